"""``c2ftp train {coarse,denoiser,joint,refine,vlstm,wta}`` and ``c2ftp train --recipe NAME``: a\nJob (what one stage trains, with every setting resolved) run by its stage function (STAGES)."""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch

from c2ftp.config import (ConfigError, Preset, TrainConfig, check_model_config, check_train_config, get_preset,
                          parse_model_overrides, parse_train_overrides, with_overrides)
from c2ftp.data.augment import Augment
from c2ftp.data.batches import Batch, load_split
from c2ftp.data.samples import SampleSet
from c2ftp.modules.coarse import CoarseModule
from c2ftp.modules.denoiser import Denoiser
from c2ftp.modules.vlstm import VanillaLSTM
from c2ftp_runtime.featurize import DEFAULT_SPEC

from . import checkpoint
from .loop import dist_info, fit
from .objectives import (CoarseObjective, LateralWeighting, DenoiserObjective, JointObjective, RefineObjective, VlstmObjective,
                         WtaObjective, pick_mode, stratify_one_group, true_mode)
from .recipes import get_recipe

VAL_MAX = 4000


def _chunks(batch: Batch, size: int, device):
    for i in range(0, len(batch), size):
        yield batch.index(slice(i, i + size)).to(device)


def parse_repeats(pairs, dirs) -> dict[str, int]:
    """``--repeat DIR=N`` pairs -> {DIR: N}; DIR must be one of ``dirs`` (the --data list), N >= 1."""
    if len(set(dirs)) != len(dirs):
        raise ConfigError(f"--data {list(dirs)}: a directory given twice; expected each once (--repeat DIR=N repeats one)")
    out = {}
    for pair in pairs or []:
        d, sep, n = pair.rpartition("=")
        if not sep or not n.isascii() or not n.isdigit() or int(n) < 1:
            raise ConfigError(f"--repeat {pair!r}; expected DIR=N with N a whole number >= 1")
        if d not in dirs:
            raise ConfigError(f"--repeat {pair!r}: {d!r} is not a --data directory; expected one of {list(dirs)}")
        if d in out:
            raise ConfigError(f"--repeat {pair!r}: {d!r} has a repeat already ({out[d]}); expected one per directory")
        out[d] = int(n)
    return out


def provenance(dirs, repeats=None) -> list[dict]:
    out = []
    for d in dirs:
        s = Path(d) / "summary.json"
        entry = {"dir": str(d)}
        n = (repeats or {}).get(d, 1)
        if n != 1:
            entry["repeat"] = n
        if s.exists():
            summ = json.loads(s.read_text())
            entry.update(source=summ.get("source"), files=len(summ.get("files", [])),
                         samples={k: v["samples"] for k, v in summ.get("splits", {}).items()})
        out.append(entry)
    return out


def val_subset(val_set, seed: int):
    """At most VAL_MAX validation samples: a random subset of distinct ones (seeded), in order."""
    if len(val_set) <= VAL_MAX:
        return val_set
    keep = np.random.default_rng(seed).choice(len(val_set), VAL_MAX, replace=False)
    return val_set.subset(np.sort(keep))


@dataclass(frozen=True)
class Job:
    """One stage to train, resolved from the command line (``c2ftp train STAGE``) or from a
    recipe's step: the preset with every override applied, the data and where it goes.
    ``epochs`` / ``max_train_samples`` None: the stage's settings'."""
    stage: str
    preset: Preset
    data: tuple
    run_dir: Path
    repeats: dict = field(default_factory=dict)
    model_overrides: dict = field(default_factory=dict)
    init: Path | None = None
    epochs: int | None = None
    max_train_samples: int | None = None
    seed: int = 0
    resume: bool = False
    quiet: bool = False
    device: str | None = None


