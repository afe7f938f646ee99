"""Training settings: one small frozen dataclass per stage (and for the augmentation and the
lateral head's weighting), composed into TrainConfig beside the optimiser's settings that every
stage shares. Saved in every checkpoint and set with ``--train-set KEY=VALUE`` under flat keys:
a section's field is ``<section>_<field>`` (``coarse_mse_weight`` = TrainConfig.coarse.mse_weight),
a shared one its own name (``lr_schedule``)."""
from __future__ import annotations

from dataclasses import dataclass, field, fields

from c2ftp_runtime.errors import C2FTPError
from c2ftp_runtime.sampling import NOISES, PLACEMENTS, check_choice


class ConfigError(C2FTPError, ValueError):
    """A preset, override or training setting that is not allowed; names the value and the
    allowed ones."""


def _at_least(name: str, value, low, note: str = "") -> None:
    if value < low:
        raise ConfigError(f"{name}={value}; expected >= {low}{note}")


def _weights(section: str, s) -> None:
    for f in fields(s):
        if f.name.endswith("_weight"):
            _at_least(f"{section}_{f.name}", getattr(s, f.name), 0)


@dataclass(frozen=True)
class AugmentSettings:
    """Augmentation of the C2F-TP stages' training batches (c2ftp/data/augment.py): the share
    of samples mirrored (x -> -x, lanes and lateral labels left <-> right), the half-range r of
    the speed factor (y x U[1 - r, 1 + r]) and the share of histories (targets and each
    neighbour) cut to 0.4 .. 2.8 s and filled by the runtime's short-history rule, and the
    share of samples laid onto a bent road (augment.bend: straight, an arc, straight) with the
    bend beginning up to ``bend_ahead_s`` seconds ahead (from 3 s in the past; <= 0: turns the
    history already shows), and at a yaw rate of at least ``bend_min_yaw_rate_rad_s`` where the
    lateral-acceleration range allows (Augment.bend_min_yaw_rate_rad_s)."""
    mirror_p: float = 0.0
    speed_range: float = 0.0
    truncate_p: float = 0.0
    bend_p: float = 0.0
    bend_ahead_s: float = 4.0
    bend_min_yaw_rate_rad_s: float = 0.0

    def check(self) -> None:
        for name in ("mirror_p", "truncate_p", "bend_p"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"aug_{name}={getattr(self, name)}; expected a probability in [0, 1]")
        if not -3.0 <= self.bend_ahead_s <= 5.0:
            raise ConfigError(f"aug_bend_ahead_s={self.bend_ahead_s}; expected -3 .. 5 s (where a bend may begin)")
        if not 0.0 <= self.bend_min_yaw_rate_rad_s <= 1.0:
            raise ConfigError(f"aug_bend_min_yaw_rate_rad_s={self.bend_min_yaw_rate_rad_s}; expected 0 .. 1 rad/s")
        if not 0.0 <= self.speed_range < 1.0:
            raise ConfigError(f"aug_speed_range={self.speed_range}; expected 0 <= r < 1")


@dataclass(frozen=True)
class LateralSettings:
    """The lateral maneuver head's cross-entropy (coarse and joint stages): focal weighting
    (1 - p_true)^gamma (0: plain) and class weights (training-split frequency)^-balance (0:
    none, 1: inverse frequency), normalised to a mean weight of 1 over the samples."""
    focal_gamma: float = 0.0
    balance: float = 0.0

    def check(self) -> None:
        _at_least("lat_focal_gamma", self.focal_gamma, 0)
        _at_least("lat_balance", self.balance, 0)


@dataclass(frozen=True)
class CoarseSettings:
    """Stage ``coarse``: ``mse_epochs`` epochs of the true mode's mean squared error, then its
    NLL + ``mse_weight`` x the mixture mean's squared error (m^2; 0: none)."""
    epochs: int = 8
    mse_epochs: int = 2
    lr: float = 1e-3
    mse_weight: float = 0.0

    def check(self) -> None:
        _weights("coarse", self)


