"""`c2ftp bench`'s table and plot on a report written here (schema c2ftp-bench/2): every
figure lands in its column, the baseline columns only with a baseline, untrained presets
starred; the plot draws each preset's tau at 1 thread against the batch."""
from __future__ import annotations

import pytest

from c2ftp.bench_report import markdown, plot, plot_figure


def result(tau, batch, threads=1, trained=True, base=True, torch=True):
    r = {"preset": "edge", "tau": tau, "batch": batch, "threads": threads, "trained_weights": trained,
         "runtime_ms": {"p50": 2.0 * batch + tau / 10, "p90": 3.0 * batch, "p99": 4.0 * batch},
         "per_target_ms": (2.0 * batch + tau / 10) / batch, "flops_per_target": 12.5e6,
         "compute_floor_ratio": 0.0123, "outside_onnxruntime_share": 0.25}
    if torch:
        r["torch_ms"] = {"p50": 7.25}
    if base:
        r["baseline"] = {"runtime_ms": {"p50": 20.0 * batch}, "flops": 4e8 * batch, "speedup_p50": 9.5,
                         "per_target_ms": 20.0}
    return r


def report(results, baseline="benchmarks/baselines/x"):
    return {"machine": {"cpu": "Test CPU", "logical_cores": 2, "onnxruntime": "1.32"},
            "matmul_gflops_per_s": {"1": 51.4, "2": 98.6}, "k": 20, "inputs": "synthetic",
            "baseline": baseline, "paper_ms": {"3": 10, "10": 31, "15": 45}, "results": results}


def test_markdown_rows_put_every_figure_in_its_column():
    md = markdown(report([result(10, 4), result(3, 1, base=False, torch=False, trained=False)]))
    lines = md.splitlines()
    assert lines[0] == ("Machine: Test CPU (2 logical cores), onnxruntime 1.32; fp32 matmul 51 GFLOP/s (1 thread), "
                        "99 GFLOP/s (2 threads). K = 20; inputs: synthetic. Paper: the authors' GPU figures.")
    assert lines[1] == "Baseline (timed in the same run, interleaved): `benchmarks/baselines/x`."
    assert lines[3].endswith("| baseline p50 ms | baseline MFLOP per target | speed-up | paper ms |")
    assert lines[5] == ("| edge | 10 | 4 | 1 | 9.00 / 12.00 / 16.00 | 2.250 | 7.25 | 12.5 | 1.2 % | 25.0 % | "
                        "80.0 | 400 | 9.5x | 31 |")
    assert lines[6] == "| edge* | 3 | 1 | 1 | 2.30 / 3.00 / 4.00 | 2.300 |  | 12.5 | 1.2 % | 25.0 % | | | | 10 |"
    assert lines[-1] == "\\* untrained (random) weights of that preset: timing only."


def test_markdown_without_a_baseline_has_no_baseline_columns_and_no_star_note():
    md = markdown(report([result(15, 1, base=False)], baseline=None))
    assert "Baseline" not in md and "speed-up" not in md and "untrained" not in md
    assert md.splitlines()[-1] == "| edge | 15 | 1 | 1 | 3.50 / 3.00 / 4.00 | 3.500 | 7.25 | 12.5 | 1.2 % | 25.0 % | 45 |"
    old = report([result(3, 1)])
    del old["k"], old["inputs"]  # reports of schema 1 lack them
    assert "K = 20; inputs: None." in markdown(old)


def test_plot_draws_each_tau_at_one_thread_against_the_batch(tmp_path):
    import matplotlib.pyplot as plt
    rep = report([result(10, 1), result(10, 4), result(10, 4, threads=2), result(3, 1)])
    fig = plot_figure(rep)
    try:
        left, right = fig.axes
        lines = {ln.get_label(): ln for ln in left.get_lines()}
        assert list(lines["edge, tau=10"].get_xdata()) == [1, 4]
        assert list(lines["edge, tau=10"].get_ydata()) == [3.0, 9.0]  # p50 per call, 1 thread only
        assert list(lines["baseline, tau=10"].get_ydata()) == [20.0, 80.0]
        assert list(lines["edge, tau=3"].get_xdata()) == [1]
        assert "edge, tau=15" not in lines  # no result: no line
        budget = lines["50 ms (32 targets at 10 Hz target)"]
        assert list(budget.get_ydata()) == [50, 50]
        per_target = [ln for ln in right.get_lines() if ln.get_label() == "edge, tau=10"][0]
        assert list(per_target.get_ydata()) == pytest.approx([3.0, 2.25])
        assert left.get_xscale() == "log" and left.get_yscale() == "log"
        assert left.get_title() == "whole scene, K = 20" and right.get_title() == "cost per target"
        assert left.get_xlabel() == "targets per call (1 thread)" and right.get_ylabel() == "p50 per target (ms)"
    finally:
        plt.close(fig)
    plot(rep, tmp_path / "b.png")
    assert (tmp_path / "b.png").read_bytes()[:4] == b"\x89PNG" and len(list(tmp_path.iterdir())) == 1
