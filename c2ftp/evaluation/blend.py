"""The refinement's strength per horizon step, chosen across domains (docs/DESIGN.md, "Blend").

The runtime's output at step t is ``coarse_t + w_t (refined_t - coarse_t)`` (the manifest's
``diffusion.refine_blend``; w = 1 everywhere is the plain loop, w = 0 the coarse samples).
The rule that picks w:

1. Candidates are ramps ``w_t = w_max * clip((t - t0) / (t1 - t0), 0, 1)`` over the future steps
   t = 1..T (``ramp``): nothing before step t0, the full strength w_max from t1 on.
2. A candidate is scored on each domain's validation split by the ratios blended / coarse of
   minADE and minFDE at every horizon (1..5 s), each the ratio of the means over sampling seeds
   (``ratios``).
3. A candidate is *safe* on a set of domains when none of its ratios exceeds 1 on any of them:
   it never makes the samples it starts from worse, at any horizon, on any domain.
4. Among the safe candidates the one with the lowest worst-domain minFDE ratio at the last
   horizon is chosen (ties: the lower mean over domains, then the earlier candidate; w = 0 is
   the first, and always safe).
5. Leave one domain out (``lodo``): the rule run on all domains but one, scored on the one left
   out, says how the choice carries to a road it was not chosen on.
"""
from __future__ import annotations

import itertools

import numpy as np

from c2ftp.metrics.trajectory import min_ade_fde

T_FUT = 25
T0S = (0, 2, 5, 8, 10, 15)
SPANS = (1, 5, 10, 15, 20)
W_MAXS = (0.0, 0.25, 0.5, 0.75, 1.0)


def ramp(t0: int, t1: int, w_max: float, t_fut: int = T_FUT) -> np.ndarray:
    """[t_fut] float64: 0 up to step t0, linear to w_max at step t1, w_max after (steps 1-based)."""
    if not 0 <= t0 < t1:
        raise ValueError(f"ramp t0={t0}, t1={t1}; expected 0 <= t0 < t1")
    if not 0.0 <= w_max <= 1.0:
        raise ValueError(f"ramp w_max={w_max}; expected a weight in [0, 1]")
    t = np.arange(1, t_fut + 1, dtype=np.float64)
    return w_max * np.clip((t - t0) / (t1 - t0), 0.0, 1.0)


def candidates(t_fut: int = T_FUT) -> list[tuple[tuple, np.ndarray]]:
    """[((t0, t1, w_max), w [t_fut])], w = 0 first; ramps with the same weights kept once."""
    out, seen = [((0, 1, 0.0), np.zeros(t_fut))], {np.zeros(t_fut).tobytes()}
    for t0, span, w_max in itertools.product(T0S, SPANS, W_MAXS[1:]):
        if t0 + span > t_fut:
            continue
        w = ramp(t0, t0 + span, w_max, t_fut)
        if w.tobytes() not in seen:
            seen.add(w.tobytes())
            out.append(((t0, t0 + span, w_max), w))
    return out


def blend(refined: np.ndarray, coarse: np.ndarray, w: np.ndarray) -> np.ndarray:
    """refined, coarse [N, K, T, 2], w [T] -> coarse + w (refined - coarse), [N, K, T, 2]."""
    w = np.asarray(w, dtype=np.float64)
    if w.shape != (refined.shape[2],):
        raise ValueError(f"blend weights of shape {w.shape}; expected [{refined.shape[2]}] (one per future step)")
    return coarse + w[None, None, :, None] * (refined - coarse)


def seed_mean(runs, fut: np.ndarray, w: np.ndarray | None) -> dict:
    """runs: one (refined, coarse) pair per sampling seed, fut [N, T, 2] -> {"minADE": [H],
    "minFDE": [H]}, the means over seeds of the blended samples' (w None: the coarse samples')."""
    per = [min_ade_fde(coarse if w is None else blend(refined, coarse, w), fut) for refined, coarse in runs]
    return {"minADE": np.mean([p[0] for p in per], 0), "minFDE": np.mean([p[1] for p in per], 0)}


