"""Runtime behaviour checked without torch (a runtime-only install runs this module):
the reverse loop against an independent reimplementation (eta = 0 and eta > 0), the noise
shared over a sample's steps, the per-call seed, origin_xy, and every manifest failure.
Uses the shipped bundle, whatever its weights."""
from __future__ import annotations

import json
from pathlib import Path
import shutil

import numpy as np
import onnxruntime as ort
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE

from c2ftp_runtime import BundleError, InputError, Predictor
from c2ftp_runtime.philox import target_normal
from c2ftp_runtime.sideways import SidewaysMix

from c2ftp_runtime.synthetic import scene_inputs

ROOT = Path(__file__).resolve().parents[2]

from bundle_edits import PLAIN, SHIPPED, bundle_copy, edit_manifest  # noqa: E402


def independent_loop(bundle, pred, start_m, chi, tau, eta, seed):
    """Paper Algorithm 1 written out from the beta table alone:
    y <- (y - (1 - alpha_t) / sqrt(1 - alpha_bar_t) eps) / sqrt(alpha_t) + eta sqrt(beta_t) z."""
    m = json.loads((bundle / "manifest.json").read_text())
    betas = np.asarray(m["diffusion"]["betas"], np.float64)
    alphas = 1.0 - betas
    alpha_bars = np.cumprod(alphas)
    scale = np.asarray(m["scale"], np.float32)
    est = ort.InferenceSession(str(bundle / m["graphs"]["estimator"]["file"]), providers=["CPUExecutionProvider"])
    y = (start_m / scale).astype(np.float64)
    for i, t in enumerate(range(tau - 1, -1, -1)):
        beta = np.full(y.shape[0], betas[t], np.float32)
        (eps,) = est.run(None, {"y": y.astype(np.float32), "context": chi, "beta": beta})
        y = (y - (1 - alphas[t]) / np.sqrt(1 - alpha_bars[t]) * eps) / np.sqrt(alphas[t])
        if eta:
            z = target_normal(seed, 0, y.shape[0], int(np.prod(y.shape[1:])), stream=1 + i).reshape(y.shape)
            y = y + eta * np.sqrt(betas[t]) * z
    return (y * scale).astype(np.float32)


def context_of(pred, h, nb, m):
    _, ctx_feeds = pred.graph_feeds(h, nb, m)
    return pred.context.run(ctx_feeds)[0]


@pytest.mark.parametrize("tau", [3, 10])
def test_deterministic_loop_equals_independent_reimplementation(tau):
    h, nb, m = scene_inputs(3, seed=1)
    p = Predictor(PLAIN, steps=tau, seed=4, sideways_mix=SidewaysMix.off())  # the loop alone
    out = p.predict(h, nb, m)
    ref = independent_loop(PLAIN, p, out.coarse_samples, context_of(p, h, nb, m), tau, 0.0, 4)
    assert np.max(np.abs(out.trajectories - ref)) < 1e-4


def test_eta_positive_loop_equals_independent_reimplementation(tmp_path):
    eta = 0.5
    b = bundle_copy(tmp_path)

    def set_eta(m):
        d = m["diffusion"]
        d["eta"] = eta
        for tau, tab in d["schedules"].items():
            tab["c"] = [eta * float(np.sqrt(d["betas"][t])) for t in tab["t"]]
    edit_manifest(b, set_eta)
    h, nb, m = scene_inputs(2, seed=2)
    p = Predictor(b, steps=10, seed=7, sideways_mix=SidewaysMix.off())  # the loop alone
    out = p.predict(h, nb, m)
    ref = independent_loop(b, p, out.coarse_samples, context_of(p, h, nb, m), 10, eta, 7)
    assert np.max(np.abs(out.trajectories - ref)) < 1e-4
    det = Predictor(SHIPPED, steps=10, seed=7).predict(h, nb, m)
    assert np.max(np.abs(out.trajectories - det.trajectories)) > 1e-3  # the noise did enter


def test_sample_noise_shared_over_the_25_steps():
    """Each coarse sample is mu_t + L_t z with one z per sample: recover z at every step."""
    h, nb, m = scene_inputs(3, seed=3)
    out = Predictor(SHIPPED, steps=3, seed=2, placement="top_mode").predict(h, nb, m)
    g = out.coarse[np.arange(3), out.mode][:, None]  # [B, 1, 25, 5]
    s = out.coarse_samples
    z1 = (s[..., 0] - g[..., 0]) / g[..., 2]
    z2 = ((s[..., 1] - g[..., 1]) / g[..., 3] - g[..., 4] * z1) / np.sqrt(1 - g[..., 4] ** 2)
    for z in (z1, z2):
        assert np.max(np.abs(z - z[..., :1])) < 1e-3  # the same z at all 25 steps
    assert np.std(z1[..., 0]) > 0.3  # and different between samples


