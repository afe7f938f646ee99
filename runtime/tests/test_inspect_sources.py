"""`inspect_bundle` (what a bundle holds and its problems, never raising), the native core's
source hash (_sources.py) by hand, and the synthetic scenes the benchmarks use. Torch-free."""
from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE
from c2ftp_runtime._sources import sources_sha256
from c2ftp_runtime.featurize import FeatureSpec
from c2ftp_runtime.inspect_bundle import format_inspection, inspect_bundle
from c2ftp_runtime.plausibility import check_inputs
from c2ftp_runtime.synthetic import scene_inputs

from bundle_edits import SHIPPED, bundle_copy, edit_manifest  # noqa: E402

RAW = json.loads((DEFAULT_BUNDLE / "manifest.json").read_text())


def test_the_shipped_bundle_inspects_ok_with_the_manifests_facts():
    r = inspect_bundle(DEFAULT_BUNDLE)
    d = RAW["diffusion"]
    assert r["ok"] and r["problems"] == [] and r["bundle"] == str(DEFAULT_BUNDLE)
    assert r["format_version"] == RAW["format_version"]
    assert r["diffusion"] == {"num_steps": d["num_steps"], "tau_tabulated": sorted(int(t) for t in d["schedules"]),
                              "default_steps": d["default_steps"], "k": d["k"], "eta": d["eta"],
                              "eps_basis": d["eps_basis"], "refined": d["refined"], "refine_blend": d["refine_blend"]}
    assert r["turns"] == RAW["sampling"]["turns"] and r["turns"]["share"] > 0  # the shipped bundle has the rule
    text = format_inspection(r)
    assert "refinement weight per step: 0 for steps 1-10, 1 at step 25" in text
    assert f"turning histories (|yaw rate| >= {r['turns']['min_yaw_rate_rad_s']:g} rad/s)" in text
    assert r["preset"]["name"] == RAW["preset"]["name"] and r["preset"]["parameters"] == RAW["preset"]["parameters"]
    assert r["placement"] == RAW["sampling"]["placement"] and r["noise"] == RAW["sampling"]["noise"]
    assert set(r["graphs"]) == set(RAW["graphs"]) and all(g["sha256_ok"] for g in r["graphs"].values())
    for role, g in RAW["graphs"].items():
        assert r["graphs"][role]["sha256"] == g["sha256"] and r["graphs"][role]["bytes"] == g["bytes"]
    text = format_inspection(r).splitlines()
    assert text[0] == f"bundle {DEFAULT_BUNDLE}: OK"
    assert text[1].startswith(f"format version {RAW['format_version']}; preset {RAW['preset']['name']} (")
    assert any(t.startswith(f"diffusion: T = {d['num_steps']}, tau tabulated ") and f"K = {d['k']}" in t for t in text)
    assert f"estimator: eps on {d['eps_basis']} DCT components per axis; fine-tuned through the reverse loop" in text
    assert sum("sha256 ok" in t for t in text) == len(RAW["graphs"]) and not any(t.startswith("problem:") for t in text)
    assert sum(t.startswith("  metrics at export, ") for t in text) == len(RAW.get("metrics") or {})
    assert r["scale"] == RAW["scale"] and r["roads"] == RAW["domain"]["roads"]
    for role, g in RAW["graphs"].items():
        assert r["graphs"][role]["inputs"] == g["inputs"] and r["graphs"][role]["outputs"] == g["outputs"]
    p = RAW["preset"]
    params = ", ".join(f"{k} {v:,}" for k, v in p["parameters"].items())
    assert text[1] == f"format version {RAW['format_version']}; preset {p['name']} ({params} parameters)"
    assert text[2] == (f"estimator {RAW['estimator_kind']}, social pooling {RAW['social_pooling']}, "
                       f"neighbours as {RAW['neighbour_encoding']['kind']}")
    assert text[3] == (f"diffusion: T = {d['num_steps']}, tau tabulated {sorted(int(t) for t in d['schedules'])} "
                       f"(default {d['default_steps']}), K = {d['k']}, eta = {d['eta']}; scale {RAW['scale']}")
    assert text[5].startswith("refinement weight per step: ") and text[7].startswith("turning histories")
    assert text[6] == (f"samples placed: {RAW['sampling']['placement']}, noise {RAW['sampling']['noise']}; "
                       f"meant for {RAW['domain']['roads']} roads")
    role, g = next(iter(RAW["graphs"].items()))
    assert text[8] == f"  {role}: {g['file']} ({g['bytes']:,} bytes, sha256 ok)"
    assert text[9] == "    in:  " + ", ".join(f"{t['name']} {t['dtype']} {t['shape']}" for t in g["inputs"])


def test_a_missing_or_unreadable_manifest_is_a_problem_not_an_exception(tmp_path):
    r = inspect_bundle(tmp_path)
    assert not r["ok"] and len(r["problems"]) == 1 and "manifest.json" in r["problems"][0]
    assert "format_version" not in r and format_inspection(r).splitlines()[0].endswith(": BROKEN")
    (tmp_path / "manifest.json").write_text("{not json")
    r = inspect_bundle(tmp_path)
    assert not r["ok"] and "Expecting property name" in r["problems"][0]


