"""The bundle manifest: one versioned JSON beside the three graphs, read into one frozen
``Manifest`` (docs/BUNDLE.md: every field, its unit, since which version).

``Manifest.from_json`` applies each format version's defaults once; export writes through
``Manifest.to_json``; the Predictor, ``inspect`` and parity read the same object.
"""
from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import BundleError
from .featurize import FeatureSpec
from .sampling import check_sampling
from .scheduler import Scheduler
from .turns import TurnMix

# 1.1: neighbours enter the coarse and context graphs as slots (slot_nbrs, slot_cell,
# slot_mask) and the manifest names the estimator kind; 1.0 bundles (dense 39-cell inputs)
# still load.
# 1.2: target frames from the lane direction or the target's own motion (docs/FRAMES.md);
# the feature spec adds lane_width_m, heading_window_s, min_motion_m, max_heading_diff_deg
# (older bundles get their defaults).
# 1.3: sampling.noise ("independent" or "latin_hypercube"; older bundles: independent).
# 1.4: diffusion.eps_basis (the DCT components the estimator's eps is projected onto, inside
# its graph; 0 = none, older bundles) and diffusion.refined (the estimator was fine-tuned
# through the reverse loop from the coarse samples; older bundles: false). Informational: the
# graphs' inputs and the update are unchanged, so a 1.3 runtime loop runs a 1.4 bundle alike.
# 1.5: provenance.training_recipe (informational). 1.6: the recipe records joint_jerk_weight.
# 1.7: diffusion.refine_blend, the refinement's weight per future step (the output is
# coarse_t + w_t (refined_t - coarse_t); chosen across domains, c2ftp/evaluation/blend.py);
# older bundles and null: the plain loop (w = 1 everywhere); and sampling.turns, the rule that
# swaps some samples of a turning history for CTRA rollouts (turns.py; older bundles and null:
# none).
FORMAT_VERSION = "1.7"
MANIFEST_FILE = "manifest.json"
GRAPH_FILES = {"coarse": "coarse.onnx", "context": "context.onnx", "estimator": "estimator.onnx"}
REQUIRED_KEYS = ("format_version", "preset", "graphs", "feature_spec", "diffusion", "scale", "units")


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_version(found: str, expected: str = FORMAT_VERSION) -> None:
    if not isinstance(found, str) or not re.fullmatch(r"\d+\.\d+", found):
        raise BundleError(f"manifest format_version {found!r} is not 'major.minor' text; "
                          f"this runtime reads {expected}")
    f_major = int(found.split(".")[0])
    if f_major != int(expected.split(".")[0]):
        raise BundleError(f"bundle format version {found} is not compatible with this runtime's "
                          f"format version {expected} (major versions differ)")


def graph_path(bundle_dir: Path, name, role: str) -> Path:
    """The graph file ``name`` of a manifest as a path confined to the bundle directory: a
    plain relative file name, no '..', no absolute path, no symlink leading out."""
    if not isinstance(name, str) or not name:
        raise BundleError(f"graph {role!r}: file {name!r}; expected a file name inside the bundle")
    rel = Path(name)
    if rel.is_absolute() or ".." in rel.parts:
        raise BundleError(f"graph {role!r}: file {name!r} leaves the bundle directory; expected a "
                          "relative name inside it")
    p = bundle_dir / rel
    root = bundle_dir.resolve()
    if p.is_symlink() or root not in p.resolve().parents:
        raise BundleError(f"graph {role!r}: file {name!r} is a symlink or resolves outside "
                          f"{bundle_dir}; expected a plain file inside the bundle")
    return p


ROLES = tuple(GRAPH_FILES)
SCHEDULE_KEYS = ("t", "beta", "a", "b", "c")
SCHEDULE_RTOL = 1e-6  # stored step coefficients against those recomputed from the betas


@dataclass(frozen=True)
class Schedule:
    """One tabulated tau-step schedule: per step t, beta_t and y <- a y - b eps + c z."""
    t: tuple
    beta: tuple
    a: tuple
    b: tuple
    c: tuple

    def to_json(self) -> dict:
        return {k: list(getattr(self, k)) for k in SCHEDULE_KEYS}


@dataclass(frozen=True)
class Diffusion:
    betas: tuple  # [T], the forward process's beta_t, t = 1..T (0-based in the tables)
    eta: float
    k: int  # the default number of samples (the Predictor's default)
    default_steps: int  # the default tau (the Predictor's default)
    schedules: dict  # {tau: Schedule}
    schedule: str = "linear"
    beta_start: float | None = None
    beta_end: float | None = None
    eps_basis: int = 0  # 1.4
    refined: bool = False  # 1.4
    refine_blend: tuple | None = None  # 1.7: [num_fut_steps] weights in [0, 1]; None: the plain loop
    update: str = "y <- a*y - b*eps + c*z per tabulated step (t = tau-1 .. 0)"

    @property
    def num_steps(self) -> int:
        return len(self.betas)

    def scheduler(self) -> Scheduler:
        return Scheduler(np.asarray(self.betas, dtype=np.float64), eta=float(self.eta))


