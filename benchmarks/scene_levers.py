"""Where the time of a scene goes, and which runtime levers pay (1 thread, K = 20).

    python benchmarks/scene_levers.py --bundle c2ftp/assets/c2ftp-edge --inputs data/metric/test.npz \
        [--targets 1,32,64] [--calls 100] [--json benchmarks/results/scene_levers.json]

For each scene size, interleaved in one loop (p50 over --calls):
- split: coarse graph, context graph, the tau = 10 estimator calls, and everything else
  (slot packing, sampling, reverse updates) of one Predictor.predict;
- lever "iobinding": the estimator loop with onnxruntime IOBinding, inputs bound once and
  the output written into a pre-allocated buffer, against plain session.run;
- lever "no_spin": session option allow_spinning = 0 for the estimator.
"""
from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort

from c2ftp.benchmark import machine_info, make_inputs
from c2ftp.io import atomic_write_json
from c2ftp_runtime import Predictor
from c2ftp_runtime.session import session_options


def est_loop_plain(sess, y0, chi, betas):
    y = y0.copy()
    for bt in betas:
        (eps,) = sess.run(["eps"], {"y": y, "context": chi, "beta": np.full(len(chi), bt, np.float32)})
        y = 0.99 * y - 0.01 * eps
    return y


def est_loop_bound(sess, y0, chi, betas):
    y = y0.copy()
    eps = np.empty_like(y)
    beta = np.empty(len(chi), np.float32)
    io = sess.io_binding()
    io.bind_cpu_input("context", chi)
    io.bind_output("eps", "cpu", 0, np.float32, list(eps.shape), eps.ctypes.data)
    io.bind_cpu_input("y", y)
    io.bind_cpu_input("beta", beta)
    for bt in betas:
        beta.fill(bt)
        sess.run_with_iobinding(io)
        y *= np.float32(0.99)
        y -= np.float32(0.01) * eps
    return y


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--bundle", default="c2ftp/assets/c2ftp-edge")
    ap.add_argument("--inputs", default=None)
    ap.add_argument("--targets", default="1,32,64")
    ap.add_argument("--calls", type=int, default=100)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    targets = [int(t) for t in a.targets.split(",")]
    h_all, nb_all, m_all = make_inputs(max(targets), Path(a.inputs) if a.inputs else None)
    p = Predictor(a.bundle, steps=10, threads=1)
    est_path = str(Path(a.bundle) / p.manifest["graphs"]["estimator"]["file"])
    plain = ort.InferenceSession(est_path, session_options(1), providers=["CPUExecutionProvider"])
    so = session_options(1)
    so.add_session_config_entry("session.intra_op.allow_spinning", "0")
    nospin = ort.InferenceSession(est_path, so, providers=["CPUExecutionProvider"])
    out = {"machine": machine_info(), "bundle": a.bundle, "calls": a.calls, "scenes": {}}
    for n in targets:
        h, nb, m = h_all[:n], nb_all[:n], m_all[:n]
        feeds, ctx_feeds = p.graph_feeds(h, nb, m)
        (chi,) = p.context.run(ctx_feeds, check=False)
        y0 = np.random.default_rng(0).standard_normal((n, 20, 25, 2)).astype(np.float32)
        betas = list(p._beta)
        assert np.allclose(est_loop_plain(plain, y0, chi, betas), est_loop_bound(plain, y0, chi, betas), atol=1e-5)
        t = {k: [] for k in ("predict", "coarse", "context", "estimator_loop", "estimator_loop_iobinding",
                             "estimator_loop_no_spin")}
        for _ in range(a.calls):
            for key, fn in (("predict", lambda: p.predict(h, nb, m)),
                            ("coarse", lambda: p.coarse.run(feeds, check=False)),
                            ("context", lambda: p.context.run(ctx_feeds, check=False)),
                            ("estimator_loop", lambda: est_loop_plain(plain, y0, chi, betas)),
                            ("estimator_loop_iobinding", lambda: est_loop_bound(plain, y0, chi, betas)),
                            ("estimator_loop_no_spin", lambda: est_loop_plain(nospin, y0, chi, betas))):
                t0 = time.perf_counter()
                fn()
                t[key].append((time.perf_counter() - t0) * 1e3)
        med = {k: statistics.median(v) for k, v in t.items()}
        # Predictor.predict runs the estimator loop with IOBinding
        med["other"] = med["predict"] - med["coarse"] - med["context"] - med["estimator_loop_iobinding"]
        out["scenes"][str(n)] = med
        print(f"{n:>3} targets: " + ", ".join(f"{k} {v:.2f} ms" for k, v in med.items()), flush=True)
    if a.json:
        atomic_write_json(Path(a.json), out)


if __name__ == "__main__":
    main()