def job_from_args(a) -> Job:
    """``c2ftp train STAGE --data ... [--train-set KEY=V] ...`` -> Job."""
    preset = with_overrides(get_preset(a.preset), batch_size=a.batch_size, samples_per_epoch=a.max_train_samples)
    model_overrides = parse_model_overrides(a.model_set)
    if model_overrides:
        preset = replace(preset, model=replace(preset.model, **model_overrides))
        check_model_config(preset.model)
    preset = replace(preset, train=preset.train.override(**parse_train_overrides(a.train_set)))
    return Job(stage=a.stage, preset=preset, data=tuple(a.data), run_dir=Path(a.out),
               repeats=parse_repeats(a.repeat, a.data), model_overrides=model_overrides,
               init=Path(a.init) if a.init else None, epochs=a.epochs, max_train_samples=a.max_train_samples,
               seed=a.seed, resume=a.resume, quiet=a.quiet, device=a.device)


def run_train(a) -> None:
    """``c2ftp train``: one stage from the flags, or the stages of ``--recipe`` (all, in order,
    or the one of ``--stage``)."""
    for job in (jobs_from_recipe(a) if a.recipe else [job_from_args(a)]):
        train_job(job)


def jobs_from_recipe(a) -> list[Job]:
    """``c2ftp train --recipe NAME --out RUN_DIR [--stage STAGE]`` -> the Jobs of the recipe's
    steps (all, in order, or the one named) into RUN_DIR, with --seed / --resume / --quiet / --device."""
    recipe = get_recipe(a.recipe)
    jobs = []
    for s in [recipe.step(a.recipe_stage)] if a.recipe_stage else recipe.steps:
        model = dict(s.model)
        preset = replace(recipe.preset, train=s.train, model=replace(recipe.preset.model, **model))
        check_model_config(preset.model)
        jobs.append(Job(stage=s.stage, preset=preset, data=s.data, run_dir=Path(a.out), repeats=dict(s.repeats),
                        model_overrides=model, seed=a.seed, resume=a.resume, quiet=a.quiet, device=a.device))
    return jobs


@dataclass
class Stage:
    """What a stage function gets: the job, its settings and the loaded splits."""
    job: Job
    tc: TrainConfig
    mc: object  # ModelConfig
    train_set: SampleSet
    val: Batch
    device: torch.device
    payload: dict
    common: dict  # the training loop's arguments every stage shares
    lat_w: LateralWeighting

    def epochs(self, settings) -> int:
        return self.job.epochs or settings.epochs

    def samples_per_epoch(self, own: int) -> int:
        """--max-train-samples (0: the whole split) over the stage's own setting (joint, refine)."""
        mts = self.job.max_train_samples
        return mts if mts is not None else own


def train_job(job: Job) -> None:
    check_train_config(job.preset.train)
    try:
        device = torch.device(job.device or ("cuda" if torch.cuda.is_available() else "cpu"))
    except RuntimeError:
        raise ConfigError(f"--device {job.device!r}; expected cpu, cuda or cuda:N") from None
    torch.manual_seed(job.seed)
    data, repeats = list(job.data), job.repeats
    # each directory read once; a repeated one's samples N times over (so also in the lateral
    # class frequencies and the denoiser's scale, which are the training set's)
    train_set = SampleSet.concat([s for d in data for s in [load_split([d], "train")] * repeats.get(d, 1)])
    val_set = val_subset(load_split(data, "val"), job.seed)
    train, val = Batch.from_samples(train_set), Batch.from_samples(val_set)
    tc, mc = job.preset.train, job.preset.model
    payload = {"preset": job.preset.to_dict(), "feature_spec": DEFAULT_SPEC.to_dict(),
               "data": provenance(data, repeats), "seed": job.seed}
    common = dict(train=train, batch_size=tc.batch_size, samples_per_epoch=tc.samples_per_epoch,
                  decay_every=tc.lr_decay_every, decay=tc.lr_decay, grad_clip=tc.grad_clip,
                  weight_decay=tc.weight_decay, run_dir=job.run_dir, seed=job.seed, device=device,
                  resume=job.resume, quiet=job.quiet, lr_schedule=tc.lr_schedule,
                  patience=tc.early_stop_patience,
                  augment=Augment(tc.aug.mirror_p, tc.aug.speed_range, tc.aug.truncate_p, tc.aug.bend_p,
                                  bend_start_s=(-3.0, tc.aug.bend_ahead_s),
                                  bend_min_yaw_rate_rad_s=tc.aug.bend_min_yaw_rate_rad_s))
    lat_w = LateralWeighting.from_frequencies(tc.lat.focal_gamma, train_set.lat, mc.num_lat, tc.lat.balance)
    STAGES[job.stage](Stage(job, tc, mc, train_set, val, device, payload, common, lat_w))
    rank, world = dist_info()
    if world > 1:
        torch.distributed.destroy_process_group()