@dataclass(frozen=True)
class Manifest:
    format_version: str
    preset: dict  # {"name", "model": the ModelConfig fields, "parameters": {stage: count}}
    feature_spec: FeatureSpec
    scale: tuple  # (x, y) metres per unit of the diffusion space
    diffusion: Diffusion
    graphs: dict  # {role: {"file", "sha256", "bytes", "inputs", "outputs"}}
    units: dict
    estimator_kind: str = "transformer"  # 1.1 (1.0 bundles: the transformer)
    social_pooling: str = "dense"
    neighbour_encoding: str = "dense"  # 1.1: "slots"; 1.0: the dense 39-cell grid
    neighbour_rule: str = ""
    placement: str = "top_mode"  # 1.2 (older: Algorithm 1's top mode)
    placement_rule: str = ""
    noise: str = "independent"  # 1.3 (older: independent pairs)
    noise_rule: str = ""
    turns: TurnMix | None = None  # 1.7: kinematic samples for turning histories (turns.py)
    roads: str = "highway"
    grid: dict = field(default_factory=dict)
    modes: dict = field(default_factory=dict)
    opset: int | None = None
    created_utc: str = ""
    provenance: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)

    @classmethod
    def from_json(cls, m: dict, where: str = "manifest") -> "Manifest":
        """The manifest dict as written by any 1.x export -> Manifest, with the defaults of
        the fields its version predates; BundleError naming the field when one is wrong."""
        if not isinstance(m, dict):
            raise BundleError(f"{where}: expected a JSON object, got {type(m).__name__}")
        missing = [k for k in REQUIRED_KEYS if k not in m]
        if missing:
            raise BundleError(f"{where}: missing keys {missing}; expected {list(REQUIRED_KEYS)}")
        check_version(m["format_version"])
        try:
            spec = FeatureSpec.from_dict(m["feature_spec"])
        except (TypeError, ValueError) as e:
            raise BundleError(f"{where}: feature_spec: {e}") from None
        d = m["diffusion"]
        try:
            betas = tuple(float(b) for b in d["betas"])
            schedules = {int(t): Schedule(**{k: tuple(v[k]) for k in SCHEDULE_KEYS}) for t, v in d["schedules"].items()}
            diff = Diffusion(betas=betas, eta=float(d["eta"]), k=int(d.get("k", 20)),
                             default_steps=int(d.get("default_steps", 10)), schedules=schedules,
                             schedule=d.get("schedule", "linear"), beta_start=d.get("beta_start"),
                             beta_end=d.get("beta_end"), eps_basis=int(d.get("eps_basis", 0)),
                             refined=bool(d.get("refined", False)), update=d.get("update", Diffusion.update),
                             refine_blend=None if d.get("refine_blend") is None
                             else tuple(float(v) for v in d["refine_blend"]))
        except (KeyError, TypeError, ValueError) as e:
            raise BundleError(f"{where}: diffusion: {type(e).__name__} {e}; expected betas, eta and "
                              f"schedules of {list(SCHEDULE_KEYS)}") from None
        check_schedules(diff, where)
        samp = m.get("sampling", {})
        try:
            turns = None if samp.get("turns") is None else TurnMix.from_json(samp["turns"])
        except (KeyError, TypeError, ValueError) as e:
            raise BundleError(f"{where}: sampling.turns: {type(e).__name__} {e}; expected min_yaw_rate_rad_s, "
                              "share, accels and omega_scales, or null") from None
        ne = m.get("neighbour_encoding", {"kind": "dense"})
        out = cls(format_version=m["format_version"], preset=m["preset"], feature_spec=spec,
                  scale=tuple(float(v) for v in m["scale"]), diffusion=diff, graphs=m["graphs"], units=m["units"],
                  estimator_kind=m.get("estimator_kind", "transformer"), social_pooling=m.get("social_pooling", "dense"),
                  neighbour_encoding=ne.get("kind", "dense"), neighbour_rule=ne.get("rule", ""),
                  placement=samp.get("placement", "top_mode"), placement_rule=samp.get("rule", ""),
                  noise=samp.get("noise", "independent"), noise_rule=samp.get("noise_rule", ""), turns=turns,
                  roads=m.get("domain", {}).get("roads", "highway"), grid=m.get("grid", {}), modes=m.get("modes", {}),
                  opset=m.get("opset"), created_utc=m.get("created_utc", ""), provenance=m.get("provenance", {}),
                  metrics=m.get("metrics", {}))
        out.check(where)
        return out

    def check(self, where: str = "manifest") -> None:
        check_sampling(self.placement, self.noise, BundleError, where=f"{where}: sampling.")
        if self.neighbour_encoding not in ("dense", "slots"):
            raise BundleError(f"{where}: neighbour_encoding {self.neighbour_encoding!r}; this runtime reads "
                              "'dense' (format 1.0) or 'slots' (1.1)")
        if len(self.scale) != 2 or not all(np.isfinite(self.scale)) or min(self.scale) <= 0:
            raise BundleError(f"{where}: scale {list(self.scale)}; expected two positive metres per unit")
        d = self.diffusion
        if not 1 <= d.default_steps <= d.num_steps or d.k < 1:
            raise BundleError(f"{where}: diffusion default_steps {d.default_steps} / k {d.k}; expected "
                              f"1..{d.num_steps} and >= 1")
        w, n = d.refine_blend, self.feature_spec.num_fut_steps
        if w is not None and (len(w) != n or not all(0.0 <= v <= 1.0 for v in w)):
            raise BundleError(f"{where}: diffusion.refine_blend {list(w)[:4]}... ({len(w)} values); expected "
                              f"{n} weights in [0, 1], one per future step, or null")
        for role in ROLES:
            if role not in self.graphs:
                raise BundleError(f"{where}: no graph entry {role!r}; expected {list(ROLES)}")

    def to_json(self) -> dict:
        """The manifest.json object (the layout every 1.x runtime reads)."""
        d = self.diffusion
        return {
            "format_version": self.format_version, "created_utc": self.created_utc, "preset": self.preset,
            "estimator_kind": self.estimator_kind, "social_pooling": self.social_pooling,
            "neighbour_encoding": {"kind": self.neighbour_encoding, "rule": self.neighbour_rule},
            "units": self.units, "feature_spec": self.feature_spec.to_dict(), "grid": self.grid,
            "modes": self.modes, "scale": list(self.scale), "domain": {"roads": self.roads},
            "sampling": {"placement": self.placement, "rule": self.placement_rule, "noise": self.noise,
                         "noise_rule": self.noise_rule,
                         "turns": None if self.turns is None else self.turns.to_json()},
            "diffusion": {"num_steps": d.num_steps, "schedule": d.schedule, "beta_start": d.beta_start,
                          "beta_end": d.beta_end, "betas": list(d.betas), "eta": d.eta, "k": d.k,
                          "default_steps": d.default_steps, "eps_basis": d.eps_basis, "refined": d.refined,
                          "refine_blend": None if d.refine_blend is None else list(d.refine_blend),
                          "schedules": {str(t): s.to_json() for t, s in sorted(d.schedules.items())},
                          "update": d.update},
            "graphs": self.graphs, "opset": self.opset, "provenance": self.provenance, "metrics": self.metrics,
        }