@dataclass(frozen=True)
class DenoiserSettings:
    """Stage ``denoiser`` (stage 1): noise-prediction loss, ``noise_draws`` draws a sample."""
    epochs: int = 30
    lr: float = 1e-3
    noise_draws: int = 4

    def check(self) -> None:
        pass


JOINT_PLACEMENTS = ("true_mode", "by_probability")


@dataclass(frozen=True)
class JointSettings:
    """Stage ``joint``: the coarse module trained through the frozen denoiser (``steps``
    reverse steps, ``k`` samples). Beside min-of-K: ``coarse_weight`` x the true mode's NLL (0:
    the paper's objective, which lets the coarse mean drift from a point forecast);
    ``mse_weight`` x the mixture mean's squared error relative to constant velocity's per
    horizon (c2ftp.losses.gaussian.mean_error_vs_cv); ``jerk_weight`` x the coarse samples' mean
    |third difference| (m per step^3); ``near_weight`` x their min-of-K ADE over the first
    second. ``noise``: "independent" or "latin_hypercube" (train with the bundle's);
    ``placement``: "true_mode" (all K from the labelled mode, the paper's) or "by_probability"
    (the runtime's placement, c2ftp_runtime.sampling.sample_modes)."""
    epochs: int = 4
    lr: float = 5e-4
    steps: int = 10
    k: int = 20
    samples_per_epoch: int = 0
    coarse_weight: float = 0.0
    mse_weight: float = 0.0
    jerk_weight: float = 0.0
    near_weight: float = 0.0
    noise: str = "independent"
    placement: str = "true_mode"

    def check(self) -> None:
        check_choice("joint_noise", self.noise, NOISES, ConfigError)
        check_choice("joint_placement", self.placement, JOINT_PLACEMENTS, ConfigError)
        _weights("joint", self)


@dataclass(frozen=True)
class RefineSettings:
    """Stage ``refine`` (stage 3): the denoiser fine-tuned through the unrolled tau-step loop
    from the frozen coarse module's runtime samples (``placement``, ``noise`` as the bundle
    samples); each batch runs one of ``taus`` in turn. Loss = min-of-K ADE + ``fde_weight`` x
    min-of-K FDE + ``sample_weight`` x the mean ADE of all K + ``jerk_weight`` x their mean
    |third difference| + ``near_weight`` x min-of-K ADE over the first second (0: none).
    ``blend``: () (the plain loop), or a ramp (t0, t1, w_max) of the refinement's weight per
    future step (c2ftp.evaluation.blend.ramp, the runtime's ``diffusion.refine_blend``) that the
    loss sees the samples through: coarse + w (refined - coarse)."""
    epochs: int = 6
    lr: float = 3e-4
    samples_per_epoch: int = 0  # 0: the whole training split
    taus: tuple = (3, 10, 15)
    blend: tuple = ()
    placement: str = "by_probability"
    noise: str = "latin_hypercube"
    fde_weight: float = 1.0
    sample_weight: float = 0.1
    jerk_weight: float = 1.0
    near_weight: float = 0.0

    def check(self) -> None:
        check_choice("refine_placement", self.placement, PLACEMENTS, ConfigError)
        check_choice("refine_noise", self.noise, NOISES, ConfigError)
        if not self.taus or any(t < 1 for t in self.taus):
            raise ConfigError(f"refine_taus={self.taus}; expected one or more step counts >= 1")
        try:
            self.blend_weights()
        except (TypeError, ValueError) as e:
            raise ConfigError(f"refine_blend={list(self.blend)}; expected () or a ramp t0,t1,w_max with "
                              f"0 <= t0 < t1 and w_max in [0, 1] ({e})") from None
        _weights("refine", self)

    def blend_weights(self):
        """[T_f] weights of ``blend`` (c2ftp.evaluation.blend.ramp), None without one."""
        if not self.blend:
            return None
        from c2ftp.evaluation.blend import ramp
        t0, t1, w_max = self.blend
        return ramp(int(t0), int(t1), float(w_max))


