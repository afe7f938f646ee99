"""What the parity figures MEAN (export/parity.py compare): the largest absolute error, the
largest relative error |a - b| / max(|reference|, 1e-3), and the index of the largest
ABSOLUTE error with both values there; on a case where the max, the mean, a relative error
against the other operand or without the floor, and the worst relative index all differ."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")

from c2ftp_export.parity import REL_FLOOR, compare  # noqa: E402


def test_compare_max_abs_max_rel_and_the_worst_absolute_index():
    ref = np.array([[1.0, 2.0], [0.0002, -4.0]])
    got = np.array([[1.1, 2.0], [0.0012, -4.2]])
    r = compare(ref, got)
    # |errors|: 0.1, 0, 0.001, 0.2 -> the largest 0.2 at [1, 1] (ref -4.0, got -4.2)
    assert r["max_abs"] == pytest.approx(0.2)
    assert r["worst_index"] == [1, 1]
    assert r["ref_at_worst"] == -4.0 and r["got_at_worst"] == pytest.approx(-4.2)
    # relative: 0.1 / 1, 0 / 2, 0.001 / max(0.0002, 0.001) = 1.0, 0.2 / 4 = 0.05 -> 1.0
    assert REL_FLOOR == 1e-3
    assert r["max_rel"] == pytest.approx(0.001 / 1e-3)
    # the wrong definitions on the same input
    assert (0.1 + 0 + 0.001 + 0.2) / 4 != pytest.approx(0.2)               # the mean error
    assert 0.001 / 0.0012 != pytest.approx(1.0)                            # against |got|
    assert 0.001 / (0.0002 + 1e-3) != pytest.approx(1.0)                   # floor added, not a max
    assert 0.001 / 0.0002 != pytest.approx(1.0)                            # no floor
    assert [1, 0] != r["worst_index"]                                      # where the relative error is largest


def test_compare_of_equal_arrays_is_zero_and_shapes_must_match():
    from c2ftp_runtime.errors import InputError
    a = np.arange(6.0).reshape(2, 3)
    r = compare(a, a.copy())
    assert r["max_abs"] == 0.0 and r["max_rel"] == 0.0
    with pytest.raises(InputError, match=r"shape \(3, 2\) != reference \(2, 3\)"):
        compare(a, a.reshape(3, 2))
