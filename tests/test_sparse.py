"""The scene-scale architecture against its dense definitions: the Wave-MLP block read at
the target's cell from the occupied cells only, neighbour slots, the context encoder on
slots, and the MLP noise estimator's per-sample independence."""
from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from c2ftp.config import EDGE, REFERENCE  # noqa: E402
from c2ftp.layers.wave_mlp import WaveBlock  # noqa: E402
from c2ftp.modules.coarse import CoarseModule  # noqa: E402
from c2ftp.modules.denoiser import Denoiser, MlpNoiseEstimator  # noqa: E402
from c2ftp.modules.slots import dense_to_slots  # noqa: E402
from c2ftp_runtime import slots as np_slots  # noqa: E402

from .conftest import scene_inputs  # noqa: E402

ROWS, COLS = 13, 3
CENTRE = (COLS // 2) * ROWS + ROWS // 2  # cell 19


def grid_of(x, cell, mask, rows=ROWS, cols=COLS):
    """Slots -> the dense [N, rows, cols, C] grid, written out cell by cell (cell = col * rows + row)."""
    n, s, c = x.shape
    grid = torch.zeros(n, rows, cols, c, dtype=x.dtype)
    for i in range(n):
        for j in range(s):
            if mask[i, j]:
                col, row = divmod(int(cell[i, j]), rows)
                grid[i, row, col] = x[i, j]
    return grid


def random_block(dim=16, seed=0):
    torch.manual_seed(seed)
    blk = WaveBlock(dim, ROWS, COLS, 4, norm="layer").eval()
    with torch.no_grad():  # move every parameter off its initial value (LN weight 1, biases 0)
        for p in blk.parameters():
            p.add_(torch.randn_like(p) * 0.3)
    return blk


def random_slots(n=6, s=5, dim=16, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(n, s, dim, generator=g) * 2
    cell = torch.stack([torch.randperm(ROWS * COLS, generator=g)[:s] for _ in range(n)])
    mask = torch.rand(n, s, generator=g) > 0.3
    mask[0] = False  # a target without neighbours
    cell[1, 0], mask[1, 0] = CENTRE, True  # the target's own cell occupied
    cell[2, :3] = torch.tensor([0, 12, 38])  # the grid's corners and edges
    mask[2, :3] = True
    return x, cell, mask


def test_wave_centre_from_slots_equals_dense_grid():
    blk = random_block()
    x, cell, mask = random_slots()
    with torch.no_grad():
        dense = blk(grid_of(x, cell, mask))[:, ROWS // 2, COLS // 2]
        got = blk.centre(x, cell, mask)
    assert got.shape == dense.shape
    assert torch.max(torch.abs(got - dense)) < 1e-4 * max(1.0, float(dense.abs().max()))


def test_wave_centre_ignores_unused_slots_and_gradients_match():
    blk = random_block(seed=1)
    x, cell, mask = random_slots(seed=1)
    x2, cell2 = x.clone(), cell.clone()
    x2[~mask] = 1e3  # garbage in unused slots, pointing at the centre
    cell2[~mask] = CENTRE
    assert torch.equal(blk.centre(x, cell, mask), blk.centre(x2, cell2, mask))
    xa = x.clone().requires_grad_(True)
    xb = x.clone().requires_grad_(True)
    blk.zero_grad()
    (blk.centre(xa, cell, mask) ** 2).sum().backward()
    g_centre = {n: p.grad.clone() for n, p in blk.named_parameters()}
    blk.zero_grad()
    (blk(grid_of(xb, cell, mask))[:, ROWS // 2, COLS // 2] ** 2).sum().backward()
    assert torch.allclose(xa.grad, xb.grad, atol=1e-4)
    assert torch.all(xa.grad[~mask] == 0)
    # the parameters' gradients agree too (the token-mixing tables are built from them)
    for n, p in blk.named_parameters():
        assert torch.allclose(g_centre[n], p.grad, atol=1e-4, rtol=1e-4), n


def test_wave_centre_refuses_batch_norm():
    blk = WaveBlock(8, ROWS, COLS, 2, norm="batch").eval()
    x, cell, mask = random_slots(dim=8)
    with pytest.raises(ValueError, match="norm='layer'"):
        blk.centre(x, cell, mask)


def test_slots_numpy_and_torch_agree_and_pack_in_cell_order():
    h, nb, m = scene_inputs(5, seed=4, present=0.15)
    m[0] = False
    nb[~m] = 7.0  # garbage where absent must not reach the slots
    sl = np_slots.dense_to_slots(nb, m)
    t_nb, t_cell, t_mask = dense_to_slots(torch.from_numpy(nb), torch.from_numpy(m))
    assert sl.nbrs.shape[1] == max(1, int(m.sum(1).max()))
    assert np.array_equal(sl.cell, t_cell.numpy()) and np.array_equal(sl.mask, t_mask.numpy())
    assert np.array_equal(sl.nbrs, t_nb.numpy())
    for i in range(5):
        cells = np.flatnonzero(m[i])
        k = cells.size
        assert np.array_equal(sl.cell[i, :k], cells) and sl.mask[i, :k].all() and not sl.mask[i, k:].any()
        assert np.array_equal(sl.nbrs[i, :k], nb[i, cells])
        assert np.all(sl.nbrs[i, k:] == 0) and np.all(sl.cell[i, k:] == 0)


def test_slots_of_an_empty_scene_keep_one_slot():
    for b in (1, 64):
        nb = np.zeros((b, 39, 16, 2), np.float32)
        m = np.zeros((b, 39), bool)
        sl = np_slots.dense_to_slots(nb, m)
        assert sl.nbrs.shape == (b, 1, 16, 2) and not sl.mask.any()
        assert dense_to_slots(torch.from_numpy(nb), torch.from_numpy(m))[0].shape == (b, 1, 16, 2)


@pytest.mark.parametrize("preset", [EDGE, REFERENCE])
def test_coarse_on_slots_equals_dense_grid_definition(preset):
    """forward_slots against the block applied to the full grid (every cell encoded)."""
    torch.manual_seed(0)
    c = CoarseModule(preset.model).eval()
    h, nb, m = (torch.from_numpy(a) for a in scene_inputs(4, seed=5, present=0.1))
    with torch.no_grad():
        got = c.social(*dense_to_slots(nb, m))
        enc = c.encoder(nb.reshape(-1, 16, 2) / c.pos_scale).view(4, 39, 16, -1) * m[:, :, None, None]
        grid = enc.view(4, COLS, ROWS, 16, -1).permute(0, 3, 2, 1, 4).reshape(4 * 16, ROWS, COLS, -1)
        ref = c.wave(grid)[:, ROWS // 2, COLS // 2].view(4, 16, -1)
    assert torch.allclose(got, ref, atol=1e-4)


def test_context_on_slots_equals_context_on_the_grid():
    torch.manual_seed(0)
    d = Denoiser(EDGE.model).eval()
    h, nb, m = (torch.from_numpy(a) for a in scene_inputs(6, seed=6, present=0.1))
    s_nb, _, s_mask = dense_to_slots(nb, m)
    with torch.no_grad():
        assert torch.allclose(d.context(h, nb, m), d.context(h, s_nb, s_mask), atol=1e-5)


def test_mlp_estimator_treats_samples_independently():
    torch.manual_seed(0)
    est = MlpNoiseEstimator(EDGE.model).eval()
    y = torch.randn(2, 6, 25, 2)
    chi, beta = torch.randn(2, EDGE.model.ctx_dim), torch.tensor([0.01, 0.03])
    with torch.no_grad():
        a = est(y, chi, beta)
        perm = torch.tensor([3, 0, 5, 1, 4, 2])
        assert torch.allclose(est(y[:, perm], chi, beta), a[:, perm], atol=1e-6)
        y2 = y.clone()
        y2[:, 1:] = 50.0  # other samples change; sample 0's estimate must not
        assert torch.allclose(est(y2, chi, beta)[:, 0], a[:, 0], atol=1e-6)
        assert not torch.allclose(est(y, chi, beta * 3)[:, 0], a[:, 0])  # beta matters


def test_attention_with_key_mask_equals_attention_over_present_tokens_alone():
    from c2ftp.layers.attention import MultiHeadSelfAttention, TransformerLayer
    torch.manual_seed(0)
    x = torch.randn(3, 7, 16)
    keep = torch.tensor([[1, 1, 0, 1, 0, 0, 1], [1, 0, 0, 0, 0, 0, 0], [1, 1, 1, 1, 1, 1, 0]], dtype=torch.bool)
    for mod in (MultiHeadSelfAttention(16, 2).eval(), TransformerLayer(16, 2, 32).eval()):
        with torch.no_grad():
            full = mod(x, keep)
            for i in range(3):
                alone = mod(x[i:i + 1, keep[i]])  # the absent tokens removed, no mask at all
                assert torch.allclose(full[i, keep[i]], alone[0], atol=1e-5)


def test_context_equals_a_run_on_the_present_neighbours_alone():
    torch.manual_seed(0)
    d = Denoiser(EDGE.model).eval()
    h, nb, m = (torch.from_numpy(a) for a in scene_inputs(4, seed=7, present=0.1))
    with torch.no_grad():
        chi = d.context(h, nb, m)
        for i in range(4):
            cells = torch.nonzero(m[i]).squeeze(1)
            alone = d.context(h[i:i + 1], nb[i:i + 1, cells], torch.ones(1, cells.numel(), dtype=torch.bool))
            assert torch.allclose(chi[i], alone[0], atol=1e-5)
