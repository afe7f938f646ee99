"""Sample sets and batches (c2ftp/data/samples.py SampleSet, c2ftp/data/batches.py): splits
saved, loaded, concatenated and indexed with every array kept in step; the torch batch's
dtypes; refusals naming the file."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from c2ftp.data.batches import Batch, load_split
from c2ftp.data.samples import ARRAY_NAMES, SampleSet
from c2ftp.data.tracks import DataFormatError


def sample_set(n, offset=0):
    r = np.arange(n) + offset
    return SampleSet(hist=np.broadcast_to(r[:, None, None], (n, 16, 2)).astype(np.float64),
                     fut=np.broadcast_to(r[:, None, None], (n, 25, 2)).astype(np.float64),
                     nbrs=np.broadcast_to(r[:, None, None, None], (n, 39, 16, 2)).astype(np.float64),
                     nbrs_mask=(r[:, None] + np.arange(39)[None]) % 2 == 0, lat=r % 3, lon=r % 2,
                     recording=np.array([f"rec{v}" for v in r]), vehicle_id=r * 10, t_s=r * 0.2)


def test_subset_concat_and_arrays_keep_every_array_in_step():
    s = SampleSet.concat([sample_set(3), sample_set(2, offset=3)])
    assert len(s) == 5 and set(s.arrays()) == set(ARRAY_NAMES)
    sub = s.subset(np.array([4, 1]))
    assert sub.vehicle_id.tolist() == [40, 10] and sub.recording.tolist() == ["rec4", "rec1"]
    assert sub.hist[:, 0, 0].tolist() == [4.0, 1.0] and sub.nbrs[:, 0, 0, 0].tolist() == [4.0, 1.0]
    assert sub.lat.tolist() == [1, 1] and sub.t_s.tolist() == pytest.approx([0.8, 0.2])


def test_load_split_from_dirs_or_files_and_refusals(tmp_path):
    for name, s in (("a", sample_set(3)), ("b", sample_set(2, offset=3))):
        (tmp_path / name).mkdir()
        np.savez(tmp_path / name / "train.npz", **s.arrays())
    both = load_split([tmp_path / "a", tmp_path / "b"], "train")
    assert both.vehicle_id.tolist() == [0, 10, 20, 30, 40]
    assert load_split([tmp_path / "b" / "train.npz"], "val").vehicle_id.tolist() == [30, 40]  # a file: as it is
    with pytest.raises(DataFormatError, match=r"a/val\.npz: not found; expected the output of `c2ftp prepare`"):
        load_split([tmp_path / "a"], "val")
    arrays = sample_set(1).arrays()
    del arrays["lon"], arrays["t_s"]
    np.savez(tmp_path / "short.npz", **arrays)
    with pytest.raises(DataFormatError, match=r"short\.npz: missing arrays \['lon', 't_s'\]; expected \["):
        SampleSet.load(tmp_path / "short.npz")


def test_batch_from_samples_dtypes_index_and_tensors():
    s = sample_set(4)
    s.nbrs_mask = s.nbrs_mask.astype(np.uint8)  # a mask saved as 0 / 1 still becomes bool
    b = Batch.from_samples(s)
    assert len(b) == 4
    assert (b.hist.dtype, b.fut.dtype, b.nbrs.dtype, b.nbrs_mask.dtype, b.lat.dtype, b.lon.dtype) == \
        (torch.float32, torch.float32, torch.float32, torch.bool, torch.int64, torch.int64)
    sub = b.index(torch.tensor([3, 0]))
    assert sub.hist[:, 0, 0].tolist() == [3.0, 0.0] and sub.lat.tolist() == [0, 0] and sub.lon.tolist() == [1, 0]
    assert sub.nbrs_mask[0].tolist() == sample_set(4).nbrs_mask[3].tolist()
    h, f, nb, m, lat, lon = sub.to("cpu").tensors()
    assert h is not None and f.shape == (2, 25, 2) and nb.shape == (2, 39, 16, 2) and m.shape == (2, 39)
    assert torch.equal(lat, sub.lat) and torch.equal(lon, sub.lon)
