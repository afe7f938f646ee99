"""benchmarks/turning.py end to end on a tiny split (the synthetic scenes as val and test):
the JSON's classes and counts, every model per class, the markdown table and the plot."""
from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from .conftest import ROOT


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("turning_bench", ROOT / "benchmarks" / "turning.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_turning_benchmark_on_a_tiny_split(bench, tmp_path, monkeypatch):
    from c2ftp.data.turning import turning_set
    s, meta = turning_set()
    d = tmp_path / "data" / "tiny"
    d.mkdir(parents=True)
    for split in ("val", "test"):
        np.savez(d / f"{split}.npz", **s.arrays())
    monkeypatch.setattr(bench, "DATA_ROOT", tmp_path)
    monkeypatch.setattr(bench, "SPLITS", {"mona": "data/tiny"})
    assert bench.main(["--seeds", "0", "--max-samples", "60", "--out", str(tmp_path / "out" / "turning")]) == 0
    rep = json.loads((tmp_path / "out" / "turning.json").read_text())
    sp = rep["splits"]["mona"]
    assert sp["windows"] == 60 and sp["of"] == len(s) and sp["subset"].startswith("seeded")
    assert sum(sp["counts"].values()) == 60 and set(sp["models"]) == set(bench.MODELS)
    for m in bench.MODELS:
        assert sp["models"][m]["all"]["n"] == 60 and len(sp["models"][m]["turning"]["minFDE"]) == 5
    assert sp["domain_flags"]["all"]["n"] == 60
    syn = rep["synthetic"]
    turns = int(np.isin(meta["kind"], ("circle", "turn90", "uturn")).sum())
    assert syn["windows"] == len(s) and syn["counts"]["turning"] == turns
    assert syn["models"]["ctra_issue"]["kind=circle"]["n"] == int((meta["kind"] == "circle").sum())
    md = (tmp_path / "out" / "turning.md").read_text()
    assert "| windows | n | c2ftp | cv | cv_grid | ctra_grid | ctra_issue | ctra_turning |" in md
    assert (tmp_path / "out" / "turning.png").stat().st_size > 10000
