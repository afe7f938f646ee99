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
    assert lines[4] == "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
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


def test_markdown_large_figures_other_k_and_a_baseline_without_flops():
    big = result(10, 1)
    big.update(flops_per_target=1e12, compute_floor_ratio=0.5)
    big["baseline"]["flops"] = 4e12
    nof = result(15, 2)
    nof["baseline"]["flops"] = None
    rep = report([big, nof])
    rep["k"] = 5
    lines = markdown(rep).splitlines()
    assert "K = 5;" in lines[0]
    assert "| 1000000.0 | 50.0 % |" in lines[5] and "| 4000000 | 9.5x |" in lines[5]
    assert lines[6].endswith("| 40.0 |  | 9.5x | 45 |")  # no baseline FLOPs: an empty cell


def test_plot_markers_per_preset_taus_present_and_titles(tmp_path):
    import matplotlib.pyplot as plt
    ref = result(15, 1, base=False)
    ref["preset"] = "reference"
    rep = report([result(10, 1), result(10, 4), result(15, 1), ref])
    del rep["k"]
    fig = plot_figure(rep)
    try:
        left, right = fig.axes
        lines = {ln.get_label(): ln for ln in left.get_lines()}
        assert lines["edge, tau=10"].get_marker() == "o" and lines["reference, tau=15"].get_marker() == "s"
        assert "edge, tau=15" in lines and "edge, tau=3" not in lines  # tau 3 has no result: the others still drawn
        assert "baseline, tau=15" in lines and "baseline, tau=10" in lines
        right_lines = right.get_lines()
        assert [list(ln.get_xdata()) for ln in right_lines if ln.get_label() == "edge, tau=10"] == [[1, 4]]
        assert any(list(ln.get_ydata()) == [20.0, 20.0] and list(ln.get_xdata()) == [1, 4] for ln in right_lines)
        assert left.get_legend() is not None and right.get_legend() is None
        assert left.get_title() == "whole scene, K = 20"  # a report without k: the default 20
        assert list(lines["baseline, tau=10"].get_xdata()) == [1, 4]
        assert list(lines["baseline, tau=10"].get_ydata()) == [20.0, 80.0]
    finally:
        plt.close(fig)
    rep["k"] = 5
    fig = plot_figure(rep)
    try:
        assert fig.axes[0].get_title() == "whole scene, K = 5"
    finally:
        plt.close(fig)