def ratios(runs, fut: np.ndarray, w: np.ndarray, base: dict | None = None) -> dict:
    """{"minADE": [H], "minFDE": [H]}: the blended samples' seed-mean metric over the coarse
    samples' (rule 2; ``base``: seed_mean(runs, fut, None) when already at hand)."""
    base = seed_mean(runs, fut, None) if base is None else base
    got = seed_mean(runs, fut, w)
    return {m: (np.asarray(got[m]) / np.asarray(base[m])).tolist() for m in got}


def choose(scores: dict, names) -> int:
    """scores {domain: [candidate] -> ratios dict} -> the index chosen on ``names`` (rule 3-4)."""
    best, best_key = 0, None
    for i in range(len(next(iter(scores.values())))):
        per = [scores[d][i] for d in names]
        if max(max(r["minADE"] + r["minFDE"]) for r in per) > 1.0:
            continue
        last = [r["minFDE"][-1] for r in per]
        key = (max(last), float(np.mean(last)), i)
        if best_key is None or key < best_key:
            best, best_key = i, key
    return best


def lodo(scores: dict) -> dict:
    """{held-out domain: index chosen on the other domains} (rule 5)."""
    return {d: choose(scores, [o for o in scores if o != d]) for d in scores}


def study(runs: dict, futs: dict, tests: dict | None = None) -> dict:
    """The rule over ``runs`` {domain: [(refined, coarse) per seed]} of validation splits with
    futures ``futs`` {domain: [N, T, 2]}; ``tests`` {domain: (runs, fut)} optional, scored with
    the chosen weights and the plain loop -> the report (every candidate's ratios per domain,
    the choice, the LODO folds)."""
    cands = candidates()
    scores = {}
    for name, r in runs.items():
        base = seed_mean(r, futs[name], None)
        scores[name] = [ratios(r, futs[name], w, base) for _, w in cands]
    i = choose(scores, list(scores))
    folds = lodo(scores)
    rep = {"n": {d: int(f.shape[0]) for d, f in futs.items()}, "seeds": len(next(iter(runs.values()))),
           "candidates": [list(c) for c, _ in cands], "scores": scores,
           "chosen": {"ramp": list(cands[i][0]), "index": i, "val": {d: scores[d][i] for d in scores}},
           "refine_blend": cands[i][1].tolist(),
           "lodo": {d: {"ramp": list(cands[j][0]), "held_out_val": scores[d][j]} for d, j in folds.items()}}
    if tests:
        rep["test"] = {}
        for name, (r, fut) in tests.items():
            base = seed_mean(r, fut, None)
            rep["test"][name] = {"n": int(fut.shape[0]), "chosen": ratios(r, fut, cands[i][1], base),
                                 "plain_loop": ratios(r, fut, np.ones(T_FUT), base)}
    return rep


def markdown(rep: dict) -> str:
    """The report's choice, LODO folds and test ratios as a table per domain and horizon."""
    hs = len(next(iter(rep["chosen"]["val"].values()))["minFDE"])
    head = "| set | weights | " + " | ".join(f"minADE@{h + 1}s" for h in range(hs)) + " | " + \
        " | ".join(f"minFDE@{h + 1}s" for h in range(hs)) + " |"
    lines = [f"Refinement weight per step: ramp (t0, t1, w_max) = {tuple(rep['chosen']['ramp'])}, chosen on "
             f"{', '.join(rep['n'])} val (ratios blended / coarse samples, {rep['seeds']} seeds).", "",
             head, "|" + "---|" * (2 + 2 * hs)]

    def row(label, ramp, r):
        vals = " | ".join(f"{v:.3f}" for v in r["minADE"] + r["minFDE"])
        lines.append(f"| {label} | {ramp} | {vals} |")
    for d, r in rep["chosen"]["val"].items():
        row(f"{d} val", tuple(rep["chosen"]["ramp"]), r)
    for d, f in rep["lodo"].items():
        row(f"{d} val, chosen without it", tuple(f["ramp"]), f["held_out_val"])
    for d, t in rep.get("test", {}).items():
        row(f"{d} test ({t['n']})", tuple(rep["chosen"]["ramp"]), t["chosen"])
        row(f"{d} test, plain loop", "w = 1", t["plain_loop"])
    return "\n".join(lines)
