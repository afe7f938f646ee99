"""Presets and their overrides (c2ftp/config.py): a preset survives its dict form, unknown keys
and wrong types are refused naming what is allowed, each train and model check refuses the value
just outside its range and accepts its bound."""
from __future__ import annotations

import pytest

from c2ftp.config import (EDGE, ConfigError, ModelConfig, Preset, TrainConfig, check_model_config, check_train_config,
                          get_preset, parse_model_overrides, parse_train_overrides, with_overrides)


def test_presets_round_trip_their_dict_form_with_tuples():
    for name in ("edge", "reference"):
        p = get_preset(name)
        back = Preset.from_dict(p.to_dict())
        assert back == p and isinstance(back.model.eps_mlp_dims, tuple)
    with pytest.raises(ConfigError, match=r"preset 'tiny'; expected one of \['edge', 'reference'\]"):
        get_preset("tiny")
    with pytest.raises(ConfigError, match=r"Preset: unknown keys \['extra'\]"):
        Preset.from_dict({**EDGE.to_dict(), "extra": 1})
    d = EDGE.to_dict()
    d["model"]["ctx_dimz"] = 3
    with pytest.raises(ConfigError, match=r"ModelConfig: unknown keys \['ctx_dimz'\]; allowed \["):
        Preset.from_dict(d)
    bare = Preset.from_dict({"name": "x"})
    assert bare.model == ModelConfig() and bare.train == TrainConfig()


def test_overrides_are_typed_by_the_defaults():
    got = parse_model_overrides(["eps_mlp_dims=8,16", "ctx_dim=96", "eps_basis_kind=poly", "beta_end=0.02"])
    assert got == {"eps_mlp_dims": (8, 16), "ctx_dim": 96, "eps_basis_kind": "poly", "beta_end": 0.02}
    assert parse_train_overrides(["refine_taus=2,5", "lr_schedule=cosine"]) == {"refine_taus": (2, 5),
                                                                                 "lr_schedule": "cosine"}
    assert parse_model_overrides(None) == {} and parse_model_overrides([]) == {}
    assert parse_model_overrides(["eps_basis_kind=a=b"]) == {"eps_basis_kind": "a=b"}  # split at the first "="
    bools = [f for f, v in TrainConfig().to_flat().items() if isinstance(v, bool)] + \
        [f for f, v in ModelConfig().__dict__.items() if isinstance(v, bool)]
    if bools:
        name = bools[0]
        parse = parse_train_overrides if name in TrainConfig().to_flat() else parse_model_overrides
        assert parse([f"{name}=true"]) == {name: True} and parse([f"{name}=false"]) == {name: False}
        with pytest.raises(ConfigError, match=rf"{name}=yes.*'yes' is not a bool"):
            parse([f"{name}=yes"])


@pytest.mark.parametrize("item,match", [
    ("ctx_dim", r"ModelConfig override 'ctx_dim'; expected KEY=VALUE with KEY one of \["),
    ("nope=3", r"ModelConfig override 'nope=3'; expected KEY=VALUE"),
    ("ctx_dim=big", r"ModelConfig override 'ctx_dim=big': 'big' is not a int \(default \d+\)"),
    ("eps_mlp_dims=8,x", r"'8,x' is not a tuple")])
def test_bad_overrides_name_the_item_and_what_was_expected(item, match):
    with pytest.raises(ConfigError, match=match):
        parse_model_overrides([item])


def test_with_overrides_replaces_only_the_given_train_fields():
    p = with_overrides(EDGE, batch_size=7, samples_per_epoch=None)
    assert p.train.batch_size == 7 and p.train.samples_per_epoch == EDGE.train.samples_per_epoch
    assert with_overrides(EDGE, batch_size=None) is EDGE


@pytest.mark.parametrize("field,bad,ok", [("joint_noise", "white", "independent"), ("refine_placement", "x", "top_mode"),
                                          ("refine_noise", "x", "latin_hypercube"), ("early_stop_patience", -1, 0),
                                          ("aug_mirror_p", 1.01, 1.0), ("aug_truncate_p", -0.01, 0.0),
                                          ("aug_speed_range", -0.01, 0.0), ("refine_taus", (), (1,)),
                                          ("refine_taus", (3, 0), (3, 1)), ("wta_k", 0, 1), ("wta_hidden", 0, 1),
                                          ("wta_layers", 0, 1), ("refine_fde_weight", -0.1, 0.0),
                                          ("refine_sample_weight", -0.1, 0.0), ("refine_jerk_weight", -1e-9, 0.0),
                                          ("wta_ce_weight", -1.0, 0.0)])
def test_each_train_check_at_its_bound(field, bad, ok):
    check_train_config(TrainConfig.from_flat({field: ok}))
    with pytest.raises(ConfigError, match=rf"{field}="):
        check_train_config(TrainConfig.from_flat({field: bad}))


@pytest.mark.parametrize("field,bad,ok", [("social", "mean", "sparse"), ("eps_kind", "cnn", "mlp"),
                                          ("eps_basis_kind", "fourier", "poly"), ("eps_basis", 26, 25),
                                          ("eps_basis", -1, 0), ("k", 0, 1), ("num_diffusion_steps", 0, 1),
                                          ("eta", 1.01, 1.0), ("eta", -0.01, 0.0)])
def test_each_model_check_at_its_bound(field, bad, ok):
    check_model_config(ModelConfig(**{field: ok}))
    with pytest.raises(ConfigError, match=rf"{field}="):
        check_model_config(ModelConfig(**{field: bad}))


def test_a_missing_torch_names_the_extra_to_install(hide_import):
    from c2ftp.extras import MissingExtra, need_torch
    need_torch("train")  # present here: nothing happens
    hide_import("torch")
    with pytest.raises(MissingExtra, match=r"^c2ftp evaluate --wta needs PyTorch, which the base \(runtime-only\) "
                                           r"install does not include: pip install 'c2ftp\[train\]'$"):
        need_torch("evaluate --wta")
    assert issubclass(MissingExtra, SystemExit)


def test_the_last_override_of_a_key_wins():
    """A later --train-set of the same key wins (an experiment appends its settings after a recipe line)."""
    from c2ftp.config import parse_train_overrides
    assert parse_train_overrides(["refine_lr=2e-4", "refine_sample_weight=0.1", "refine_lr=1e-4"]) == {
        "refine_lr": 1e-4, "refine_sample_weight": 0.1}
