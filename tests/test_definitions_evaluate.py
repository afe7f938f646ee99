"""What the evaluation's coarse point forecast MEANS (c2ftp/evaluation/cli.py predict_bundle
"means", the series under the report's c2ftp_coarse "rmse"): each target's most probable
mode's mean (mu_x, mu_y), not the first mode's nor its sigmas; targets in order across
chunks, target j drawn from (seed, j). A stand-in runtime Predictor whose modes are known."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from c2ftp.data.samples import SampleSet


def test_predict_bundle_means_are_the_most_probable_modes_mean(monkeypatch):
    import c2ftp_runtime
    from c2ftp.evaluation.cli import predict_bundle
    calls = []

    class Fake:
        def __init__(self, bundle, **kw):
            pass

        def predict(self, hist, nbrs, mask, seed=0, first_target=0):
            b = hist.shape[0]
            j = first_target + np.arange(b)  # global target index
            calls.append((first_target, b, seed))
            coarse = np.zeros((b, 6, 25, 5))
            coarse[..., 0] = 10.0 * np.arange(6)[None, :, None] + j[:, None, None]  # mode m, target j: x = 10 m + j
            coarse[..., 1] = 0.5
            coarse[..., 2:4] = 7.0
            mode = (j % 5) + 1  # never mode 0
            probs = np.full((b, 6), 0.1)
            probs[np.arange(b), mode] = 0.5
            return SimpleNamespace(trajectories=np.zeros((b, 2, 25, 2)), coarse_samples=np.zeros((b, 2, 25, 2)),
                                   coarse=coarse, mode=mode, mode_probs=probs)
    monkeypatch.setattr(c2ftp_runtime, "Predictor", Fake)
    n = 3
    s = SampleSet(hist=np.zeros((n, 16, 2)), fut=np.zeros((n, 25, 2)), nbrs=np.zeros((n, 39, 16, 2)),
                  nbrs_mask=np.zeros((n, 39), bool), lat=np.zeros(n, np.int64), lon=np.zeros(n, np.int64),
                  recording=np.array(["r"] * n), vehicle_id=np.arange(n), t_s=np.zeros(n))
    out = predict_bundle("b", s, steps=3, k=2, seed=4, show=False, chunk=2)
    assert calls == [(0, 2, 4), (2, 1, 4)]
    # target j's mode is j % 5 + 1: its mean x = 10 (j % 5 + 1) + j, y = 0.5, at every step
    want_x = [10 * 1 + 0, 10 * 2 + 1, 10 * 3 + 2]
    assert out["means"].shape == (3, 25, 2)
    np.testing.assert_allclose(out["means"][:, :, 0], np.repeat(np.array(want_x, float)[:, None], 25, 1))
    np.testing.assert_allclose(out["means"][:, :, 1], 0.5)
    assert want_x != [0, 1, 2]  # the first mode's mean
    assert out["gauss"].shape == (3, 6, 25, 5) and out["probs"][1].argmax() == 2
