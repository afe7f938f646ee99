"""No import circle among the product's modules (c2ftp, c2ftp_export, c2ftp_runtime): every
import statement counts, at module level or inside a function (a lazy import only hides a
circle until someone moves it), except a module's import of its own package (its parent's
__init__ has run already)."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {"c2ftp": ROOT / "c2ftp", "c2ftp_export": ROOT / "export",
            "c2ftp_runtime": ROOT / "runtime" / "c2ftp_runtime"}


def module_files(packages: dict) -> dict[str, Path]:
    """{dotted module name: file} of every .py file under each package directory."""
    out = {}
    for name, root in packages.items():
        for f in sorted(root.rglob("*.py")):
            parts = [name, *f.relative_to(root).with_suffix("").parts]
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


def imported(name: str, f: Path, known) -> set[str]:
    """The known modules that ``name`` (file ``f``) imports anywhere in its body."""
    package = name.split(".") if f.name == "__init__.py" else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(f.read_text(), str(f))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package[:len(package) - node.level + 1] + ([node.module] if node.module else []))
            # `from pkg import sub` imports the module pkg.sub; `from pkg import name`, pkg
            found.update(f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names)
    own_packages = {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}
    return {m for m in found if m in known and m != name and m not in own_packages}


def import_cycles(packages: dict) -> list[list[str]]:
    """The import circles (strongly connected sets of two or more modules), each sorted."""
    files = module_files(packages)
    graph = {m: sorted(imported(m, f, files)) for m, f in files.items()}
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's algorithm
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while not comp or comp[-1] != v:
                comp.append(stack.pop())
                on_stack.discard(comp[-1])
            if len(comp) > 1:
                cycles.append(sorted(comp))
    for v in graph:
        if v not in index:
            visit(v)
    return sorted(cycles)


def test_the_product_has_no_import_circle():
    files = module_files(PACKAGES)
    assert {"c2ftp.data.prepare", "c2ftp_runtime.sampling", "c2ftp_export.bundle"} <= set(files)
    assert import_cycles(PACKAGES) == []


def _package(tmp_path, files: dict) -> dict:
    root = tmp_path / "pkg"
    for rel, text in {"__init__.py": "", **files}.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)
    return {"pkg": root}


@pytest.mark.parametrize("files,cycle", [
    # module level, absolute
    ({"a.py": "import pkg.b\n", "b.py": "from pkg.a import x\n"}, ["pkg.a", "pkg.b"]),
    # one side lazy and relative (as c2ftp.data.commonroad -> prepare was)
    ({"a.py": "from .b import y\n", "b.py": "def f():\n    from .a import x\n"}, ["pkg.a", "pkg.b"]),
    # `from . import sub` in a subpackage, three modules around
    ({"sub/__init__.py": "", "sub/a.py": "from . import b\n", "sub/b.py": "from ..c import z\n",
      "c.py": "from pkg.sub import a\n"}, ["pkg.c", "pkg.sub.a", "pkg.sub.b"]),
])
def test_a_planted_circle_is_found(tmp_path, files, cycle):
    assert import_cycles(_package(tmp_path, files)) == [cycle]


def test_importing_the_own_package_or_an_outside_module_is_no_circle(tmp_path):
    pkg = _package(tmp_path, {"__init__.py": "from .a import x\n", "a.py": "import numpy\n\ndef f():\n    from . import x\n",
                              "b.py": "from pkg.a import x\nimport pkg\n"})
    assert import_cycles(pkg) == []
