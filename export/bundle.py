"""Write one bundle directory: three ONNX graphs + manifest.json + MODEL_CARD.md."""
from __future__ import annotations

import time
import warnings
from pathlib import Path

import onnx
import onnxruntime as ort
import torch

from c2ftp.io import atomic_dir, atomic_write_json
from c2ftp.training import checkpoint
from c2ftp_runtime.featurize import FeatureSpec
from c2ftp_runtime.manifest import (FORMAT_VERSION, GRAPH_FILES, MANIFEST_FILE, Diffusion, Manifest, schedule_from,
                                    sha256_file)
from c2ftp_runtime.sampling import check_sampling

from .graphs import CoarseGraph, ContextGraph, EstimatorGraph
from .model_card import model_card

OPSET = 17
TAUS = (3, 10, 15)
DEFAULT_TAU = 10  # the Predictor's default tau (manifest diffusion.default_steps)
# Neighbours enter the graphs as S slots (the occupied cells, S >= 1 by construction, see
# c2ftp_runtime/slots.py); every slot goes through the LSTM and unused ones are zeroed, so no
# graph holds a NonZero / ScatterND whose output can be empty (onnxruntime 1.32 aborted the
# process on an LSTM batch of 0 in the earlier gathered path).
NEIGHBOUR_ENCODING = "slots"


RECIPE_KEYS = ("aug_mirror_p", "aug_speed_range", "aug_truncate_p", "lat_focal_gamma", "lat_balance", "joint_placement", "joint_jerk_weight")


def recipe_of(cck: dict, dck: dict) -> dict:
    """The training settings of the two checkpoints that change what the model learned from
    (augmentation, lateral weighting, joint placement); older checkpoints lack them -> {}."""
    out = {}
    for name, ck in (("coarse", cck), ("denoiser", dck)):
        train = (ck.get("preset") or {}).get("train", {})
        got = {k: train[k] for k in RECIPE_KEYS if k in train}
        if got:
            out[name] = got
    return out


def dummy_inputs(spec: FeatureSpec, b: int = 2, k: int = 3, ctx_dim: int = 64, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    s = 3
    hist = torch.randn(b, spec.num_hist_steps, 2, generator=g)
    slot_nbrs = torch.randn(b, s, spec.num_hist_steps, 2, generator=g)
    slot_cell = torch.stack([torch.randperm(spec.num_cells, generator=g)[:s] for _ in range(b)])
    slot_mask = torch.rand(b, s, generator=g) > 0.3
    y = torch.randn(b, k, spec.num_fut_steps, 2, generator=g)
    ctx = torch.randn(b, ctx_dim, generator=g)
    beta = torch.full((b,), 0.01)
    return (hist, slot_nbrs, slot_cell, slot_mask), (y, ctx, beta)


def _io_spec(spec: FeatureSpec, ctx_dim: int) -> dict:
    th, tf = spec.num_hist_steps, spec.num_fut_steps
    hist = {"name": "hist", "shape": ["B", th, 2], "dtype": "float32"}
    slot_nbrs = {"name": "slot_nbrs", "shape": ["B", "S", th, 2], "dtype": "float32"}
    slot_cell = {"name": "slot_cell", "shape": ["B", "S"], "dtype": "int64"}
    slot_mask = {"name": "slot_mask", "shape": ["B", "S"], "dtype": "bool"}
    return {
        "coarse": {"inputs": [hist, slot_nbrs, slot_cell, slot_mask],
                   "outputs": [{"name": "gauss", "shape": ["B", 6, tf, 5], "dtype": "float32"},
                               {"name": "mode_probs", "shape": ["B", 6], "dtype": "float32"}]},
        "context": {"inputs": [hist, slot_nbrs, slot_mask],
                    "outputs": [{"name": "context", "shape": ["B", ctx_dim], "dtype": "float32"}]},
        "estimator": {"inputs": [{"name": "y", "shape": ["B", "K", tf, 2], "dtype": "float32"},
                                 {"name": "context", "shape": ["B", ctx_dim], "dtype": "float32"},
                                 {"name": "beta", "shape": ["B"], "dtype": "float32"}],
                      "outputs": [{"name": "eps", "shape": ["B", "K", tf, 2], "dtype": "float32"}]},
    }


def _export_one(module, args, path: Path, io: dict) -> None:
    names_in = [i["name"] for i in io["inputs"]]
    names_out = [o["name"] for o in io["outputs"]]
    dyn = {}
    for t in io["inputs"] + io["outputs"]:
        axes = {i: a for i, a in enumerate(t["shape"]) if isinstance(a, str)}
        if axes:
            dyn[t["name"]] = axes
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(module, args, str(path), input_names=names_in, output_names=names_out,
                          dynamic_axes=dyn, opset_version=OPSET, dynamo=False, do_constant_folding=True)
    onnx.checker.check_model(onnx.load(str(path)), full_check=True)
    ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])


