"""MODEL_CARD.md from the manifest: data, metrics, latency, intended use, limits."""
from __future__ import annotations


def _table(models: dict) -> str:
    rows = ["| model | metric | 1 s | 2 s | 3 s | 4 s | 5 s |", "|---|---|---|---|---|---|---|"]
    for name, mets in models.items():
        for met, vals in mets.items():
            rows.append(f"| {name} | {met} | " + " | ".join(f"{v:.2f}" for v in vals) + " |")
    return "\n".join(rows)


def step_study_table(rows: list) -> list[str]:
    """A step study's rows ([{"tau", "minADE" [5], "minFDE" [5]}], tau 0 the coarse samples) as a
    table of each tau's minADE and minFDE at 1-5 s over tau 0's; [] without tau 0."""
    base = next((r for r in rows if r["tau"] == 0), None)
    if base is None:
        return []
    out = ["| tau | minADE 1 / 2 / 3 / 4 / 5 s | minFDE 1 / 2 / 3 / 4 / 5 s |", "|---|---|---|"]
    for r in rows:
        if r["tau"]:
            out.append(f"| {r['tau']} | " + " | ".join(" / ".join(f"{v / b:.3f}" for v, b in zip(r[k], base[k]))
                                                    for k in ("minADE", "minFDE")) + " |")
    return out


def _step_study(rep: dict) -> list[str]:
    """A split's step study by horizon (metrics[split]["step_study"]: {"seeds", "rows"},
    benchmarks/step_study.py --attach) as step_study_table; [] without one."""
    st = rep.get("step_study")
    table = step_study_table(st["rows"]) if st else []
    if not table:
        return []
    return [f"Step study (sampling seeds {st.get('seeds')}): the output at each tau (the loop, its weight per "
            "step and the kinematic samples after it) over the coarse samples it starts from, minADE and minFDE at "
            "1 / 2 / 3 / 4 / 5 s (below 1: better than the coarse samples):", "", *table, ""]


def _refinement(m: dict) -> str:
    d = m.get("diffusion", {})
    parts = []
    if d.get("refined"):
        parts.append("fine-tuned through the reverse loop from the coarse samples it starts from (stage 3)")
    if d.get("eps_basis"):
        kind = m.get("preset", {}).get("model", {}).get("eps_basis_kind", "dct")
        parts.append(f"each step's correction restricted to {d['eps_basis']} smooth {kind} components per axis")
    return (", " + "; ".join(parts)) if parts else ""


def _taus(m: dict) -> list[int]:
    """The manifest's tabulated taus (export's 3, 10, 15 where a test manifest has none)."""
    return sorted(int(t) for t in m.get("diffusion", {}).get("schedules", {})) or [3, 10, 15]


def _sampling_after_loop(m: dict) -> list[str]:
    """1.7: the refinement's weight per step and the kinematic samples, in words."""
    d, t = m.get("diffusion", {}), m.get("sampling", {}).get("turns")
    w = d.get("refine_blend")
    out = []
    if w is not None:
        first = next((i for i, v in enumerate(w) if v > 0), len(w))
        out.append(f"The refinement's weight per future step (coarse + w (refined - coarse)): 0 for steps 1-{first} "
                   f"({first / 5:g} s: the coarse samples), {w[-1]:g} at step {len(w)}.")
    if t:
        out.append(f"Where a moving target's yaw rate now reaches {t['min_yaw_rate_rad_s']:g} rad/s, "
                   f"{t['share']:.0%} of its samples are constant-turn-rate rollouts of its present state.")
    cal = m.get("provenance", {}).get("calibration")
    if cal:
        out.append(f"Chosen by `c2ftp calibrate` on the validation splits of {', '.join(cal.get('val', []))} "
                   f"at tau = {cal.get('steps')} (sampling seeds {cal.get('seeds')}).")
    return ["## After the loop", "", " ".join(out), ""] if out else []


def model_card(m: dict) -> str:
    p = m["preset"]
    met = m.get("metrics") or {}
    roads = m.get("domain", {}).get("roads", "highway")
    placement = m.get("sampling", {}).get("placement", "top_mode")
    samples = ("K samples of the most probable mode" if placement == "top_mode" else
               "K samples spread over the modes by their probabilities")
    if m.get("sampling", {}).get("noise") == "latin_hypercube":
        samples += " (their noise stratified within each mode, a Latin hypercube)"
    parts = [f"# C2F-TP Edge model card: preset `{p['name']}`", "",
             f"Bundle format {m['format_version']}, created {m['created_utc']}, ONNX opset {m['opset']}. "
             f"Parameters: coarse {p['parameters']['coarse']:,}, denoiser {p['parameters']['denoiser']:,}.", "",
             "## What it does", "",
             f"Predicts 5 s (25 steps at 5 Hz) of a vehicle's future on {roads} roads from 3 s of its "
             "history and the histories of neighbours on a 13 x 3 grid (own lane and the two adjacent "
             "lanes, ±27.4 m), each in the target's frame (origin at the target now, y along its lane "
             "direction or motion; docs/FRAMES.md). "
             "A coarse module predicts a Gaussian per maneuver mode (3 lateral x 2 longitudinal); "
             f"{samples} are refined by a conditional denoiser in tau reverse "
             f"steps ({', '.join(str(t) for t in _taus(m))} tabulated, "
             f"{m.get('diffusion', {}).get('default_steps', 10)} by default)" + _refinement(m) + ". Outputs are metres in the target's frame; "
             "`predict_tracks` also maps them back to the caller's frame.", "",
             *_sampling_after_loop(m),
             "## Training data", "",
             "```", str(m["provenance"].get("data")), "```", "",
             *(["Denoiser:", "", "```", str(m["provenance"]["denoiser_data"]), "```", ""]
               if m["provenance"].get("denoiser_data") not in (None, m["provenance"].get("data")) else []),
             "## Metrics measured at export (metres, test split)", ""]
    if met:
        for src, rep in met.items():
            parts += [f"### {src} (n = {rep.get('n_samples')}, tau = {rep.get('steps')}, K = {rep.get('k')})", "",
                      _table(rep.get("models", {})), "", *_step_study(rep)]
    else:
        parts += ["No metrics were recorded for this bundle.", ""]
    parts += ["## Latency", "",
              "See `c2ftp-runtime bench --bundle DIR` on the target machine; docs/RESULTS.md of the project lists the "
              "figures measured on its development machine.", "",
              "## Intended use and limits", "",
              f"- Research and integration testing of trajectory prediction on {roads} roads; **not** a "
              "safety function. Never use it as the only input to a driving decision.",
              "- Trained on small real sets (see Training data): a few hundred vehicles of NGSIM US-101 "
              "(southbound, Los Angeles, 2005, congested) and CommonRoad US-101 scenes"
              + (", plus 8 minutes of MONA urban traffic (Munich ring road, 2024)" if "urban" in roads else "")
              + ". Other roads, speeds, countries and sensors are out of distribution.",
              "- Inputs must follow the manifest's frame, units, sample rate and grid rules; the "
              "runtime rejects wrong shapes, dtypes and non-finite values but cannot detect a wrong frame.",
              ""]
    return "\n".join(parts)
