"""Boundary cases that mutation testing (tests/MUTATION.md) showed no other test pinned:
each one is a bug that would otherwise pass the suite. Torch-free except where marked."""
from __future__ import annotations

import dataclasses
import os

import numpy as np
import pytest

from c2ftp_runtime import BundleError, InputError, load_manifest
from c2ftp_runtime.frames import forward_from_heading
from c2ftp_runtime.manifest import check_version
from c2ftp_runtime.sampling import sample_modes, standard_normal
from c2ftp_runtime.scheduler import Scheduler, linear_betas
from c2ftp_runtime.slots import dense_to_slots

from bundle_edits import SHIPPED, bundle_copy, edit_manifest  # runtime/tests (pytest pythonpath)


def test_headings_along_x_give_exact_unit_vectors():
    fx, fy = forward_from_heading(np.array([0.0, np.pi, np.pi / 2, -np.pi / 2]))
    assert fx.tolist() == [1.0, -1.0, 0.0, 0.0] and fy.tolist() == [0.0, 0.0, 1.0, -1.0]


def test_schedules_of_one_step_and_of_every_step():
    assert linear_betas(1, 1e-4, 5e-2).tolist() == [1e-4]
    with pytest.raises(InputError, match="num_steps=0"):
        linear_betas(0, 1e-4, 5e-2)
    s = Scheduler(linear_betas(100, 1e-4, 5e-2))
    assert s.timesteps(1).tolist() == [0]
    assert s.timesteps(100).tolist() == list(range(99, -1, -1))
    for bad in (0, 101, 2.0):
        with pytest.raises(InputError, match="tau="):
            s.timesteps(bad)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.eta = 0.5


def test_add_noise_with_one_timestep_per_sample():
    s = Scheduler(linear_betas(100, 1e-4, 5e-2))
    rng = np.random.default_rng(0)
    y0, eps = rng.normal(size=(3, 4, 25, 2)), rng.normal(size=(3, 4, 25, 2))
    t = np.array([0, 50, 99])
    got = s.add_noise(y0, eps, t)
    assert got.shape == y0.shape
    for i, ti in enumerate(t):
        ab = np.prod(1.0 - linear_betas(100, 1e-4, 5e-2)[: ti + 1])
        assert np.allclose(got[i], np.sqrt(ab) * y0[i] + np.sqrt(1 - ab) * eps[i])


def test_sampling_standard_normal_is_stream_zero():
    from c2ftp_runtime import philox
    assert np.array_equal(standard_normal(7, (10,)), philox.standard_normal(7, (10,), 0))


def test_sample_modes_normalises_the_probabilities():
    p = np.array([[2.0, 2.0, 0.0, 0.0, 0.0, 0.0]])  # unnormalised: half and half
    assert np.bincount(sample_modes(p, 20, "by_probability")[0], minlength=6).tolist() == [10, 10, 0, 0, 0, 0]


def test_slots_of_an_empty_batch_have_one_slot():
    sl = dense_to_slots(np.zeros((0, 39, 16, 2), np.float32), np.zeros((0, 39), bool))
    assert sl.nbrs.shape == (0, 1, 16, 2) and sl.cell.shape == (0, 1) and sl.mask.shape == (0, 1)


def test_torch_slots_of_an_empty_batch_have_one_slot():
    torch = pytest.importorskip("torch")
    from c2ftp.modules.slots import dense_to_slots as torch_slots
    nb, cell, mask = torch_slots(torch.zeros(0, 39, 16, 2), torch.zeros(0, 39, dtype=torch.bool))
    assert tuple(nb.shape) == (0, 1, 16, 2) and tuple(cell.shape) == (0, 1) and tuple(mask.shape) == (0, 1)


@pytest.mark.parametrize("text", ["1.x", "1", "1.2.3", 1.2])
def test_version_text_must_be_major_dot_minor(text):
    with pytest.raises(BundleError, match="major.minor"):
        check_version(text)


def test_empty_graph_file_name_is_refused(tmp_path):
    from c2ftp_runtime import Predictor
    b = bundle_copy(tmp_path)
    edit_manifest(b, lambda m: m["graphs"]["coarse"].update(file=""))
    with pytest.raises(BundleError, match="expected a file name inside the bundle"):
        Predictor(b)


