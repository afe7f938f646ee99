"""Checkpoints (c2ftp/training/checkpoint.py): what a run directory is made of. A run's coarse
module comes from joint.pt when the joint stage ran (else coarse.pt), its denoiser from
refine.pt when stage 3 ran (else denoiser.pt), and its preset takes the refinement fields
from the denoiser's checkpoint and the rest from the coarse one's -- checked on checkpoints
written here with weights and fields that tell them apart."""
from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from c2ftp_runtime.featurize import DEFAULT_SPEC
from c2ftp.config import get_preset
from c2ftp.training import checkpoint
from c2ftp.training.checkpoint import DENOISER_FIELDS, build_model, denoiser_file, load, load_run, save


@pytest.fixture()
def run(tmp_path):
    """An untrained edge run (coarse.pt, denoiser.pt) in tmp_path."""
    return checkpoint.save_untrained_run(tmp_path / "run", get_preset("edge"))


def first_weight(module):
    return next(iter(module.state_dict().values())).flatten()[0].item()


def marked(ck: dict, value: float, **model_fields) -> dict:
    """ck with its first weight set to ``value`` and its preset's model fields overridden."""
    sd = {k: v.clone() for k, v in ck["state_dict"].items()}
    first = next(iter(sd))
    sd[first].view(-1)[0] = value
    preset = ck["preset"]
    preset = dict(preset, model=dict(preset["model"], **model_fields))
    return dict(ck, state_dict=sd, preset=preset)


def test_missing_checkpoint_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nope\.pt: checkpoint not found"):
        load(tmp_path / "nope.pt")


def test_unknown_model_kind_is_refused_with_the_known_ones(run):
    ck = dict(load(run / "coarse.pt"), model_kind="lstm")
    with pytest.raises(ValueError, match=r"model_kind 'lstm'; expected coarse, denoiser, vlstm or wta"):
        build_model(ck)


def test_save_is_atomic_and_round_trips(tmp_path):
    save(tmp_path / "a.pt", {"x": torch.arange(3), "n": 5})
    assert [p.name for p in tmp_path.iterdir()] == ["a.pt"]  # no temporary file left beside it
    back = load(tmp_path / "a.pt")
    assert back["n"] == 5 and back["x"].tolist() == [0, 1, 2]


def test_models_come_back_in_eval_mode_with_their_weights(run):
    ck = marked(load(run / "coarse.pt"), 0.125)
    m, preset = build_model(ck)
    assert not m.training and first_weight(m) == 0.125 and preset.name == "edge"


def test_denoiser_file_is_refine_when_stage_3_ran(run):
    assert denoiser_file(run).name == "denoiser.pt"
    save(run / "refine.pt", load(run / "denoiser.pt"))
    assert denoiser_file(run).name == "refine.pt"


def test_load_run_takes_joint_and_refine_when_present_and_the_denoiser_fields_from_the_denoiser(run):
    coarse_ck, den_ck = load(run / "coarse.pt"), load(run / "denoiser.pt")
    c, d, _ = load_run(run)
    assert first_weight(c) == first_weight(build_model(coarse_ck)[0])
    # joint.pt and refine.pt with weights of their own; the denoiser's preset with other
    # refinement fields (eta, k) and another non-refinement field (pos_scale_m) that must not win
    save(run / "joint.pt", marked(coarse_ck, 0.25))
    mc = den_ck["preset"]["model"]
    save(run / "refine.pt", marked(den_ck, -0.5, eta=mc["eta"] + 0.5, k=mc["k"] + 3,
                                   pos_scale_m=mc["pos_scale_m"] * 2))
    c, d, preset = load_run(run)
    assert first_weight(c) == 0.25 and first_weight(d) == -0.5
    assert preset.model.eta == mc["eta"] + 0.5 and preset.model.k == mc["k"] + 3
    assert preset.model.pos_scale_m == coarse_ck["preset"]["model"]["pos_scale_m"]
    assert {"eta", "k", "eps_basis", "num_diffusion_steps"} <= set(DENOISER_FIELDS)
    assert "pos_scale_m" not in DENOISER_FIELDS