def train_coarse(st: Stage) -> None:
    mc, tc, val, device = st.mc, st.tc, st.val, st.device
    model = CoarseModule(mc, DEFAULT_SPEC)
    payload = st.payload
    if st.job.init is not None:  # a warm start: --init's coarse.pt weights under this job's model config
        src = st.job.init / "coarse.pt"
        warm, _ = checkpoint.build_model(checkpoint.load(src))
        try:
            model.load_state_dict(warm.state_dict())
        except RuntimeError as e:
            raise ConfigError(f"--init {st.job.init}: {src}'s weights do not fit the coarse module of this "
                              f"job's model config (expected the same sizes): {str(e).splitlines()[0]}") from None
        payload = dict(payload, init_file=str(src))
    obj = CoarseObjective(model, tc.coarse.mse_weight, st.lat_w)

    def validate(m):
        from c2ftp.losses.gaussian import bivariate_nll
        tot = []
        for b in _chunks(val, 512, device):
            g, _, _ = m(b.hist, b.nbrs, b.nbrs_mask)
            tot.append(float(bivariate_nll(pick_mode(g, true_mode(b.lat, b.lon, mc.num_lon)), b.fut)) * len(b))
        return sum(tot) / len(val)

    def warmup(epoch):
        obj.use_mse = epoch < tc.coarse.mse_epochs
    fit(stage="coarse", objective=obj, model=model, model_kind="coarse", validate=validate,
        epochs=st.epochs(tc.coarse), lr=tc.coarse.lr, payload=payload,
        on_epoch_start=warmup, select_from_epoch=tc.coarse.mse_epochs, **st.common)


def train_denoiser(st: Stage) -> None:
    val, device, tc = st.val, st.device, st.tc
    scale = st.train_set.fut.reshape(-1, 2).std(axis=0).astype(float).tolist()
    model = Denoiser(st.mc, DEFAULT_SPEC, scale=tuple(scale))
    obj = DenoiserObjective(model, tc.denoiser.noise_draws)

    def validate(m):
        gen = torch.Generator(device=device).manual_seed(1234)
        tot = 0.0
        for b in _chunks(val, 512, device):
            chi = m.context(b.hist, b.nbrs, b.nbrs_mask)
            tot += float(m.noise_loss(b.fut, chi, 4, generator=gen)) * len(b)
        return tot / len(val)
    fit(stage="denoiser", objective=obj, model=model, model_kind="denoiser", validate=validate,
        epochs=st.epochs(tc.denoiser), lr=tc.denoiser.lr, payload=dict(st.payload, scale=scale), **st.common)


