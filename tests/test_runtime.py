"""The torch-free runtime: parity with torch, validation errors, determinism, threads."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import threading

import numpy as np
import pytest

from c2ftp_runtime import BundleError, InputError, Predictor
from c2ftp_runtime.manifest import FORMAT_VERSION, Manifest, load_manifest

from .conftest import ROOT, scene_inputs


def copy_bundle(src, dst):
    shutil.copytree(src, dst)
    return dst


def test_parity_torch_vs_onnxruntime_within_1e4(tiny_bundle, metric_samples):
    from c2ftp_export.parity import parity
    run, bundle = tiny_bundle
    s = metric_samples
    idx = np.random.default_rng(0).choice(len(s), 32, replace=False)
    rep = parity(run, bundle, s.hist[idx], s.nbrs[idx], s.nbrs_mask[idx])
    assert set(rep["loop"]) == {"3", "10", "15"}
    assert rep["max_abs_loop_m"] < 1e-4
    for g in rep["graphs"].values():
        assert g["max_abs"] < 1e-4 and len(g["worst_index"]) >= 2
    assert all(r["modes_agree"] for r in rep["loop"].values())


def test_manifest_contents(tiny_bundle):
    _, bundle = tiny_bundle
    m = load_manifest(bundle)
    raw = json.loads((bundle / "manifest.json").read_text())
    assert m.format_version == raw["format_version"] == "1.7"
    assert raw["diffusion"]["refine_blend"] is None and m.diffusion.refine_blend is None  # exported without one
    assert m.noise in ("independent", "latin_hypercube")
    for key in ("lane_width_m", "heading_window_s", "min_motion_m", "max_heading_diff_deg"):
        assert key in raw["feature_spec"]  # the frame rule travels with the bundle
    assert m.estimator_kind == "mlp" and m.social_pooling == "sparse"
    assert m.neighbour_encoding == raw["neighbour_encoding"]["kind"] == "slots"
    assert [i["name"] for i in m.graphs["coarse"]["inputs"]] == ["hist", "slot_nbrs", "slot_cell", "slot_mask"]
    assert set(raw["diffusion"]["schedules"]) == {"3", "10", "15"} and set(m.diffusion.schedules) == {3, 10, 15}
    assert len(m.diffusion.betas) == 100 and m.diffusion.default_steps == 10 and m.diffusion.k == 20
    assert m.feature_spec.num_hist_steps == 16 and len(m.scale) == 2
    assert m.diffusion.eps_basis == 0 and m.diffusion.refined is False  # an untrained stage-1 run
    assert Manifest.from_json(m.to_json()) == m  # export writes what the runtime reads
    assert (bundle / "MODEL_CARD.md").read_text().startswith("# C2F-TP Edge model card")


def test_prediction_shapes_and_same_seed_bitwise(tiny_bundle):
    _, bundle = tiny_bundle
    h, nb, m = scene_inputs(3)
    p = Predictor(bundle, steps=10, k=20, seed=5)
    a, b = p.predict(h, nb, m), p.predict(h, nb, m)
    assert a.trajectories.shape == (3, 20, 25, 2) and a.mode_probs.shape == (3, 6)
    assert a.coarse.shape == (3, 6, 25, 5) and a.mode.shape == (3,)
    assert np.array_equal(a.trajectories, b.trajectories)
    c = Predictor(bundle, steps=10, k=20, seed=6).predict(h, nb, m)
    assert not np.array_equal(a.trajectories, c.trajectories)


@pytest.mark.parametrize("b", [1, 64])
def test_no_neighbours_at_all(tiny_bundle, b):
    """onnxruntime once aborted the process on an empty neighbour batch: run in a child."""
    _, bundle = tiny_bundle
    code = f"""
import numpy as np
from c2ftp_runtime import Predictor
h = np.cumsum(np.ones(({b}, 16, 2), np.float32), axis=1); h -= h[:, -1:]
out = Predictor({str(bundle)!r}, steps=3).predict(h, np.zeros(({b}, 39, 16, 2), np.float32), np.zeros(({b}, 39), bool))
assert out.trajectories.shape == ({b}, 20, 25, 2) and np.all(np.isfinite(out.trajectories))
print("ok")
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


BASELINE_1_0 = ROOT / "runtime" / "tests" / "fixtures" / "c2ftp-edge-1.0"


