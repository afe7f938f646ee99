"""The shipped bundle against the simple baselines on real test-split vehicles (NGSIM
US-101 from ../shared): what a team receiving the model can rerun to trust it. Targets of
the accuracy issue, on a seeded subset: minADE and minFDE at 5 s <= 0.85 x the 20-sample
kinematic grid's, and the coarse mixture mean no worse than constant velocity at 5 s."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp_runtime import DEFAULT_BUNDLE

from .conftest import ROOT

SHIPPED = DEFAULT_BUNDLE


@pytest.fixture(scope="module")
def test_split(metric_samples):
    from c2ftp.data.prepare import SPLIT_BY
    from c2ftp.data.samples import split_masks
    s = metric_samples.subset(split_masks(metric_samples, SPLIT_BY["ngsim-metric"])["test"])
    idx = np.sort(np.random.default_rng(0).choice(len(s), min(800, len(s)), replace=False))
    return s.subset(idx)


def test_shipped_model_beats_the_kinematic_grid_and_constant_velocity(test_split):
    from c2ftp.metrics.kinematic_grid import GridSpec, kinematic_grid
    from c2ftp.metrics.trajectory import constant_velocity, min_ade_fde, rmse_by_horizon
    from c2ftp_runtime import Predictor
    s = test_split
    assert len(s) >= 500, f"only {len(s)} test-split samples in the first metric files"
    out = Predictor(SHIPPED, steps=10, k=20, threads=1, seed=0).predict(s.hist, s.nbrs, s.nbrs_mask)
    ade, fde = min_ade_fde(out.trajectories, s.fut)
    g_ade, g_fde = min_ade_fde(kinematic_grid(s.hist, 25, 0.2, GridSpec()), s.fut)
    assert ade[-1] <= 0.85 * g_ade[-1], (ade[-1], g_ade[-1])
    assert fde[-1] <= 0.85 * g_fde[-1], (fde[-1], g_fde[-1])
    rmse = rmse_by_horizon(out.coarse_mean, s.fut)
    cv = rmse_by_horizon(constant_velocity(s.hist, 25), s.fut)
    assert rmse[-1] <= cv[-1], (rmse, cv)
    # the sampling the manifest records is what ran: independent noise does worse
    indep = Predictor(SHIPPED, steps=10, k=20, threads=1, seed=0, noise="independent").predict(
        s.hist, s.nbrs, s.nbrs_mask)
    assert min_ade_fde(indep.trajectories, s.fut)[1][-1] > fde[-1]
