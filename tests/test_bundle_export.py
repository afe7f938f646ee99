"""What `export_bundle` writes, checked against the files themselves: the manifest's graph
signatures against the ONNX graphs' own inputs and outputs, hashes and sizes against the
bytes, the opset against each model, and the provenance against the run it came from."""
from __future__ import annotations

import json
import re
import shutil

import numpy as np
import onnx
import pytest

pytest.importorskip("torch")

from c2ftp_export.bundle import OPSET, RECIPE_KEYS, TAUS, export_bundle, recipe_of  # noqa: E402
from c2ftp_runtime.errors import InputError  # noqa: E402
from c2ftp_runtime.manifest import GRAPH_FILES, sha256_file  # noqa: E402

ONNX_DTYPES = {onnx.TensorProto.FLOAT: "float32", onnx.TensorProto.INT64: "int64", onnx.TensorProto.BOOL: "bool"}


def signature(values) -> list[dict]:
    """The ONNX graph's own inputs or outputs as the manifest writes them."""
    out = []
    for v in values:
        t = v.type.tensor_type
        shape = [d.dim_param if d.dim_param else d.dim_value for d in t.shape.dim]
        out.append({"name": v.name, "shape": shape, "dtype": ONNX_DTYPES[t.elem_type]})
    return out


def exported(tmp_path):
    """An untrained edge run exported in the test itself (not by a shared fixture, whose work
    mutmut 3 credits to the first test that sets it up only) -> (run, bundle, manifest JSON)."""
    from c2ftp.config import EDGE
    from c2ftp.training.checkpoint import save_untrained_run
    from c2ftp.training import checkpoint
    run = save_untrained_run(tmp_path / "run", EDGE, scale=(1.0, 15.0))
    dck = checkpoint.load(run / "denoiser.pt")  # a denoiser trained on other data than the coarse module
    checkpoint.save(run / "denoiser.pt", dict(dck, data=[{"dir": "elsewhere", "repeat": 2}]))
    export_bundle(run, tmp_path / "bundle")
    return run, tmp_path / "bundle", json.loads((tmp_path / "bundle" / "manifest.json").read_text())


def test_each_graphs_signature_hash_size_and_opset_are_the_files(tmp_path):
    run, bundle, m = exported(tmp_path)
    assert set(m["graphs"]) == set(GRAPH_FILES) == {"coarse", "context", "estimator"}
    for role, g in m["graphs"].items():
        path = bundle / GRAPH_FILES[role]
        model = onnx.load(str(path))
        assert g["file"] == GRAPH_FILES[role]
        assert g["inputs"] == signature(model.graph.input), role
        assert g["outputs"] == signature(model.graph.output), role
        assert g["sha256"] == sha256_file(path) and g["bytes"] == path.stat().st_size
        assert [o.version for o in model.opset_import if o.domain in ("", "ai.onnx")] == [OPSET]
    assert m["opset"] == OPSET == 17
    # the axes the runtime varies are named, the rest fixed by the feature spec
    est = m["graphs"]["estimator"]
    assert est["inputs"][0]["shape"] == ["B", "K", 25, 2] and est["outputs"][0]["shape"] == ["B", "K", 25, 2]
    assert m["graphs"]["coarse"]["outputs"][0]["shape"] == ["B", 6, 25, 5]
    assert m["graphs"]["coarse"]["inputs"][1]["shape"] == ["B", "S", 16, 2]


def test_manifest_diffusion_preset_and_provenance_come_from_the_run(tmp_path):
    from c2ftp.training import checkpoint
    run, bundle, m = exported(tmp_path)
    coarse, denoiser, preset = checkpoint.load_run(run)
    d = m["diffusion"]
    assert sorted(int(t) for t in d["schedules"]) == list(TAUS) and d["default_steps"] == 10
    assert d["k"] == preset.model.k and d["eps_basis"] == preset.model.eps_basis and d["refined"] is False
    assert np.allclose(d["betas"], np.asarray(denoiser.scheduler.betas))
    assert m["scale"] == pytest.approx([1.0, 15.0])
    assert m["preset"]["parameters"] == {"coarse": sum(p.numel() for p in coarse.parameters()),
                                         "denoiser": sum(p.numel() for p in denoiser.parameters())}
    p = m["provenance"]
    assert p["run_dir"] == str(run) and p["coarse_checkpoint"] == "coarse.pt" and p["denoiser_checkpoint"] == "denoiser.pt"
    cck, dck = checkpoint.load(run / "coarse.pt"), checkpoint.load(run / "denoiser.pt")
    assert p["training_recipe"] == recipe_of(cck, dck)
    assert set(p["training_recipe"]["coarse"]) == set(RECIPE_KEYS)
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", m["created_utc"])
    assert m["sampling"]["placement"] == "top_mode" and m["sampling"]["noise"] == "independent"


