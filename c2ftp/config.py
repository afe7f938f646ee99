"""Presets: frozen dataclass configs saved inside every checkpoint (docs/DESIGN.md §4)."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

from c2ftp_runtime.kinematics import BASE_MAX_YAW_RATE_RAD_S
from c2ftp.stage_settings import (JOINT_PLACEMENTS, LR_SCHEDULES, SECTIONS, ConfigError,  # noqa: F401  (re-exported)
                                  CoarseSettings, DenoiserSettings, JointSettings, TrainConfig, VlstmSettings,
                                  check_train_config)


def _strict(cls, d: dict):
    allowed = {f.name for f in fields(cls)}
    unknown = set(d) - allowed
    if unknown:
        raise ConfigError(f"{cls.__name__}: unknown keys {sorted(unknown)}; allowed {sorted(allowed)}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


@dataclass(frozen=True)
class ModelConfig:
    # coarse stage (spatial-temporal interaction module)
    embed_dim: int = 32
    enc_dim: int = 64
    attn_heads: int = 4
    attn_head_dim: int = 48
    wave_mlp_ratio: int = 4
    dec_dim: int = 64
    # the future steps the decoder LSTM steps at (knots): () is the paper's one LSTM step per
    # future step; e.g. (5, 10, 15, 20, 25) runs 5 steps, each giving the 5 values at its knot,
    # the steps between on a natural cubic spline (CoarseModule.decode; issue 38's pilot of a
    # cheaper decoder, lab/levers/decoder_pilot)
    dec_knots: tuple = ()
    num_lat: int = 3
    num_lon: int = 2
    # social pooling: "dense" runs the Wave-MLP block (BatchNorm) on all 13 x 3 cells as the
    # paper draws it; "sparse" is the same block with LayerNorm evaluated at the target's
    # cell from the occupied cells only (exact, c2ftp/layers/wave_mlp.py), the edge choice
    social: str = "dense"
    # positions enter the motion encoders divided by this (x, y) scale in metres and the
    # decoders' means / standard deviations leave multiplied by it, so that the networks
    # work on O(1) numbers (futures reach ~100 m along travel)
    pos_scale_m: tuple = (1.0, 20.0)
    # the decoder's means are residuals on the constant-velocity extrapolation of the last
    # history step (not in the paper: with our small data the LSTM otherwise spends its
    # capacity re-learning kinematics and loses to constant velocity at every horizon)
    cv_residual: bool = True
    # the base of those residuals: "cv" (the last displacement repeated) or "ctra" (a constant
    # turn rate and acceleration rollout estimated from the history, computed in the graph:
    # c2ftp_runtime.kinematics.ctra_base; on a straight road at constant speed it is "cv"), or
    # "ctrv" (the same with the acceleration taken as 0)
    kinematic_base: str = "cv"
    # with "ctra" / "ctrv": the base's yaw rate shrunk toward 0 by this much (rad/s; rule (3b)
    # of c2ftp_runtime.kinematics.ctra_base), so that heading noise leaves straight roads straight
    base_yaw_deadzone_rad_s: float = 0.0
    # the residual at future step t (1 .. T_f) multiplied by t / T_f, so that the first steps'
    # residuals are small numbers by construction (as the WTA peer's integrated steps are)
    # instead of a fraction of pos_scale_m the decoder has to hit (issue 22: the near horizon)
    residual_ramp: bool = False
    # refinement stage: context encoder
    ctx_dim: int = 256
    ctx_heads: int = 2
    ctx_ff_dim: int = 256
    ctx_layers: int = 2
    # refinement stage: noise estimator. "transformer": ConcatSquashLinear(2 -> eps_dim) per
    # future step, a Transformer over the 25 steps, a ConcatSquashLinear head (the authors'
    # code); "mlp": each noisy future as one 50-d vector through ConcatSquashLinear layers
    # of widths eps_mlp_dims (the paper's "multi-layer perceptrons"), the edge choice
    eps_kind: str = "transformer"
    eps_mlp_dims: tuple = (128, 256, 128)
    eps_dim: int = 512
    eps_heads: int = 2
    eps_ff_dim: int = 512
    eps_layers: int = 2
    eps_head_dims: tuple = (256, 128)
    # smooth basis of the estimator's output (both kinds): 0 = none; r = eps projected onto r
    # smooth functions of each axis over the future steps, so that no reverse step can add
    # roughness outside them (c2ftp/modules/denoiser.py, basis_projection): "dct" (the lowest
    # DCT-II components) or "poly" (polynomials t^1..t^r, zero at the present)
    eps_basis: int = 0
    eps_basis_kind: str = "dct"
    # diffusion
    num_diffusion_steps: int = 100
    beta_start: float = 1e-4
    beta_end: float = 5e-2
    k: int = 20
    eta: float = 0.0

    @property
    def num_modes(self) -> int:
        return self.num_lat * self.num_lon


@dataclass(frozen=True)
class Preset:
    name: str
    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def to_dict(self) -> dict:
        return {"name": self.name, "model": asdict(self.model), "train": self.train.to_flat()}

    @staticmethod
    def from_dict(d: dict) -> "Preset":
        extra = set(d) - {"name", "model", "train"}
        if extra:
            raise ConfigError(f"Preset: unknown keys {sorted(extra)}")
        return Preset(name=d["name"], model=_strict(ModelConfig, d.get("model", {})),
                      train=TrainConfig.from_flat(d.get("train", {})))


REFERENCE = Preset(name="reference")
EDGE = Preset(
    name="edge",
    # estimator widths: 192-384-192 was more accurate on the NGSIM validation split but
    # misses the latency budget (1 target 3.0 ms, 32 targets 52 ms); 128-256-128 meets it
    # (docs/RESULTS.md, "Choosing the edge sizes")
    model=ModelConfig(social="sparse", ctx_dim=64, ctx_heads=2, ctx_ff_dim=128, eps_kind="mlp",
                      eps_mlp_dims=(128, 256, 128)),
    train=TrainConfig(samples_per_epoch=20000, coarse=CoarseSettings(epochs=9), denoiser=DenoiserSettings(epochs=60),
                      joint=JointSettings(epochs=3, samples_per_epoch=6000), vlstm=VlstmSettings(epochs=30)),
)
PRESETS = {"reference": REFERENCE, "edge": EDGE}


SOCIAL_KINDS = ("dense", "sparse")
ESTIMATOR_KINDS = ("transformer", "mlp")


KINEMATIC_BASES = ("cv", "ctra", "ctrv")


def check_model_config(mc: ModelConfig) -> None:
    if mc.kinematic_base not in KINEMATIC_BASES:
        raise ConfigError(f"kinematic_base={mc.kinematic_base!r}; expected one of {KINEMATIC_BASES}")
    if not 0.0 <= mc.base_yaw_deadzone_rad_s <= BASE_MAX_YAW_RATE_RAD_S:
        raise ConfigError(f"base_yaw_deadzone_rad_s={mc.base_yaw_deadzone_rad_s}; expected 0 .. "
                          f"{BASE_MAX_YAW_RATE_RAD_S} rad/s (the base's yaw-rate limit)")
    if not all(isinstance(k, int) and not isinstance(k, bool) for k in mc.dec_knots):
        raise ConfigError(f"dec_knots={list(mc.dec_knots)}; expected integer future steps")
    if mc.social not in SOCIAL_KINDS:
        raise ConfigError(f"social={mc.social!r}; expected one of {SOCIAL_KINDS}")
    if mc.eps_kind not in ESTIMATOR_KINDS:
        raise ConfigError(f"eps_kind={mc.eps_kind!r}; expected one of {ESTIMATOR_KINDS}")
    if mc.eps_basis_kind not in ("dct", "poly"):
        raise ConfigError(f"eps_basis_kind={mc.eps_basis_kind!r}; expected 'dct' or 'poly'")
    if not 0 <= mc.eps_basis <= 25:
        raise ConfigError(f"eps_basis={mc.eps_basis}; expected 0 (none) .. 25 DCT components per axis")
    if not mc.k >= 1:
        raise ConfigError(f"k={mc.k}; expected at least 1 sample per target")
    if not mc.num_diffusion_steps >= 1:
        raise ConfigError(f"num_diffusion_steps={mc.num_diffusion_steps}; expected at least 1")
    if not 0.0 <= mc.eta <= 1.0:
        raise ConfigError(f"eta={mc.eta}; expected 0 (deterministic) .. 1")


def get_preset(name: str) -> Preset:
    if name not in PRESETS:
        raise ConfigError(f"preset {name!r}; expected one of {sorted(PRESETS)}")
    return PRESETS[name]


def with_overrides(p: Preset, **train_overrides) -> Preset:
    kw = {k: v for k, v in train_overrides.items() if v is not None}
    return replace(p, train=replace(p.train, **kw)) if kw else p


def _number(text: str):
    """An int where the text is one, else a float (the items of a tuple whose default is empty)."""
    try:
        return int(text)
    except ValueError:
        return float(text)


def parse_overrides(items, cls=None) -> dict:
    """["eps_mlp_dims=256,512,256", "ctx_dim=96"] -> typed overrides of the dataclass ``cls``
    (ModelConfig by default; TrainConfig: its flat keys, TrainConfig.to_flat); unknown keys and
    values of the wrong type are errors naming the allowed keys / the expected type."""
    cls = cls or ModelConfig
    defaults = cls().to_flat() if cls is TrainConfig else asdict(cls())
    out = {}
    for item in items or ():
        key, sep, text = item.partition("=")
        if not sep or key not in defaults:
            raise ConfigError(f"{cls.__name__} override {item!r}; expected KEY=VALUE with KEY one of {sorted(defaults)}")
        cur = defaults[key]
        try:
            if isinstance(cur, tuple):
                val = tuple(type(cur[0])(v) for v in text.split(",")) if cur else tuple(_number(v) for v in text.split(","))
            elif isinstance(cur, bool):
                if text not in ("true", "false"):
                    raise ValueError(text)
                val = text == "true"
            else:
                val = type(cur)(text)
        except ValueError:
            raise ConfigError(f"{cls.__name__} override {item!r}: {text!r} is not a {type(cur).__name__} "
                              f"(default {cur!r})") from None
        out[key] = val
    return out


def parse_model_overrides(items) -> dict:
    return parse_overrides(items, ModelConfig)


def parse_train_overrides(items) -> dict:
    return parse_overrides(items, TrainConfig)