def test_predict_tracks_origin_is_each_vehicles_position_now():
    # three vehicles 1 m/step along y, lanes 1, 2, 3, x = 3.66 * lane - 1.83 + vehicle offset
    t = np.round(np.arange(-3.0, 1e-9, 0.2), 1)
    ids, ts, xs, ys, lanes = [], [], [], [], []
    for v, lane in ((7, 1), (8, 2), (9, 3)):
        ids += [v] * t.size
        ts += list(t)
        xs += list(3.66 * lane - 1.83 + 0.1 * v + 0 * t)
        ys += list(100.0 + 10 * v + 5.0 * (t + 3.0))
        lanes += [lane] * t.size
    tp = Predictor(SHIPPED, steps=3).predict_tracks(np.array(ids), np.array(ts), np.array(xs),
                                                    np.array(ys), np.array(lanes))
    assert list(tp.vehicle_ids) == [7, 8, 9]
    for i, (v, lane) in enumerate(((7, 1), (8, 2), (9, 3))):
        assert tp.origin_xy[i] == pytest.approx([3.66 * lane - 1.83 + 0.1 * v, 100.0 + 10 * v + 15.0])


@pytest.mark.parametrize("key", ["format_version", "preset", "graphs", "feature_spec", "diffusion",
                                 "scale", "units"])
def test_each_required_manifest_key(tmp_path, key):
    b = bundle_copy(tmp_path)
    edit_manifest(b, lambda m: m.pop(key))
    with pytest.raises(BundleError, match=f"missing keys \\['{key}'\\]"):
        Predictor(b)


def test_manifest_not_json(tmp_path):
    b = bundle_copy(tmp_path)
    (b / "manifest.json").write_text('{"format_version": "1.1",')
    with pytest.raises(BundleError, match="not valid JSON"):
        Predictor(b)


@pytest.mark.parametrize("role", ["coarse", "context", "estimator"])
def test_each_graphs_sha256_is_verified(tmp_path, role):
    b = bundle_copy(tmp_path)
    with open(b / f"{role}.onnx", "ab") as f:
        f.write(b"\0")
    with pytest.raises(BundleError, match=f"{role}.onnx: sha256"):
        Predictor(b)
    with pytest.raises(BundleError, match="cannot load the graph"):  # without the hash check
        Predictor(b, verify_hashes=False)


@pytest.mark.parametrize("role", ["coarse", "context", "estimator"])
def test_graph_input_names_must_match_the_manifest(tmp_path, role):
    b = bundle_copy(tmp_path)
    edit_manifest(b, lambda m: m["graphs"][role]["inputs"][0].update(name="renamed"))
    with pytest.raises(BundleError, match="differ from the manifest"):
        Predictor(b)


def test_unreadable_graph_is_a_bundle_error(tmp_path):
    b = bundle_copy(tmp_path)
    (b / "coarse.onnx").write_bytes(b"not an onnx graph")
    with pytest.raises(BundleError, match="cannot load the graph"):
        Predictor(b, verify_hashes=False)


def test_predict_refuses_non_arrays():
    p = Predictor(SHIPPED, steps=3)
    h, nb, m = scene_inputs(1)
    with pytest.raises(InputError, match="hist: expected a numpy array"):
        p.predict(h.tolist(), nb, m)


@pytest.mark.parametrize("eta", [0.0, 0.5])
def test_batch_invariant_and_chunking_invariant(tmp_path, eta):
    b = bundle_copy(tmp_path)
    if eta:
        def set_eta(m):
            d = m["diffusion"]
            d["eta"] = eta
            for tab in d["schedules"].values():
                tab["c"] = [eta * float(np.sqrt(d["betas"][t])) for t in tab["t"]]
        edit_manifest(b, set_eta)
    h, nb, m = scene_inputs(23, seed=8, present=0.1)
    whole = Predictor(b, steps=3, seed=3).predict(h, nb, m)
    head = Predictor(b, steps=3, seed=3).predict(h[:10], nb[:10], m[:10])
    chunked = Predictor(b, steps=3, seed=3, max_batch=4).predict(h, nb, m)
    assert np.max(np.abs(whole.trajectories[:10] - head.trajectories)) < 1e-5
    assert np.max(np.abs(whole.trajectories - chunked.trajectories)) < 1e-5
    assert np.array_equal(whole.mode, chunked.mode)
    assert np.array_equal(whole.coarse_samples[:10], head.coarse_samples)
    # a target's noise is its own: the same target at another index draws other noise
    moved = Predictor(b, steps=3, seed=3).predict(h[1:2], nb[1:2], m[1:2])
    assert not np.allclose(moved.coarse_samples[0], whole.coarse_samples[1])


