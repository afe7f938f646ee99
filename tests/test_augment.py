"""Training augmentation (c2ftp/data/augment.py), lateral-head weighting and the mode
calibration error, each against answers known by construction."""
import numpy as np
import pytest
import torch
from torch.nn import functional as F

from c2ftp.data.augment import Augment, mirror, rebin_rows, speed_scale, truncate
from c2ftp.data.batches import Batch
from c2ftp.data.samples import LAT_KEEP, LAT_LEFT, LAT_RIGHT
from c2ftp.metrics.trajectory import calibration_error
from c2ftp.training.objectives import LateralWeighting
from c2ftp_runtime.featurize import DEFAULT_SPEC as S

CELL = S.cell_m  # 4.572 m; row r's centre is at dy = (r - 6) * CELL


def cell(col, row):
    return col * S.grid_rows + row


def scene(nbrs_at):
    """One target driving straight at 10 m/s; neighbours {cell: (x, dy)} standing still."""
    t = np.arange(-15, 1) * S.dt_s
    hist = np.stack([np.zeros(16), 10 * t], -1)[None].astype(np.float32)
    fut = np.stack([np.zeros(25), 10 * S.dt_s * np.arange(1, 26)], -1)[None].astype(np.float32)
    nbrs = np.zeros((1, S.num_cells, 16, 2), np.float32)
    mask = np.zeros((1, S.num_cells), bool)
    for c, (x, dy) in nbrs_at.items():
        nbrs[0, c] = (x, dy)
        mask[0, c] = True
    return hist, fut, nbrs, mask


def test_mirror_swaps_columns_labels_and_x():
    hist, fut, nbrs, mask = scene({cell(0, 3): (-3.7, -13.716), cell(2, 9): (3.7, 13.716)})
    hist[0, :, 0] = np.linspace(0.5, 0.0, 16)  # drifting left towards x = 0
    lat = np.array([LAT_LEFT])
    h, f, nb, m, lt = mirror(hist, fut, nbrs, mask, lat)
    assert lt.tolist() == [LAT_RIGHT]
    assert sorted(np.flatnonzero(m[0])) == [cell(0, 9), cell(2, 3)]
    np.testing.assert_allclose(nb[0, cell(2, 3), :, 0], 3.7, rtol=1e-6)  # the left neighbour now on the right
    np.testing.assert_allclose(nb[0, cell(2, 3), :, 1], -13.716, rtol=1e-6)
    np.testing.assert_array_equal(h[..., 0], -hist[..., 0])
    np.testing.assert_array_equal(h[..., 1], hist[..., 1])
    fut[0, :, 0] = np.linspace(0.1, 2.5, 25)  # the future drifts too
    f = mirror(hist, fut, nbrs, mask, lat)[1]
    np.testing.assert_array_equal(f, fut * np.array([-1, 1], np.float32))
    assert mirror(hist, fut, nbrs, mask, np.array([LAT_KEEP]))[4].tolist() == [LAT_KEEP]
    back = mirror(h, f, nb, m, lt)  # an involution
    for a, b in zip(back, (hist, fut, nbrs, mask, lat)):
        np.testing.assert_array_equal(a, b)


def test_speed_scale_rebins_drops_and_keeps_the_closer():
    # rows 8 (dy = 2 cells) and 11 (dy = 5 cells) of the left lane; rows 7 and 8 of the right one
    hist, fut, nbrs, mask = scene({cell(0, 8): (-3.7, 2 * CELL), cell(0, 11): (-3.7, 5 * CELL),
                                   cell(2, 7): (3.7, CELL), cell(2, 8): (3.7, 2 * CELL)})
    h, f, nb, m = speed_scale(hist, fut, nbrs, mask, np.array([1.5]))
    np.testing.assert_allclose(h[..., 1], 1.5 * hist[..., 1])
    np.testing.assert_allclose(f[..., 1], 1.5 * fut[..., 1])
    # 2 cells x 1.5 = 3 cells ahead: row 9; 5 x 1.5 = 7.5 cells: off the grid (half range 6)
    assert sorted(np.flatnonzero(m[0])) == [cell(0, 9), cell(2, 8), cell(2, 9)]
    np.testing.assert_allclose(nb[0, cell(0, 9), -1], (-3.7, 3 * CELL), rtol=1e-6)
    # x 0.6, left lane: 2 cells -> 1.2 (row 7), 5 -> 3 (row 9); right lane: 1 cell -> 0.6
    # (row 7, 0.4 cells off its centre), 2 cells -> 1.2 (row 7, 0.2 off): the closer kept
    h, f, nb, m = speed_scale(hist, fut, nbrs, mask, np.array([0.6]))
    assert sorted(np.flatnonzero(m[0])) == [cell(0, 7), cell(0, 9), cell(2, 7)]
    np.testing.assert_allclose(nb[0, cell(2, 7), -1], (3.7, 1.2 * CELL), rtol=1e-6)
    np.testing.assert_array_equal(nb[0, cell(2, 8)], 0.0)


