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
    h0, _, _ = parity_inputs(str(tmp_path / "t.npz"), n=4)  # seed 0 by default
    assert h0[:, 0, 0].tolist() == np.sort(np.random.default_rng(0).choice(n, 4, replace=False)).tolist()


def test_parity_inputs_default_to_the_embedded_sample():
    from c2ftp.assets import sample_samples
    s = sample_samples()
    h, nb, m = parity_inputs(None, n=5, seed=0)
    idx = np.sort(np.random.default_rng(0).choice(len(s), 5, replace=False))
    assert np.array_equal(h, s.hist[idx]) and np.array_equal(m, s.nbrs_mask[idx])
    assert PARITY_TOL_M == 1e-4


def test_export_check_writes_the_bundle_and_its_parity_report(tiny_bundle, tmp_path, capsys):
    """The whole command on the untrained run: the manifest records what was asked, parity
    runs on the seeded draw of --data (64 of the split at most), and both lines are printed."""
    from c2ftp.cli import main
    run, _ = tiny_bundle
    from c2ftp_runtime.synthetic import scene_inputs
    hist, nbrs, mask = scene_inputs(70, seed=3)
    np.savez(tmp_path / "d.npz", hist=hist, nbrs=nbrs, nbrs_mask=mask)
    (tmp_path / "m.json").write_text(json.dumps({"n_samples": 70}))
    out = tmp_path / "b"
    assert main(["export", "--checkpoint", str(run), "--out", str(out), "--check", "--data", str(tmp_path / "d.npz"),
                 "--placement", "by_probability", "--noise", "latin_hypercube", "--roads", "urban",
                 "--metrics", f"val={tmp_path / 'm.json'}"]) == 0
    printed = capsys.readouterr().out
    j = json.loads((out / "manifest.json").read_text())
    assert (j["sampling"]["placement"], j["sampling"]["noise"], j["domain"]["roads"]) == (
        "by_probability", "latin_hypercube", "urban")
    assert j["metrics"] == {"val": {"n_samples": 70}}
    size = sum(g["bytes"] for g in j["graphs"].values())
    assert f"wrote {out}: 3 graphs, {size / 1e6:.2f} MB, preset edge, format {j['format_version']}" in printed
    rep = json.loads((out / "parity.json").read_text())
    assert rep["max_abs_loop_m"] <= PARITY_TOL_M and f"parity ok: loop max abs {rep['max_abs_loop_m']:.3e} m" in printed
    assert rep["n_samples"] == 64 and rep["k"] == 20
    from c2ftp_export.parity import format_report
    assert format_report(rep) in printed  # the table, graph by graph and tau by tau


def test_export_without_check_writes_no_parity_and_takes_the_defaults(tiny_bundle, tmp_path, capsys):
    from c2ftp.cli import main
    run, _ = tiny_bundle
    out = tmp_path / "b"
    assert main(["export", "--checkpoint", str(run), "--out", str(out)]) == 0
    j = json.loads((out / "manifest.json").read_text())
    assert (j["sampling"]["placement"], j["sampling"]["noise"], j["domain"]["roads"]) == (
        "top_mode", "independent", "highway")
    assert not (out / "parity.json").exists() and "parity" not in capsys.readouterr().out
