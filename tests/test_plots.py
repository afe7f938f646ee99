"""The case-study figure draws what it says: per target the neighbours' histories, every
refined sample, the history, the truth and the coarse mean, with their labels and limits;
the cases picked prefer lateral motion."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from c2ftp.evaluation.plots import case_study, case_study_figure, pick_cases  # noqa: E402


def arrays(n=3, k=2):
    rng = np.random.default_rng(0)
    hist = rng.normal(size=(n, 16, 2))
    fut = rng.normal(size=(n, 25, 2))
    refined = rng.normal(size=(n, k, 25, 2))
    mean = rng.normal(size=(n, 25, 2))
    nbrs = rng.normal(size=(n, 39, 16, 2))
    mask = np.zeros((n, 39), bool)
    mask[0, [4, 20]] = True
    mask[1, 7] = True
    return hist, fut, refined, mean, nbrs, mask


def xy(line):
    return np.stack([line.get_xdata(), line.get_ydata()], axis=-1)


def test_each_panel_draws_neighbours_samples_history_truth_and_coarse_mean():
    import matplotlib.pyplot as plt
    hist, fut, refined, mean, nbrs, mask = arrays(k=3)
    fig = case_study_figure(hist, fut, refined, mean, "a title", n=2, nbrs=nbrs, nbrs_mask=mask)
    try:
        axes = fig.axes
        assert len(axes) == 2  # n = 2 of 3 targets
        for i, ax in enumerate(axes):
            cells = np.flatnonzero(mask[i])
            lines = ax.get_lines()
            assert len(lines) == 2 * len(cells) + 3 + 3  # each neighbour: track + last position
            for j, c in enumerate(cells):
                assert np.array_equal(xy(lines[2 * j]), nbrs[i, c])
                assert np.array_equal(xy(lines[2 * j + 1]), nbrs[i, c, -1:])
            rest = lines[2 * len(cells):]
            assert all(np.array_equal(xy(rest[k]), refined[i, k]) for k in range(3))
            assert np.array_equal(xy(rest[3]), hist[i]) and np.array_equal(xy(rest[4]), fut[i])
            assert np.array_equal(xy(rest[5]), mean[i])
            assert ax.get_xlim() == (-6.0, 6.0) and ax.get_xlabel() == "lateral x (m)"
        assert axes[0].get_ylabel() == "longitudinal y (m)" and axes[1].get_ylabel() == ""
        labels = [t.get_text() for t in axes[0].get_legend().get_texts()]
        assert labels == ["refined samples (K)", "history (3 s)", "ground truth (5 s)", "coarse mean"]
        assert axes[1].get_legend() is None
        assert fig._suptitle.get_text() == "a title"
    finally:
        plt.close(fig)


def test_without_neighbours_or_title_and_more_panels_than_targets():
    import matplotlib.pyplot as plt
    hist, fut, refined, mean, _, _ = arrays(n=2, k=3)
    fig = case_study_figure(hist, fut, refined, mean, n=4)
    try:
        assert len(fig.axes) == 2 and len(fig.axes[0].get_lines()) == 3 + 3
        assert fig._suptitle.get_text() == "C2F-TP predictions (target frame)"
    finally:
        plt.close(fig)


def test_case_study_writes_a_png(tmp_path):
    hist, fut, refined, mean, nbrs, mask = arrays()
    case_study(tmp_path / "c.png", hist, fut, refined, mean, nbrs=nbrs, nbrs_mask=mask)
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["c.png"]  # written atomically, nothing left


def test_pick_cases_takes_n_of_the_10n_most_lateral_in_order():
    fut = np.zeros((200, 25, 2))
    fut[:, -1, 0] = np.linspace(-1, 1, 200) ** 3  # most lateral at both ends
    lateral = np.argsort(-np.abs(fut[:, -1, 0]))[:40]
    for seed in range(5):
        idx = pick_cases(fut, n=4, seed=seed)
        assert idx.shape == (4,) and np.all(np.diff(idx) > 0) and set(idx) <= set(lateral)
    assert not np.array_equal(pick_cases(fut, seed=0), pick_cases(fut, seed=1))
    assert np.array_equal(pick_cases(fut, seed=3), pick_cases(fut, seed=3)) and pick_cases(fut).shape == (4,)
    assert np.array_equal(pick_cases(fut), pick_cases(fut, seed=0))
    assert pick_cases(fut[:3], n=4).tolist() == [0, 1, 2]  # fewer targets than n: all of them


def test_defaults_four_panels_and_case_study_hands_everything_to_the_figure(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    import c2ftp.evaluation.plots as plots
    hist, fut, refined, mean, nbrs, mask = arrays(n=6)
    fig = case_study_figure(hist, fut, refined, mean)
    try:
        assert len(fig.axes) == 4
    finally:
        plt.close(fig)
    got = []
    real = plots.case_study_figure
    monkeypatch.setattr(plots, "case_study_figure", lambda *a: got.append(a) or real(*a))
    case_study(tmp_path / "c.png", hist, fut, refined, mean, "t", 3, nbrs, mask)
    case_study(tmp_path / "d.png", hist, fut, refined, mean)
    assert got[0][4:6] == ("t", 3) and got[0][6] is nbrs and got[0][7] is mask
    assert got[1][4:] == ("", 4, None, None)
