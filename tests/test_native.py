"""The native C++ core against the numpy runtime: exact featurization, same samples."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from c2ftp_runtime import InputError, backend
from c2ftp_runtime import featurize as npf
from c2ftp_runtime import philox, sampling

from .conftest import ROOT

native = pytest.importorskip("c2ftp_runtime._native", reason="the native core was not built (no C++ compiler?)")


def random_scene(seed, n_veh=100, secs=4.0):
    rng = np.random.default_rng(seed)
    rows = []
    for v in range(n_veh):
        t0 = rng.choice([-4.0, -3.0, -2.0, -1.0]) if rng.random() < 0.3 else -secs
        t = np.round(np.arange(t0, 0.0 + 1e-9, 0.1), 1)
        lane = rng.integers(1, 6)
        y0 = rng.uniform(0, 300)
        spd = rng.uniform(5, 20)
        x = (lane - 0.5) * 3.66 + rng.normal(0, 0.2, t.size)
        ln = np.full(t.size, lane)
        if rng.random() < 0.2:
            ln[t.size // 2:] += 1
        rows.append((np.full(t.size, 1000 + v), t, x, y0 + spd * (t - t0), ln))
    cols = [np.concatenate(c) for c in zip(*rows)]
    perm = rng.permutation(cols[0].size)
    # shuffle rows between vehicles but keep each vehicle's order (times increase)
    order = np.lexsort((perm, cols[1]))  # by time, vehicles interleaved at random
    return [c[order] for c in cols]


def both(*args, **kw):
    """(numpy, native) featurizations of one scene."""
    from c2ftp_runtime import backends as bk
    if bk.backend() != "native":
        pytest.skip("native backend disabled")
    return npf.featurize_scene(*args, **kw), bk.featurize_scene(*args, **kw)


def assert_same(a, b, min_targets=10):
    (ids_n, f_n), (ids_c, f_c) = a, b
    assert ids_n.size >= min_targets and np.array_equal(ids_n, ids_c)
    for k in ("hist", "nbrs", "nbrs_mask", "origin_xy", "forward_xy"):
        assert np.array_equal(getattr(f_n, k), getattr(f_c, k)), k


def rotated(x, y, angle):
    c, s = np.cos(angle), np.sin(angle)
    return 100.0 + c * x - s * y, -50.0 + s * x + c * y


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_featurization_exact_on_random_scenes(seed):
    vid, t, x, y, lane = random_scene(seed)
    assert_same(*both(vid, t, x, y, lane))
    assert both(vid, t, x, y, lane)[0][1].nbrs_mask.sum() > 50
    # a world frame: no lanes (lateral columns), no headings (motion), some headings given
    wx, wy = rotated(x, y, 0.3 + seed)
    assert_same(*both(vid, t, wx, wy))
    heading = np.where(np.arange(vid.size) % 3 == 0, np.pi / 2 + 0.3 + seed, np.nan)
    assert_same(*both(vid, t, wx, wy, np.where(lane % 2 == 0, lane, -1), heading_rad=heading))


def test_featurization_exact_on_real_scene():
    from c2ftp.data.track_csv import read_track_csv
    tr = read_track_csv(ROOT / "c2ftp" / "assets" / "ngsim_us101_sample.csv")
    for now in (200.0, 400.0, 600.0):
        sel = (tr.t_s <= now + 1e-6) & (tr.t_s > now - 3.5)
        args = (tr.vehicle_id[sel], tr.t_s[sel], tr.x_m[sel], tr.y_m[sel], tr.lane[sel])
        assert_same(*both(*args), min_targets=1)
        assert_same(*both(*args, heading_rad=np.full(sel.sum(), np.pi / 2)), min_targets=1)


def test_philox_known_answer_and_same_samples():
    want = [0x6627E8D5, 0xE169C58D, 0xBC57AC4C, 0x9B00DBD8]  # Random123 KAT, ctr = key = 0
    assert philox.philox4x32(np.zeros((1, 4), np.uint32), (0, 0))[0].tolist() == want
    for seed, stream in ((0, 0), (12345, 0), (2 ** 40 + 7, 3)):
        a = philox.standard_normal(seed, (1001,), stream)
        b = native.standard_normal(seed, stream, 1001)
        assert np.max(np.abs(a - b)) <= 1e-6
        assert np.mean(a == b) > 0.999


def test_sampling_and_reverse_step_within_1e6():
    rng = np.random.default_rng(0)
    g = np.concatenate([rng.normal(0, 5, (4, 25, 2)), rng.uniform(0.1, 3, (4, 25, 2)),
                        rng.uniform(-0.99, 0.99, (4, 25, 1))], -1).astype(np.float32)
    z = rng.normal(size=(4, 20, 25, 2)).astype(np.float32)
    assert np.max(np.abs(sampling.sample_bivariate(g, z) - native.sample_bivariate(g, z))) <= 1e-6
    y1 = rng.normal(size=(4, 20, 25, 2)).astype(np.float32)
    eps = rng.normal(size=y1.shape).astype(np.float32)
    nz = rng.normal(size=y1.shape).astype(np.float32)
    y2 = y1.copy()
    ref = (y1 * np.float32(1.01) - eps * np.float32(0.05)) + np.float32(0.1) * nz
    native.reverse_step(y2, eps, 1.01, 0.05, 0.1, nz)
    assert np.max(np.abs(ref - y2)) <= 1e-6


@pytest.mark.parametrize("case,match", [("length", "expected a 1-D array"), ("unsorted", "does not increase"),
                                        ("nan", "not finite"), ("empty", "empty")])
def test_native_errors(case, match):
    from c2ftp_runtime import backends as bk
    if bk.backend() != "native":
        pytest.skip("native backend disabled")
    vid, t, x, y, lane = random_scene(0, n_veh=5)
    if case == "length":
        t = t[:-1]
    elif case == "unsorted":
        i = np.flatnonzero(vid == vid[0])[:2]
        t = t.copy()
        t[i[0]], t[i[1]] = t[i[1]], t[i[0]]
    elif case == "nan":
        x = x.copy()
        x[3] = np.nan
    elif case == "empty":
        vid, t, x, y, lane = (a[:0] for a in (vid, t, x, y, lane))
    with pytest.raises(InputError, match=match):
        bk.featurize_scene(vid, t, x, y, lane)
    with pytest.raises(InputError, match=match):  # and the numpy twin says the same
        npf.featurize_scene(vid, t, x, y, lane)


@pytest.mark.parametrize("options", ["", "placement='by_probability', noise='latin_hypercube'"])
def test_predictor_native_equals_numpy(tiny_bundle, tmp_path, options):
    _, bundle = tiny_bundle
    code = f"""