def test_recipe_of_keeps_the_recipe_keys_of_each_checkpoint():
    cck = {"preset": {"train": {"aug_mirror_p": 0.5, "joint_jerk_weight": 1.0, "lr": 3e-4}}}
    dck = {"preset": {"train": {"lat_balance": 0.5}}}
    assert recipe_of(cck, dck) == {"coarse": {"aug_mirror_p": 0.5, "joint_jerk_weight": 1.0},
                                   "denoiser": {"lat_balance": 0.5}}
    assert recipe_of({"preset": None}, {}) == {}  # older checkpoints: no recipe
    assert recipe_of({"preset": {"train": {"lr": 1}}}, {"preset": {}}) == {}


def test_a_refined_run_with_a_joint_stage_is_recorded_as_such(tiny_bundle, tmp_path):
    run, _ = tiny_bundle
    r = tmp_path / "run"
    shutil.copytree(run, r)
    shutil.copy(r / "coarse.pt", r / "joint.pt")
    shutil.copy(r / "denoiser.pt", r / "refine.pt")
    m = export_bundle(r, tmp_path / "b", placement="by_probability", noise="latin_hypercube", roads="urban")
    j = json.loads((tmp_path / "b" / "manifest.json").read_text())
    assert j["diffusion"]["refined"] is True and m.diffusion.refined is True
    assert j["provenance"]["coarse_checkpoint"] == "joint.pt" and j["provenance"]["denoiser_checkpoint"] == "refine.pt"
    assert j["sampling"]["placement"] == "by_probability" and j["sampling"]["noise"] == "latin_hypercube"
    assert j["domain"]["roads"] == "urban"


@pytest.mark.parametrize("kw,match", [({"placement": "best"}, r"placement='best'; expected one of \['top_mode'"),
                                      ({"noise": "sobol"}, r"noise='sobol'; expected one of \['independent'")])
def test_an_unknown_placement_or_noise_is_refused_before_anything_is_written(tiny_bundle, tmp_path, kw, match):
    run, _ = tiny_bundle
    with pytest.raises(InputError, match=match):
        export_bundle(run, tmp_path / "b", **kw)
    assert not (tmp_path / "b").exists() and list(tmp_path.iterdir()) == []


def test_manifest_describes_the_models_conventions(tmp_path):
    """The fields an integrator reads to feed and read the graphs: each from the run's preset
    and feature spec, each rule written out."""
    from c2ftp.config import EDGE
    from c2ftp.training import checkpoint
    from c2ftp_runtime.featurize import DEFAULT_SPEC as s
    run, bundle, m = exported(tmp_path)
    mc = EDGE.model
    assert m["estimator_kind"] == mc.eps_kind and m["social_pooling"] == mc.social
    assert m["neighbour_encoding"]["kind"] == "slots" and "ascending cell index" in m["neighbour_encoding"]["rule"]
    assert m["units"]["position"] == "m" and m["units"]["time"] == "s" and "target frame" in m["units"]["frame"]
    assert {k: m["grid"][k] for k in ("rows", "cols", "cell_m", "half_range_m", "target_cell")} == {
        "rows": s.grid_rows, "cols": s.grid_cols, "cell_m": s.cell_m, "half_range_m": s.half_range_m,
        "target_cell": s.target_cell}
    assert m["grid"]["cell_index"].startswith("col * rows + row")
    assert m["modes"] == {"count": 6, "index": "lat * num_lon + lon", "lat": ["keep", "left", "right"],
                          "lon": ["normal", "braking"]}
    assert "top_mode" in m["sampling"]["rule"] and "by_probability" in m["sampling"]["rule"]
    assert "latin_hypercube" in m["sampling"]["noise_rule"]
    d = m["diffusion"]
    assert (d["schedule"], d["beta_start"], d["beta_end"]) == ("linear", mc.beta_start, mc.beta_end)
    assert m["metrics"] == {}
    cck, dck = checkpoint.load(run / "coarse.pt"), checkpoint.load(run / "denoiser.pt")
    assert m["provenance"]["data"] == cck.get("data") and m["provenance"]["denoiser_data"] == [{"dir": "elsewhere", "repeat": 2}]
    assert m["provenance"]["training_history"] == {"coarse": len(cck.get("history", [])),
                                                   "denoiser": len(dck.get("history", []))}


