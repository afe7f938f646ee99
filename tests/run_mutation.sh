#!/usr/bin/env bash
# `make mutation [FILES="a.py b.py"]`: mutmut 2 in a copy of the tree (mutants are written
# into source files, so the working tree -- and anything running from it -- never sees one),
# one file at a time with a fresh cache, each file's outcome stored with this tree's commit in
# tests/mutation_results.json, then the report tests/MUTATION.md (tests/mutation_report.py).
# Usage: tests/run_mutation.sh [FILE...]   (default: every file of [tool.mutmut] paths_to_mutate)
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${MUTATION_WORK:-$(mktemp -d /tmp/c2ftp-mutation.XXXXXX)}"
mkdir -p "$WORK"
# the sources and tests (+ the built native core and the shipped bundle), not data or runs
tar -C "$ROOT" --exclude=./.venv --exclude=./.git --exclude=./data --exclude=./runs --exclude=./models \
    --exclude=./demo_out --exclude=./benchmarks/baselines --exclude=./.mutmut-cache --exclude=./build --exclude=./dist -cf - . | tar -C "$WORK" -xf -
# import the copy: runtime/c2ftp_runtime is a package of its own; export/ under its package name
ln -sfn export "$WORK/c2ftp_export"
export PYTHONPATH="$WORK:$WORK/runtime" C2FTP_SHARED="${C2FTP_SHARED:-$ROOT/../shared}"
commit="$(git -C "$ROOT" rev-parse HEAD)"
# the mutated sources and their tests as committed? (the results and report this writes excluded)
[ -z "$(git -C "$ROOT" status --porcelain -- c2ftp export runtime tests mutmut_config.py \
        ':!tests/mutation_results.json' ':!tests/MUTATION.md')" ] || commit="$commit+uncommitted"
cd "$WORK"
if [ "$#" -gt 0 ]; then files="$*"; else
  files=$(python -c "import tomllib; print(tomllib.load(open('pyproject.toml','rb'))['tool']['mutmut']['paths_to_mutate'].replace(',', ' '))")
fi
for f in $files; do
  [ -f "$f" ] || { echo "no such file: $f (expected a path from the repository root)" >&2; exit 2; }
done
start=$(date +%s)
for f in $files; do
  echo "== $f ($(date +%T))" >&2
  rm -f .mutmut-cache
  # mutmut 2.5.1 can crash mid-file; a crash then costs that file only (its not-run mutants are
  # counted), and any mutant it left on disk is undone
  timeout 5400 mutmut run --paths-to-mutate "$f" --disable-mutation-types string,fstring >/dev/null 2>&1 || true
  find . -name "*.py.bak" | while read -r b; do cp "$b" "${b%.bak}"; rm "$b"; echo "restored ${b%.bak}" >&2; done
  python -m tests.mutation_report --record "$f" --commit "$commit" --root "$ROOT" || true
done
echo "mutmut took $(( ($(date +%s) - start) / 60 )) min in $WORK" >&2
python -m tests.mutation_report --root "$ROOT"
