"""Optimisation levers for the edge preset, measured side by side in one process:
p50 of one prediction (tau = 10, K = 20, 1 target, 1 thread) for each variant, interleaved.

    python -m lab.levers.session_levers --bundle c2ftp/assets/c2ftp-edge --checkpoint models/edge [--calls 200]

Variants: baseline session options; spinning off; each optimisation level; the estimator
through onnxruntime's transformer optimizer; the estimator quantized to int8 (dynamic);
torch eager of the same weights. Writes --json with the medians.
"""
from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort

from c2ftp.benchmark import TorchPredictor, make_inputs
from c2ftp.io import atomic_write_json
from c2ftp_runtime import Predictor
from c2ftp_runtime.manifest import sha256_file


def variant_bundle(src: Path, dst: Path, estimator_path: Path) -> Path:
    shutil.copytree(src, dst)
    shutil.copy(estimator_path, dst / "estimator.onnx")
    m = json.loads((dst / "manifest.json").read_text())
    m["graphs"]["estimator"]["sha256"] = sha256_file(dst / "estimator.onnx")
    (dst / "manifest.json").write_text(json.dumps(m))
    return dst


def with_options(p: Predictor, **opts) -> Predictor:
    """Rebuild p's sessions with extra session options."""
    for name in ("coarse", "context", "estimator"):
        s = getattr(p, name)
        so = ort.SessionOptions()
        so.intra_op_num_threads = 1
        so.inter_op_num_threads = 1
        so.graph_optimization_level = opts.get("level", ort.GraphOptimizationLevel.ORT_ENABLE_ALL)
        if opts.get("no_spin"):
            so.add_session_config_entry("session.intra_op.allow_spinning", "0")
        s.sess = ort.InferenceSession(str(s.path), sess_options=so, providers=["CPUExecutionProvider"])
    return p


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bundle", required=True)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--calls", type=int, default=200)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    bundle = Path(a.bundle)
    h, nb, m = (x[:1] for x in make_inputs())
    tmp = Path(tempfile.mkdtemp())
    variants = {"baseline (ENABLE_ALL)": Predictor(bundle, steps=10, threads=1)}
    variants["spinning off"] = with_options(Predictor(bundle, steps=10, threads=1), no_spin=True)
    variants["level BASIC"] = with_options(Predictor(bundle, steps=10, threads=1),
                                           level=ort.GraphOptimizationLevel.ORT_ENABLE_BASIC)
    variants["level DISABLE_ALL"] = with_options(Predictor(bundle, steps=10, threads=1),
                                                 level=ort.GraphOptimizationLevel.ORT_DISABLE_ALL)
    man = json.loads((bundle / "manifest.json").read_text())
    mc = man["preset"]["model"]
    try:
        from onnxruntime.transformers.optimizer import optimize_model
        opt = optimize_model(str(bundle / "estimator.onnx"), model_type="bert", num_heads=mc["eps_heads"],
                             hidden_size=mc["eps_dim"], opt_level=1)
        opt.save_model_to_file(str(tmp / "est_opt.onnx"))
        variants["estimator: transformer optimizer"] = Predictor(
            variant_bundle(bundle, tmp / "b_opt", tmp / "est_opt.onnx"), steps=10, threads=1)
    except Exception as e:  # report, keep measuring the others
        print(f"transformer optimizer failed: {e}")
    try:
        from onnxruntime.quantization import QuantType, quantize_dynamic
        quantize_dynamic(str(bundle / "estimator.onnx"), str(tmp / "est_int8.onnx"), weight_type=QuantType.QInt8)
        variants["estimator: int8 dynamic"] = Predictor(
            variant_bundle(bundle, tmp / "b_int8", tmp / "est_int8.onnx"), steps=10, threads=1)
    except Exception as e:
        print(f"int8 quantization failed: {e}")
    import torch
    torch.set_num_threads(1)
    tp = TorchPredictor(a.checkpoint, 10, 20)
    fns = {k: (lambda p=p: p.predict(h, nb, m)) for k, p in variants.items()}
    fns["torch eager"] = lambda: tp.predict(h, nb, m)
    for f in fns.values():
        for _ in range(5):
            f()
    ts = {k: [] for k in fns}
    for _ in range(a.calls):
        for k, f in fns.items():
            t0 = time.perf_counter()
            f()
            ts[k].append((time.perf_counter() - t0) * 1e3)
    base = statistics.median(ts["baseline (ENABLE_ALL)"])
    out = {}
    print("| variant | p50 ms | p90 ms | vs baseline |\n|---|---|---|---|")
    for k, v in ts.items():
        p50, p90 = statistics.median(v), float(np.percentile(v, 90))
        out[k] = {"p50_ms": p50, "p90_ms": p90}
        print(f"| {k} | {p50:.2f} | {p90:.2f} | {p50 / base:.2f}x |")
    ref = variants["baseline (ENABLE_ALL)"].predict(h, nb, m).trajectories
    for k, p in variants.items():
        d = float(np.max(np.abs(p.predict(h, nb, m).trajectories - ref)))
        out[k]["max_abs_diff_vs_baseline_m"] = d
        print(f"  {k}: max |trajectory - baseline| = {d:.2e} m")
    if a.json:
        atomic_write_json(Path(a.json), out)
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