def test_max_batch_refused():
    with pytest.raises(InputError, match="max_batch=0"):
        Predictor(SHIPPED, max_batch=0)


def sample_tracks():
    import csv
    path = ROOT / "c2ftp" / "assets" / "ngsim_us101_sample.csv"
    if not path.is_file():
        pytest.skip(f"{path}: the embedded NGSIM sample lives in the repository beside runtime/")
    rows = list(csv.DictReader(open(path)))
    cols = {k: np.array([float(r[k]) for r in rows]) for k in ("vehicle_id", "t_s", "x_m", "y_m", "lane")}
    now = 300.0
    sel = (cols["t_s"] <= now + 1e-6) & (cols["t_s"] > now - 3.5)
    return {k: (v[sel].astype(np.int64) if k in ("vehicle_id", "lane") else v[sel]) for k, v in cols.items()}


def test_tracks_in_feet_refused_and_accepted_when_checks_are_off():
    tr = sample_tracks()
    p = Predictor(SHIPPED, steps=3)
    ok = p.predict_tracks(tr["vehicle_id"], tr["t_s"], tr["x_m"], tr["y_m"], tr["lane"])
    assert ok.vehicle_ids.size >= 2
    ft = 1 / 0.3048
    with pytest.raises(InputError, match="feet instead of metres"):
        p.predict_tracks(tr["vehicle_id"], tr["t_s"], tr["x_m"] * ft, tr["y_m"] * ft, tr["lane"])
    Predictor(SHIPPED, steps=3, plausibility=False).predict_tracks(
        tr["vehicle_id"], tr["t_s"], tr["x_m"] * ft, tr["y_m"] * ft, tr["lane"])


def test_tracks_with_frames_as_seconds_say_the_row_spacing():
    tr = sample_tracks()
    with pytest.raises(InputError, match="median 1 s apart"):
        Predictor(SHIPPED, steps=3, plausibility=False).predict_tracks(
            tr["vehicle_id"], np.round(tr["t_s"] * 10), tr["x_m"], tr["y_m"], tr["lane"])


@pytest.mark.parametrize("case,match", [("world", "world or road frame"), ("feet_speed", "feet instead"),
                                        ("jump", "step 3 -> 4"), ("nbr_far", "not in the target's frame")])
def test_implausible_model_inputs_name_the_cause(case, match):
    h, nb, m = scene_inputs(4, seed=9, present=0.0)
    h = np.repeat(np.linspace(-30.0, 0.0, 16, dtype=np.float32)[None, :, None], 4, 0) * np.float32([0, 1])
    h = np.ascontiguousarray(h, dtype=np.float32)  # 10 m/s straight along y, a plausible target
    Predictor(SHIPPED, steps=3).predict(h, nb, m)
    if case == "world":
        h = h + np.float32([500.0, 1200.0])
    elif case == "feet_speed":
        h = h * np.float32(10.0)  # 100 m/s
    elif case == "jump":
        h[2, :4, 1] -= 30.0
    elif case == "nbr_far":
        m[1, 5] = True
        nb[1, 5] = h[1] + np.float32([2.0, 300.0])
    with pytest.raises(InputError, match=match):
        Predictor(SHIPPED, steps=3).predict(h, nb, m)
    Predictor(SHIPPED, steps=3, plausibility=False).predict(h, nb, m)


def test_dense_to_slots_dtypes_and_order():
    """The slot arrays the graphs take: neighbours float32 (whatever float the caller gave),
    cells int64 in ascending cell order, unused slots zero and masked."""
    from c2ftp_runtime.slots import dense_to_slots
    nbrs = np.zeros((2, 39, 16, 2))  # float64 in
    mask = np.zeros((2, 39), bool)
    mask[0, [30, 4]] = True
    mask[1, 7] = True
    nbrs[0, 4], nbrs[0, 30], nbrs[1, 7] = 1.0, 2.0, 3.0
    s = dense_to_slots(nbrs, mask)
    assert s.nbrs.dtype == np.float32 and s.cell.dtype == np.int64 and s.mask.dtype == bool
    assert s.cell.tolist() == [[4, 30], [7, 0]] and s.mask.tolist() == [[True, True], [True, False]]
    assert s.nbrs[0, 0, 0, 0] == 1.0 and s.nbrs[0, 1, 0, 0] == 2.0 and s.nbrs[1, 0, 0, 0] == 3.0
    assert not s.nbrs[1, 1].any()


