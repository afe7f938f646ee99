"""What a bundle holds, at a glance, and whether it is sound (``c2ftp inspect``).

``inspect_bundle`` never raises for a broken bundle: it returns the facts it could read and
a list of problems (an empty list: the bundle loads). torch-free.
"""
from __future__ import annotations

import json
from pathlib import Path

from .errors import BundleError, C2FTPError
from .manifest import MANIFEST_FILE, Manifest, graph_path, sha256_file


def inspect_bundle(bundle_dir) -> dict:
    """Facts of the manifest (read leniently, so that a broken bundle still shows what it
    holds) and ``problems``: the error loading it for prediction raises (load_manifest, the
    sessions), or none."""
    bundle_dir = Path(bundle_dir)
    out: dict = {"bundle": str(bundle_dir), "problems": []}
    try:
        raw = json.loads((bundle_dir / MANIFEST_FILE).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raw = None
        out["problems"].append(f"{bundle_dir / MANIFEST_FILE}: {e}")
    m = None
    if raw is not None:
        try:
            m = Manifest.from_json(raw, str(bundle_dir / MANIFEST_FILE))
        except C2FTPError as e:
            out["problems"].append(str(e))
    if m is not None:
        d = m.diffusion
        out["format_version"] = m.format_version
        out["preset"] = {"name": m.preset.get("name"), "parameters": m.preset.get("parameters", {}),
                         "estimator_kind": m.estimator_kind, "social_pooling": m.social_pooling,
                         "neighbour_encoding": m.neighbour_encoding}
        out["diffusion"] = {"num_steps": d.num_steps, "tau_tabulated": sorted(d.schedules),
                            "default_steps": d.default_steps, "k": d.k, "eta": d.eta,
                            "eps_basis": d.eps_basis, "refined": d.refined,
                            "refine_blend": None if d.refine_blend is None else list(d.refine_blend)}
        out["turns"] = None if m.turns is None else m.turns.to_json()
        out["scale"] = list(m.scale)
        out["placement"], out["noise"], out["roads"], out["metrics"] = m.placement, m.noise, m.roads, m.metrics
        out["graphs"] = {}
        for role, g in m.graphs.items():
            try:
                p = graph_path(bundle_dir, g.get("file"), role)
                ok = p.is_file() and sha256_file(p) == g.get("sha256")
            except BundleError:
                ok = False
            out["graphs"][role] = {"file": g.get("file"), "bytes": g.get("bytes"), "inputs": g.get("inputs", []),
                                   "outputs": g.get("outputs", []), "sha256": g.get("sha256"), "sha256_ok": ok}
    try:  # everything the runtime checks: version, keys, confinement, sha256, graph inputs
        from .predictor import Predictor
        if m is not None:
            Predictor(bundle_dir, threads=1)
    except C2FTPError as e:
        if str(e) not in out["problems"]:
            out["problems"].append(str(e))
    out["ok"] = not out["problems"]
    return out


def _tensors(ts) -> str:
    return ", ".join(f"{t['name']} {t['dtype']} {t['shape']}" for t in ts)


def format_inspection(r: dict) -> str:
    lines = [f"bundle {r['bundle']}: {'OK' if r['ok'] else 'BROKEN'}"]
    if "format_version" in r:
        p = r.get("preset", {})
        params = ", ".join(f"{k} {v:,}" for k, v in p.get("parameters", {}).items())
        lines += [f"format version {r['format_version']}; preset {p.get('name')} ({params} parameters)",
                  f"estimator {p.get('estimator_kind')}, social pooling {p.get('social_pooling')}, "
                  f"neighbours as {p.get('neighbour_encoding')}"]
        d = r.get("diffusion", {})
        lines.append(f"diffusion: T = {d.get('num_steps')}, tau tabulated {d.get('tau_tabulated')} "
                     f"(default {d.get('default_steps')}), K = {d.get('k')}, eta = {d.get('eta')}; scale {r.get('scale')}")
        lines.append(f"estimator: eps on {d.get('eps_basis') or 'all'} DCT components per axis; "
                     f"{'fine-tuned through the reverse loop' if d.get('refined') else 'denoising-trained only'}")
        w = d.get("refine_blend")
        if w is not None:
            first = next((i for i, v in enumerate(w) if v > 0), len(w))
            lines.append(f"refinement weight per step: 0 for steps 1-{first}, {w[-1]:g} at step {len(w)} "
                         "(coarse + w (refined - coarse))" if first else
                         f"refinement weight per step: {w[0]:g} .. {w[-1]:g}")
        lines.append(f"samples placed: {r.get('placement')}, noise {r.get('noise')}; meant for {r.get('roads')} roads")
        t = r.get("turns")
        if t:
            lines.append(f"turning histories (|yaw rate| >= {t['min_yaw_rate_rad_s']:g} rad/s): "
                         f"{t['share']:.0%} of the samples are CTRA rollouts")
        for role, g in r.get("graphs", {}).items():
            sha = "sha256 ok" if g.get("sha256_ok") else "sha256 MISMATCH"
            lines.append(f"  {role}: {g['file']} ({g.get('bytes') or 0:,} bytes, {sha})")
            lines.append(f"    in:  {_tensors(g['inputs'])}")
            lines.append(f"    out: {_tensors(g['outputs'])}")
        for dom, met in r.get("metrics", {}).items():
            try:
                c = met["models"]["c2ftp"]
                lines.append(f"  metrics at export, {dom}: n = {met.get('n_samples')}, minADE@5s "
                             f"{c['minADE'][-1]:.3f} m, minFDE@5s {c['minFDE'][-1]:.3f} m")
            except (KeyError, TypeError, IndexError):
                lines.append(f"  metrics at export, {dom}: (unreadable)")
    for pr in r["problems"]:
        lines.append(f"problem: {pr}")
    return "\n".join(lines)
