"""Score the decoder pilot (run.sh): each run's coarse samples (by probability, Latin hypercube,
K 20, sampling seed 0) on 3,000 val samples per domain by motion class, minADE / minFDE at 1 s
and 5 s, and its coarse graph exported to ONNX and timed on one onnxruntime thread at 1 / 64
targets (S = 1 and 4 occupied cells), every run's graph in the same rounds (medians).

    python -m lab.levers.decoder_pilot.score runs/dec64_s0 runs/dec32_s0 runs/dec64_s1 runs/dec32_s1 \
        > lab/levers/decoder_pilot/results.txt
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort

from c2ftp.evaluation.cli import predict_checkpoint
from c2ftp.training.checkpoint import load_run
from export.bundle import _export_one, _io_spec, dummy_inputs
from export.graphs import CoarseGraph
from lab.common import run_with_denoiser, val_subsets
from lab.turning.study import score


def coarse_graph(run: Path, out: Path) -> ort.InferenceSession:
    coarse, _, _ = load_run(run)
    coarse.eval()
    coarse.encode_all_slots = True
    io = _io_spec(coarse.spec, 64)["coarse"]
    _export_one(CoarseGraph(coarse), dummy_inputs(coarse.spec)[0], out, io)
    so = ort.SessionOptions()
    so.intra_op_num_threads, so.inter_op_num_threads = 1, 1
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    return ort.InferenceSession(str(out), so, providers=["CPUExecutionProvider"])


def feeds(b: int, s: int) -> dict:
    r = np.random.default_rng(0)
    return {"hist": r.normal(size=(b, 16, 2)).astype(np.float32),
            "slot_nbrs": r.normal(size=(b, s, 16, 2)).astype(np.float32),
            "slot_cell": r.integers(0, 39, (b, s)).astype(np.int64), "slot_mask": np.ones((b, s), bool)}


def main(runs: list[str]) -> None:
    sets = val_subsets(3000)
    print("coarse samples, 3,000 val per domain: minADE@1s / minFDE@1s / minFDE@5s (straight | turning | all)")
    with tempfile.TemporaryDirectory() as tmp:
        sessions = {}
        for run in runs:
            d = run_with_denoiser(Path(run), Path("models/edge"), Path(tmp))
            line = []
            for name, s in sets.items():
                out = predict_checkpoint(d, s, steps=1, k=20, seed=0, show=False, placement="by_probability",
                                         noise="latin_hypercube")
                r = score(out["samples"], s)
                line.append(f"{name}: " + " | ".join(f"{c} {v['minADE'][0]:.3f}/{v['minFDE'][0]:.3f}/{v['minFDE'][-1]:.3f}"
                                                     for c, v in r.items() if c in ("straight", "turning", "all")))
            print(f"{run}\n  " + "\n  ".join(line), flush=True)
            sessions[run] = coarse_graph(d, Path(tmp) / f"{Path(run).name}.onnx")
        cases = [(1, 1), (1, 4), (64, 1), (64, 4)]
        times = {(run, c): [] for run in runs for c in cases}
        for _ in range(8):  # rounds: every run's graph in each
            for c in cases:
                f = feeds(*c)
                for run, sess in sessions.items():
                    sess.run(None, f)
                    t = time.perf_counter()
                    for _ in range(5):
                        sess.run(None, f)
                    times[(run, c)].append((time.perf_counter() - t) / 5 * 1e3)
        print("\ncoarse graph, one thread, ms (median of 8 rounds of 5 calls): " + ", ".join(f"B={b} S={s}" for b, s in cases))
        for run in runs:
            print(f"  {run:20s} " + "  ".join(f"{np.median(times[(run, c)]):7.2f}" for c in cases))


if __name__ == "__main__":
    main(sys.argv[1:])
