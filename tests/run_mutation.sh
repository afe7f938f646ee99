#!/usr/bin/env bash
# `make mutation`: mutmut 2 in a copy of the tree (mutants are written into source files, so
# the working tree -- and anything running from it -- never sees one), then the report
# tests/MUTATION.md. Usage: tests/run_mutation.sh [WORKDIR]   (default: a fresh temp dir;
# an existing WORKDIR resumes from its .mutmut-cache).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${1:-$(mktemp -d /tmp/c2ftp-mutation.XXXXXX)}"
mkdir -p "$WORK"
# the sources and tests (+ the built native core and the shipped bundle), not data or runs
tar -C "$ROOT" --exclude=.venv --exclude=.git --exclude=data --exclude=runs --exclude=models \
    --exclude=demo_out --exclude=benchmarks/baselines --exclude=.mutmut-cache -cf - . | tar -C "$WORK" -xf -
# import the copy: runtime/c2ftp_runtime is a package of its own; export/ under its package name
ln -sfn export "$WORK/c2ftp_export"
export PYTHONPATH="$WORK:$WORK/runtime" C2FTP_SHARED="${C2FTP_SHARED:-$ROOT/../shared}"
cd "$WORK"
start=$(date +%s)
# one file per run: mutmut 2.5.1 can crash mid-file (pony "Attribute Mutant.line is
# required"); a crash then costs that file only, and any mutant it left on disk is undone
files=$(python -c "import tomllib; print(tomllib.load(open('pyproject.toml','rb'))['tool']['mutmut']['paths_to_mutate'].replace(',', ' '))")
for f in $files; do
  echo "== $f" >&2
  timeout 3600 mutmut run --paths-to-mutate "$f" --disable-mutation-types string,fstring >/dev/null 2>&1 || true
  find . -name "*.py.bak" | while read -r b; do cp "$b" "${b%.bak}"; rm "$b"; echo "restored ${b%.bak}" >&2; done
done
echo "mutmut took $(( ($(date +%s) - start) / 60 )) min in $WORK" >&2
rc=0
python -m tests.mutation_report > "$ROOT/tests/MUTATION.md.tmp" || rc=$?
mv "$ROOT/tests/MUTATION.md.tmp" "$ROOT/tests/MUTATION.md"
exit $rc
