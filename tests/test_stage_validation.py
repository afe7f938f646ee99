"""Each stage's validation metric (the number early stopping and the best-epoch choice read)
recomputed here from the checkpoint the stage wrote. With the learning rate at 0 the weights
stay as built, so the logged value must be the metric of exactly those weights on the whole
validation split."""
from __future__ import annotations

import csv

import pytest

torch = pytest.importorskip("torch")

from c2ftp.cli import main  # noqa: E402
from c2ftp.data.batches import Batch, load_split  # noqa: E402
from c2ftp.losses.gaussian import bivariate_nll  # noqa: E402
from c2ftp.training import checkpoint  # noqa: E402
from c2ftp.training.objectives import pick_mode, true_mode  # noqa: E402

from .test_stages import write_splits  # noqa: E402


@pytest.fixture(scope="module")
def data(tmp_path_factory):  # more validation samples than one chunk (512)
    return write_splits(tmp_path_factory.mktemp("val_metric"), train=32, val=600)


def run_stage(data, out, stage, *extra):
    assert main(["train", stage, "--data", str(data), "--out", str(out), "--epochs", "1", "--batch-size", "16",
                 "--quiet", "--seed", "2", "--max-train-samples", "16", "--train-set", f"{stage}_lr=0", *extra]) == 0
    with open(out / f"{stage}_log.csv") as f:
        (row,) = list(csv.DictReader(f))
    return float(row["val_metric"]), checkpoint.build_model(checkpoint.load(out / f"{stage}.pt"))[0].eval()


def val(data):
    return Batch.from_samples(load_split([data], "val"))


def test_coarse_validation_is_the_nll_of_the_true_modes_gaussian(data, tmp_path):
    got, m = run_stage(data, tmp_path / "c", "coarse")
    v = val(data)
    with torch.no_grad():
        g, _, _ = m(v.hist, v.nbrs, v.nbrs_mask)
        want = float(bivariate_nll(pick_mode(g, true_mode(v.lat, v.lon, m.cfg.num_lon)), v.fut))
    assert got == pytest.approx(want, rel=1e-4)


def test_a_large_validation_split_is_scored_on_its_seeded_subset(data, tmp_path, monkeypatch):
    """More than VAL_MAX validation samples: the stage scores val_subset(val, --seed)."""
    from c2ftp.data.samples import SampleSet
    from c2ftp.training import cli as tcli
    monkeypatch.setattr(tcli, "VAL_MAX", 100)
    got, m = run_stage(data, tmp_path / "c", "coarse")
    v = Batch.from_samples(tcli.val_subset(SampleSet.load(data / "val.npz"), 2))
    with torch.no_grad():
        g, _, _ = m(v.hist, v.nbrs, v.nbrs_mask)
        want = float(bivariate_nll(pick_mode(g, true_mode(v.lat, v.lon, m.cfg.num_lon)), v.fut))
    assert len(v) == 100 and got == pytest.approx(want, rel=1e-4)


def test_denoiser_validation_is_the_noise_loss_with_its_fixed_draws(data, tmp_path):
    got, m = run_stage(data, tmp_path / "d", "denoiser")
    v = val(data)
    gen = torch.Generator().manual_seed(1234)
    tot = 0.0
    with torch.no_grad():
        for i in range(0, len(v), 512):
            b = v.index(slice(i, i + 512))
            tot += float(m.noise_loss(b.fut, m.context(b.hist, b.nbrs, b.nbrs_mask), 4, generator=gen)) * len(b)
    assert got == pytest.approx(tot / len(v), rel=1e-4)


@pytest.fixture()
def small_chunks(monkeypatch):
    """Validation in chunks of 7 targets (600 = 85 x 7 + 5): a chunk's sum must add to the others'."""
    from c2ftp.training import cli as tcli
    chunks = tcli._chunks
    monkeypatch.setattr(tcli, "_chunks", lambda batch, size, device: chunks(batch, 7, device))


def test_vlstm_validation_is_the_squared_error_summed_over_axes(data, tmp_path, small_chunks):
    got, m = run_stage(data, tmp_path / "v", "vlstm")
    v = val(data)
    with torch.no_grad():
        want = float(((m(v.hist) - v.fut) ** 2).sum(-1).double().mean())
    assert got == pytest.approx(want, rel=1e-6)  # 1 / 600 of a metre^2 too much would show


def test_wta_validation_is_min_ade_plus_min_fde(data, tmp_path, small_chunks):
    got, m = run_stage(data, tmp_path / "w", "wta", "--train-set", "wta_hidden=32")
    v = val(data)
    with torch.no_grad():
        d = (m(v.hist, v.nbrs, v.nbrs_mask)[0] - v.fut[:, None]).norm(dim=-1).double()
    want = float(d.mean(-1).min(-1).values.mean() + d[..., -1].min(-1).values.mean())
    assert got == pytest.approx(want, rel=1e-6)


