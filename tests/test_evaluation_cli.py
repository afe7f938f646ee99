"""`c2ftp evaluate`'s pieces (c2ftp/evaluation/cli.py): WTA checkpoints named by the training
seed each records (by position when seeds repeat or are missing), the baselines run over
every sample, the sample loading refusals."""
from __future__ import annotations

import re
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from c2ftp.config import get_preset
from c2ftp.data.tracks import DataFormatError
from c2ftp.evaluation.cli import load_eval_samples, predict_vlstm, predict_wta, wta_runs
from c2ftp.training import checkpoint
from c2ftp_runtime.featurize import DEFAULT_SPEC

from .test_batches import sample_set


def wta_ckpt(path, seed):
    preset = get_preset("edge")
    preset = replace(preset, train=preset.train.override(wta_k=3, wta_hidden=8, wta_layers=1))
    torch.manual_seed(seed or 0)
    m = checkpoint.build_wta(preset, DEFAULT_SPEC)
    ck = {"preset": preset.to_dict(), "feature_spec": DEFAULT_SPEC.to_dict(), "model_kind": "wta",
          "state_dict": m.state_dict()}
    if seed is not None:
        ck["seed"] = seed
    checkpoint.save(path, ck)
    return path


@pytest.mark.parametrize("seeds,keys", [((7, 3), ["seed7", "seed3"]), ((4, 4), ["seed0", "seed1"]),
                                        ((5, None), ["seed0", "seed1"])])
def test_wta_runs_are_named_by_their_training_seed(tmp_path, seeds, keys):
    s = sample_set(5)
    paths = [wta_ckpt(tmp_path / f"w{i}.pt", sd) for i, sd in enumerate(seeds)]
    runs = wta_runs(",".join(str(p) for p in paths), s)
    assert list(runs) == keys and all(v.shape == (5, 3, 25, 2) for v in runs.values())
    assert np.array_equal(runs[keys[0]], predict_wta(paths[0], s))


def test_one_wta_checkpoint_is_its_trajectories(tmp_path):
    s = sample_set(4)
    p = wta_ckpt(tmp_path / "w.pt", 1)
    one = wta_runs(f"{p},", s)  # a trailing comma: still one
    assert isinstance(one, np.ndarray) and one.shape == (4, 3, 25, 2)


def vlstm_ckpt(path):
    """An untrained vanilla-LSTM checkpoint at ``path`` -> its model."""
    from c2ftp.modules.vlstm import VanillaLSTM
    preset = get_preset("edge")
    m = VanillaLSTM(preset.model.embed_dim, preset.model.enc_dim, 25, preset.model.pos_scale_m)
    checkpoint.save(path, {"preset": preset.to_dict(), "feature_spec": DEFAULT_SPEC.to_dict(),
                           "model_kind": "vlstm", "state_dict": m.state_dict()})
    return m


def test_the_vanilla_lstm_runs_over_every_sample(tmp_path):
    m = vlstm_ckpt(tmp_path / "v.pt")
    s = sample_set(6)
    out = predict_vlstm(tmp_path / "v.pt", s)
    with torch.no_grad():
        want = m.eval()(torch.from_numpy(s.hist.astype(np.float32))).numpy()
    assert out.shape == (6, 25, 2) and np.allclose(out, want, atol=1e-6)


def test_sample_loading_refusals(tmp_path):
    with pytest.raises(DataFormatError, match="--source ngsim-metric needs at least one PATH"):
        load_eval_samples(SimpleNamespace(data=None, source="ngsim-metric", paths=[], split="test"))
    with pytest.raises(DataFormatError, match=r"give --data FILE\.npz or --source NAME PATH\.\.\."):
        load_eval_samples(SimpleNamespace(data=None, source=None, paths=[], split="test"))
    np.savez(tmp_path / "a.npz", **sample_set(2).arrays())
    np.savez(tmp_path / "b.npz", **sample_set(3, offset=2).arrays())
    s = load_eval_samples(SimpleNamespace(data=[tmp_path / "a.npz", tmp_path / "b.npz"], source=None, paths=[], split="test"))
    assert s.vehicle_id.tolist() == [0, 10, 20, 30, 40]


def test_baselines_run_chunk_by_chunk_over_every_sample(tmp_path, monkeypatch):
    """in_chunks: every row once, in order, one call per chunk; the WTA peer over 7 samples in
    chunks of 3 is the peer on all 7 at once, and a mask given as 0/1 integers reads as the bool one."""
    from c2ftp.evaluation import cli as ecli
    calls = []
    out = ecli.in_chunks(lambda a, b: calls.append(len(a)) or a + b, (np.arange(7.0), np.ones(7)), size=3)
    assert out.tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0] and calls == [3, 3, 1]
    s = sample_set(7)
    p = wta_ckpt(tmp_path / "w.pt", 1)
    whole = predict_wta(p, s)
    monkeypatch.setattr(ecli, "BASELINE_CHUNK", 3)
    assert np.allclose(predict_wta(p, s), whole, atol=1e-4)  # float32 sums by batch: a few um apart
    as_int = replace(s, nbrs_mask=s.nbrs_mask.astype(np.uint8))
    assert np.allclose(predict_wta(p, as_int), whole, atol=1e-4)


def test_wta_without_torch_names_the_option(hide_import):
    from c2ftp.extras import MissingExtra
    hide_import("torch")
    with pytest.raises(MissingExtra, match=r"c2ftp evaluate --wta needs PyTorch"):
        wta_runs("x.pt", sample_set(2))


def test_checkpoint_evaluation_shows_its_progress_by_chunk(tmp_path, capsys):
    """5 samples (float64 arrays, as a split saved by hand may hold) in chunks of 2: a bar
    "evaluate" to 3 of 3; none with show=False."""
    from c2ftp.evaluation.cli import predict_checkpoint
    run = checkpoint.save_untrained_run(tmp_path / "run", get_preset("edge"))
    s = sample_set(5)
    predict_checkpoint(run, s, steps=2, k=3, seed=0, chunk=2)
    err = capsys.readouterr().err
    assert "evaluate" in err and re.search(r"3/3(?![.0-9])", err.split("\r")[-1])  # an integer total
    predict_checkpoint(run, s, steps=2, k=3, seed=0, chunk=2, show=False)
    assert capsys.readouterr().err == ""
