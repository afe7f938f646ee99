"""`c2ftp export`'s own pieces (export/cli.py): the --metrics argument (name=path or a path
named by its stem) and the parity inputs (a seeded, sorted draw from a prepared split, or the
embedded sample's scene)."""
from __future__ import annotations

import json

import numpy as np

from c2ftp_export.cli import PARITY_TOL_M, _metrics, parity_inputs


def test_metrics_argument_names_and_paths(tmp_path):
    (tmp_path / "ngsim.json").write_text(json.dumps({"n_samples": 3}))
    (tmp_path / "cr.json").write_text(json.dumps({"n_samples": 4}))
    assert _metrics(None) is None and _metrics("") is None
    got = _metrics(f"highway={tmp_path / 'ngsim.json'},{tmp_path / 'cr.json'}")
    assert got == {"highway": {"n_samples": 3}, "cr": {"n_samples": 4}}


def test_parity_inputs_are_a_seeded_sorted_draw(tmp_path):
    n = 10
    hist = np.arange(n, dtype=np.float32)[:, None, None] * np.ones((1, 16, 2), np.float32)
    np.savez(tmp_path / "t.npz", hist=hist, nbrs=np.zeros((n, 39, 16, 2), np.float32), nbrs_mask=np.zeros((n, 39), bool))
    h, nb, m = parity_inputs(str(tmp_path / "t.npz"), n=4, seed=1)
    idx = np.sort(np.random.default_rng(1).choice(n, 4, replace=False))
    assert h[:, 0, 0].tolist() == idx.tolist() and nb.shape == (4, 39, 16, 2) and m.shape == (4, 39)
    assert parity_inputs(str(tmp_path / "t.npz"), n=64)[0].shape[0] == n  # at most what the split holds
    h2, _, _ = parity_inputs(str(tmp_path / "t.npz"), n=4, seed=2)
    assert not np.array_equal(h, h2)


def test_parity_inputs_default_to_the_embedded_sample():
    from c2ftp.assets import sample_samples
    s = sample_samples()
    h, nb, m = parity_inputs(None, n=5, seed=0)
    idx = np.sort(np.random.default_rng(0).choice(len(s), 5, replace=False))
    assert np.array_equal(h, s.hist[idx]) and np.array_equal(m, s.nbrs_mask[idx])
    assert PARITY_TOL_M == 1e-4
