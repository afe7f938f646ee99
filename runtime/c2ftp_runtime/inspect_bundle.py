"""What a bundle holds, at a glance, and whether it is sound (``c2ftp inspect``).

``inspect_bundle`` never raises for a broken bundle: it returns the facts it could read and
a list of problems (an empty list: the bundle loads). torch-free.
"""
from __future__ import annotations

import json
from pathlib import Path

from .errors import BundleError, C2FTPError
from .manifest import GRAPH_FILES, MANIFEST_FILE, graph_path, sha256_file


def inspect_bundle(bundle_dir) -> dict:
    """Facts of the manifest (read leniently, so that a broken bundle still shows what it
    holds) and ``problems``: the error loading it for prediction raises (load_manifest, the
    sessions), or none."""
    bundle_dir = Path(bundle_dir)
    out: dict = {"bundle": str(bundle_dir), "problems": []}
    try:
        m = json.loads((bundle_dir / MANIFEST_FILE).read_text())
    except (OSError, json.JSONDecodeError):
        m = None
    if isinstance(m, dict):
        preset = m.get("preset", {})
        d = m.get("diffusion", {})
        out["format_version"] = m.get("format_version")
        out["preset"] = {"name": preset.get("name"), "parameters": preset.get("parameters", {}),
                         "estimator_kind": m.get("estimator_kind", "transformer"),
                         "social_pooling": m.get("social_pooling", "dense"),
                         "neighbour_encoding": m.get("neighbour_encoding", {"kind": "dense"}).get("kind")}
        out["diffusion"] = {"num_steps": d.get("num_steps"), "tau_tabulated": sorted(int(t) for t in d.get("schedules", {})),
                            "default_steps": d.get("default_steps"), "k": d.get("k"), "eta": d.get("eta")}
        out["scale"] = m.get("scale")
        out["placement"] = m.get("sampling", {}).get("placement", "top_mode")
        out["noise"] = m.get("sampling", {}).get("noise", "independent")
        out["roads"] = m.get("domain", {}).get("roads", "highway")
        out["metrics"] = m.get("metrics", {})
        out["graphs"] = {}
        for role in GRAPH_FILES:
            g = m.get("graphs", {}).get(role)
            if g is None:
                continue
            try:
                p = graph_path(bundle_dir, g.get("file"), role)
                ok = p.is_file() and sha256_file(p) == g.get("sha256")
            except BundleError:
                ok = False
            out["graphs"][role] = {"file": g.get("file"), "bytes": g.get("bytes"), "inputs": g.get("inputs", []),
                                   "outputs": g.get("outputs", []), "sha256": g.get("sha256"), "sha256_ok": ok}
    try:  # everything the runtime checks: version, keys, confinement, sha256, graph inputs
        from .predictor import Predictor
        taus = out.get("diffusion", {}).get("tau_tabulated") or [1]
        Predictor(bundle_dir, steps=min(taus), threads=1)
    except C2FTPError as e:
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
        lines.append(f"samples placed: {r.get('placement')}, noise {r.get('noise')}; meant for {r.get('roads')} roads")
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
