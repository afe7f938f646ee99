"""Mutation results, file by file, and the report tests/MUTATION.md.

tests/run_mutation.sh runs mutmut 3 in a copy of the tree, one file at a time. There ``python
-m tests.mutation_report --configure pyproject.toml FILE`` writes the copy's [tool.mutmut] (the
file, mapped to the copy's import layout, and its tests from tests/mutation_tests.py), and
``--record --commit SHA FILE`` reads mutants/<file>.meta after the run and stores the file's outcome
in tests/mutation_results.json of the source tree (--root): counts, every surviving mutant's
diff, the commit the run was made on. Runs may be split over sessions: each file keeps its
latest run. ``python -m tests.mutation_report`` renders tests/MUTATION.md from that JSON, per
package and per file; equivalent mutants (a survivor whose diff cannot change behaviour) are
matched by file and diff text (whitespace aside) in tests/mutation_equivalent.json, with the
reason. Exit 1 when a package that was run is below TARGET of its non-equivalent mutants
killed.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import tomllib
from collections import Counter
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
TARGET = 0.90
# mutmut 3's exit codes of a mutant's test run (mutmut.stats.status_by_exit_code): killed when
# a test failed, crashed, timed out or pytest itself failed; survived when every test passed or
# no test executes the mutated function (a gap just the same)
KILLED_CODES = {1, 3, 36, 24, -24, 152, 255, -11, -9, 37}
SURVIVED_CODES = {0, 5, 33}
TIMEOUT_CODES = {24, -24, 152, -9}  # of the killed: the CPU limit (SIGXCPU) or the kill after it
NOT_RUN_CODES = {None, 2, 34}
PACKAGES = (("runtime", "runtime/"), ("data", "c2ftp/data/"), ("metrics", "c2ftp/metrics/"),
            ("losses", "c2ftp/losses/"), ("training", "c2ftp/training/"), ("evaluation", "c2ftp/evaluation/"),
            ("export", "export/"), ("model", "c2ftp/modules/"), ("model", "c2ftp/layers/"), ("cli", "c2ftp/"))
# repository path prefix -> where the copy puts it (its import name at the copy's root)
LAYOUT = (("runtime/c2ftp_runtime/", "c2ftp_runtime/"), ("export/", "c2ftp_export/"))


def package_of(path: str) -> str:
    return next(name for name, prefix in PACKAGES if path.startswith(prefix))


def listed(root: Path) -> list[str]:
    f = root / "pyproject.repo.toml"  # the repository's, in the mutation copy
    return tomllib.loads((f if f.exists() else root / "pyproject.toml").read_text())["tool"]["mutmut"]["source_paths"]


def in_copy(path: str) -> str:
    for repo, copy in LAYOUT:
        if path.startswith(repo):
            return copy + path[len(repo):]
    return path


def configure(pyproject: Path, path: str) -> None:
    """Rewrite the copy's [tool.mutmut] for a mutmut 3 run of one file: ``path`` in the copy's
    layout, every other top-level entry copied along, its tests (tests/mutation_tests.py) to
    choose from."""
    from tests.mutation_tests import DEFAULT, TESTS
    if path not in listed(pyproject.parent):
        raise SystemExit(f"{path} is not in [tool.mutmut] source_paths; expected one of {listed(pyproject.parent)}")
    text = pyproject.read_text()
    i = text.index("[tool.mutmut]")
    j = text.find("\n[", i + 1)
    skip = {"mutants", ".git", "mutmut.log", "pyproject.repo.toml"}
    also = sorted(p.name for p in pyproject.parent.iterdir() if p.name not in skip)
    block = ("[tool.mutmut]\n"
             f"source_paths = {json.dumps([in_copy(path)])}\n"
             f"also_copy = {json.dumps(also)}\n"
             f"pytest_add_cli_args_test_selection = {json.dumps(TESTS.get(path, DEFAULT))}\n"
             'pytest_add_cli_args = ["-p", "no:cacheprovider"]\n'
             # a mutant's tests may use 10 x (their clean time + 1 s) of CPU (mutmut's default,
             # 30 x, let a mutant that trains 12 epochs instead of 1 hold a lane for minutes)
             "timeout_multiplier = 5.0\n"
             # each mutant forks from a server that never ran a test: forked straight from the
             # process that ran the suite for its stats, torch's OpenMP pool (libgomp) waits on
             # its lost threads in the child (a futex, no CPU) until the wall-clock limit
             'process_isolation = "forkserver"\n'
             # message texts are checked by the tests' match= patterns, not mutant by mutant
             'disable_mutation_types = ["string.wrap", "string.lower", "string.upper"]\n')
    pyproject.write_text(text[:i] + block + (text[j:] if j > 0 else ""))


def _diff(name: str, path: str) -> str:
    from mutmut.mutation.diff_apply import get_diff_for_mutant
    text = get_diff_for_mutant(name, path=path)
    return "\n".join(line for line in text.splitlines() if line[:1] in "+-" and not line.startswith(("---", "+++")))


def record(cwd: Path, root: Path, path: str, commit: str) -> dict:
    """FILE's outcome from mutants/<file>.meta in ``cwd`` -> stored in root/tests/mutation_results.json."""
    meta = cwd / "mutants" / (in_copy(path) + ".meta")
    empty = not meta.exists() or not json.loads(meta.read_text()).get("exit_code_by_key")
    if empty and not _has_functions(cwd / in_copy(path)):
        return _store(root, path, {"commit": commit, "tool": "mutmut 3.10.0", "mutants": 0, "killed": 0,
                                   "not_run": 0, "survivors": [], "note": "no function to mutate"})
    if not meta.exists():
        raise SystemExit(f"{path}: mutmut left no {meta} (it crashed before mutating, or the file has no function); "
                         "the last result is kept")
    codes = json.loads(meta.read_text())["exit_code_by_key"]
    if not codes:
        raise SystemExit(f"{path}: no mutants in {meta}; the last result is kept")
    state = {k: "killed" if c in KILLED_CODES else "survived" if c in SURVIVED_CODES else "not_run"
             for k, c in codes.items()}
    c = Counter(state.values())
    if not c["killed"] + c["survived"]:
        raise SystemExit(f"{path}: none of its {len(codes)} mutants was run (see mutmut.log in the copy); "
                         "the last result is kept")
    entry = {"commit": commit, "tool": "mutmut 3.10.0", "mutants": len(codes), "killed": c["killed"],
             "timed_out": sum(1 for code in codes.values() if code in TIMEOUT_CODES), "not_run": c["not_run"],
             "survivors": [_diff(k, in_copy(path)) for k in sorted(codes) if state[k] == "survived"]}
    return _store(root, path, entry)