def test_a_tampered_graph_shows_its_mismatch_and_the_loading_error(tmp_path):
    b = bundle_copy(tmp_path, src=SHIPPED)
    role, g = next(iter(RAW["graphs"].items()))
    with open(b / g["file"], "ab") as f:
        f.write(b"x")
    r = inspect_bundle(b)
    assert not r["ok"] and r["graphs"][role]["sha256_ok"] is False
    assert any("sha256 does not match" in p for p in r["problems"])
    text = format_inspection(r)
    assert f"  {role}: {g['file']} (" in text and "sha256 MISMATCH" in text and "problem: " in text


def test_a_manifest_error_is_reported_once(tmp_path):
    b = bundle_copy(tmp_path, src=SHIPPED)
    edit_manifest(b, lambda m: m.update(format_version="9.0"))
    r = inspect_bundle(b)
    assert not r["ok"] and len(r["problems"]) == 1 and "9.0" in r["problems"][0] and "format_version" not in r
    edit_manifest(b, lambda m: m.update(format_version=RAW["format_version"], scale=[1.0]))
    r = inspect_bundle(b)
    assert r["problems"] == [f"{b / 'manifest.json'}: scale [1.0]; expected two positive metres per unit"]
    b2 = bundle_copy(tmp_path, "b2", src=SHIPPED)
    edit_manifest(b2, lambda m: m["diffusion"]["schedules"].pop(str(m["diffusion"]["default_steps"])))
    r = inspect_bundle(b2)  # loads for inspection; what the graphs' check adds is reported too
    assert r["ok"] == (r["problems"] == []) and r["diffusion"]["tau_tabulated"] == sorted(
        int(t) for t in RAW["diffusion"]["schedules"] if int(t) != RAW["diffusion"]["default_steps"])


def test_unreadable_metrics_are_said_so(tmp_path):
    r = inspect_bundle(DEFAULT_BUNDLE)
    r["metrics"] = {"x": {"models": {}}, "y": {"n_samples": 3, "models": {"c2ftp": {"minADE": [1.0, 0.5],
                                                                                    "minFDE": [2.0, 0.75]}}}}
    text = format_inspection(r)
    assert "  metrics at export, x: (unreadable)" in text
    assert "  metrics at export, y: n = 3, minADE@5s 0.500 m, minFDE@5s 0.750 m" in text


def test_source_hash_by_hand(tmp_path):
    assert sources_sha256(tmp_path) is None
    (tmp_path / "b.cpp").write_bytes(b"int b;")
    (tmp_path / "a.hpp").write_bytes(b"int a;")
    (tmp_path / "notes.txt").write_bytes(b"ignored")
    want = hashlib.sha256(b"a.hpp\0int a;\0" + b"b.cpp\0int b;\0").hexdigest()
    assert sources_sha256(tmp_path) == want
    (tmp_path / "notes.txt").write_bytes(b"changed")
    assert sources_sha256(tmp_path) == want
    (tmp_path / "b.cpp").write_bytes(b"int b; ")
    assert sources_sha256(tmp_path) != want


def test_synthetic_defaults_and_the_documented_geometry():
    h, nb, m = scene_inputs()
    assert h.shape[0] == 3 and all(np.array_equal(a, b) for a, b in zip((h, nb, m), scene_inputs(3, 0, 0.2)))
    h, nb, m = scene_inputs(400, seed=5, present=0.5)
    steps = np.diff(h, axis=1)
    assert abs(steps.mean()) < 0.05 and abs(steps.std() - 1.0) < 0.05  # a unit random walk
    rows, cols = np.arange(39) % 13 - 6, np.arange(39) // 13 - 1
    now = nb[:, :, -1]
    dy = now[..., 1] - 4.572 * rows
    dx = now[..., 0] - 3.7 * cols
    assert np.all(np.abs(dy[m]) <= 2.2 + 1e-5) and dy[m].std() > 1.0  # inside its cell, spread over it
    assert np.all(np.abs(dx[m]) < 1.85) and abs(dx[m].std() - 0.3) < 0.05
    v = np.diff(nb, axis=2)[m]  # [P, 15, 2]: straight at a constant velocity ...
    assert np.allclose(v, v[:, :1], atol=1e-4) and abs(v[:, 0].std() / 0.2 - 1.0) < 0.1  # ... N(0, 1) m/s
    assert abs(v[:, 0].mean() / 0.2) < 0.1


@pytest.mark.parametrize("present", [0.0, 0.2, 1.0])
def test_synthetic_scenes_are_plausible_and_as_documented(present):
    h, nb, m = scene_inputs(50, seed=3, present=present)
    assert h.shape == (50, 16, 2) and nb.shape == (50, 39, 16, 2) and m.shape == (50, 39)
    assert h.dtype == np.float32 and nb.dtype == np.float32 and m.dtype == bool
    assert np.all(h[:, -1] == 0) and not m[:, 19].any() and not nb[~m].any()
    assert abs(m.mean() - present * 38 / 39) < 0.06
    check_inputs(h.astype(np.float64), nb.astype(np.float64), m, FeatureSpec())
    a, b = scene_inputs(5, seed=3, present=present), scene_inputs(5, seed=4, present=present)
    assert np.array_equal(a[0], scene_inputs(5, seed=3, present=present)[0]) and not np.array_equal(a[0], b[0])
    if present:
        col = np.arange(39) // 13 - 1
        now = nb[:, :, -1]
        assert np.all(np.abs(now[..., 0][m] - 3.7 * np.broadcast_to(col, m.shape)[m]) < 1.5)
