"""TrainConfig as per-stage sections (c2ftp/stage_settings.py) keeps its flat record: the keys
a checkpoint holds and --train-set takes are <section>_<field> (or a shared field's name)."""
from __future__ import annotations

from pathlib import Path

import pytest

from c2ftp.config import EDGE, ConfigError, Preset, TrainConfig
from c2ftp.stage_settings import SECTIONS, CoarseSettings, JointSettings

ROOT = Path(__file__).resolve().parents[1]


def test_the_flat_keys_are_the_sections_fields_with_their_prefix():
    flat = TrainConfig().to_flat()
    assert flat["coarse_mse_weight"] == 0.0 and flat["refine_taus"] == (3, 10, 15) and flat["lr_schedule"] == "step"
    assert len(flat) == 8 + sum(len(cls.__dataclass_fields__) for cls in SECTIONS.values()) == 53  # as before the sections + aug_bend_p, aug_bend_ahead_s, aug_bend_min_yaw_rate_rad_s, refine_blend
    assert flat["aug_bend_p"] == 0.0
    assert TrainConfig.from_flat(EDGE.train.to_flat()) == EDGE.train
    assert TrainConfig.from_flat({"refine_taus": [2, 4]}).refine.taus == (2, 4)  # a checkpoint's lists read as tuples
    assert EDGE.train.override(coarse_mse_weight=0.05, lr_schedule="cosine") == \
        EDGE.train.__class__(**{**EDGE.train.__dict__, "lr_schedule": "cosine",
                                "coarse": CoarseSettings(epochs=9, mse_weight=0.05)})
    assert EDGE.train.override() is EDGE.train
    with pytest.raises(ConfigError, match=r"TrainConfig: unknown keys \['coarse_mse'\]; allowed \["):
        TrainConfig.from_flat({"coarse_mse": 1.0})


def test_the_shipped_checkpoints_record_reads_back_key_for_key():
    torch = pytest.importorskip("torch")
    f = ROOT / "models" / "edge" / "joint.pt"
    if not f.exists():
        pytest.skip("no shipped run in this checkout")
    stored = torch.load(f, map_location="cpu", weights_only=True)["preset"]
    p = Preset.from_dict(stored)
    assert p.train.joint == JointSettings(epochs=3, samples_per_epoch=6000, mse_weight=3.0, noise="latin_hypercube",
                                          placement="by_probability", jerk_weight=1.0)
    back = p.to_dict()["train"]
    assert {k: back[k] for k in stored["train"]} == {k: tuple(v) if isinstance(v, list) else v for k, v in stored["train"].items()}
    # the settings the run predates read as their defaults
    assert {k: v for k, v in back.items() if k not in stored["train"]} == {"joint_near_weight": 0.0, "refine_near_weight": 0.0,
                                                                     "aug_bend_p": 0.0, "aug_bend_ahead_s": 4.0,
                                                                     "aug_bend_min_yaw_rate_rad_s": 0.0,
                                                                     "refine_blend": ()}


@pytest.mark.parametrize("key,bad", [("joint_placement", "top_mode"), ("refine_noise", "sobol"), ("wta_layers", 0),
                                     ("refine_near_weight", -1.0), ("lat_balance", -0.5), ("aug_speed_range", 1.0),
                                     ("refine_blend", (25, 10, 1.0)), ("refine_blend", (0, 10, 1.5)), ("refine_blend", (1, 2))])
def test_each_sections_check_names_the_flat_key(key, bad):
    with pytest.raises(ConfigError, match=rf"^{key}="):
        TrainConfig.from_flat({key: bad}).check()
