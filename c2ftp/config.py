"""Presets: frozen dataclass configs saved inside every checkpoint (docs/DESIGN.md §4)."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

from c2ftp_runtime.errors import C2FTPError
from c2ftp_runtime.sampling import NOISES as JOINT_NOISES
from c2ftp_runtime.sampling import PLACEMENTS as REFINE_PLACEMENTS


class ConfigError(C2FTPError, ValueError):
    """A preset, override or training setting that is not allowed; names the value and the
    allowed ones."""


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
class TrainConfig:
    batch_size: int = 128
    samples_per_epoch: int = 0  # 0: the whole training split each epoch
    coarse_epochs: int = 8
    coarse_mse_epochs: int = 2
    coarse_lr: float = 1e-3
    denoiser_epochs: int = 30
    denoiser_lr: float = 1e-3
    denoiser_noise_draws: int = 4
    joint_epochs: int = 4
    joint_lr: float = 5e-4
    joint_steps: int = 10
    joint_k: int = 20
    joint_samples_per_epoch: int = 0
    # weight of the coarse NLL (true mode) beside min-of-K in the joint stage; 0: the paper's
    # objective, which lets the coarse mean drift away from a point forecast
    joint_coarse_weight: float = 0.0
    # weight of the mixture mean's squared error (m^2) beside the coarse NLL in the coarse
    # stage; 0: none
    coarse_mse_weight: float = 0.0
    # weight of the mixture mean's squared error relative to constant velocity's, per
    # horizon (c2ftp.losses.gaussian.mean_error_vs_cv), beside min-of-K in the joint stage
    joint_mse_weight: float = 0.0
    # weight of the coarse samples' mean |third difference| (m per step^3) beside min-of-K in
    # the joint stage; 0: none
    joint_jerk_weight: float = 0.0
    # weight of the coarse samples' min-of-K ADE over the first second beside min-of-K in the
    # joint stage (the stage otherwise trades the first second for the endpoint); 0: none
    joint_near_weight: float = 0.0
    # the joint stage's sample noise: "independent" draws or "latin_hypercube" (stratified,
    # c2ftp_runtime.sampling.latin_hypercube); train with the noise the bundle samples with
    joint_noise: str = "independent"
    # refinement stage (c2ftp train refine): the denoiser fine-tuned where it is used, through
    # the unrolled tau-step loop started from the runtime's coarse samples (placement and
    # noise as the bundle will sample), coarse module frozen
    refine_epochs: int = 6
    refine_lr: float = 3e-4
    refine_samples_per_epoch: int = 0  # 0: the whole training split
    refine_taus: tuple = (3, 10, 15)  # each batch runs one of these, in turn
    refine_placement: str = "by_probability"
    refine_noise: str = "latin_hypercube"
    # loss = min-of-K ADE + refine_fde_weight x min-of-K FDE + refine_sample_weight x the mean
    # ADE of all K samples (each sample towards the truth, not only the best one) +
    # refine_jerk_weight x the samples' mean |third difference| (m per step^3)
    refine_fde_weight: float = 1.0
    refine_sample_weight: float = 0.1
    refine_jerk_weight: float = 1.0
    # x min-of-K ADE over the first second (the near horizon the refinement otherwise trades
    # for the endpoint; docs/RESULTS.md, "Where the peer still wins"); 0: none
    refine_near_weight: float = 0.0
    vlstm_epochs: int = 8
    vlstm_lr: float = 1e-3
    # the winner-takes-all MLP peer baseline (c2ftp train wta, c2ftp/modules/wta.py): K
    # heads, wta_layers x wta_hidden ReLU; loss = the winning head's ADE (m) + wta_ce_weight x
    # the cross-entropy of the logits on the winner's index
    wta_epochs: int = 25
    wta_lr: float = 1e-3
    wta_k: int = 20
    wta_hidden: int = 512
    wta_layers: int = 3
    wta_ce_weight: float = 1.0
    # augmentation of every stage's training batches (c2ftp/data/augment.py): the share of
    # samples mirrored (x -> -x, lanes and lateral labels left <-> right), the half-range r of
    # the speed factor (y x U[1 - r, 1 + r]) and the share of histories (targets and each
    # neighbour) cut to 0.4 .. 2.8 s and filled by the runtime's short-history rule
    aug_mirror_p: float = 0.0
    aug_speed_range: float = 0.0
    aug_truncate_p: float = 0.0
    # the lateral maneuver head's cross-entropy (coarse and joint stages): focal weighting
    # (1 - p_true)^gamma (0: plain) and class weights (training-split frequency)^-balance
    # (0: none, 1: inverse frequency), normalised to a mean weight of 1 over the samples
    lat_focal_gamma: float = 0.0
    lat_balance: float = 0.0
    # the joint stage's samples: "true_mode" (all K from the labelled mode's Gaussian, the
    # paper's) or "by_probability" (the runtime's placement over the predicted modes,
    # c2ftp_runtime.sampling.sample_modes; min-of-K then trains what the runtime samples)
    joint_placement: str = "true_mode"
    lr_schedule: str = "step"  # "step" (lr_decay every lr_decay_every epochs) or "cosine"
    lr_decay_every: int = 10  # epochs
    lr_decay: float = 0.5
    # stop a stage once this many epochs brought no better validation metric (0: never)
    early_stop_patience: int = 0
    grad_clip: float = 10.0
    weight_decay: float = 0.0


@dataclass(frozen=True)
class Preset:
    name: str
    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)

    def to_dict(self) -> dict:
        return asdict(self)

    @staticmethod
    def from_dict(d: dict) -> "Preset":
        extra = set(d) - {"name", "model", "train"}
        if extra:
            raise ConfigError(f"Preset: unknown keys {sorted(extra)}")
        return Preset(name=d["name"], model=_strict(ModelConfig, d.get("model", {})),
                      train=_strict(TrainConfig, d.get("train", {})))


REFERENCE = Preset(name="reference")
EDGE = Preset(
    name="edge",
    # estimator widths: 192-384-192 was more accurate on the NGSIM validation split but
    # misses the latency budget (1 target 3.0 ms, 32 targets 52 ms); 128-256-128 meets it
    # (docs/RESULTS.md, "Choosing the edge sizes")
    model=ModelConfig(social="sparse", ctx_dim=64, ctx_heads=2, ctx_ff_dim=128, eps_kind="mlp",
                      eps_mlp_dims=(128, 256, 128)),
    train=TrainConfig(samples_per_epoch=20000, coarse_epochs=9, denoiser_epochs=60,
                      joint_epochs=3, joint_samples_per_epoch=6000, vlstm_epochs=30),
)
PRESETS = {"reference": REFERENCE, "edge": EDGE}


SOCIAL_KINDS = ("dense", "sparse")
ESTIMATOR_KINDS = ("transformer", "mlp")


LR_SCHEDULES = ("step", "cosine")
JOINT_PLACEMENTS = ("true_mode", "by_probability")


def check_train_config(tc: TrainConfig) -> None:
    if tc.lr_schedule not in LR_SCHEDULES:
        raise ConfigError(f"lr_schedule={tc.lr_schedule!r}; expected one of {LR_SCHEDULES}")
    if tc.joint_noise not in JOINT_NOISES:
        raise ConfigError(f"joint_noise={tc.joint_noise!r}; expected one of {JOINT_NOISES}")
    if tc.early_stop_patience < 0:
        raise ConfigError(f"early_stop_patience={tc.early_stop_patience}; expected >= 0 (0: off)")
    if tc.refine_placement not in REFINE_PLACEMENTS:
        raise ConfigError(f"refine_placement={tc.refine_placement!r}; expected one of {REFINE_PLACEMENTS}")
    if tc.joint_placement not in JOINT_PLACEMENTS:
        raise ConfigError(f"joint_placement={tc.joint_placement!r}; expected one of {JOINT_PLACEMENTS}")
    for name in ("aug_mirror_p", "aug_truncate_p"):
        if not 0.0 <= getattr(tc, name) <= 1.0:
            raise ConfigError(f"{name}={getattr(tc, name)}; expected a probability in [0, 1]")
    if not 0.0 <= tc.aug_speed_range < 1.0:
        raise ConfigError(f"aug_speed_range={tc.aug_speed_range}; expected 0 <= r < 1")
    if tc.refine_noise not in JOINT_NOISES:
        raise ConfigError(f"refine_noise={tc.refine_noise!r}; expected one of {JOINT_NOISES}")
    if not tc.refine_taus or any(t < 1 for t in tc.refine_taus):
        raise ConfigError(f"refine_taus={tc.refine_taus}; expected one or more step counts >= 1")
    if min(tc.wta_k, tc.wta_hidden, tc.wta_layers) < 1:
        raise ConfigError(f"wta_k={tc.wta_k}, wta_hidden={tc.wta_hidden}, wta_layers={tc.wta_layers}; expected >= 1")
    for name in ("joint_coarse_weight", "coarse_mse_weight", "joint_mse_weight", "refine_fde_weight",
                 "refine_sample_weight", "refine_jerk_weight", "refine_near_weight", "joint_jerk_weight", "joint_near_weight", "wta_ce_weight", "lat_focal_gamma", "lat_balance"):
        if getattr(tc, name) < 0:
            raise ConfigError(f"{name}={getattr(tc, name)}; expected >= 0")


def check_model_config(mc: ModelConfig) -> None:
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


def parse_overrides(items, cls=None) -> dict:
    """["eps_mlp_dims=256,512,256", "ctx_dim=96"] -> typed overrides of the dataclass ``cls``
    (ModelConfig by default); unknown keys and values of the wrong type are errors naming
    the allowed keys / the expected type."""
    cls = cls or ModelConfig
    known = {f.name: f for f in fields(cls)}
    defaults = cls()
    out = {}
    for item in items or ():
        key, sep, text = item.partition("=")
        if not sep or key not in known:
            raise ConfigError(f"{cls.__name__} override {item!r}; expected KEY=VALUE with KEY one of {sorted(known)}")
        cur = getattr(defaults, key)
        try:
            if isinstance(cur, tuple):
                val = tuple(type(cur[0])(v) for v in text.split(",")) if cur else tuple(int(v) for v in text.split(","))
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