def test_rebin_keeps_each_sample_to_itself():
    """The one-per-cell rule holds within each sample: a batch of two where the second
    sample's two neighbours collide (x 0.6: 1 -> 0.6 and 2 -> 1.2 cells, both row 7)."""
    one = scene({cell(0, 8): (-3.7, 2 * CELL)})
    two = scene({cell(2, 7): (3.7, CELL), cell(2, 8): (3.7, 2 * CELL)})
    hist, fut, nbrs, mask = (np.concatenate([a, b]) for a, b in zip(one, two))
    _, _, nb, m = speed_scale(hist, fut, nbrs, mask, np.array([1.0, 0.6]))
    assert sorted(np.flatnonzero(m[0])) == [cell(0, 8)]
    assert sorted(np.flatnonzero(m[1])) == [cell(2, 7)]
    np.testing.assert_allclose(nb[1, cell(2, 7), -1, 1], 1.2 * CELL, rtol=1e-6)  # the closer one


def test_speed_factors_and_kept_steps_span_their_ranges():
    rng = np.random.default_rng(0)
    f = Augment(speed_range=0.15).speed_factors(rng, 20000)
    assert 0.85 <= f.min() < 0.851 and 1.149 < f.max() <= 1.15
    aug = Augment(truncate_p=1.0)
    assert aug.min_steps() == 3  # 0.4 s at 0.2 s: the present + 2 steps
    k = aug.kept_steps(rng, 20000)
    assert k.min() == 3 and k.max() == S.num_hist_steps - 1 and len(np.unique(k)) == 13
    k = Augment(truncate_p=0.3).kept_steps(rng, 20000)
    assert abs(np.mean(k < S.num_hist_steps) - 0.3) < 0.02


def test_speed_scale_never_lands_on_the_target_cell():
    hist, fut, nbrs, mask = scene({cell(1, 7): (0.0, CELL)})
    _, _, nb, m = speed_scale(hist, fut, nbrs, mask, np.array([0.4]))  # 0.4 cells ahead: the target's own cell
    assert not m.any() and not nb.any()


def test_rebin_is_identity_on_unscaled_real_samples(metric_samples):
    s = metric_samples
    assert s.nbrs_mask.sum() > 100  # real neighbours on every kind of row
    nb, m = rebin_rows(s.nbrs, s.nbrs_mask)
    np.testing.assert_array_equal(m, s.nbrs_mask)
    np.testing.assert_array_equal(nb, s.nbrs * s.nbrs_mask[..., None, None])


