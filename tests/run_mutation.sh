#!/usr/bin/env bash
# `make mutation [FILES="a.py b.py"]`: mutmut 3 in a copy of the tree (mutants are written into
# the copy, so the working tree -- and anything running from it -- never sees one), one file at
# a time: the file's tests (tests/mutation_tests.py) run once to record which of them execute
# which function, then each mutant runs only those, in a forked process. Each file's outcome is
# stored with this tree's commit in tests/mutation_results.json, then the report
# tests/MUTATION.md (tests/mutation_report.py).
# Usage: tests/run_mutation.sh [FILE...]   (default: every file of [tool.mutmut] source_paths)
# MUTATION_JOBS: mutants in parallel (default 2); MUTATION_WORK: the copy's directory. Runs in
# two directories at once share the results: their writes take a lock on tests/ (flock).
# MUTATION_RESUME=1 (with MUTATION_WORK and one FILE): go on with the run of that file that
# stopped in MUTATION_WORK (the 90-minute cap, or killed): the same copy and commit, mutants with a
# result kept, the rest run. Only the last file of a run can be resumed (each file starts afresh):
# run a long file on its own.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
export C2FTP_SHARED="${C2FTP_SHARED:-$ROOT/../shared}"  # the real data the tests read, in the copy too

mutate() {  # one file, in the copy: configure, run mutmut (the results already in mutants/ kept), record
  cp pyproject.repo.toml pyproject.toml
  python -m tests.mutation_report --configure pyproject.toml "$1"
  # a crash of mutmut costs that file only: what its .meta holds is recorded (mutants not run
  # are counted as such; none run at all keeps the file's last result)
  timeout 5400 mutmut run --max-children "${MUTATION_JOBS:-2}" >>mutmut.log 2>&1 \
    || echo "mutmut exited $? on $1 (see $WORK/mutmut.log)" >&2
  flock "$ROOT/tests" python -m tests.mutation_report --record --commit "$commit" --root "$ROOT" "$1" || true
}

report() {  # the copy's own pyproject back, then tests/MUTATION.md from every file's last result
  cp pyproject.repo.toml pyproject.toml
  flock "$ROOT/tests" python -m tests.mutation_report --root "$ROOT"
}

if [ -n "${MUTATION_RESUME:-}" ]; then
  [ "$#" -eq 1 ] && [ -n "${MUTATION_WORK:-}" ] || {
    echo "MUTATION_RESUME needs MUTATION_WORK (the stopped run's copy) and one FILE, got: $*" >&2; exit 2; }
  WORK="$MUTATION_WORK"
  [ "$(cat "$WORK/.mutation_file" 2>/dev/null)" = "$1" ] && [ -d "$WORK/mutants" ] || {
    echo "no stopped run of $1 in $WORK (it holds: $(cat "$WORK/.mutation_file" 2>/dev/null || echo nothing))" >&2; exit 2; }
  commit="$(cat "$WORK/.mutation_commit")"
  cd "$WORK"
  echo "== $1: resuming the run at $commit in $WORK ($(date +%T))" >&2
  mutate "$1"
  report
  exit 0
fi
WORK="${MUTATION_WORK:-$(mktemp -d /tmp/c2ftp-mutation.XXXXXX)}"
rm -rf "$WORK" && mkdir -p "$WORK"  # a fresh copy every run
# the sources and tests (+ the built native core and the shipped bundle), not data or runs
tar -C "$ROOT" --exclude=./.venv --exclude=./.git --exclude=./data --exclude=./runs --exclude=./models \
    --exclude=./demo_out --exclude=./mutants --exclude=./build --exclude=./dist -cf - . | tar -C "$WORK" -xf -
commit="$(git -C "$ROOT" rev-parse HEAD)"
# the mutated sources and their tests as committed? (the results and report this writes excluded)
[ -z "$(git -C "$ROOT" status --porcelain -- c2ftp export runtime tests pyproject.toml \
        ':!tests/mutation_results.json' ':!tests/MUTATION.md')" ] || commit="$commit+uncommitted"
cd "$WORK"
if [ "$#" -gt 0 ]; then files="$*"; else
  files=$(python -c "import tomllib; print(' '.join(tomllib.load(open('pyproject.toml','rb'))['tool']['mutmut']['source_paths']))")
fi
for f in $files; do
  [ -f "$f" ] || { echo "no such file: $f (expected a path from the repository root)" >&2; exit 2; }
done
# mutmut 3 imports the mutants by module name from the copy's root (mutants/): the runtime
# package and export/ move there under their import names; links keep their repository paths
mv runtime/c2ftp_runtime c2ftp_runtime && ln -s ../c2ftp_runtime runtime/c2ftp_runtime
rm -rf c2ftp_export && mv export c2ftp_export && ln -s c2ftp_export export
cp pyproject.toml pyproject.repo.toml
start=$(date +%s)
for f in $files; do
  echo "== $f ($(date +%T))" >&2
  rm -rf mutants mutmut.log
  echo "$f" >.mutation_file && echo "$commit" >.mutation_commit  # what MUTATION_RESUME goes on with
  mutate "$f"
done
echo "mutmut took $(( ($(date +%s) - start) / 60 )) min in $WORK" >&2
report
