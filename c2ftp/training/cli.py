"""``c2ftp train {coarse,denoiser,joint,refine,vlstm,wta}``."""
from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from c2ftp.config import (ConfigError, check_model_config, check_train_config, get_preset, parse_model_overrides, parse_train_overrides,
                          with_overrides)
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


def run_train(a) -> None:
    preset = with_overrides(get_preset(a.preset), batch_size=a.batch_size,
                            samples_per_epoch=a.max_train_samples)
    model_overrides = parse_model_overrides(a.model_set)
    if model_overrides:
        preset = replace(preset, model=replace(preset.model, **model_overrides))
        check_model_config(preset.model)
    train_overrides = parse_train_overrides(a.train_set)
    if train_overrides:
        preset = replace(preset, train=replace(preset.train, **train_overrides))
    check_train_config(preset.train)
    try:
        device = torch.device(a.device or ("cuda" if torch.cuda.is_available() else "cpu"))
    except RuntimeError:
        raise ConfigError(f"--device {a.device!r}; expected cpu, cuda or cuda:N") from None
    torch.manual_seed(a.seed)
    repeats = parse_repeats(a.repeat, a.data)
    # each directory read once; a repeated one's samples N times over (so also in the lateral
    # class frequencies and the denoiser's scale, which are the training set's)
    train_set = SampleSet.concat([s for d in a.data for s in [load_split([d], "train")] * repeats.get(d, 1)])
    val_set = val_subset(load_split(a.data, "val"), a.seed)
    train, val = Batch.from_samples(train_set), Batch.from_samples(val_set)
    tc, mc = preset.train, preset.model
    run_dir = Path(a.out)
    payload = {"preset": preset.to_dict(), "feature_spec": DEFAULT_SPEC.to_dict(),
               "data": provenance(a.data, repeats), "seed": a.seed}
    common = dict(train=train, batch_size=tc.batch_size, samples_per_epoch=tc.samples_per_epoch,
                  decay_every=tc.lr_decay_every, decay=tc.lr_decay, grad_clip=tc.grad_clip,
                  weight_decay=tc.weight_decay, run_dir=run_dir, seed=a.seed, device=device,
                  resume=a.resume, quiet=a.quiet, lr_schedule=tc.lr_schedule,
                  patience=tc.early_stop_patience,
                  augment=Augment(tc.aug_mirror_p, tc.aug_speed_range, tc.aug_truncate_p))
    lat_w = LateralWeighting.from_frequencies(tc.lat_focal_gamma, train_set.lat, mc.num_lat, tc.lat_balance)
    epochs = a.epochs

    if a.stage == "coarse":
        model = CoarseModule(mc, DEFAULT_SPEC)
        obj = CoarseObjective(model, tc.coarse_mse_weight, lat_w)

        def validate(m):
            from c2ftp.losses.gaussian import bivariate_nll
            tot = []
            for b in _chunks(val, 512, device):
                g, _, _ = m(b.hist, b.nbrs, b.nbrs_mask)
                tot.append(float(bivariate_nll(pick_mode(g, true_mode(b.lat, b.lon, mc.num_lon)), b.fut)) * len(b))
            return sum(tot) / len(val)

        def warmup(epoch):
            obj.use_mse = epoch < tc.coarse_mse_epochs
        fit(stage="coarse", objective=obj, model=model, model_kind="coarse", validate=validate,
            epochs=epochs or tc.coarse_epochs, lr=tc.coarse_lr, payload=payload,
            on_epoch_start=warmup, select_from_epoch=tc.coarse_mse_epochs, **common)

    elif a.stage == "denoiser":
        scale = train_set.fut.reshape(-1, 2).std(axis=0).astype(float).tolist()
        model = Denoiser(mc, DEFAULT_SPEC, scale=tuple(scale))
        obj = DenoiserObjective(model, tc.denoiser_noise_draws)

        def validate(m):
            gen = torch.Generator(device=device).manual_seed(1234)
            tot = 0.0
            for b in _chunks(val, 512, device):
                chi = m.context(b.hist, b.nbrs, b.nbrs_mask)
                tot += float(m.noise_loss(b.fut, chi, 4, generator=gen)) * len(b)
            return tot / len(val)
        fit(stage="denoiser", objective=obj, model=model, model_kind="denoiser", validate=validate,
            epochs=epochs or tc.denoiser_epochs, lr=tc.denoiser_lr,
            payload=dict(payload, scale=scale), **common)

    elif a.stage == "joint":
        init = Path(a.init) if a.init else run_dir
        ck_c = checkpoint.load(init / "coarse.pt")
        coarse, _ = checkpoint.build_model(ck_c)
        # the stage continues coarse.pt's module: its architecture is coarse.pt's (a field
        # such as residual_ramp changes no weight shape, so a mismatch would load silently)
        c_preset = checkpoint.Preset.from_dict(ck_c["preset"])
        c_model = c_preset.model
        clash = sorted(k for k, v in model_overrides.items()
                       if k not in checkpoint.DENOISER_FIELDS and getattr(c_model, k) != v)
        if clash:
            raise ConfigError(f"--model-set {', '.join(f'{k}={model_overrides[k]!r}' for k in clash)}: the joint stage "
                              f"continues {init / 'coarse.pt'}, which has "
                              f"{', '.join(f'{k}={getattr(c_model, k)!r}' for k in clash)}")
        denoiser, _ = checkpoint.build_model(checkpoint.load(init / "denoiser.pt"))
        denoiser.to(device).eval()
        obj = JointObjective(coarse, denoiser, tc.joint_k, tc.joint_steps, tc.joint_coarse_weight,
                             tc.joint_mse_weight, tc.joint_noise, tc.joint_placement, lat_w,
                             jerk_weight=tc.joint_jerk_weight, near_weight=tc.joint_near_weight)
        gen = torch.Generator().manual_seed(4321)
        vsub = val.index(slice(0, 1000))
        z_val = torch.randn(len(vsub), tc.joint_k, 1, 2, generator=gen)
        if tc.joint_noise == "latin_hypercube":
            z_val = stratify_one_group(z_val)
        z_val = z_val.expand(-1, -1, DEFAULT_SPEC.num_fut_steps, -1)

        def validate(m):
            from c2ftp.losses.gaussian import min_of_k_ade
            tot = 0.0
            for i in range(0, len(vsub), 250):
                b = vsub.index(slice(i, i + 250)).to(device)
                if tc.joint_placement == "by_probability":  # as trained: the runtime's placement, fixed draws
                    with torch.random.fork_rng():
                        torch.manual_seed(4321 + i)
                        pred, _, _ = obj.placed_refined(b.hist, b.nbrs, b.nbrs_mask)
                else:
                    pred, _, _ = obj.refined(b.hist, b.nbrs, b.nbrs_mask, z=z_val[i:i + 250].to(device))
                tot += float(min_of_k_ade(pred, b.fut)) * len(b)
            return tot / len(vsub)
        denoiser.eval()
        # --max-train-samples (0: the whole split) wins over the preset's joint setting
        common["samples_per_epoch"] = (a.max_train_samples if a.max_train_samples is not None
                                       else tc.joint_samples_per_epoch or tc.samples_per_epoch)
        fit(stage="joint", objective=obj, model=coarse, model_kind="coarse", validate=validate,
            epochs=epochs or tc.joint_epochs, lr=tc.joint_lr,
            payload=dict(payload, preset=dict(payload["preset"], model=c_preset.to_dict()["model"]),
                         denoiser_file=str(init / "denoiser.pt")), **common)

    elif a.stage == "refine":
        run_refine(a, run_dir, val, tc, device, payload, common, epochs, model_overrides)

    elif a.stage == "vlstm":
        model = VanillaLSTM(mc.embed_dim, mc.enc_dim, DEFAULT_SPEC.num_fut_steps, mc.pos_scale_m)
        obj = VlstmObjective(model)

        def validate(m):
            tot = 0.0
            for b in _chunks(val, 1024, device):
                tot += float(((m(b.hist) - b.fut) ** 2).sum(-1).mean()) * len(b)
            return tot / len(val)
        fit(stage="vlstm", objective=obj, model=model, model_kind="vlstm", validate=validate,
            epochs=epochs or tc.vlstm_epochs, lr=tc.vlstm_lr, payload=payload, **common)

    elif a.stage == "wta":
        model = checkpoint.build_wta(preset, DEFAULT_SPEC)
        obj = WtaObjective(model, tc.wta_ce_weight)

        def validate(m):  # minADE + minFDE at 5 s over the validation subset (metres)
            tot = 0.0
            for b in _chunks(val, 1024, device):
                d = (m(b.hist, b.nbrs, b.nbrs_mask)[0] - b.fut[:, None]).norm(dim=-1)  # [B, K, T]
                tot += float(d.mean(-1).min(-1).values.sum() + d[..., -1].min(-1).values.sum())
            return tot / len(val)
        fit(stage="wta", objective=obj, model=model, model_kind="wta", validate=validate,
            epochs=epochs or tc.wta_epochs, lr=tc.wta_lr, payload=payload, **common)
    rank, world = dist_info()
    if world > 1:
        torch.distributed.destroy_process_group()


