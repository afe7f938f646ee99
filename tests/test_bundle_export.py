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


@pytest.fixture(scope="module")
def manifest(tiny_bundle):
    run, bundle = tiny_bundle
    return run, bundle, json.loads((bundle / "manifest.json").read_text())


def test_each_graphs_signature_hash_size_and_opset_are_the_files(manifest):
    run, bundle, m = manifest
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


def test_manifest_diffusion_preset_and_provenance_come_from_the_run(manifest):
    from c2ftp.training import checkpoint
    run, bundle, m = manifest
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
