"""The readers' shared pieces (c2ftp/data/tracks.py) on small files written here: tables
concatenated (an optional column survives only where every table has it), time order within
a vehicle of a recording in file order, the header and column lookup, and numeric rows, each
refusal naming the file and what is wrong."""
from __future__ import annotations

import numpy as np
import pytest

from c2ftp.data.tracks import (DataFormatError, TrackTable, check_monotonic, column_index, load_numeric,
                               read_header)


def table(n, rec="r", length=True):
    return TrackTable(recording=np.full(n, rec), vehicle_id=np.arange(n), t_s=np.zeros(n), x_m=np.zeros(n),
                      y_m=np.zeros(n), lane=np.zeros(n, np.int64), length_m=np.ones(n) if length else None)


def test_concat_keeps_optional_columns_only_when_every_table_has_them():
    both = TrackTable.concat([table(2, "a"), table(3, "b")])
    assert len(both) == 5 and both.recording.tolist() == ["a", "a", "b", "b", "b"] and both.length_m.size == 5
    assert TrackTable.concat([table(2), table(1, length=False)]).length_m is None
    assert TrackTable.concat([table(2)]).heading_rad is None
    with pytest.raises(DataFormatError, match="no track tables to concatenate"):
        TrackTable.concat([])


def test_time_order_within_a_vehicle_of_a_recording():
    v, t = np.array([1, 1, 2, 2]), np.array([0.0, 0.1, 0.5, 0.2])
    with pytest.raises(DataFormatError, match=r"f\.csv: line 5: vehicle 2 time 0\.200 s does not increase after "
                                              r"0\.500 s"):
        check_monotonic("f.csv", v, t)
    with pytest.raises(DataFormatError, match="line 7: vehicle 2"):
        check_monotonic("f.csv", v, t, line_offset=4)
    # the same id in the next recording starts over
    check_monotonic("f.csv", np.array([1, 1, 1]), np.array([0.0, 0.5, 0.1]), recording=np.array(["a", "a", "b"]))
    with pytest.raises(DataFormatError, match="line 4: vehicle 1"):
        check_monotonic("f.csv", np.array([1, 1, 1]), np.array([0.0, 0.5, 0.5]), recording=np.array(["a", "a", "a"]))
    with pytest.raises(DataFormatError, match="line 4: vehicle 1 time 0.100 s does not increase after 0.500 s"):
        check_monotonic("f.csv", np.array([1, 1, 1]), np.array([0.0, 0.5, 0.1]), recording=np.array(["a", "b", "b"]))
    # two vehicles of one recording: each on its own clock
    check_monotonic("f.csv", np.array([1, 2]), np.array([5.0, 0.0]), recording=np.array(["a", "a"]))


def test_header_comma_or_whitespace_and_its_refusals(tmp_path):
    f = tmp_path / "h.csv"
    f.write_text("\ufeff a , B ,c\n1,2,3\n")
    assert read_header(f) == ["a", "B", "c"]
    f.write_text("a  b\tc\n")
    assert read_header(f, sep=None) == ["a", "b", "c"]
    f.write_text("  \n1,2\n")
    with pytest.raises(DataFormatError, match=r"h\.csv: empty file: expected a header line and rows"):
        read_header(f)
    f.write_bytes(b"\xff\xfe\x81")
    with pytest.raises(DataFormatError, match=r"h\.csv: not a text file"):
        read_header(f)
    with pytest.raises(DataFormatError, match=r"none\.csv: cannot read: No such file or directory"):
        read_header(tmp_path / "none.csv")


def test_column_lookup_ignores_case_and_names_what_is_missing():
    assert column_index("f", ["Vehicle_ID", "t", "X"], ["x", "vehicle_id"]) == [2, 0]
    with pytest.raises(DataFormatError, match=r"f: missing column\(s\) \['y', 'Lane'\]; found \['Vehicle_ID', 't'\]"):
        column_index("f", ["Vehicle_ID", "t"], ["t", "y", "Lane"])


def test_numeric_rows_and_their_refusals(tmp_path):
    f = tmp_path / "n.csv"
    f.write_text("a,b,c\n1,2,3\n4,5,6\n")
    assert load_numeric(f, [0, 2], ",", 1).tolist() == [[1.0, 3.0], [4.0, 6.0]]
    f.write_text("a,b\n1,2\n")
    assert load_numeric(f, [1], ",", 1).shape == (1, 1)  # one row, one column: still 2-D
    f.write_text("a,b\n1,x\n")
    with pytest.raises(DataFormatError, match=r"n\.csv: malformed row: .* \(row numbers count data rows after 1 header"):
        load_numeric(f, [0, 1], ",", 1)
    f.write_text("a,b\n")
    with pytest.raises(DataFormatError, match=r"n\.csv: no data rows: expected at least one"):
        load_numeric(f, [0, 1], ",", 1)
    with pytest.raises(DataFormatError, match=r"none\.csv: cannot read"):
        load_numeric(tmp_path / "none.csv", [0], ",", 1)