def test_untrained_run_holds_both_stages_with_the_scale(tmp_path):
    run = checkpoint.save_untrained_run(tmp_path / "run", get_preset("edge"), scale=(2.0, 7.0))
    assert sorted(p.name for p in run.iterdir()) == ["coarse.pt", "denoiser.pt"]
    ck = load(run / "denoiser.pt")
    assert ck["model_kind"] == "denoiser" and ck["scale"] == [2.0, 7.0] and ck["stage"] == "denoiser"
    assert load(run / "coarse.pt")["model_kind"] == "coarse" and load(run / "coarse.pt")["stage"] == "coarse"
    d, _ = build_model(ck)
    assert tuple(float(v) for v in d.scale.flatten()) == (2.0, 7.0)
    # the default seed is 0: the same weights as asked for explicitly
    again = checkpoint.save_untrained_run(tmp_path / "again", get_preset("edge"), scale=(2.0, 7.0), seed=0)
    assert all(torch.equal(a, b) for a, b in zip(load(run / "coarse.pt")["state_dict"].values(),
                                                 load(again / "coarse.pt")["state_dict"].values()))


def test_models_rebuild_with_their_checkpoints_feature_spec(tmp_path):
    """A checkpoint of another horizon (10 future steps) rebuilds with it, not the default 25
    (whose weights would not even load: their shapes follow the horizon)."""
    from c2ftp.modules.coarse import CoarseModule
    from c2ftp.modules.denoiser import Denoiser
    from c2ftp_runtime.featurize import FeatureSpec
    preset, spec = get_preset("edge"), FeatureSpec(num_fut_steps=10)
    base = {"preset": preset.to_dict(), "feature_spec": spec.to_dict()}
    c, _ = build_model(dict(base, model_kind="coarse", state_dict=CoarseModule(preset.model, spec).state_dict()))
    assert c.spec.num_fut_steps == 10
    d, _ = build_model(dict(base, model_kind="denoiser", scale=[1.5, 9.0],
                            state_dict=Denoiser(preset.model, spec, scale=(1.5, 9.0)).state_dict()))
    with torch.no_grad():
        y = d.refine(torch.zeros(1, 2, 10, 2), d.context(torch.zeros(1, 16, 2), torch.zeros(1, 39, 16, 2),
                                                         torch.zeros(1, 39, dtype=torch.bool)), 2)
    assert y.shape == (1, 2, 10, 2)


def test_vlstm_checkpoint_rebuilds_with_its_sizes_horizon_and_scale():
    from c2ftp.modules.vlstm import VanillaLSTM
    from c2ftp_runtime.featurize import FeatureSpec
    preset = get_preset("edge")
    preset = replace(preset, model=replace(preset.model, embed_dim=8, enc_dim=12, pos_scale_m=(2.0, 30.0)))
    spec = FeatureSpec(num_fut_steps=7)
    torch.manual_seed(0)
    m = VanillaLSTM(8, 12, 7, (2.0, 30.0)).eval()
    back, _ = build_model({"preset": preset.to_dict(), "feature_spec": spec.to_dict(), "model_kind": "vlstm",
                           "state_dict": m.state_dict()})
    hist = torch.randn(3, 16, 2) * 10
    with torch.no_grad():
        want, got = m(hist), back(hist)
    assert got.shape == (3, 7, 2) and torch.equal(got, want)


def test_wta_checkpoint_rebuilds_with_the_presets_sizes(tmp_path):
    preset = get_preset("edge")
    preset = replace(preset, train=preset.train.override(wta_k=4, wta_hidden=16, wta_layers=1),
                     model=replace(preset.model, pos_scale_m=(2.0, 30.0)))
    from c2ftp.modules.wta import WtaMlp
    from c2ftp_runtime.featurize import FeatureSpec
    spec = FeatureSpec(num_fut_steps=9)
    m = WtaMlp(k=4, hidden=16, layers=1, spec=spec, pos_scale_m=preset.model.pos_scale_m)  # built by hand
    ck = {"preset": preset.to_dict(), "feature_spec": spec.to_dict(), "model_kind": "wta", "state_dict": m.state_dict()}
    back, _ = build_model(ck)  # loads m's weights: the same sizes
    assert back.k == 4 and back.pos_scale.tolist() == [2.0, 30.0]  # a buffer the state dict does not hold
    traj, logits = back(torch.zeros(2, 16, 2), torch.zeros(2, 39, 16, 2), torch.zeros(2, 39, dtype=torch.bool))
    assert traj.shape == (2, 4, 9, 2) and logits.shape == (2, 4)


class Payload:
    """Anything but tensors and plain containers: what a tampered checkpoint would carry."""


def test_a_checkpoint_with_pickled_objects_is_refused(tmp_path):
    save(tmp_path / "evil.pt", {"state_dict": {}, "x": Payload()})
    with pytest.raises(Exception, match="[Ww]eights only load failed|Unsupported global"):
        load(tmp_path / "evil.pt")