REFINE_VAL = 1500  # validation targets of the refinement stage (each at every tau)


def run_refine(a, run_dir: Path, val: Batch, tc, device, payload: dict, common: dict, epochs, model_overrides):
    """Stage 3: the stage-1 denoiser of RUN_DIR (or --init) fine-tuned through the reverse
    loop from the frozen joint coarse module's samples -> RUN_DIR/refine.pt. Model overrides
    of the refinement fields (e.g. --model-set eps_basis=8) apply to the denoiser."""
    init = Path(a.init) if a.init else run_dir
    cfile = init / ("joint.pt" if (init / "joint.pt").exists() else "coarse.pt")
    coarse, _ = checkpoint.build_model(checkpoint.load(cfile))
    dck = checkpoint.load(init / "denoiser.pt")
    d_preset = checkpoint.Preset.from_dict(dck["preset"])
    extra = {k: v for k, v in model_overrides.items() if k in checkpoint.DENOISER_FIELDS}
    if extra:
        d_preset = replace(d_preset, model=replace(d_preset.model, **extra))
        check_model_config(d_preset.model)
    denoiser = Denoiser(d_preset.model, DEFAULT_SPEC, scale=tuple(dck["scale"]))
    denoiser.load_state_dict(dck["state_dict"])
    obj = RefineObjective(coarse.to(device), denoiser, tc.joint_k, tc.refine_taus, tc.refine_placement,
                          tc.refine_noise, tc.refine_fde_weight, tc.refine_sample_weight,
                          tc.refine_jerk_weight, seed=a.seed, near_weight=tc.refine_near_weight)
    vsub = val.index(slice(0, REFINE_VAL)).to(device)
    v_samples = obj.coarse_samples(vsub.hist, vsub.nbrs, vsub.nbrs_mask, seed=4321)
    base = obj.losses(v_samples, vsub.fut)

    def validate(m):
        chi = m.context(vsub.hist, vsub.nbrs, vsub.nbrs_mask)
        tot, parts = 0.0, []
        for tau in tc.refine_taus:
            t = obj.losses(m.refine(v_samples, chi, tau), vsub.fut)
            tot += float(obj.total(t))
            parts.append(f"tau {tau}: minADE {float(t['min_ade']):.3f} minFDE {float(t['min_fde']):.3f} "
                         f"minADE@1s {float(t['min_ade_near']):.3f} "
                         f"jerk {float(t['jerk']):.4f}")
        print(f"refine val (coarse samples: minADE {float(base['min_ade']):.3f} minFDE {float(base['min_fde']):.3f} "
              f"minADE@1s {float(base['min_ade_near']):.3f} "
              f"jerk {float(base['jerk']):.4f}) " + "; ".join(parts), flush=True)
        return tot / len(tc.refine_taus)
    common["samples_per_epoch"] = (a.max_train_samples if a.max_train_samples is not None
                                   else tc.refine_samples_per_epoch)
    fit(stage="refine", objective=obj, model=denoiser, model_kind="denoiser", validate=validate,
        epochs=epochs or tc.refine_epochs, lr=tc.refine_lr,
        payload=dict(payload, preset=dict(payload["preset"], model=d_preset.to_dict()["model"]),
                     scale=list(dck["scale"]), init=str(init), coarse_file=str(cfile)), **common)