def test_refine_validation_is_its_objective_on_the_first_targets_averaged_over_taus(data, tmp_path, monkeypatch):
    """Stage 3's score: the objective's own total (every weight as configured) of the refined
    samples of the first REFINE_VAL validation targets (fixed draws, seed 4321), the mean over
    its taus; the denoiser keeps its stage-1 position scale."""
    from c2ftp.config import get_preset
    from c2ftp.training import cli as tcli
    from c2ftp.training.objectives import RefineObjective
    monkeypatch.setattr(tcli, "REFINE_VAL", 20)
    run = checkpoint.save_untrained_run(tmp_path / "r", get_preset("edge"), scale=(1.5, 20.0))
    weights = {"refine_fde_weight": 0.7, "refine_sample_weight": 0.3, "refine_jerk_weight": 5.0, "refine_near_weight": 0.2}
    extra = ["--train-set", "joint_k=4", "--train-set", "refine_taus=2,3"]
    for k, w in weights.items():
        extra += ["--train-set", f"{k}={w}"]
    got, den = run_stage(data, run, "refine", *extra)
    coarse, _ = checkpoint.build_model(checkpoint.load(run / "coarse.pt"))
    assert den.scale.tolist() == [1.5, 20.0]
    obj = RefineObjective(coarse, den, 4, (2, 3), "by_probability", "latin_hypercube", 0.7, 0.3, 5.0, near_weight=0.2)
    v = val(data).index(slice(0, 20))
    with torch.no_grad():
        s = obj.coarse_samples(v.hist, v.nbrs, v.nbrs_mask, seed=4321)
        chi = den.context(v.hist, v.nbrs, v.nbrs_mask)
        want = sum(float(obj.total(obj.losses(den.refine(s, chi, tau), v.fut))) for tau in (2, 3)) / 2
    assert got == pytest.approx(want, rel=1e-4)


def joint_score(run, coarse, v, placement, n):
    """min-of-K ADE (K 4, 2 steps) of the refined samples on v's first n targets, in chunks of
    250 weighted by size: by probability each chunk drawn under seed 4321 + its offset, on the
    true mode one fixed draw from a generator seeded 4321."""
    from c2ftp.losses.gaussian import min_of_k_ade
    from c2ftp.training.objectives import JointObjective
    den, _ = checkpoint.build_model(checkpoint.load(run / "denoiser.pt"))
    obj = JointObjective(coarse, den.eval(), 4, 2, 0.0, 0.0, "independent", placement)
    z = torch.randn(n, 4, 1, 2, generator=torch.Generator().manual_seed(4321)).expand(-1, -1, 25, -1)
    tot = 0.0
    with torch.no_grad():
        for i in range(0, n, 250):
            b = v.index(slice(i, min(i + 250, n)))
            if placement == "by_probability":
                torch.manual_seed(4321 + i)
                pred, _, _ = obj.placed_refined(b.hist, b.nbrs, b.nbrs_mask)
            else:
                pred, _, _ = obj.refined(b.hist, b.nbrs, b.nbrs_mask, z=z[i:i + 250])
            tot += float(min_of_k_ade(pred, b.fut)) * len(b)
    return tot / n


def run_joint(data, tmp_path, placement):
    from c2ftp.config import get_preset
    run = checkpoint.save_untrained_run(tmp_path / "j", get_preset("edge"))
    got, coarse = run_stage(data, run, "joint", "--train-set", "joint_k=4", "--train-set", "joint_steps=2",
                            "--train-set", f"joint_placement={placement}")
    return got, run, coarse


@pytest.mark.parametrize("placement", ["by_probability", "true_mode"])
def test_joint_validation_is_min_of_k_ade_of_the_refined_samples_in_chunks_of_250(data, tmp_path, placement):
    """The joint stage's score on the first 1,000 validation targets (600 here: three chunks,
    the last one short): min-of-K ADE of the refined samples, weighted by chunk size. By
    probability (the runtime's placement) each chunk draws under seed 4321 + its offset; on the
    true mode the draws are one fixed set from a generator seeded 4321 (independent noise, the
    preset's)."""
    got, run, coarse = run_joint(data, tmp_path, placement)
    v = val(data)
    assert len(v) == 600 and got == pytest.approx(joint_score(run, coarse, v, placement, 600), rel=1e-5)


def test_joint_validation_scores_the_first_1000_targets(tmp_path):
    """1,100 validation targets: the joint stage scores the first 1,000 (four chunks of 250),
    not all of them -- the last 100 would move the score by more than the tolerance."""
    (tmp_path / "d").mkdir()
    data = write_splits(tmp_path / "d", train=32, val=1100)
    got, run, coarse = run_joint(data, tmp_path, "true_mode")
    v = val(data)
    first = joint_score(run, coarse, v, "true_mode", 1000)
    assert len(v) == 1100 and got == pytest.approx(first, rel=1e-5)
    assert got != pytest.approx(joint_score(run, coarse, v, "true_mode", 1100), rel=1e-3)