def _has_functions(file: Path) -> bool:
    import ast
    return any(isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) for n in ast.walk(ast.parse(file.read_text())))


def _store(root: Path, path: str, entry: dict) -> dict:
    results_file = root / "tests" / "mutation_results.json"
    results = json.loads(results_file.read_text()) if results_file.exists() else {}
    results[path] = entry
    tmp = results_file.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(dict(sorted(results.items())), indent=1) + "\n")
    tmp.replace(results_file)
    return entry


def _same(a: str, b: str) -> bool:
    """Two diffs alike but for indentation (mutmut 3 shows a method dedented)."""
    norm = lambda d: [ln[0] + ln[1:].strip() for ln in d.strip().splitlines() if ln.strip()]
    return norm(a) == norm(b)


def render(root: Path) -> tuple[str, bool]:
    results = json.loads((root / "tests" / "mutation_results.json").read_text())
    known = json.loads((root / "tests" / "mutation_equivalent.json").read_text())
    rows, per_pkg, survivors, equivalent = [], {}, [], []
    for path, e in results.items():
        eq = []
        surv = []
        for diff in e["survivors"]:
            why = next((k["reason"] for k in known if k["file"] == path and _same(k["diff"], diff)), None)
            (eq if why else surv).append((diff, why))
        survivors += [(path, d) for d, _ in surv]
        equivalent += [(path, d, w) for d, w in eq]
        sha, _, mark = e["commit"].partition("+")
        killed = f"{e['killed']} ({e['timed_out']} timed out)" if e.get("timed_out") else e["killed"]
        rows.append((path, killed, len(surv), len(eq), e["not_run"], sha[:10] + (f" +{mark}" if mark else ""),
                     e.get("tool", "mutmut 2.5.1") + (f" ({e['note']})" if e.get("note") else "")))
        p = per_pkg.setdefault(package_of(path), Counter())
        p.update(killed=e["killed"], survived=len(surv), equivalent=len(eq), files=1)
    per_listed = Counter(package_of(f) for f in listed(root))
    ok = True
    lines = ["# Mutation testing", "",
             "`make mutation` (mutmut 3.10.0, in a copy of the tree: tests/run_mutation.sh), file by file:",
             "the file's tests (tests/mutation_tests.py) run once to record which of them execute which",
             "function, then every mutant of a function runs those that execute it, in a process forked",
             "from mutmut's fork server (a process that never ran a test: forked from the one that ran",
             "the stats, torch's OpenMP pool hung the children on a futex until the time limit).",
             "String literals are not mutated (message texts are checked by the tests' `match=` patterns,",
             "not mutant by mutant). mutmut 3 mutates code inside functions and methods (module-level",
             "constants and class attributes are not mutated), and credits a function to the tests during",
             "which it ran: a shared fixture's work only to the first test that set it up (so the tests of",
             "an export export in their own bodies). A mutant no test executes counts as a survivor; one",
             "whose tests time out counts as killed, and the file table says how many did (recorded from",
             "2026-12-17 on; in files run before 2026-12-18, i.e. before the fork server, some of those",
             "were such hangs, not slow mutants: read their counts as an upper bound).",
             "Slow end-to-end tests are left out of some files' lists",
             "(tests/mutation_tests.py says which and why). `make mutation FILES=...` runs some files and",
             "keeps the others' last results",
             "(tests/mutation_results.json, with the commit each file was run on). Generated by",
             "tests/mutation_report.py; equivalent mutants and their reasons live in",
             "tests/mutation_equivalent.json.", "",
             "| package | files run | killed | survived | equivalent | killed of the non-equivalent |",
             "|---|---|---|---|---|---|"]
    for name in dict.fromkeys(n for n, _ in PACKAGES):
        if name not in per_pkg:
            lines.append(f"| {name} | 0 of {per_listed[name]} | | | | not run yet |")
            continue
        p = per_pkg[name]
        if not p["killed"] + p["survived"]:
            lines.append(f"| {name} | {p['files']} of {per_listed[name]} | 0 | 0 | {p['equivalent']} | no mutants yet |")
            continue
        rate = p["killed"] / (p["killed"] + p["survived"])
        ok &= rate >= TARGET
        lines.append(f"| {name} | {p['files']} of {per_listed[name]} | {p['killed']} | {p['survived']} | {p['equivalent']} | "
                     f"**{100 * rate:.1f} %**{'' if rate >= TARGET else ' (below 90 %)'} |")
    lines += ["", "| file | killed | survived | equivalent | not run | commit | tool |", "|---|---|---|---|---|---|---|"]
    lines += [f"| {p} | {k} | {s} | {q} | {n} | {c} | {t} |" for p, k, s, q, n, c, t in sorted(rows)]
    lines += ["", "## Survivors", ""]
    for path, diff in survivors:
        lines += [f"### {path}", "```diff", diff, "```", ""]
    if not survivors:
        lines.append("none")
    lines += ["", "## Equivalent mutants", ""]
    for path, diff, why in equivalent:
        last = diff.splitlines()[-1].lstrip("+").strip() if diff else ""
        lines.append(f"- **{path}** `{re.sub('`', '', last)}`: {why}")
    legacy = root / "tests" / "mutation_legacy.md"
    if legacy.exists():
        lines += ["", legacy.read_text().strip()]
    return "\n".join(lines) + "\n", ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("files", nargs="*", help="repository paths (default: every listed file)")
    ap.add_argument("--configure", default=None, metavar="PYPROJECT",
                    help="write the mutation copy's [tool.mutmut] for the one file given")
    ap.add_argument("--record", action="store_true", help="store the files' outcomes from ./mutants/*.meta")
    ap.add_argument("--commit", default="unknown")
    ap.add_argument("--root", default=str(HERE), help="the source tree holding tests/mutation_results.json")
    a = ap.parse_args(argv)
    root = Path(a.root)
    if a.configure:
        if len(a.files) != 1:
            raise SystemExit(f"--configure takes one file, got {a.files}")
        configure(Path(a.configure), a.files[0])
        return 0
    if a.record:
        failed = 0
        for path in a.files or listed(root):
            try:
                e = record(Path.cwd(), root, path, a.commit)
            except SystemExit as err:
                print(err, file=sys.stderr)
                failed += 1
                continue
            print(f"{path}: {e['killed']} of {e['mutants']} killed, {len(e['survivors'])} survived, "
                  f"{e['not_run']} not run", file=sys.stderr)
        return 1 if failed else 0
    text, ok = render(root)
    out = root / "tests" / "MUTATION.md"
    tmp = out.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(out)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
