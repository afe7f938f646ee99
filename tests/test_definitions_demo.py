"""What `c2ftp demo`'s latency figure MEANS (c2ftp/demo.py): per tau of the bundle, the median
of ``repeats`` timed single-target calls after three untimed ones; on a stand-in predictor and
clock whose timed calls last (1, 2, 3, 4, 100) x tau ms (median 3 tau, mean 22 tau) and whose
warm-ups last 1 s. The accuracy half of the demo is build_report's (tests/test_definitions_report.py)."""
from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest


def test_demo_latency_is_the_median_of_the_timed_calls(monkeypatch, tmp_path):
    import c2ftp_runtime
    from c2ftp import demo
    from c2ftp.evaluation import cli as ev_cli
    from c2ftp.evaluation import plots, report
    now = [0.0]
    made = []

    class Fake:
        def __init__(self, bundle, steps=None, threads=None, seed=0):
            made.append((steps, threads))
            tau = steps or 1
            self.ms = iter([1000.0] * 3 + [v * tau for v in (1.0, 2.0, 3.0, 4.0, 100.0)])

        def predict(self, *a):
            now[0] += next(self.ms) / 1e3

        def predict_tracks(self, *a, **kw):
            return SimpleNamespace(status=np.array(["full"]), vehicle_ids=np.array([1]), too_short_ids=np.array([], int),
                                   prediction=SimpleNamespace(trajectories=np.zeros((1, 2, 25, 2))))

    def fake_predict_bundle(bundle, s, steps, k, seed, show):
        n = len(s)
        return {"refined": np.zeros((n, k, 25, 2)), "means": np.zeros((n, 25, 2)), "samples": np.zeros((n, k, 25, 2)),
                "gauss": np.zeros((n, 6, 25, 5)), "probs": np.zeros((n, 6))}
    monkeypatch.setattr(c2ftp_runtime, "Predictor", Fake)
    monkeypatch.setattr(c2ftp_runtime, "load_manifest", lambda b: SimpleNamespace(
        diffusion=SimpleNamespace(default_steps=3, k=2, schedules={3: None, 10: None})))
    monkeypatch.setattr(ev_cli, "predict_bundle", fake_predict_bundle)
    monkeypatch.setattr(report, "build_report", lambda *a, **kw: {})
    monkeypatch.setattr(report, "markdown", lambda rep: "")
    monkeypatch.setattr(plots, "case_study", lambda *a, **kw: None)
    monkeypatch.setattr(plots, "pick_cases", lambda fut: [0])
    monkeypatch.setattr(demo, "time", SimpleNamespace(perf_counter=lambda: now[0]))
    demo.run_demo(SimpleNamespace(bundle=str(tmp_path / "bundle"), repeats=5, out=str(tmp_path / "out")))
    lat = json.loads((tmp_path / "out" / "demo.json").read_text())["latency_ms_p50"]
    assert lat == {"3": pytest.approx(3.0 * 3), "10": pytest.approx(3.0 * 10)}
    assert np.mean([1.0, 2.0, 3.0, 4.0, 100.0]) * 3 != pytest.approx(9.0)
    assert (3, 1) in made and (10, 1) in made  # one thread each