def test_the_graphs_have_no_op_whose_output_can_be_empty(tmp_path):
    """Every slot goes through the LSTM (encode_all_slots): no NonZero, whose empty output
    (an LSTM batch of 0) once aborted onnxruntime."""
    _, bundle, _ = exported(tmp_path)
    for role in GRAPH_FILES:
        ops = {n.op_type for n in onnx.load(str(bundle / GRAPH_FILES[role])).graph.node}
        assert "NonZero" not in ops, role


def test_created_utc_is_utc_in_any_time_zone_and_metrics_are_kept(tiny_bundle, tmp_path, monkeypatch):
    import time
    run, _ = tiny_bundle
    monkeypatch.setenv("TZ", "Asia/Tokyo")  # UTC + 9 h
    time.tzset()
    try:
        before = time.time()
        export_bundle(run, tmp_path / "b", metrics={"ngsim": {"minADE": [0.5]}})
    finally:
        monkeypatch.delenv("TZ")
        time.tzset()
    j = json.loads((tmp_path / "b" / "manifest.json").read_text())
    import calendar
    stamp = calendar.timegm(time.strptime(j["created_utc"], "%Y-%m-%dT%H:%M:%SZ"))
    assert before - 2 <= stamp <= time.time() + 2
    assert j["metrics"] == {"ngsim": {"minADE": [0.5]}}


def test_a_preset_of_another_context_width_exports_its_own_shapes(tmp_path):
    from dataclasses import replace

    from c2ftp.config import EDGE
    from c2ftp.training.checkpoint import save_untrained_run
    preset = replace(EDGE, model=replace(EDGE.model, ctx_dim=32))
    run = save_untrained_run(tmp_path / "run", preset, scale=(1.0, 15.0))
    export_bundle(run, tmp_path / "b")
    j = json.loads((tmp_path / "b" / "manifest.json").read_text())
    assert j["graphs"]["context"]["outputs"][0]["shape"] == ["B", 32]
    model = onnx.load(str(tmp_path / "b" / GRAPH_FILES["estimator"]))
    assert signature(model.graph.input)[1] == {"name": "context", "shape": ["B", 32], "dtype": "float32"}


def test_a_coarse_module_with_the_residual_ramp_exports_at_parity(tmp_path):
    """residual_ramp is traced into the coarse graph: the bundle's coarse Gaussians and its
    whole loop match torch's within the export tolerance, and differ from the same weights'
    without the ramp (so the graph holds it)."""
    from dataclasses import replace

    from c2ftp.config import EDGE
    from c2ftp.training.checkpoint import save_untrained_run
    from c2ftp_export.cli import PARITY_TOL_M
    from c2ftp_export.parity import parity
    from c2ftp_runtime.synthetic import scene_inputs
    h, nb, m = scene_inputs(4, seed=1)
    ramps = {}
    for ramp in (True, False):
        run = save_untrained_run(tmp_path / f"run{ramp}", replace(EDGE, model=replace(EDGE.model, residual_ramp=ramp)),
                                 scale=(1.0, 15.0))
        export_bundle(run, tmp_path / f"b{ramp}")
        ramps[ramp] = parity(run, tmp_path / f"b{ramp}", h, nb, m, steps=(3,), k=4)
    rep = ramps[True]
    assert rep["max_abs_loop_m"] <= PARITY_TOL_M and all(g["max_abs"] <= PARITY_TOL_M for g in rep["graphs"].values())
    from c2ftp_runtime import Predictor
    means = [Predictor(tmp_path / f"b{r}", steps=3).predict(h, nb, m, seed=0).coarse[..., :2] for r in (True, False)]
    assert np.abs(means[0] - means[1]).max() > 1e-3