@dataclass(frozen=True)
class VlstmSettings:
    """Stage ``vlstm``: the vanilla-LSTM baseline (squared error)."""
    epochs: int = 8
    lr: float = 1e-3

    def check(self) -> None:
        pass


@dataclass(frozen=True)
class WtaSettings:
    """Stage ``wta``: the winner-takes-all MLP peer (c2ftp/modules/wta.py): ``k`` heads,
    ``layers`` x ``hidden`` ReLU; loss = the winning head's ADE (m) + ``ce_weight`` x the
    cross-entropy of the logits on the winner's index."""
    epochs: int = 25
    lr: float = 1e-3
    k: int = 20
    hidden: int = 512
    layers: int = 3
    ce_weight: float = 1.0

    def check(self) -> None:
        for name in ("k", "hidden", "layers"):
            _at_least(f"wta_{name}", getattr(self, name), 1)
        _weights("wta", self)


SECTIONS = {"aug": AugmentSettings, "lat": LateralSettings, "coarse": CoarseSettings, "denoiser": DenoiserSettings,
            "joint": JointSettings, "refine": RefineSettings, "vlstm": VlstmSettings, "wta": WtaSettings}
LR_SCHEDULES = ("step", "cosine")


@dataclass(frozen=True)
class TrainConfig:
    """The optimiser's settings every stage shares, and each stage's own section."""
    batch_size: int = 128
    samples_per_epoch: int = 0  # 0: the whole training split each epoch
    lr_schedule: str = "step"  # "step" (lr_decay every lr_decay_every epochs) or "cosine"
    lr_decay_every: int = 10  # epochs
    lr_decay: float = 0.5
    # stop a stage once this many epochs brought no better validation metric (0: never)
    early_stop_patience: int = 0
    grad_clip: float = 10.0
    weight_decay: float = 0.0
    aug: AugmentSettings = field(default_factory=AugmentSettings)
    lat: LateralSettings = field(default_factory=LateralSettings)
    coarse: CoarseSettings = field(default_factory=CoarseSettings)
    denoiser: DenoiserSettings = field(default_factory=DenoiserSettings)
    joint: JointSettings = field(default_factory=JointSettings)
    refine: RefineSettings = field(default_factory=RefineSettings)
    vlstm: VlstmSettings = field(default_factory=VlstmSettings)
    wta: WtaSettings = field(default_factory=WtaSettings)

    def to_flat(self) -> dict:
        """{flat key: value}: the checkpoint's record and the ``--train-set`` keys."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in SECTIONS}
        for sec in SECTIONS:
            s = getattr(self, sec)
            out.update({f"{sec}_{f.name}": getattr(s, f.name) for f in fields(s)})
        return out

    @staticmethod
    def from_flat(d: dict) -> "TrainConfig":
        """The inverse of ``to_flat`` (keys left out keep their defaults; lists read as tuples);
        an unknown key is refused naming the allowed ones."""
        allowed = TrainConfig().to_flat()
        unknown = set(d) - set(allowed)
        if unknown:
            raise ConfigError(f"TrainConfig: unknown keys {sorted(unknown)}; allowed {sorted(allowed)}")
        d = {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
        parts = {sec: {f.name: d[f"{sec}_{f.name}"] for f in fields(cls) if f"{sec}_{f.name}" in d}
                 for sec, cls in SECTIONS.items()}
        top = {f.name: d[f.name] for f in fields(TrainConfig) if f.name in d and f.name not in SECTIONS}
        return TrainConfig(**top, **{sec: cls(**parts[sec]) for sec, cls in SECTIONS.items()})

    def override(self, **flat) -> "TrainConfig":
        """This config with the given flat keys replaced (``--train-set`` applied)."""
        return TrainConfig.from_flat({**self.to_flat(), **flat}) if flat else self

    def check(self) -> None:
        check_choice("lr_schedule", self.lr_schedule, LR_SCHEDULES, ConfigError)
        _at_least("early_stop_patience", self.early_stop_patience, 0, " (0: off)")
        for sec in SECTIONS:
            getattr(self, sec).check()


def check_train_config(tc: TrainConfig) -> None:
    tc.check()

