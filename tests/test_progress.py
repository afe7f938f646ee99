"""c2ftp.progress: the plain stderr counter used when tqdm is absent or a bar is disabled."""
from __future__ import annotations

from c2ftp.progress import _Plain, progress


def test_plain_counter_writes_count_of_total_and_a_final_newline(capsys):
    with _Plain(total=3, desc="read") as p:
        p.update()
        p.update(2)
        p.set_postfix_str("ignored")
    assert p.n == 3
    assert capsys.readouterr().err == "\rread: 1/3\rread: 3/3\n"


def test_disabled_bar_is_silent_and_still_counts(capsys):
    p = progress(total=5, desc="x", disable=True)
    p.update(4)
    p.close()
    assert isinstance(p, _Plain) and p.n == 4
    assert capsys.readouterr().err == ""


def test_without_tqdm_the_plain_counter_is_used(hide_import, capsys):
    hide_import("tqdm")
    p = progress(total=2, desc="y")
    assert isinstance(p, _Plain)
    p.update()
    p.close()
    assert capsys.readouterr().err == "\ry: 1/2\n"


def test_with_tqdm_the_bar_gets_its_total_description_and_options():
    from tqdm import tqdm
    p = progress(total=3, desc="z", leave=False, disable=False)
    try:
        assert isinstance(p, tqdm) and p.total == 3 and p.desc == "z" and callable(p.dynamic_ncols) and p.leave is False
    finally:
        p.close()
    d = progress(total=5, desc="x", disable=True)
    assert d.total is None and d.desc == "x"  # silent: no total to print