def train_joint(st: Stage) -> None:
    job, tc, device = st.job, st.tc, st.device
    js = tc.joint
    init = job.init or job.run_dir
    ck_c = checkpoint.load(init / "coarse.pt")
    coarse, _ = checkpoint.build_model(ck_c)
    # the stage continues coarse.pt's module: its architecture is coarse.pt's (a field
    # such as residual_ramp changes no weight shape, so a mismatch would load silently)
    c_preset = checkpoint.Preset.from_dict(ck_c["preset"])
    c_model = c_preset.model
    mo = job.model_overrides
    clash = sorted(k for k, v in mo.items() if k not in checkpoint.DENOISER_FIELDS and getattr(c_model, k) != v)
    if clash:
        raise ConfigError(f"--model-set {', '.join(f'{k}={mo[k]!r}' for k in clash)}: the joint stage "
                          f"continues {init / 'coarse.pt'}, which has "
                          f"{', '.join(f'{k}={getattr(c_model, k)!r}' for k in clash)}")
    denoiser, _ = checkpoint.build_model(checkpoint.load(init / "denoiser.pt"))
    denoiser.to(device).eval()
    obj = JointObjective(coarse, denoiser, js.k, js.steps, js.coarse_weight, js.mse_weight, js.noise, js.placement,
                         st.lat_w, jerk_weight=js.jerk_weight, near_weight=js.near_weight)
    gen = torch.Generator().manual_seed(4321)
    vsub = st.val.index(slice(0, 1000))
    z_val = torch.randn(len(vsub), js.k, 1, 2, generator=gen)
    if js.noise == "latin_hypercube":
        z_val = stratify_one_group(z_val)
    z_val = z_val.expand(-1, -1, DEFAULT_SPEC.num_fut_steps, -1)

    def validate(m):
        from c2ftp.losses.gaussian import min_of_k_ade
        tot = 0.0
        for i in range(0, len(vsub), 250):
            b = vsub.index(slice(i, i + 250)).to(device)
            if js.placement == "by_probability":  # as trained: the runtime's placement, fixed draws
                with torch.random.fork_rng():
                    torch.manual_seed(4321 + i)
                    pred, _, _ = obj.placed_refined(b.hist, b.nbrs, b.nbrs_mask)
            else:
                pred, _, _ = obj.refined(b.hist, b.nbrs, b.nbrs_mask, z=z_val[i:i + 250].to(device))
            tot += float(min_of_k_ade(pred, b.fut)) * len(b)
        return tot / len(vsub)
    denoiser.eval()
    common = dict(st.common, samples_per_epoch=st.samples_per_epoch(js.samples_per_epoch or tc.samples_per_epoch))
    fit(stage="joint", objective=obj, model=coarse, model_kind="coarse", validate=validate,
        epochs=st.epochs(js), lr=js.lr,
        payload=dict(st.payload, preset=dict(st.payload["preset"], model=c_preset.to_dict()["model"]),
                     denoiser_file=str(init / "denoiser.pt")), **common)


def train_vlstm(st: Stage) -> None:
    mc, val, device, vs = st.mc, st.val, st.device, st.tc.vlstm
    model = VanillaLSTM(mc.embed_dim, mc.enc_dim, DEFAULT_SPEC.num_fut_steps, mc.pos_scale_m)
    obj = VlstmObjective(model)

    def validate(m):
        tot = 0.0
        for b in _chunks(val, 1024, device):
            tot += float(((m(b.hist) - b.fut) ** 2).sum(-1).mean()) * len(b)
        return tot / len(val)
    fit(stage="vlstm", objective=obj, model=model, model_kind="vlstm", validate=validate,
        epochs=st.epochs(vs), lr=vs.lr, payload=st.payload, **st.common)


def train_wta(st: Stage) -> None:
    val, device, ws = st.val, st.device, st.tc.wta
    model = checkpoint.build_wta(st.job.preset, DEFAULT_SPEC)
    obj = WtaObjective(model, ws.ce_weight)

    def validate(m):  # minADE + minFDE at 5 s over the validation subset (metres)
        tot = 0.0
        for b in _chunks(val, 1024, device):
            d = (m(b.hist, b.nbrs, b.nbrs_mask)[0] - b.fut[:, None]).norm(dim=-1)  # [B, K, T]
            tot += float(d.mean(-1).min(-1).values.sum() + d[..., -1].min(-1).values.sum())
        return tot / len(val)
    fit(stage="wta", objective=obj, model=model, model_kind="wta", validate=validate,
        epochs=st.epochs(ws), lr=ws.lr, payload=st.payload, **st.common)