def schedule_from(sched: Scheduler, tau: int) -> Schedule:
    return Schedule(**{k: tuple(v) for k, v in sched.table(tau).items()})


def check_schedules(d: Diffusion, where: str = "manifest") -> None:
    """Every stored schedule must be the one its betas and eta give (scheduler.py (4)-(5))."""
    try:
        sched = d.scheduler()
    except ValueError as e:
        raise BundleError(f"{where}: diffusion.betas: {e}") from None
    for tau, s in d.schedules.items():
        if not 1 <= tau <= sched.num_steps:
            raise BundleError(f"{where}: schedule tau={tau}; expected 1..{sched.num_steps}")
        want = sched.table(tau)
        for key in SCHEDULE_KEYS:
            got, exp = np.asarray(getattr(s, key), dtype=np.float64), np.asarray(want[key], dtype=np.float64)
            if got.shape != exp.shape or not np.allclose(got, exp, rtol=SCHEDULE_RTOL, atol=1e-12):
                raise BundleError(f"{where}: schedule tau={tau} field {key!r} = {got.tolist()[:4]}... differs from "
                                  f"the one its betas give ({exp.tolist()[:4]}...)")


def load_manifest(bundle_dir, verify_hashes: bool = True) -> Manifest:
    """Read and validate ``bundle_dir/manifest.json``: version, keys, defaults, schedules
    against the betas, graph files, sha256."""
    bundle_dir = Path(bundle_dir)
    mpath = bundle_dir / MANIFEST_FILE
    if not mpath.is_file():
        raise BundleError(f"{mpath}: not found; expected a bundle directory written by `c2ftp export`")
    try:
        m = json.loads(mpath.read_text())
    except json.JSONDecodeError as e:
        raise BundleError(f"{mpath}: not valid JSON: {e}") from e
    man = Manifest.from_json(m, str(mpath))
    for role in ROLES:
        g = man.graphs[role]
        p = graph_path(bundle_dir, g.get("file"), role)
        if not p.is_file():
            raise BundleError(f"{p}: graph {role!r} missing from the bundle")
        if verify_hashes:
            h = sha256_file(p)
            if h != g["sha256"]:
                raise BundleError(f"{p}: sha256 does not match the manifest's (file {h}, manifest {g['sha256']})")
    return man