def test_philox_seed_range_and_default_stream():
    """Seeds are the 64-bit unsigned integers (2^64 - 1 accepted, 2^64 and -1 refused, named);
    the default stream is stream 0."""
    from c2ftp_runtime import philox
    top = 2 ** 64 - 1
    assert philox.standard_normal(top, (4,)).shape == (4,)
    assert philox.target_normal(top, 0, 2, 3).shape == (2, 3)
    for bad in (2 ** 64, -1):
        with pytest.raises(InputError, match=rf"seed={bad}; expected an integer in \[0, 2\^64\)"):
            philox.standard_normal(bad, (4,))
    np.testing.assert_array_equal(philox.standard_normal(5, (3, 4)), philox.standard_normal(5, (3, 4), stream=0))
    np.testing.assert_array_equal(philox.target_normal(5, 2, 3, 6), philox.target_normal(5, 2, 3, 6, stream=0))
    assert not np.array_equal(philox.standard_normal(5, (3, 4)), philox.standard_normal(5, (3, 4), stream=1))


def test_draw_samples_stratifies_within_each_modes_group():
    """by_probability + latin_hypercube: a target with modes 0.7 / 0.3 gets 14 and 6 samples,
    and within each mode's samples the x-draws fall one per stratum of 1/14 (1/6) of the
    normal's probability mass (unit sigmas, zero means: the sample is the draw itself); the
    samples are float32 and the bad arguments are refused, named."""
    from statistics import NormalDist

    from c2ftp_runtime import philox
    from c2ftp_runtime.sampling import draw_samples, mixture_mean, normal_quantile, sample_modes, standard_normal
    gauss = np.zeros((1, 6, 25, 5), np.float32)
    gauss[0, :, :, 0] = np.arange(6)[:, None] * 100.0  # mode m's mean at x = 100 m
    gauss[..., 2:4] = 1.0
    probs = np.array([[0.7, 0.3, 0, 0, 0, 0]], np.float32)
    s = draw_samples(gauss, probs, 20, "by_probability", "latin_hypercube", seed=3)
    assert s.dtype == np.float32 and s.shape == (1, 20, 25, 2)
    modes = np.round(s[0, :, 0, 0] / 100.0).astype(int)
    for m, n in ((0, 14), (1, 6)):
        z = s[0, modes == m, 0, 0] - 100.0 * m
        assert z.size == n
        u = np.sort([NormalDist().cdf(v) for v in z])
        assert np.all(np.floor(u * n) == np.arange(n)), (m, u)
    for kw, match in (({"k": True}, r"k=True; expected a positive integer"), ({"k": 0}, r"k=0; expected"),
                      ({"placement": "top"}, r"placement='top'; expected one of \['top_mode', 'by_probability'\]"),
                      ({"noise": "sobol"}, r"noise='sobol'; expected one of \['independent', 'latin_hypercube'\]")):
        args = {"k": 20, "placement": "by_probability", "noise": "latin_hypercube", **kw}
        with pytest.raises(InputError, match=match):
            draw_samples(gauss, probs, args["k"], args["placement"], args["noise"], seed=3)
    assert sample_modes(probs, 20, "top_mode").dtype == np.int64 == sample_modes(probs, 20, "by_probability").dtype
    # the probability-weighted mean of the modes' means
    mean = mixture_mean(gauss, probs)
    assert mean.shape == (1, 25, 2)
    np.testing.assert_allclose(mean[0, :, 0], 0.7 * 0 + 0.3 * 100.0, rtol=1e-6)
    np.testing.assert_array_equal(mean[0, :, 1], 0.0)
    np.testing.assert_array_equal(standard_normal(5, (3, 4), stream=1), philox.standard_normal(5, (3, 4), stream=1))
    assert normal_quantile(0.975) == pytest.approx(1.959964, abs=1e-6)
    for p in (0.0, 1.0, 1.5):  # refused as given (not after the symmetry step)
        with pytest.raises(InputError, match=rf"p={p!r}; expected 0 < p < 1"):
            normal_quantile(p)
