"""Checkpoints: atomic writes; each holds its preset so it alone rebuilds its model."""
from __future__ import annotations

import io
from dataclasses import replace
from pathlib import Path

import torch

from c2ftp.config import Preset
from c2ftp.io import atomic_write_bytes
from c2ftp.modules.coarse import CoarseModule
from c2ftp.modules.denoiser import Denoiser
from c2ftp.modules.vlstm import VanillaLSTM
from c2ftp.modules.wta import WtaMlp
from c2ftp_runtime.featurize import FeatureSpec

STAGE_FILES = {"coarse": "coarse.pt", "denoiser": "denoiser.pt", "joint": "joint.pt", "refine": "refine.pt",
               "vlstm": "vlstm.pt", "wta": "wta.pt"}


def save(path: Path, payload: dict) -> None:
    buf = io.BytesIO()
    torch.save(payload, buf)
    atomic_write_bytes(Path(path), buf.getvalue())


def load(path: Path) -> dict:
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: checkpoint not found")
    # the weights-only unpickler: a checkpoint received from elsewhere cannot run code on load
    # (every payload here is tensors, dicts, lists, strings and numbers)
    return torch.load(path, map_location="cpu", weights_only=True)


def build_model(ck: dict):
    """Rebuild the module a checkpoint holds and load its weights (eval mode)."""
    preset = Preset.from_dict(ck["preset"])
    spec = FeatureSpec.from_dict(ck["feature_spec"])
    kind = ck["model_kind"]
    if kind == "coarse":
        m = CoarseModule(preset.model, spec)
    elif kind == "denoiser":
        m = Denoiser(preset.model, spec, scale=tuple(ck["scale"]))
    elif kind == "vlstm":
        m = VanillaLSTM(preset.model.embed_dim, preset.model.enc_dim, spec.num_fut_steps,
                        preset.model.pos_scale_m)
    elif kind == "wta":
        m = build_wta(preset, spec)
    else:
        raise ValueError(f"model_kind {kind!r}; expected coarse, denoiser, vlstm or wta")
    m.load_state_dict(ck["state_dict"])
    return m.eval(), preset


def build_wta(preset: Preset, spec: FeatureSpec) -> WtaMlp:
    """The winner-takes-all MLP peer of a preset (sizes: its TrainConfig.wta settings)."""
    ws = preset.train.wta
    return WtaMlp(k=ws.k, hidden=ws.hidden, layers=ws.layers, spec=spec,
                  pos_scale_m=preset.model.pos_scale_m)


# ModelConfig fields that belong to the refinement stage: a run's preset takes them from its
# denoiser checkpoint, the rest from its coarse checkpoint (the stages train separately)
DENOISER_FIELDS = ("ctx_dim", "ctx_heads", "ctx_ff_dim", "ctx_layers", "eps_kind", "eps_mlp_dims", "eps_dim",
                   "eps_heads", "eps_ff_dim", "eps_layers", "eps_head_dims", "num_diffusion_steps",
                   "beta_start", "beta_end", "k", "eta", "eps_basis", "eps_basis_kind")


def denoiser_file(run_dir: Path) -> Path:
    """refine.pt (the denoiser fine-tuned through the reverse loop) when the run has one, else
    denoiser.pt (stage 1)."""
    run_dir = Path(run_dir)
    return run_dir / ("refine.pt" if (run_dir / "refine.pt").exists() else "denoiser.pt")


def load_run(run_dir: Path):
    """(coarse, denoiser, preset) of a run: joint.pt's coarse weights when present, refine.pt's
    denoiser when present (``denoiser_file``); the
    preset's model config is the coarse checkpoint's with the denoiser's refinement fields."""
    run_dir = Path(run_dir)
    cfile = run_dir / ("joint.pt" if (run_dir / "joint.pt").exists() else "coarse.pt")
    coarse, preset = build_model(load(cfile))
    denoiser, d_preset = build_model(load(denoiser_file(run_dir)))
    model = replace(preset.model, **{f: getattr(d_preset.model, f) for f in DENOISER_FIELDS})
    return coarse, denoiser, replace(preset, model=model)


def save_untrained_run(run_dir: Path, preset: Preset, scale=(1.0, 20.0), seed: int = 0) -> Path:
    """Randomly initialised coarse.pt + denoiser.pt (for tests and timing runs only)."""
    from c2ftp_runtime.featurize import DEFAULT_SPEC
    torch.manual_seed(seed)
    run_dir = Path(run_dir)
    base = {"preset": preset.to_dict(), "feature_spec": DEFAULT_SPEC.to_dict(),
            "data": [{"note": "untrained: random initial weights"}], "seed": seed, "history": []}
    save(run_dir / "coarse.pt", dict(base, model_kind="coarse", stage="coarse",
                                     state_dict=CoarseModule(preset.model).state_dict()))
    save(run_dir / "denoiser.pt", dict(base, model_kind="denoiser", stage="denoiser", scale=list(scale),
                                       state_dict=Denoiser(preset.model, scale=scale).state_dict()))
    return run_dir
