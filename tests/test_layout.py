"""The wall between the product and the lab: nothing shipped, benchmarked or tested imports
``lab``, no code reaches around the packages with ``sys.path``, no experiment sits in the product
tree, and ``models/`` holds the shipped run only. (.ci/run also runs the suite and the demo on a
copy of the tree without lab/.)"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PRODUCT = ("c2ftp", "export", "runtime", "benchmarks", "tests")


def product_files(suffix: str = ".py"):
    for top in PRODUCT:
        for p in sorted((ROOT / top).rglob(f"*{suffix}")):
            if not any(part.startswith(".") or part in ("build", "__pycache__") for part in p.relative_to(ROOT).parts):
                yield p


def imported_modules(source: str) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def test_imported_modules_sees_every_import_form():
    src = "import lab\nimport os, lab.common as c\nfrom lab.recipe import study\nfrom . import lab\ndef f():\n    import lab.x\n"
    assert imported_modules(src) == {"lab", "os", "lab.common", "lab.recipe", "lab.x"}


def test_no_product_module_imports_the_lab():
    bad = [f"{p.relative_to(ROOT)}: {m}" for p in product_files()
           for m in imported_modules(p.read_text()) if m == "lab" or m.startswith("lab.")]
    assert not bad, f"the product imports lab/: {bad}"


def test_no_sys_path_edits_anywhere():
    files = list(product_files()) + sorted((ROOT / "lab").rglob("*.py"))
    bad = [str(p.relative_to(ROOT)) for p in files if "sys.path.insert" in p.read_text() or "sys.path.append" in p.read_text()]
    bad = [b for b in bad if b != "tests/test_layout.py"]
    assert not bad, f"these reach around the packages with sys.path: {bad}"


def test_no_experiment_in_the_product_tree():
    pilots = [str(p.relative_to(ROOT)) for top in PRODUCT for p in (ROOT / top).rglob("*pilot*")]
    assert not pilots, f"experiments belong in lab/: {pilots}"
    code = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "benchmarks" / "results").rglob("*.py"))
    assert not code, f"benchmarks/results holds results only, not code: {code}"


def test_models_holds_the_shipped_run_only():
    models = ROOT / "models"
    if not models.is_dir():
        pytest.skip(f"{models} is absent (an installed package, not a checkout)")
    assert sorted(p.name for p in models.iterdir()) == ["edge"], "models/ keeps the shipped run alone (others: lab/runs/)"