def test_format_1_0_bundle_still_loads_and_matches_its_checkpoints(metric_samples):
    """The bundle shipped at 76a3565 (dense 39-cell inputs, transformer estimator): the
    runtime reads it and reproduces torch eager of its own checkpoints."""
    pytest.importorskip("torch")
    from c2ftp_export.parity import parity
    p = Predictor(BASELINE_1_0, steps=3)
    assert p.manifest.format_version == "1.0" and p.neighbour_encoding == "dense"
    assert p.estimator_kind == "transformer"
    s = metric_samples
    idx = np.random.default_rng(1).choice(len(s), 8, replace=False)
    rep = parity(BASELINE_1_0 / "run", BASELINE_1_0, s.hist[idx], s.nbrs[idx], s.nbrs_mask[idx], steps=(3,))
    assert rep["max_abs_loop_m"] < 1e-3 and all(g["max_abs"] < 1e-3 for g in rep["graphs"].values())


def test_one_vs_two_threads_equal(tiny_bundle):
    _, bundle = tiny_bundle
    h, nb, m = scene_inputs(8, seed=3)
    a = Predictor(bundle, threads=1).predict(h, nb, m)
    b = Predictor(bundle, threads=2).predict(h, nb, m)
    assert np.max(np.abs(a.trajectories - b.trajectories)) < 1e-5


def test_four_threads_at_once_equal_serial(tiny_bundle):
    _, bundle = tiny_bundle
    p = Predictor(bundle, steps=3)
    inputs = [scene_inputs(2, seed=s) for s in range(8)]
    serial = [p.predict(*x, seed=i).trajectories for i, x in enumerate(inputs)]
    got = [None] * 8

    def work(j):
        for i in range(j, 8, 4):
            got[i] = p.predict(*inputs[i], seed=i).trajectories
    ts = [threading.Thread(target=work, args=(j,)) for j in range(4)]
    [t.start() for t in ts]
    [t.join() for t in ts]
    for a, b in zip(serial, got):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("case,match", [
    ("dtype", "dtype float64; expected float32"), ("shape", r"shape \[2, 15, 2\]; expected"),
    ("nan", "expected finite"), ("inf", "expected finite"), ("empty", "empty batch"),
    ("mask_dtype", "nbrs_mask: dtype"), ("batch", "batch 1; expected 2")])
def test_bad_inputs_raise(tiny_bundle, case, match):
    _, bundle = tiny_bundle
    p = Predictor(bundle, steps=3)
    h, nb, m = scene_inputs(2)
    if case == "dtype":
        h = h.astype(np.float64)
    elif case == "shape":
        h = h[:, 1:]
    elif case == "nan":
        nb[1, 3, 2, 0] = np.nan
    elif case == "inf":
        h[0, 0, 1] = np.inf
    elif case == "empty":
        h, nb, m = h[:0], nb[:0], m[:0]
    elif case == "mask_dtype":
        m = m.astype(np.float32)
    elif case == "batch":
        m = m[:1]
    with pytest.raises(InputError, match=match):
        p.predict(h, nb, m)


def test_unknown_tau_and_k(tiny_bundle):
    _, bundle = tiny_bundle
    with pytest.raises(InputError, match=r"steps=0; expected an integer in 1..100"):
        Predictor(bundle, steps=0)
    with pytest.raises(InputError, match="steps=101"):
        Predictor(bundle, steps=101)
    with pytest.raises(InputError, match="k=0"):
        Predictor(bundle, k=0)