REFINE_VAL = 1500  # validation targets of the refinement stage (each at every tau)


def train_refine(st: Stage) -> None:
    """Stage 3: the stage-1 denoiser of RUN_DIR (or --init) fine-tuned through the reverse
    loop from the frozen joint coarse module's samples -> RUN_DIR/refine.pt. Model overrides
    of the refinement fields (e.g. --model-set eps_basis=8) apply to the denoiser."""
    job, rs, device = st.job, st.tc.refine, st.device
    init = job.init or job.run_dir
    cfile = init / ("joint.pt" if (init / "joint.pt").exists() else "coarse.pt")
    coarse, _ = checkpoint.build_model(checkpoint.load(cfile))
    dck = checkpoint.load(init / "denoiser.pt")
    d_preset = checkpoint.Preset.from_dict(dck["preset"])
    extra = {k: v for k, v in job.model_overrides.items() if k in checkpoint.DENOISER_FIELDS}
    if extra:
        d_preset = replace(d_preset, model=replace(d_preset.model, **extra))
        check_model_config(d_preset.model)
    denoiser = Denoiser(d_preset.model, DEFAULT_SPEC, scale=tuple(dck["scale"]))
    denoiser.load_state_dict(dck["state_dict"])
    obj = RefineObjective(coarse.to(device), denoiser, st.tc.joint.k, rs.taus, rs.placement, rs.noise, rs.fde_weight,
                          rs.sample_weight, rs.jerk_weight, seed=job.seed, near_weight=rs.near_weight,
                          blend=rs.blend_weights()).to(device)
    vsub = st.val.index(slice(0, REFINE_VAL)).to(device)
    v_samples = obj.coarse_samples(vsub.hist, vsub.nbrs, vsub.nbrs_mask, seed=4321)
    base = obj.losses(v_samples, vsub.fut)

    def validate(m):
        chi = m.context(vsub.hist, vsub.nbrs, vsub.nbrs_mask)
        tot, parts = 0.0, []
        for tau in rs.taus:
            t = obj.losses(obj.output(v_samples, m.refine(v_samples, chi, tau)), vsub.fut)
            tot += float(obj.total(t))
            parts.append(f"tau {tau}: minADE {float(t['min_ade']):.3f} minFDE {float(t['min_fde']):.3f} "
                         f"minADE@1s {float(t['min_ade_near']):.3f} "
                         f"jerk {float(t['jerk']):.4f}")
        print(f"refine val (coarse samples: minADE {float(base['min_ade']):.3f} minFDE {float(base['min_fde']):.3f} "
              f"minADE@1s {float(base['min_ade_near']):.3f} "
              f"jerk {float(base['jerk']):.4f}) " + "; ".join(parts), flush=True)
        return tot / len(rs.taus)
    fit(stage="refine", objective=obj, model=denoiser, model_kind="denoiser", validate=validate,
        epochs=st.epochs(rs), lr=rs.lr,
        payload=dict(st.payload, preset=dict(st.payload["preset"], model=d_preset.to_dict()["model"]),
                     scale=list(dck["scale"]), init=str(init), coarse_file=str(cfile)),
        **dict(st.common, samples_per_epoch=st.samples_per_epoch(rs.samples_per_epoch)))


# the stages of `c2ftp train` (docs/DESIGN.md: denoiser, coarse, joint, refine; vlstm and wta are baselines)
STAGES = {"coarse": train_coarse, "denoiser": train_denoiser, "joint": train_joint, "refine": train_refine,
          "vlstm": train_vlstm, "wta": train_wta}
