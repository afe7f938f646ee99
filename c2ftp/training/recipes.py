"""The training recipes as code: each stage in order with its data, repeats and settings (the
preset's TrainConfig with that stage's changes), read by ``c2ftp train --recipe NAME`` and so by
``make train-edge`` / ``make train-ablation``.

``edge`` reproduces the shipped model (models/edge) from the prepared data/ directories: the
denoiser, the vanilla-LSTM baseline, the coarse module and the joint stage on all three domains
(NGSIM US-101, CommonRoad US-101, MONA), then stage 3. Every stage runs its whole schedule
(full passes over the training split for coarse and joint) with a cosine learning rate and
early stopping on val. The C2F-TP stages train on augmented batches (docs/DESIGN.md §4; chosen
on val, docs/RESULTS.md, "Recipe pilots"), the baselines without. The weights, the sample
placement and the noise were chosen on the validation splits (docs/RESULTS.md, "Training
recipe", "Fine stage", "Shipped edge model (bundle 1.6)"), and so was one model for all roads
over ``us101-only``: the coarse and joint stages on NGSIM + CommonRoad alone, with the shipped
denoiser (docs/RESULTS.md, "Domains")."""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

from c2ftp.config import EDGE as EDGE_PRESET
from c2ftp.config import ConfigError, ModelConfig, Preset, TrainConfig
from c2ftp.stage_settings import AugmentSettings


@dataclass(frozen=True)
class Step:
    """One stage of a recipe: ``c2ftp train STAGE`` with these data and settings."""
    stage: str
    data: tuple  # prepared directories
    train: TrainConfig  # the stage's settings (its own section and the shared ones)
    repeats: tuple = ()  # ((directory, N), ...): that directory's train samples N times
    model: tuple = ()  # ((ModelConfig field, value), ...): e.g. the refinement's eps basis

    def __post_init__(self):
        known = {f.name for f in fields(ModelConfig)}
        bad = [k for k, _ in self.model if k not in known]
        if bad:
            raise ConfigError(f"step {self.stage}: model fields {bad}; expected ModelConfig fields {sorted(known)}")
        bad = [d for d, _ in self.repeats if d not in self.data]
        if bad:
            raise ConfigError(f"step {self.stage}: repeats of {bad}; expected directories of its data {list(self.data)}")


@dataclass(frozen=True)
class Recipe:
    name: str
    preset: Preset  # model sizes, and the settings each step starts from
    steps: tuple

    def step(self, stage: str) -> Step:
        for s in self.steps:
            if s.stage == stage:
                return s
        raise ConfigError(f"--stage {stage}: recipe {self.name} has the stages {[s.stage for s in self.steps]}")


US101 = ("data/metric", "data/commonroad")
ALL = US101 + ("data/mona",)

_BASE = EDGE_PRESET.train
_COSINE = replace(_BASE, lr_schedule="cosine")
_AUG = AugmentSettings(mirror_p=0.5, speed_range=0.15, truncate_p=0.3)

# the vanilla-LSTM baseline's validation MSE jumps from epoch to epoch (early stopping stopped
# it at epoch 7 of 30, val 17.0 against 13.6 at the end), so it runs all 30 epochs
DENOISER = replace(_COSINE, early_stop_patience=10, aug=_AUG)
VLSTM = _COSINE
COARSE = replace(_COSINE, samples_per_epoch=0, early_stop_patience=3, aug=_AUG,
                 coarse=replace(_BASE.coarse, epochs=12, mse_weight=0.05))
# the joint stage: the runtime's placement and noise, the mixture mean against constant
# velocity's error, and the coarse samples' jerk beside min-of-K
JOINT = replace(_COSINE, samples_per_epoch=0, early_stop_patience=2, aug=_AUG,
                joint=replace(_BASE.joint, epochs=4, samples_per_epoch=0, mse_weight=3.0, noise="latin_hypercube",
                              coarse_weight=0.0, placement="by_probability", jerk_weight=1.0, near_weight=0.0))
# stage 3 (docs/DESIGN.md §9): the denoiser fine-tuned through the unrolled loop from the joint
# coarse module's samples (frozen), its eps on the 8 lowest DCT components per axis
REFINE = replace(_COSINE, early_stop_patience=3, aug=_AUG,
                 refine=replace(_BASE.refine, epochs=12, samples_per_epoch=30000, lr=2e-4, sample_weight=0.1))
REFINE_MODEL = (("eps_basis", 8), ("eps_basis_kind", "dct"))

EDGE = Recipe("edge", EDGE_PRESET, (
    Step("denoiser", ALL, DENOISER),
    Step("vlstm", ALL, VLSTM),
    Step("coarse", ALL, COARSE),
    Step("joint", ALL, JOINT),
    Step("refine", ALL, REFINE, model=REFINE_MODEL),
))
# the ablation: coarse + joint on US-101 alone, over a copy of edge's denoiser.pt (make train-ablation)
US101_ONLY = Recipe("us101-only", EDGE_PRESET, (
    Step("coarse", US101, COARSE),
    Step("joint", US101, JOINT),
))
RECIPES = {r.name: r for r in (EDGE, US101_ONLY)}


def get_recipe(name: str) -> Recipe:
    if name not in RECIPES:
        raise ConfigError(f"recipe {name!r}; expected one of {sorted(RECIPES)}")
    return RECIPES[name]

