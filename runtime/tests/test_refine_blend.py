"""diffusion.refine_blend (format 1.7): the refinement's weight per future step in the manifest,
read once with its default, refused when malformed, and applied by the Predictor as
coarse + w (refined - coarse). Torch-free."""
from __future__ import annotations

import numpy as np
import pytest

from bundle_edits import bundle_copy, edit_manifest
from c2ftp_runtime import BundleError, Predictor, load_manifest
from c2ftp_runtime.sideways import SidewaysMix
from c2ftp_runtime.synthetic import scene_inputs

OFF = SidewaysMix.off()


def with_blend(tmp_path, w, version="1.7", name="b"):
    b = bundle_copy(tmp_path, name)

    def put(m):
        m["format_version"] = version
        m["diffusion"]["refine_blend"] = w
    edit_manifest(b, put)
    return b


def test_a_1_6_bundle_has_no_blend_and_a_1_7_one_reads_it(tmp_path):
    from bundle_edits import PLAIN
    assert load_manifest(PLAIN).diffusion.refine_blend is None  # 1.6: the plain loop
    w = [0.0] * 10 + [0.5] * 15
    m = load_manifest(with_blend(tmp_path, w))
    assert m.diffusion.refine_blend == tuple(w) and m.to_json()["diffusion"]["refine_blend"] == w


@pytest.mark.parametrize("w, why", [([0.5] * 24, "24 values"), ([0.5] * 24 + [1.5], "a weight above 1"),
                                    ([-0.1] + [0.5] * 24, "a negative weight")])
def test_a_malformed_blend_is_refused_naming_the_field(tmp_path, w, why):
    with pytest.raises(BundleError, match=r"refine_blend.*expected 25 weights in \[0, 1\]"):
        load_manifest(with_blend(tmp_path, w))


def test_the_predictor_blends_each_step_between_the_coarse_and_the_refined_sample(tmp_path):
    # the blend of the loop's samples: the sideways rule (random walks move sideways) off
    x = scene_inputs(5, seed=3)
    plain = Predictor(with_blend(tmp_path, None, name="plain"), steps=3, sideways_mix=OFF).predict(*x)
    w = np.linspace(0.0, 1.0, 25)
    got = Predictor(with_blend(tmp_path, w.tolist(), name="ramp"), steps=3, sideways_mix=OFF).predict(*x)
    assert np.array_equal(got.coarse_samples, plain.coarse_samples)
    want = plain.coarse_samples + w.astype(np.float32)[None, None, :, None] * (plain.trajectories - plain.coarse_samples)
    assert np.allclose(got.trajectories, want, atol=1e-6)
    assert np.array_equal(got.trajectories[:, :, 0], plain.coarse_samples[:, :, 0])  # w = 0: the coarse sample exactly
    zero = Predictor(with_blend(tmp_path, [0.0] * 25, name="zero"), steps=3, sideways_mix=OFF).predict(*x)
    assert np.array_equal(zero.trajectories, plain.coarse_samples)
