"""What the product studies' figures MEAN (benchmarks/step_study.py, benchmarks/history_length.py):
per tau the mean over sampling seeds of minADE / minFDE / MR@2m / jerk (tau 0: the coarse
samples), the per-seed 5 s values, the ratio to the coarse row, the median latency; each
history length's figures on the CUT histories. The runtime is replaced by stand-ins whose
samples lie at known distances from the truth."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from c2ftp.data.samples import SampleSet

ROOT = Path(__file__).resolve().parents[1]
T = 25
MULT = {0: 1.0, 1: 2.0, 2: 6.0}  # per sampling seed: mean 3, median 2


def load(name):
    spec = importlib.util.spec_from_file_location(f"definitions_{name}", ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def samples(fut=None, hist=None):
    n = 2
    if fut is None:
        fut = np.zeros((n, T, 2))
        fut[..., 1] = 2.0 * np.arange(1, T + 1)
    if hist is None:
        hist = np.zeros((n, 16, 2))
        hist[..., 1] = 2.0 * np.arange(-15, 1)
    return SampleSet(hist=hist, fut=fut, nbrs=np.zeros((n, 39, 16, 2)), nbrs_mask=np.zeros((n, 39), bool),
                     lat=np.zeros(n, np.int64), lon=np.zeros(n, np.int64), recording=np.array(["r"] * n),
                     vehicle_id=np.arange(n), t_s=np.zeros(n))


def growing(fut, c):
    """[N, 2, T, 2]: target i's samples c_i (j / 25) and 2 c_i (j / 25) m aside (x) at step j = 1..25:
    minFDE@h = mean_i c_i h / 5, minADE@h = mean_i c_i (5h + 1) / 50."""
    j = np.arange(1, T + 1) / 25
    s = np.repeat(fut[:, None], 2, 1).copy()
    s[:, 0, :, 0] += np.asarray(c)[:, None] * j
    s[:, 1, :, 0] += 2 * np.asarray(c)[:, None] * j
    return s


def test_step_study_accuracy_rows_by_hand(monkeypatch):
    """Refined samples at tau: c = 0.1 tau x MULT[seed] x (1, 0.3) per target; the coarse
    samples (tau 0): c = 5 x MULT[seed] x (1, 0.3)."""
    st = load("step_study")
    s = samples()
    asked = []

    def fake(bundle, ss, steps, k, seed, show, threads):
        asked.append((steps, seed))
        scale = MULT[seed] * np.array([1.0, 0.3])
        return {"refined": growing(ss.fut, 0.1 * steps * scale), "samples": growing(ss.fut, 5.0 * scale)}
    monkeypatch.setattr(st, "predict_bundle", fake)
    rows = {r["tau"]: r for r in st.accuracy("b", s, [0, 10], [0, 1, 2])}
    assert sorted(asked) == sorted((max(t, 1), sd) for t in (0, 10) for sd in (0, 1, 2))
    r = rows[10]
    # per seed c = MULT x (1, 0.3): minFDE@5 = MULT x 1.3 / 2 = 0.65 MULT -> 0.65, 1.3, 3.9
    assert r["minFDE5_per_seed"] == pytest.approx([0.65, 1.3, 3.9])
    assert r["minFDE"][-1] == pytest.approx(0.65 * (1 + 2 + 6) / 3) and r["minFDE"][-1] != pytest.approx(1.3)
    assert r["minFDE"][0] == pytest.approx(0.65 * 3 / 5)  # 1 s: a fifth of 5 s
    assert r["minADE5_per_seed"] == pytest.approx([0.65 * 26 / 50 * m for m in (1, 2, 6)])
    assert r["minADE"] == pytest.approx([0.65 * 3 * (5 * h + 1) / 50 for h in (1, 2, 3, 4, 5)])
    # misses (> 2 m at 5 s) per seed: 0 of (1, 0.3), 0 of (2, 0.6) (2 m is not a miss), 1 of (6, 1.8)
    assert r["mr_2m"] == pytest.approx((0 + 0 + 0.5) / 3)
    # tau 0: the coarse samples, c = 5 MULT (1, 0.3): 3.25 MULT at 5 s; misses 1/2, 2/2, 2/2
    r0 = rows[0]
    assert r0["minFDE5_per_seed"] == pytest.approx([3.25, 6.5, 19.5])
    assert r0["mr_2m"] == pytest.approx((0.5 + 1 + 1) / 3)
    assert r["n"] == 2 and r["seeds"] == [0, 1, 2]
    # the table: ADE / FDE at 5 s relative to the coarse row (0.2, not 5), MR in per cent
    md = st.markdown({"split": list(rows.values())}, [])
    assert "| 1.950 | 0.200 / 0.200 | 16.7 % |" in md


def test_step_study_jerk_of_the_samples_and_of_the_truth(monkeypatch):
    """x = a s^3 has jerk 6a. Truth a = 0.001; samples add a_k = 0.001 MULT[seed] (k = 0) and
    0.003 MULT[seed] (k = 1): jerk per seed 6 (0.001 + 0.002 MULT) averaged over targets and
    samples; the row: their mean over seeds."""
    st = load("step_study")
    s3 = np.arange(T, dtype=np.float64) ** 3
    fut = np.zeros((2, T, 2))
    fut[..., 1] = 2.0 * np.arange(1, T + 1)
    fut[..., 0] = 0.001 * s3
    s = samples(fut)

    def fake(bundle, ss, steps, k, seed, show, threads):
        smp = np.repeat(ss.fut[:, None], 2, 1).copy()
        smp[:, 0, :, 0] += 0.001 * MULT[seed] * s3
        smp[:, 1, :, 0] += 0.003 * MULT[seed] * s3
        return {"refined": smp, "samples": smp}
    monkeypatch.setattr(st, "predict_bundle", fake)
    (row,) = st.accuracy("b", s, [3], [0, 1, 2])
    per_seed = [6 * (0.001 + 0.002 * m) for m in (1, 2, 6)]
    assert row["jerk"] == pytest.approx(np.mean(per_seed)) and row["jerk_truth"] == pytest.approx(0.006)
    assert row["jerk"] != pytest.approx(np.median(per_seed))


def test_step_study_latency_is_the_median_call(monkeypatch):
    """Timed calls of 1, 2, 3, 4, 100 ms (the bundle) and 10x that (the baseline) after three
    1 s warm-ups each: medians 3 and 30 ms (means 22 and 220)."""
    st = load("step_study")
    now = [0.0]
    made = []

    class Fake:
        def __init__(self, bundle, steps, threads):
            made.append((bundle, steps, threads))
            f = 10.0 if bundle == "base" else 1.0
            self.ms = iter([1000.0] * 3 + [f * v for v in (1.0, 2.0, 3.0, 4.0, 100.0)])

        def predict(self, h, nb, m):
            now[0] += next(self.ms) / 1e3
    monkeypatch.setattr(st, "Predictor", Fake)
    monkeypatch.setattr(st, "time", SimpleNamespace(perf_counter=lambda: now[0]))
    inputs = (np.zeros((1, 16, 2)), np.zeros((1, 39, 16, 2)), np.zeros((1, 39), bool))
    rows = st.latency({"bundle": "b", "baseline": "base"}, [0, 3], [1], 5, inputs)
    assert rows == [{"tau": 3, "targets": 1, "bundle_ms": pytest.approx(3.0), "baseline_ms": pytest.approx(30.0)}]
    assert made == [("b", 3, 1), ("base", 3, 1)]


def history():
    """[2, 16, 2] along y: displacements (per 0.2 s) 8 m/s up to step 10, then 10 m/s
    (10 -> 11), then 12 m/s for the last 4 (11 -> 15); ends at the origin."""
    v = np.r_[np.full(10, 8.0), 10.0, np.full(4, 12.0)]
    y = np.r_[0.0, np.cumsum(v * 0.2)]
    y -= y[-1]
    h = np.zeros((2, 16, 2))
    h[..., 1] = y
    return h


def test_history_cut_keeps_the_last_l_seconds_and_fills_back_at_the_first_seconds_velocity():
    """1 s = 5 steps: the last 6 positions kept; before them, back at the mean velocity of the
    first covered second, (0.2 x 10 + 0.8 x 12) / 1 = 11.6 m/s. (Keeping 5 would fill at 12.)"""
    hl = load("history_length")
    s = samples(hist=history())
    c = hl.cut(s, 1.0)
    h0, h = s.hist[0, :, 1], c.hist[0, :, 1]
    np.testing.assert_allclose(h[-6:], h0[-6:])
    np.testing.assert_allclose(h[:-6], h0[-6] - 11.6 * 0.2 * np.arange(10, 0, -1), atol=1e-9)
    assert h0[-7] != pytest.approx(h[-7]) and h0[-6] - 12 * 0.2 != pytest.approx(h[-7])
    assert hl.cut(s, 3.0) is s  # 3 s (16 steps) or more: the whole history
    np.testing.assert_array_equal(c.fut, s.fut)


def test_history_length_rows_are_measured_on_the_cut_histories(monkeypatch, tmp_path, capsys):
    """Cut to 0.4 s (3 positions, 12 m/s): the grid (one sample: constant velocity over the last
    second, here of the filled history, 12 m/s; on the full history it would be 11.6) and
    constant velocity (the last step, 12 m/s) on a truth y = 12 t + 0.2 t^2 both fall 0.2 t^2
    behind: 5 m at 5 s; refined samples (1, 2.5) and (3, 4) m aside by 5 s, growing linearly
    (j / 25 at step j): minFDE@h 2 h / 5, minADE@5s 2 x 26 / 50 = 1.04, MR 1/2."""
    from c2ftp.metrics.kinematic_grid import GridSpec
    hl = load("history_length")
    t = 0.2 * np.arange(1, T + 1)
    fut = np.zeros((2, T, 2))
    fut[..., 1] = 12 * t + 0.2 * t ** 2
    s = samples(fut, history())
    seen = {}

    def fake_predict(bundle, c, steps, k, seed, show, threads, plausibility):
        seen["hist"] = c.hist.copy()
        smp = np.repeat(c.fut[:, None], 2, 1).copy()
        smp[..., 0] += np.array([[1.0, 2.5], [3.0, 4.0]])[:, :, None] * (np.arange(1, T + 1) / 25)
        return {"refined": smp}
    written = {}
    monkeypatch.setattr(hl, "predict_bundle", fake_predict)
    monkeypatch.setattr(hl.SampleSet, "load", staticmethod(lambda path: s))
    monkeypatch.setattr(hl, "choose_grid", lambda h, f, dt: (GridSpec(accel_min=0.0, accel_max=0.0, num_accels=1,
                                                                       lat_offset_m=0.0), []))
    monkeypatch.setattr(hl, "atomic_write_json", lambda path, obj: written.update(json.loads(json.dumps(obj))))
    assert hl.main(["--bundle", "b", "--data", "d/test.npz", "--grid-val", "d/val.npz", "--lengths", "0.4,0",
                    "--json", str(tmp_path / "h.json")]) == 0
    np.testing.assert_allclose(seen["hist"], hl.cut(s, 0.0).hist)
    row, row0 = written["rows"]
    # 0 s: the present position alone, held: constant velocity stands still, 12 x 5 + 0.2 x 25
    # = 65 m short at 5 s (on the full history it would be the 0.4 s row's 5 m)
    assert row0["history_s"] == 0.0 and row0["cv_minFDE"][-1] == pytest.approx(65.0, rel=1e-5)
    assert row0["grid_minFDE"][-1] == pytest.approx(65.0, rel=1e-5)
    assert row["history_s"] == 0.4 and row["n"] == 2
    assert row["minFDE"] == pytest.approx([(1.0 + 3.0) / 2 * h / 5 for h in (1, 2, 3, 4, 5)]) and row["mr_2m"] == 0.5
    assert row["minADE"][-1] == pytest.approx((1.0 + 3.0) / 2 * 26 / 50)
    assert row["grid_minFDE"][-1] == pytest.approx(0.2 * 25, rel=1e-5)  # 11.6 m/s would be 5 + 0.4 x 5
    assert row["grid_minFDE"][0] == pytest.approx(0.2 * 1, rel=1e-4)
    assert row["grid_mr_2m"] == 1.0
    assert row["cv_minFDE"] == pytest.approx([0.2 * h * h for h in (1, 2, 3, 4, 5)], rel=1e-4)
    # the printed row: C2F-TP minADE / minFDE / MR, grid minFDE / MR, CV minFDE, C2F-TP over grid
    # at 5 s = 2 / 5 (inverted: 2.50)
    assert "| d | 0.4 s | 1.040 / 2.000 / 50.0 % | 5.000 / 100.0 % | 5.000 | 0.40 |" in capsys.readouterr().out