def test_bundle_errors(tiny_bundle, tmp_path):
    _, bundle = tiny_bundle
    b = copy_bundle(bundle, tmp_path / "major")
    m = json.loads((b / "manifest.json").read_text())
    m["format_version"] = "2.0"
    (b / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(BundleError, match=r"2\.0.*" + FORMAT_VERSION.replace(".", r"\.")):
        Predictor(b)
    b = copy_bundle(bundle, tmp_path / "missing")
    (b / "estimator.onnx").unlink()
    with pytest.raises(BundleError, match="estimator.*missing"):
        Predictor(b)
    b = copy_bundle(bundle, tmp_path / "sha")
    with open(b / "context.onnx", "ab") as f:
        f.write(b"\0")
    with pytest.raises(BundleError, match="sha256"):
        Predictor(b)
    with pytest.raises(BundleError, match="not found"):
        Predictor(tmp_path / "nothing")


def test_minor_version_accepted(tiny_bundle, tmp_path):
    _, bundle = tiny_bundle
    b = copy_bundle(bundle, tmp_path / "minor")
    m = json.loads((b / "manifest.json").read_text())
    m["format_version"] = "1.7"
    (b / "manifest.json").write_text(json.dumps(m))
    Predictor(b, steps=3).predict(*scene_inputs(1))


def test_predict_tracks_matches_featurized_predict(tiny_bundle, metric_samples):
    from c2ftp.data.track_csv import read_track_csv
    _, bundle = tiny_bundle
    t = read_track_csv(ROOT / "c2ftp" / "assets" / "ngsim_us101_sample.csv")
    now = 300.0
    sel = (t.t_s <= now + 1e-6) & (t.t_s > now - 3.5)
    p = Predictor(bundle, steps=3, seed=1)
    tp = p.predict_tracks(t.vehicle_id[sel], t.t_s[sel], t.x_m[sel], t.y_m[sel], t.lane[sel])
    assert tp.vehicle_ids.size >= 2
    direct = p.predict(tp.hist, *_feats(t, sel), seed=1)
    assert np.array_equal(direct.trajectories, tp.prediction.trajectories)


def _feats(t, sel):
    from c2ftp_runtime.featurize import featurize_scene
    _, f = featurize_scene(t.vehicle_id[sel], t.t_s[sel], t.x_m[sel], t.y_m[sel], t.lane[sel])
    return f.nbrs, f.nbrs_mask


def test_runtime_without_torch_subprocess(tiny_bundle):
    _, bundle = tiny_bundle
    code = f"""
import sys
sys.modules['torch'] = None  # any import of torch now fails
import numpy as np
import c2ftp_runtime
from c2ftp_runtime import Predictor
rng = np.random.default_rng(0)
h = rng.normal(size=(2, 16, 2)).astype(np.float32)
h -= h[:, -1:]
nb = np.zeros((2, 39, 16, 2), np.float32)
m = np.zeros((2, 39), bool)
out = Predictor({str(bundle)!r}, steps=3).predict(h, nb, m)
assert out.trajectories.shape == (2, 20, 25, 2)
assert 'torch' not in [k for k, v in sys.modules.items() if v is not None]
assert not any(k == 'c2ftp' or k.startswith('c2ftp.') for k in sys.modules)
print('ok')
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


@pytest.mark.parametrize("name,why", [("../estimator.onnx", "leaves the bundle"),
                                      ("/etc/passwd", "leaves the bundle"),
                                      ("link.onnx", "symlink"), ("", "expected a file name")])
def test_manifest_graph_files_confined_to_the_bundle(tiny_bundle, tmp_path, name, why):
    _, bundle = tiny_bundle
    b = copy_bundle(bundle, tmp_path / "b")
    shutil.copy(b / "estimator.onnx", tmp_path / "estimator.onnx")  # a valid graph just outside
    (b / "link.onnx").symlink_to(tmp_path / "estimator.onnx")
    m = json.loads((b / "manifest.json").read_text())
    m["graphs"]["estimator"]["file"] = name
    (b / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(BundleError, match=why):
        Predictor(b, verify_hashes=False)


@pytest.mark.parametrize("version", ["1.x", "1", 1.1, "v1.1", "1.1.0"])
def test_format_version_must_be_major_minor_text(tiny_bundle, tmp_path, version):
    _, bundle = tiny_bundle
    b = copy_bundle(bundle, tmp_path / "v")
    m = json.loads((b / "manifest.json").read_text())
    m["format_version"] = version
    (b / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(BundleError, match="major.minor"):
        Predictor(b)


@pytest.mark.parametrize("kw,match", [({"seed": -1}, "seed=-1"), ({"seed": 2 ** 64}, "seed="),
                                      ({"seed": 1.5}, "seed=1.5"), ({"threads": 0}, "threads=0"),
                                      ({"threads": True}, "threads=True"), ({"k": True}, "k=True"),
                                      ({"steps": 2.0}, "steps=2.0"), ({"steps": True}, "steps=True")])
def test_arguments_refused_at_construction(tiny_bundle, kw, match):
    _, bundle = tiny_bundle
    with pytest.raises(InputError, match=match):
        Predictor(bundle, **kw)


def test_per_call_seed_validated_and_honoured(tiny_bundle):
    _, bundle = tiny_bundle
    p = Predictor(bundle, steps=3, seed=0)
    h, nb, m = scene_inputs(2)
    with pytest.raises(InputError, match="seed=-3"):
        p.predict(h, nb, m, seed=-3)
    a = p.predict(h, nb, m, seed=9).trajectories
    assert np.array_equal(a, Predictor(bundle, steps=3, seed=9).predict(h, nb, m).trajectories)
    assert not np.array_equal(a, p.predict(h, nb, m).trajectories)
