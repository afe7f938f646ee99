"""Markdown table and plot of a ``c2ftp bench`` report (schema c2ftp-bench/2)."""
from __future__ import annotations

from pathlib import Path


def markdown(rep: dict) -> str:
    m = rep["machine"]
    rows = [f"Machine: {m['cpu']} ({m['logical_cores']} logical cores), onnxruntime {m['onnxruntime']}; "
            f"fp32 matmul {rep['matmul_gflops_per_s']['1']:.0f} GFLOP/s (1 thread), "
            f"{rep['matmul_gflops_per_s']['2']:.0f} GFLOP/s (2 threads). K = {rep.get('k', 20)}; "
            f"inputs: {rep.get('inputs')}. Paper: the authors' GPU figures.", ""]
    base = rep.get("baseline")
    head = "| preset | tau | B | thr | runtime p50 / p90 / p99 ms | ms per target | torch p50 ms | MFLOP per target | of floor | outside ORT |"
    sep = "|---|---|---|---|---|---|---|---|---|---|"
    if base:
        head += " baseline p50 ms | baseline MFLOP per target | speed-up |"
        sep += "---|---|---|"
        rows.insert(1, f"Baseline (timed in the same run, interleaved): `{base}`.")
    rows += [head + " paper ms |", sep + "---|"]
    for r in rep["results"]:
        rt = r["runtime_ms"]
        w = "" if r["trained_weights"] else "*"
        torch_ms = f"{r['torch_ms']['p50']:.2f}" if "torch_ms" in r else ""
        line = (f"| {r['preset']}{w} | {r['tau']} | {r['batch']} | {r['threads']} | "
                f"{rt['p50']:.2f} / {rt['p90']:.2f} / {rt['p99']:.2f} | {r['per_target_ms']:.3f} | {torch_ms} | "
                f"{r['flops_per_target'] / 1e6:.1f} | {100 * r['compute_floor_ratio']:.1f} % | "
                f"{100 * r['outside_onnxruntime_share']:.1f} % |")
        if base:
            b = r.get("baseline")
            if b:
                bf = f"{b['flops'] / r['batch'] / 1e6:.0f}" if b.get("flops") else ""
                line += f" {b['runtime_ms']['p50']:.1f} | {bf} | {b['speedup_p50']:.1f}x |"
            else:
                line += " | | |"
        rows.append(line + f" {rep['paper_ms'][str(r['tau'])]} |")
    if any(not r["trained_weights"] for r in rep["results"]):
        rows += ["", "\\* untrained (random) weights of that preset: timing only."]
    return "\n".join(rows)


def plot(rep: dict, path: Path) -> None:
    """plot_figure as a PNG at path (written atomically)."""
    from c2ftp.io import write_png
    write_png(plot_figure(rep), path, dpi=110)


def plot_figure(rep: dict):
    """Left: p50 per call against the number of targets (1 thread), with the 10 Hz budget;
    right: p50 per target. One line per tau; the baseline dashed. The caller closes it."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    colours = {3: "tab:green", 10: "tab:blue", 15: "tab:purple"}
    for preset in sorted({r["preset"] for r in rep["results"]}):
        for tau, col in colours.items():
            rs = sorted((r for r in rep["results"] if r["preset"] == preset and r["tau"] == tau
                         and r["threads"] == 1), key=lambda r: r["batch"])
            if not rs:
                continue
            bs = [r["batch"] for r in rs]
            mk = "o-" if preset == "edge" else "s-."
            axes[0].plot(bs, [r["runtime_ms"]["p50"] for r in rs], mk, color=col, label=f"{preset}, tau={tau}")
            axes[1].plot(bs, [r["per_target_ms"] for r in rs], mk, color=col, label=f"{preset}, tau={tau}")
            if preset == "edge" and rs[0].get("baseline"):
                axes[0].plot(bs, [r["baseline"]["runtime_ms"]["p50"] for r in rs], "x--", color=col,
                             alpha=0.6, label=f"baseline, tau={tau}")
                axes[1].plot(bs, [r["baseline"]["per_target_ms"] for r in rs], "x--", color=col, alpha=0.6)
    axes[0].axhline(50, color="k", lw=0.8, ls=":", label="50 ms (32 targets at 10 Hz target)")
    for ax, yl in zip(axes, ("p50 per call (ms)", "p50 per target (ms)")):
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xlabel("targets per call (1 thread)")
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3, which="both")
    axes[0].set_title(f"whole scene, K = {rep.get('k', 20)}")
    axes[1].set_title("cost per target")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    return fig