def test_truncate_fills_by_the_runtime_rule():
    t = np.arange(16) * S.dt_s
    track = np.stack([0.1 * t ** 2, 5 * t + t ** 2], -1)[None].astype(np.float32)  # accelerating
    out = truncate(track, np.array([6]))  # the last 6 steps (1 s) kept
    np.testing.assert_array_equal(out[0, 10:], track[0, 10:])
    v = (track[0, 15] - track[0, 10]) / 1.0  # velocity over the first covered second (5 steps)
    back = track[0, 10] - v * S.dt_s * np.arange(10, 0, -1)[:, None]
    np.testing.assert_allclose(out[0, :10], back, rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(truncate(track, np.array([16])), track)  # full: unchanged


def _batch(n=64, seed=0):
    rng = np.random.default_rng(seed)
    nbrs = rng.normal(size=(n, S.num_cells, 16, 2)).astype(np.float32)
    mask = rng.random((n, S.num_cells)) < 0.2
    mask[:, S.target_cell] = False
    nbrs[..., -1, 1] = ((np.arange(S.num_cells) % S.grid_rows) - 6) * CELL  # at the row centres
    nbrs *= mask[..., None, None]
    return Batch(torch.from_numpy(rng.normal(size=(n, 16, 2)).astype(np.float32)),
                 torch.from_numpy(rng.normal(size=(n, 25, 2)).astype(np.float32)),
                 torch.from_numpy(nbrs), torch.from_numpy(mask),
                 torch.from_numpy(rng.integers(0, 3, n)), torch.from_numpy(rng.integers(0, 2, n)))


def test_augment_off_is_identity_and_on_is_seeded():
    b = _batch()
    assert Augment()(b, np.random.default_rng(0)) is b
    aug = Augment(mirror_p=0.5, speed_range=0.2, truncate_p=0.5)
    one, two = aug(b, np.random.default_rng(3)), aug(b, np.random.default_rng(3))
    for x, y in zip(one.tensors(), two.tensors()):
        assert torch.equal(x, y)
    # about half mirrored: their lateral labels swapped left <-> right
    flipped = (one.lat != b.lat)
    assert 0 < int(flipped.sum()) < len(b)
    assert not torch.equal(one.hist, b.hist)
    assert torch.equal(one.lon, b.lon)
    assert one.nbrs_mask.dtype == torch.bool and one.lat.dtype == torch.int64
    # the input batch is not modified in place
    fresh = _batch()
    for x, y in zip(b.tensors(), fresh.tensors()):
        assert torch.equal(x, y)


def test_augment_mirror_all_flips_every_sample():
    b = _batch()
    out = Augment(mirror_p=1.0)(b, np.random.default_rng(0))
    assert torch.equal(out.hist[..., 0], -b.hist[..., 0])
    swap = torch.tensor([LAT_KEEP, LAT_RIGHT, LAT_LEFT])
    assert torch.equal(out.lat, swap[b.lat])


def test_lateral_weighting_plain_focal_and_balanced():
    p = torch.tensor([[0.7, 0.2, 0.1], [0.1, 0.3, 0.6], [0.5, 0.25, 0.25]])
    lat = torch.tensor([0, 2, 1])
    logp = torch.log(torch.tensor([0.7, 0.6, 0.25]))
    assert torch.allclose(LateralWeighting()(p, lat), F.nll_loss(torch.log(p), lat), atol=1e-6)
    w = torch.tensor([0.3, 0.4, 0.75]) ** 2  # focal gamma 2: (1 - p_true)^2
    want = -(w / w.mean() * logp).mean()
    assert torch.allclose(LateralWeighting(gamma=2.0)(p, lat), want, atol=1e-6)
    lw = LateralWeighting.from_frequencies(0.0, np.array([0, 0, 0, 1]), 3, balance=1.0)
    cw = torch.tensor([4 / 3, 4.0, 1e6])[lat]  # inverse frequencies (class 2 absent: 1e-6 floor)
    want = -(cw / cw.mean() * logp).mean()
    assert torch.allclose(lw(p, lat), want, rtol=1e-5)


def test_calibration_error_by_hand():
    # two samples in the 0.9 bin (one right), two in the 0.6 bin (both right)
    probs = np.array([[0.9, 0.1], [0.1, 0.9], [0.6, 0.4], [0.4, 0.6]])
    label = np.array([0, 0, 0, 1])
    assert calibration_error(probs, label) == pytest.approx(0.5 * abs(0.5 - 0.9) + 0.5 * abs(1.0 - 0.6))
    assert calibration_error(np.eye(3), np.arange(3)) == pytest.approx(0.0)  # certain and right


def test_bundle_provenance_names_the_training_recipe():
    from c2ftp_export.bundle import recipe_of
    cck = {"preset": {"train": {"aug_mirror_p": 0.5, "joint_placement": "by_probability", "coarse_lr": 1e-3}}}
    dck = {"preset": {"train": {"aug_truncate_p": 0.3}}}
    assert recipe_of(cck, dck) == {"coarse": {"aug_mirror_p": 0.5, "joint_placement": "by_probability"},
                                   "denoiser": {"aug_truncate_p": 0.3}}
    assert recipe_of({}, {"preset": {"train": {}}}) == {}  # checkpoints from before the recipe keys
