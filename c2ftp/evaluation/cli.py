"""``c2ftp evaluate``: checkpoint (torch) or bundle (runtime, no torch) on a test set."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from c2ftp.data.samples import SampleSet
from c2ftp.data.tracks import DataFormatError
from c2ftp.io import atomic_write_json
from c2ftp.progress import progress

from c2ftp_runtime.featurize import DEFAULT_SPEC

from .plots import case_study, pick_cases
from .report import PAPER_NOTE, build_report, markdown, summary_ok

CHUNK = 256


CHECKPOINT_PLACEMENT, CHECKPOINT_NOISE = "by_probability", "latin_hypercube"  # the shipped recipe's


def predict_checkpoint(run_dir, s: SampleSet, steps: int, k: int, seed: int, show=True, placement=None,
                       noise=None, chunk: int = CHUNK):
    """The torch model doing what the runtime does (c2ftp.modules.coarse_to_fine with the
    runtime's sample chain: placement and noise, target j from (seed, j) whatever the chunk)."""
    import torch

    from c2ftp.modules.coarse_to_fine import coarse_to_fine, runtime_sampler
    from c2ftp.training.checkpoint import load_run
    placement = placement or CHECKPOINT_PLACEMENT
    noise = noise or CHECKPOINT_NOISE
    coarse, denoiser, _ = load_run(run_dir)
    refined, samples, means, gausses, probss = [], [], [], [], []
    n = len(s)
    feats = model_inputs(s)
    with torch.no_grad(), progress(total=(n + chunk - 1) // chunk, desc="evaluate", disable=not show) as bar:
        for a in range(0, n, chunk):
            h, nb, m = (torch.from_numpy(x[a:a + chunk]) for x in feats)
            out = coarse_to_fine(coarse, denoiser, h, nb, m, steps, runtime_sampler(k, placement, noise, seed, a))
            gausses.append(out.gauss.numpy())
            probss.append(out.probs.numpy())
            refined.append(out.refined.numpy())
            samples.append(out.samples.numpy())
            means.append(out.gauss[torch.arange(out.gauss.shape[0]), out.probs.argmax(-1)][..., :2].numpy())
            bar.update(1)
    return _outputs(refined, samples, means, gausses, probss)


def _outputs(*parts) -> dict:
    names = ("refined", "samples", "means", "gauss", "probs")
    return {n: np.concatenate(p) for n, p in zip(names, parts)}


def predict_bundle(bundle, s: SampleSet, steps: int, k: int, seed: int, show=True, threads=None,
                   plausibility=True, providers=None, placement=None, noise=None, chunk: int = CHUNK,
                   lane_paths=None):
    """The runtime on every sample; target j draws from (seed, j) whatever ``chunk`` is.
    ``lane_paths``: None, or [len(s)] entries of target-frame polylines (scene_lanes.py)."""
    from c2ftp_runtime import Predictor
    p = Predictor(bundle, steps=steps, k=k, seed=seed, threads=threads, plausibility=plausibility,
                  providers=providers, placement=placement, noise=noise)
    refined, samples, means, gausses, probss = [], [], [], [], []
    n = len(s)
    with progress(total=(n + chunk - 1) // chunk, desc="evaluate", disable=not show) as bar:
        for a in range(0, n, chunk):
            lanes = {} if lane_paths is None else {"lane_paths": lane_paths[a:a + chunk]}
            out = p.predict(s.hist[a:a + chunk], s.nbrs[a:a + chunk], s.nbrs_mask[a:a + chunk], seed=seed,
                            first_target=a, **lanes)
            refined.append(out.trajectories)
            samples.append(out.coarse_samples)
            means.append(out.coarse[np.arange(out.mode.size), out.mode, :, :2])
            gausses.append(out.coarse)
            probss.append(out.mode_probs)
            bar.update(1)
    return _outputs(refined, samples, means, gausses, probss)


def model_inputs(s: SampleSet):
    """(hist, nbrs, nbrs_mask) as the torch models take them: float32, float32, bool (a split
    saved in float64 or with an integer mask reads the same)."""
    return np.asarray(s.hist, np.float32), np.asarray(s.nbrs, np.float32), np.asarray(s.nbrs_mask, bool)


BASELINE_CHUNK = 2048  # samples per forward pass of the torch baselines


def in_chunks(fn, arrays, size: int | None = None) -> np.ndarray:
    """fn(tensors of rows a .. a + size of every array) for consecutive a, concatenated: one
    forward pass per chunk (default BASELINE_CHUNK rows), in order, every row once."""
    import torch
    size = size or BASELINE_CHUNK
    with torch.no_grad():
        return np.concatenate([fn(*(torch.from_numpy(np.ascontiguousarray(x[a:a + size])) for x in arrays)).numpy()
                               for a in range(0, len(arrays[0]), size)])


def predict_vlstm(path, s: SampleSet):
    from c2ftp.training.checkpoint import build_model, load
    model, _ = build_model(load(path))
    return in_chunks(model, (np.asarray(s.hist, np.float32),))


def predict_wta(path, s: SampleSet) -> np.ndarray:
    """The winner-takes-all MLP peer (wta.pt) on every sample -> [N, K, 25, 2] metres."""
    from c2ftp.training.checkpoint import build_model, load
    model, _ = build_model(load(path))
    return in_chunks(lambda *x: model(*x)[0], model_inputs(s))


def wta_runs(spec: str, s: SampleSet) -> dict | np.ndarray:
    """--wta PATH[,PATH...] -> one checkpoint's trajectories, or {"seedN": trajectories} of
    several (N: the training seed each checkpoint records; its position if two share one)."""
    from c2ftp.extras import need_torch
    need_torch("evaluate --wta")
    from c2ftp.training.checkpoint import load
    paths = [p for p in spec.split(",") if p]
    if len(paths) == 1:
        return predict_wta(paths[0], s)
    seeds = [load(p).get("seed") for p in paths]
    if None in seeds or len(set(seeds)) < len(seeds):
        seeds = list(range(len(paths)))
    return {f"seed{sd}": predict_wta(p, s) for sd, p in zip(seeds, paths)}


def load_eval_samples(a) -> SampleSet:
    if a.data:
        return SampleSet.concat([SampleSet.load(p) for p in a.data])
    if a.source:
        if not a.paths:
            raise DataFormatError(f"--source {a.source} needs at least one PATH")
        from c2ftp.data.prepare import SPLIT_BY, read_tracks
        from c2ftp.data.samples import build_samples, split_masks
        s = build_samples(read_tracks(a.source, a.paths))
        split = a.split
        if split == "all":
            return s
        return s.subset(split_masks(s, SPLIT_BY[a.source])[split])
    raise DataFormatError("give --data FILE.npz or --source NAME PATH...")


def resolve_steps_k(a) -> tuple[int, int]:
    """tau and K: the flags, else the bundle's defaults (Manifest), else the exported
    defaults of a checkpoint (tau 10, its preset's K)."""
    if a.bundle:
        from c2ftp_runtime.manifest import load_manifest
        d = load_manifest(a.bundle, verify_hashes=False).diffusion
        steps, k = d.default_steps, d.k
    else:
        from c2ftp.training.checkpoint import load_run
        from c2ftp_export.bundle import DEFAULT_TAU
        steps, k = DEFAULT_TAU, load_run(a.checkpoint)[2].model.k
    return (steps if a.steps is None else a.steps), (k if a.k is None else a.k)


def evaluate(a, show=True) -> dict:
    import copy
    a = copy.copy(a)
    if a.checkpoint and getattr(a, "lane_paths", None):
        raise DataFormatError("--lane-paths goes with --bundle (the runtime follows the lanes; the torch model does not)")
    if a.checkpoint:  # before its K is read from the checkpoint (torch)
        from c2ftp.extras import need_torch
        need_torch("evaluate --checkpoint")
    a.steps, a.k = resolve_steps_k(a)
    s = load_eval_samples(a)
    if len(s) == 0:
        raise DataFormatError("no samples to evaluate")
    vlstm, note = None, None
    lane_paths = lane_info = None
    if getattr(a, "lane_paths", None):
        from .scene_lanes import window_lane_paths
        lane_paths, lane_info = window_lane_paths(s, [a.lane_paths])
        if not lane_info["in_scenes"]:
            raise DataFormatError(f"--lane-paths {a.lane_paths}: none of the {len(s)} samples' recordings is a "
                                  f"scene there; expected the CommonRoad files the samples were prepared from")
    if a.checkpoint:
        out = predict_checkpoint(a.checkpoint, s, a.steps, a.k, a.seed, show, placement=a.placement,
                                 noise=a.noise)
        vpath = Path(a.checkpoint) / "vlstm.pt"
        if vpath.exists():
            vlstm = predict_vlstm(vpath, s)
        else:
            note = f"skipped: {vpath} not found"
    else:
        out = predict_bundle(a.bundle, s, a.steps, a.k, a.seed, show, threads=a.threads,
                             plausibility=not a.no_plausibility,
                             placement=a.placement, noise=a.noise, lane_paths=lane_paths)
        if a.vlstm:
            try:
                vlstm = predict_vlstm(a.vlstm, s)
            except ImportError:
                note = "skipped: the vanilla-LSTM baseline needs torch (pip install 'c2ftp[train]')"
        else:
            note = "skipped: no --vlstm checkpoint given (the learned baseline runs in torch)"
        if note:
            print(f"vlstm baseline {note}", file=sys.stderr)
    grid = ctra = None
    if a.grid_val:  # the kinematic grid and the CTRA grid, each tuned on the validation split
        from c2ftp.metrics.kinematic_grid import choose_ctra, choose_grid
        v = SampleSet.load(a.grid_val)
        grid = choose_grid(v.hist, v.fut, DEFAULT_SPEC.dt_s)
        ctra = choose_ctra(v.hist, v.fut, DEFAULT_SPEC.dt_s)
    wta = wta_runs(a.wta, s) if a.wta else None
    refined, means = out["refined"], out["means"]
    rep = build_report(s.fut, refined, out["samples"], means, s.hist, a.steps, a.k, vlstm, note, grid=grid, ctra=ctra,
                       coarse=(out["gauss"], out["probs"]), labels=(s.lat, s.lon), wta=wta)
    rep["evaluated"] = {"samples": len(s), "split": (a.split if a.source else "as given"),
                        "inputs": [str(p) for p in (a.data or a.paths)], "sampling_seed": a.seed}
    if lane_info is not None:
        rep["evaluated"]["lane_paths"] = {"scenes": str(a.lane_paths), **lane_info}
    if a.bundle:  # which graphs the numbers are of
        from c2ftp_runtime.manifest import load_manifest
        m = load_manifest(a.bundle)
        rep["evaluated"]["bundle"] = {"dir": str(a.bundle), "format_version": m.format_version,
                                      "graphs_sha256": {r: g["sha256"] for r, g in m.graphs.items()}}
    if a.plot:
        idx = pick_cases(s.fut)
        case_study(a.plot, s.hist[idx], s.fut[idx], refined[idx], means[idx],
                   title=f"C2F-TP, tau = {a.steps}, K = {a.k}", nbrs=s.nbrs[idx], nbrs_mask=s.nbrs_mask[idx])
    return rep


def run_evaluate(a) -> None:
    import copy

    from .report import aggregate_seeds
    seeds = list(a.seeds) if a.seeds else [a.seed]
    reports = []
    for i, seed in enumerate(seeds):
        b = copy.copy(a)
        b.seed = seed
        if i:
            b.plot = None  # the case figure of the first seed only
        reports.append(evaluate(b))
    rep = reports[0] if len(seeds) == 1 else aggregate_seeds(reports, seeds)
    ev = rep["evaluated"]
    if len(seeds) > 1:
        print(f"sampling seeds {seeds}: the table shows their mean; the JSON has the spread")
    print(f"evaluated {ev['samples']} samples (split: {ev['split']}) of {', '.join(ev['inputs'])}")
    if "lane_paths" in ev:
        lp = ev["lane_paths"]
        print(f"with lane paths from {lp['scenes']}: {lp['with_paths']} of {lp['windows']} samples in a lanelet "
              f"({lp['frame_mismatch']} whose frame did not match their scene)")
    print(markdown(rep))
    print("\nchecks: " + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in summary_ok(rep).items()))
    print(f"\n{PAPER_NOTE}; the data differ (ours: a few hundred US-101 vehicles).")
    if a.json:
        atomic_write_json(Path(a.json), rep)
        print(f"wrote {a.json}")