def test_graph_behind_a_symlinked_directory_is_refused(tmp_path):
    from c2ftp_runtime import Predictor
    b = bundle_copy(tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    os.replace(b / "coarse.onnx", outside / "coarse.onnx")
    os.symlink(outside, b / "sub")
    edit_manifest(b, lambda m: m["graphs"]["coarse"].update(file="sub/coarse.onnx"))
    with pytest.raises(BundleError, match="resolves outside"):
        Predictor(b, verify_hashes=False)


def test_load_manifest_verifies_hashes_by_default(tmp_path):
    b = bundle_copy(tmp_path)
    with open(b / "estimator.onnx", "ab") as f:
        f.write(b"\0")
    with pytest.raises(BundleError, match="sha256"):
        load_manifest(b)
    load_manifest(b, verify_hashes=False)  # and the switch turns it off


def test_attention_and_transformer_layer_equal_torchs_reference_layers():
    """The written-out attention against torch.nn's own (same weights, key padding mask):
    a wrong score scale or a flipped residual sign shows here."""
    torch = pytest.importorskip("torch")
    from torch import nn

    from c2ftp.layers.attention import TransformerLayer
    torch.manual_seed(0)
    dim, heads, ff = 8, 2, 16
    ours = TransformerLayer(dim, heads, ff).eval()
    ref = nn.TransformerEncoderLayer(dim, heads, ff, dropout=0.0, activation="gelu", batch_first=True,
                                     norm_first=False).eval()
    with torch.no_grad():
        ref.self_attn.in_proj_weight.copy_(ours.attn.qkv.weight)
        ref.self_attn.in_proj_bias.copy_(ours.attn.qkv.bias)
        ref.self_attn.out_proj.weight.copy_(ours.attn.out.weight)
        ref.self_attn.out_proj.bias.copy_(ours.attn.out.bias)
        ref.linear1.load_state_dict(ours.ff[0].state_dict())
        ref.linear2.load_state_dict(ours.ff[2].state_dict())
        ref.norm1.load_state_dict(ours.norm1.state_dict())
        ref.norm2.load_state_dict(ours.norm2.state_dict())
        x = torch.randn(3, 5, dim) * 3.0
        mask = torch.tensor([[True] * 5, [True, True, False, True, False], [True, False, False, False, False]])
        want = ref(x, src_key_padding_mask=~mask)
        got = ours(x, mask)
    assert torch.allclose(got[mask], want[mask], atol=1e-5)


def test_backend_numpy_fallbacks_equal_the_native_core(monkeypatch):
    """Each backends.* function on its numpy path (as on a machine without a compiler)
    against the native core: the same numbers."""
    from c2ftp_runtime import backends as bk
    if bk.backend() != "native":
        pytest.skip("the native core was not built: only one path to compare")
    from .conftest import scene_inputs
    from .test_native import random_scene
    rng = np.random.default_rng(1)
    gauss = np.concatenate([rng.normal(size=(3, 25, 2)), rng.uniform(0.5, 2, (3, 25, 2)),
                            rng.uniform(-0.5, 0.5, (3, 25, 1))], -1).astype(np.float32)
    z = rng.normal(size=(3, 4, 25, 2)).astype(np.float32)
    y0 = rng.normal(size=(3, 4, 25, 2)).astype(np.float32)
    eps = rng.normal(size=y0.shape).astype(np.float32)
    noise = rng.normal(size=y0.shape).astype(np.float32)
    h, nb, m = scene_inputs(4, seed=2, present=0.3)
    scene = random_scene(5)

    def run():
        out = {"tn": bk.target_normal(9, 3, 4, 10, stream=1),
               "sb": bk.sample_bivariate(gauss, z)}
        for name, nz, c in (("rs", None, 0.0), ("rs_noise", noise, 0.3)):
            y = y0.copy()
            bk.reverse_step(y, eps.copy(), 1.01, 0.2, c, nz)
            out[name] = y
        sl = bk.dense_to_slots(nb, m)
        out["slots"] = (sl.nbrs, sl.cell, sl.mask)
        ids, f = bk.featurize_scene(*scene)
        out["feat"] = (ids, f.hist, f.nbrs, f.nbrs_mask)
        return out

    native = run()
    monkeypatch.setattr(bk, "_native", None)
    numpy_ = run()
    for key in native:
        a, b = native[key], numpy_[key]
        for x, y in (zip(a, b) if isinstance(a, tuple) else [(a, b)]):
            assert x.shape == y.shape and np.allclose(x, y, atol=1e-5), key
    assert np.array_equal(bk.target_normal(9, 0, 2, 6), bk.target_normal(9, 0, 2, 6, stream=0))  # default stream 0
    # the noise term counts: with it the update differs from the noiseless one
    assert not np.allclose(native["rs"], native["rs_noise"])


def test_native_reverse_step_refuses_a_float64_state():
    from c2ftp_runtime import backends as bk
    if bk.backend() != "native":
        pytest.skip("the native core was not built")
    y = np.zeros((2, 3), np.float64)
    with pytest.raises(InputError, match="writeable C-contiguous float32"):
        bk.reverse_step(y, np.zeros_like(y), 1.0, 0.1, 0.0)


@pytest.mark.parametrize("threads", [0, -1, 1.5, "2"])
def test_session_options_refuse_bad_thread_counts(threads):
    from c2ftp_runtime.session import session_options
    with pytest.raises(InputError, match="threads="):
        session_options(threads)


def test_session_options_pin_the_thread_counts():
    from c2ftp_runtime.session import session_options
    so = session_options(1)
    assert (so.intra_op_num_threads, so.inter_op_num_threads) == (1, 1)
    assert session_options(3).intra_op_num_threads == 3


@pytest.mark.parametrize("providers,match", [("CPUExecutionProvider", "non-empty list"), ([], "non-empty list"),
                                             ([1], "non-empty list"), (["NoSuchProvider"], "not in this onnxruntime")])
def test_check_providers_refuses(providers, match):
    from c2ftp_runtime.session import check_providers
    with pytest.raises(InputError, match=match):
        check_providers(providers)


def test_session_checks_feeds_by_default_and_binds_only_writeable_outputs():
    import json

    from c2ftp_runtime.session import Session
    m = json.loads((SHIPPED / "manifest.json").read_text())
    s = Session(SHIPPED / "context.onnx", m["graphs"]["context"], threads=1)
    bad = {"hist": np.zeros((1, 16, 2), np.float64), "slot_nbrs": np.zeros((1, 1, 16, 2), np.float32),
           "slot_mask": np.zeros((1, 1), bool)}
    with pytest.raises(InputError, match="hist: dtype float64"):
        s.run(bad)
    ok = dict(bad, hist=np.zeros((1, 16, 2), np.float32))
    (chi,) = s.run(ok)
    assert s.sess.get_session_options().intra_op_num_threads == 1  # the options reach onnxruntime
    out = np.zeros_like(chi)
    out.flags.writeable = False
    with pytest.raises(InputError, match="writeable C-contiguous"):
        s.bind(ok, {"context": out})
    with pytest.raises(BundleError, match="context.onnx"):  # errors name the graph file
        Session(SHIPPED / "context.onnx", dict(m["graphs"]["context"], inputs=[{"name": "x", "dtype": "float32",
                                                                                 "shape": [1]}]))


def test_without_the_native_core_the_backend_is_numpy():
    """A machine without a C++ compiler: the import of the core fails, numpy does the work."""
    import subprocess
    import sys
    code = ("import sys; sys.modules['c2ftp_runtime._native'] = None\n"
            "import numpy as np\n"
            "from c2ftp_runtime import backends as b\n"
            "assert b.backend() == 'numpy', b.backend()\n"
            "y = np.ones((2, 3), np.float32); b.reverse_step(y, np.ones_like(y), 2.0, 0.5, 0.0)\n"
            "assert np.allclose(y, 1.5), y\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=dict(os.environ))
    assert r.returncode == 0, r.stderr


def test_predictor_accepts_every_boundary_value_and_refuses_the_next():
    from c2ftp_runtime import Predictor
    from c2ftp_runtime.predictor import SEED_MAX
    from .conftest import scene_inputs
    assert SEED_MAX == 2 ** 64 - 1
    p = Predictor(SHIPPED)
    assert (p.steps, p.k, p.seed, p.max_batch) == (5, 20, 0, 128)  # the documented defaults (the bundle's tau: 5)
    h, nb, m = scene_inputs(2)
    lo = Predictor(SHIPPED, steps=1, k=1, threads=1, max_batch=1, seed=SEED_MAX)
    assert lo.predict(h, nb, m).trajectories.shape == (2, 1, 25, 2)
    assert Predictor(SHIPPED, steps=100).steps == 100
    for kw in ({"steps": 0}, {"steps": 101}, {"k": 0}, {"k": True}, {"max_batch": 0}, {"threads": 0},
               {"threads": 1.0}, {"seed": SEED_MAX + 1}, {"seed": -1}, {"seed": True}, {"steps": 2.0}):
        with pytest.raises(InputError, match=f"{next(iter(kw))}="):
            Predictor(SHIPPED, **kw)
    with pytest.raises(InputError, match=r"tabulated in the bundle: \[3, 5, 10, 15\], default 5"):
        Predictor(SHIPPED, steps=0)
    with pytest.raises(InputError, match="seed="):
        p.predict(h, nb, m, seed=SEED_MAX + 1)


def test_to_caller_takes_one_point_per_target_and_refuses_flat_input():
    from c2ftp_runtime import Predictor
    from .test_frames import sample_scene
    sc = sample_scene()
    tp = Predictor(SHIPPED, steps=3, k=2).predict_tracks(sc["vehicle_id"], sc["t_s"], sc["x_m"], sc["y_m"])
    assert np.allclose(tp.to_caller(np.zeros((tp.vehicle_ids.size, 2))), tp.origin_xy)
    ahead = np.tile([[0.0, 1.0]], (tp.vehicle_ids.size, 1))
    assert np.allclose(tp.to_caller(ahead), tp.origin_xy + tp.forward_xy)
    right = np.tile([[1.0, 0.0]], (tp.vehicle_ids.size, 1))
    assert np.allclose(tp.to_caller(right), tp.origin_xy + tp.forward_xy[:, ::-1] * [1.0, -1.0])
    with pytest.raises(InputError, match=rf"expected \[{tp.vehicle_ids.size}, \.\.\., 2\]"):
        tp.to_caller(np.zeros(2 * tp.vehicle_ids.size))


def test_session_refusals_name_the_input_and_what_was_expected():
    """Each feed check of the session wrapper says which input and what it expected; the
    outputs come back in the manifest's order; a bound run writes the caller's array."""
    import json

    from c2ftp_runtime.session import Session
    m = json.loads((SHIPPED / "manifest.json").read_text())
    s = Session(SHIPPED / "context.onnx", m["graphs"]["context"], threads=1)
    ok = {"hist": np.zeros((2, 16, 2), np.float32), "slot_nbrs": np.zeros((2, 1, 16, 2), np.float32),
          "slot_mask": np.zeros((2, 1), bool)}
    cases = [({k: v for k, v in ok.items() if k != "slot_mask"}, r"missing input 'slot_mask'; expected \['hist', "),
             (dict(ok, hist=[[0.0]]), r"hist: expected a numpy array, got list"),
             (dict(ok, hist=np.zeros((2, 16), np.float32)), r"hist: shape \[2, 16\]; expected \['B', 16, 2\]"),
             (dict(ok, hist=np.zeros((2, 15, 2), np.float32)), r"hist: shape \[2, 15, 2\]; expected \['B', 16, 2\]"),
             (dict(ok, slot_mask=np.zeros((3, 1), bool)), r"slot_mask: axis B is 3 but 2 elsewhere")]
    for feeds, match in cases:
        with pytest.raises(InputError, match=match):
            s.run(feeds)
    (chi,) = s.run(ok)
    assert [o["name"] for o in m["graphs"]["context"]["outputs"]] == s.outputs and chi.shape[0] == 2
    out = np.full_like(chi, np.nan)
    s.run_binding(s.bind(ok, {s.outputs[0]: out}))
    np.testing.assert_array_equal(out, chi)
    with pytest.raises(InputError, match="input hist: expected a C-contiguous array to bind"):
        s.bind(dict(ok, hist=np.zeros((2, 2, 16), np.float32).transpose(0, 2, 1)), {s.outputs[0]: out})