def export_bundle(run_dir: Path, out: Path, metrics: dict | None = None,
                  placement: str = "top_mode", roads: str = "highway", noise: str = "independent",
                  refine_blend=None) -> Manifest:
    """Export the run's coarse (joint.pt when present) and denoiser to ``out``; ``refine_blend``:
    the refinement's weight per future step (c2ftp/evaluation/blend.py), None for the plain loop."""
    run_dir = Path(run_dir)
    coarse, denoiser, preset = checkpoint.load_run(run_dir)
    dck = checkpoint.load(checkpoint.denoiser_file(run_dir))
    cfile = "joint.pt" if (run_dir / "joint.pt").exists() else "coarse.pt"
    check_sampling(placement, noise)
    cck = checkpoint.load(run_dir / cfile)
    spec = FeatureSpec.from_dict(cck["feature_spec"])
    mc = preset.model
    coarse.encode_all_slots = True
    io = _io_spec(spec, mc.ctx_dim)
    scene, step = dummy_inputs(spec, ctx_dim=mc.ctx_dim)
    sched = denoiser.scheduler
    with atomic_dir(Path(out)) as tmp:
        with torch.no_grad():
            _export_one(CoarseGraph(coarse).eval(), scene, tmp / GRAPH_FILES["coarse"], io["coarse"])
            _export_one(ContextGraph(denoiser).eval(), (scene[0], scene[1], scene[3]), tmp / GRAPH_FILES["context"], io["context"])
            _export_one(EstimatorGraph(denoiser).eval(), step, tmp / GRAPH_FILES["estimator"], io["estimator"])
        graphs = {role: dict(io[role], file=fname, sha256=sha256_file(tmp / fname),
                             bytes=(tmp / fname).stat().st_size)
                  for role, fname in GRAPH_FILES.items()}
        n_params = {"coarse": sum(p.numel() for p in coarse.parameters()),
                    "denoiser": sum(p.numel() for p in denoiser.parameters())}
        dfile = checkpoint.denoiser_file(run_dir)
        diffusion = Diffusion(betas=tuple(sched.betas.tolist()), eta=sched.eta, k=mc.k, default_steps=DEFAULT_TAU,
                              schedules={t: schedule_from(sched, t) for t in TAUS}, schedule="linear",
                              beta_start=mc.beta_start, beta_end=mc.beta_end, eps_basis=mc.eps_basis,
                              refined=dfile.name == "refine.pt",
                              refine_blend=None if refine_blend is None else tuple(float(v) for v in refine_blend))
        manifest = Manifest(
            format_version=FORMAT_VERSION,
            created_utc=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            preset={"name": preset.name, "model": preset.to_dict()["model"], "parameters": n_params},
            estimator_kind=mc.eps_kind, social_pooling=mc.social, neighbour_encoding=NEIGHBOUR_ENCODING,
            neighbour_rule="the occupied grid cells in ascending cell index, padded with zeros, cell 0 and "
                           "mask False to S = max(1, most occupied cells of a target in the call)",
            units={"position": "m", "time": "s",
                   "frame": "target frame: origin at the target's position at the prediction "
                            "time; y along its direction of travel (the row's heading, else its motion), "
                            "x to the right of it (docs/FRAMES.md)"},
            feature_spec=spec,
            grid={"rows": spec.grid_rows, "cols": spec.grid_cols, "cell_m": spec.cell_m,
                  "cell_index": "col * rows + row; cols = left, own, right lane (lane ids when both "
                                "rows have one, else floor(dx / lane_width_m + 0.5)); "
                                "row = floor((dy + half_range_m) / cell_m + 0.5)",
                  "half_range_m": spec.half_range_m, "target_cell": spec.target_cell},
            modes={"count": mc.num_modes, "index": "lat * num_lon + lon",
                   "lat": ["keep", "left", "right"], "lon": ["normal", "braking"]},
            scale=tuple(float(v) for v in denoiser.scale.tolist()),
            roads=roads,
            placement=placement,
            placement_rule="top_mode: all K samples from the most probable mode (Algorithm 1); "
                           "by_probability: round(K p_m) from mode m by largest remainders, "
                           "modes in order of probability",
            noise=noise,
            noise_rule="independent: one standard-normal pair per sample (Philox, shared by its "
                       "25 steps); latin_hypercube: those pairs stratified within each mode's "
                       "samples, per axis the n samples take Phi^-1((r + 0.5) / n) by the rank r "
                       "of their own draw",
            diffusion=diffusion,
            graphs=graphs,
            opset=OPSET,
            provenance={"run_dir": str(run_dir), "coarse_checkpoint": cfile, "denoiser_checkpoint": dfile.name,
                        "data": cck.get("data"), "denoiser_data": dck.get("data"), "training_history": {
                            "coarse": len(cck.get("history", [])), "denoiser": len(dck.get("history", []))},
                        "training_recipe": recipe_of(cck, dck)},
            metrics=metrics or {},
        )
        manifest.check(str(tmp / MANIFEST_FILE))
        atomic_write_json(tmp / MANIFEST_FILE, manifest.to_json())
        (tmp / "MODEL_CARD.md").write_text(model_card(manifest.to_json()))
    return manifest