import numpy as np, c2ftp_runtime as r
from tests.conftest import scene_inputs
out = r.Predictor({str(bundle)!r}, steps=10, {options}).predict(*scene_inputs(3))
np.save({str(tmp_path)!r} + '/' + r.backend() + '.npy', out.trajectories)
"""
    for be in ("native", "numpy"):
        env = dict(os.environ, C2FTP_BACKEND=be if be == "numpy" else "")
        subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=ROOT, timeout=120)
    a, b = np.load(tmp_path / "native.npy"), np.load(tmp_path / "numpy.npy")
    assert np.max(np.abs(a - b)) <= 1e-5
    assert backend() == "native"


def test_native_slots_equal_numpy():
    from c2ftp_runtime import slots as np_slots
    rng = np.random.default_rng(3)
    for b, p in ((1, 0.0), (64, 0.0), (50, 0.1), (7, 0.9)):
        nb = rng.normal(0, 5, (b, 39, 16, 2)).astype(np.float32)
        m = rng.random((b, 39)) < p
        got = native.pack_slots(nb, m)
        want = np_slots.dense_to_slots(nb, m)
        assert got[0].shape == want.nbrs.shape and got[0].shape[1] == max(1, int(m.sum(1).max()))
        assert np.array_equal(got[0], want.nbrs) and np.array_equal(got[1], want.cell)
        assert np.array_equal(got[2], want.mask)
    with pytest.raises(ValueError, match="nbrs_mask: expected shape"):
        native.pack_slots(nb, m[:, :5])


def test_native_target_normal_equals_numpy_and_is_per_target():
    for seed, stream, first, n, per in ((0, 0, 0, 3, 40), (2 ** 63 + 5, 7, 2 ** 32 + 3, 2, 1001), (9, 1, 5, 1, 3)):
        a = philox.target_normal(seed, first, n, per, stream)
        b = native.target_normal(seed, stream, first, n, per)
        assert a.shape == (n, per) and np.array_equal(a, b)
    whole = philox.target_normal(4, 0, 6, 40, 0)
    assert np.array_equal(whole[2:5], philox.target_normal(4, 2, 3, 40, 0))
    assert not np.allclose(whole[0], whole[1])


def test_native_leaves_out_another_roads_matching_lane_ids_like_numpy():
    vid, t, x, y, lane = random_scene(4)
    # a second, parallel road 40 m to the left whose lanes are numbered the same way
    args = [np.concatenate([a, b]) for a, b in zip((vid, t, x, y, lane), (vid + 5000, t, x - 40.0, y, lane))]
    a, b = both(*args)
    assert_same(a, b)
    f = a[1]
    now_x = f.nbrs[..., -1, 0][f.nbrs_mask]
    assert f.nbrs_mask.sum() > 50 and np.abs(now_x).max() < 10.0


def test_native_sample_modes_and_latin_hypercube_equal_numpy():
    rng = np.random.default_rng(11)
    probs = rng.dirichlet(np.full(6, 0.4), size=300).astype(np.float32)
    probs[:20] = np.float32(1 / 6)  # all-tied rows: ties go to the lower mode
    probs[20:40] = np.eye(6, dtype=np.float32)[rng.integers(0, 6, 20)]  # one certain mode
    for k in (1, 2, 5, 20):
        got = native.sample_modes_by_probability(probs, k)
        np.testing.assert_array_equal(got, sampling.sample_modes(probs, k, "by_probability"))
    modes = sampling.sample_modes(probs, 20, "by_probability")
    z = rng.standard_normal((300, 20, 2)).astype(np.float32)
    z[:5, :4] = 0.5  # tied draws: ranks by sample index
    np.testing.assert_array_equal(native.latin_hypercube(z, modes), sampling.latin_hypercube(z, modes))
    with pytest.raises(ValueError, match="matching z"):
        native.latin_hypercube(z, modes[:, :19])


def test_every_dispatcher_gives_the_same_arrays_with_the_native_core_and_without(monkeypatch):
    """backends.* with the native core and with it absent (the numpy fallback a runtime-only
    install without a compiler takes): the same arrays, call by call, and the same refusals."""
    from c2ftp_runtime import backends as bk
    if bk.backend() != "native":
        pytest.skip("native backend disabled")
    rng = np.random.default_rng(5)
    probs = rng.dirichlet(np.full(6, 0.5), size=40).astype(np.float32)
    z = rng.standard_normal((40, 20, 2)).astype(np.float32)
    gauss = np.concatenate([rng.normal(0, 5, (40, 25, 2)), rng.uniform(0.5, 2, (40, 25, 2)),
                            rng.uniform(-0.5, 0.5, (40, 25, 1))], -1).astype(np.float32)  # [B, T, 5]
    nbrs = rng.normal(0, 10, (40, 39, 16, 2)).astype(np.float32)
    mask = rng.random((40, 39)) < 0.3
    vid, t, x, y, lane = random_scene(3, n_veh=40)
    heading = np.where(rng.random(t.size) < 0.5, np.pi / 2 + rng.normal(0, 0.02, t.size), np.nan)
    y0, eps = rng.standard_normal((40, 20, 25, 2)).astype(np.float32), rng.standard_normal((40, 20, 25, 2)).astype(np.float32)

    def run():
        out = {"modes": bk.sample_modes(probs, 20, "by_probability"), "top": bk.sample_modes(probs, 20, "top_mode")}
        out["lhs"] = bk.latin_hypercube(z, out["modes"])
        out["biv"] = bk.sample_bivariate(gauss, rng_z)
        out["target"] = bk.target_normal(7, 4, 3, 10, stream=1)
        s = bk.dense_to_slots(nbrs, mask)
        out.update(slot_nbrs=s.nbrs, slot_cell=s.cell, slot_mask=s.mask)
        yy = y0.copy()
        bk.reverse_step(yy, eps, 1.1, 0.3, 0.0)
        out["step"] = yy
        for name, kw in (("plain", {}), ("lanes", {"lane": lane}), ("heads", {"lane": lane, "heading_rad": heading})):
            ids, f = bk.featurize_scene(vid, t, x, y, **kw)
            out[f"{name}_ids"] = ids
            for k in ("hist", "nbrs", "nbrs_mask", "origin_xy", "forward_xy"):
                out[f"{name}_{k}"] = getattr(f, k)
        bad = heading.copy()
        bad[17] = np.inf
        with pytest.raises(InputError, match=r"heading_rad\[17\] = inf is not finite"):
            bk.featurize_scene(vid, t, x, y, lane=lane, heading_rad=bad)
        return out

    rng_z = rng.standard_normal((40, 20, 1, 2)).astype(np.float32).repeat(25, axis=2)
    with_native = run()
    monkeypatch.setattr(bk, "_native", None)
    assert bk.backend() == "numpy"
    without = run()
    assert with_native["heads_ids"].size >= 10
    assert not np.array_equal(with_native["heads_forward_xy"], with_native["lanes_forward_xy"])  # headings used
    for k, v in with_native.items():
        w = without[k]
        assert v.shape == w.shape and v.dtype == w.dtype, k
        if k in ("biv", "step"):
            np.testing.assert_allclose(v, w, rtol=0, atol=1e-5, err_msg=k)
        else:
            np.testing.assert_array_equal(v, w, err_msg=k)
