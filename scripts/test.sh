#!/usr/bin/env bash
# Set up the workspace (scripts/setup.sh), then run every test: tests/ and
# each package's test/ folder, with the venv's Python.
#
#   bash scripts/test.sh                 # everything
#   bash scripts/test.sh -k roundtrip    # extra arguments go to pytest
#   bash scripts/test.sh tests/test_interfaces_roundtrip.py   # only these paths
#   bash scripts/test.sh --fast          # the core tier: -m "not graph and not slow"
#
# Tiers (markers, see conftest.py): `graph` tests start ROS 2 processes, `slow`
# core tests take more than ~10 s. --fast skips both. ruff and mypy
# (scripts/lint.sh) run before the tests in either case.
#
# Two pytest runs (issue 28): the tests that are not `graph` on HASEL_TEST_WORKERS
# xdist workers (--dist loadfile: a file's tests stay on one worker), then the
# `graph` tests serially (timing-sensitive under CPU contention on 2 cores: never
# two at once). Both count in the exit code; each prints its own summary, and a
# closing line gives both. --fast has no graph part. Arguments with -m or -n
# (your own tier or parallelism) make it one plain pytest run.
#
# Environment: HASEL_TEST_WORKERS (default 2: the non-graph part on 2 xdist workers;
#              1 = everything in one serial run, as before issue 28),
#              HASEL_TEST_TIMEOUT (per-test timeout in s, default 180).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

FAST=0
ARGS=()
for a in "$@"; do
    if [[ "$a" == "--fast" ]]; then FAST=1; else ARGS+=("$a"); fi
done
set -- "${ARGS[@]+"${ARGS[@]}"}"

bash scripts/setup.sh
bash scripts/lint.sh

echo "==> [test] collecting test folders"
TARGETS=()
[[ -d tests ]] && TARGETS+=(tests)
for d in hasel_*/test; do [[ -d "$d" ]] && TARGETS+=("$d"); done
# Paths among the arguments replace the default folders (bash scripts/test.sh tests/test_x.py).
for a in "$@"; do [[ -e "${a%%::*}" ]] && { TARGETS=(); break; }; done
echo "    ${TARGETS[*]:-(from arguments)}"
# pytest imports test files by basename (prepend mode, see pytest.ini).
DUPES=""
if ((${#TARGETS[@]})); then
    DUPES="$(find "${TARGETS[@]}" -name 'test_*.py' -printf '%f\n' | sort | uniq -d)"
fi
if [[ -n "$DUPES" ]]; then
    echo "test.sh: FAILED: test file names must be unique across test folders; rename:" >&2
    for f in $DUPES; do find "${TARGETS[@]}" -name "$f" >&2; done
    exit 1
fi

LOGDIR="$(mktemp -d "${TMPDIR:-/tmp}/hasel-test-rosl.XXXXXX")"
trap 'rm -rf "$LOGDIR"' EXIT
export ROS_LOG_DIR="$LOGDIR"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unset ROS_STATIC_PEERS
export AMENT_PREFIX_PATH="$ROOT/.venv"
export MPLBACKEND=Agg
# small-matrix linear algebra: BLAS threads only contend on a 2-core machine
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
export PYTHONDONTWRITEBYTECODE=1

WORKERS="${HASEL_TEST_WORKERS:-2}"
[[ "$WORKERS" =~ ^[0-9]+$ ]] || WORKERS=1
OWN=0   # the caller chose a tier (-m) or the parallelism (-n): one plain run
for a in "$@"; do
    case "$a" in -m|-m*|-n|-n*|--numprocesses*|--dist*) OWN=1 ;; esac
done
PYTEST=("$ROOT/.venv/bin/python" -m pytest --timeout="${HASEL_TEST_TIMEOUT:-180}")

# One pytest run: "$1" is a label, the rest its arguments; output shown and kept (for
# the closing summary). Sets RC and LAST (the run's closing summary line).
run_part() {
    local label="$1"; shift
    local log="$LOGDIR/pytest-$label.log"
    echo "==> [test] $label: pytest $*"
    set +e
    "${PYTEST[@]}" "$@" 2>&1 | tee "$log"
    RC=${PIPESTATUS[0]}
    set -e
    LAST="$(grep -E '^=+ .* in [0-9.]+s' "$log" | tail -n 1 || true)"
    LAST="${LAST:-(no summary line; exit code $RC)}"
}

echo "==> [test] per-test timeout ${HASEL_TEST_TIMEOUT:-180} s"
declare -A RCS=() SUMS=()
PARTS=()
if ((OWN)); then
    run_part all "${TARGETS[@]}" "$@"; PARTS+=(all); RCS[all]=$RC; SUMS[all]=$LAST
else
    PAR=()
    ((WORKERS > 1)) && PAR=(-n "$WORKERS" --dist loadfile)
    if ((FAST)); then
        run_part fast "${PAR[@]}" -m "not graph and not slow" "${TARGETS[@]}" "$@"
        PARTS+=(fast); RCS[fast]=$RC; SUMS[fast]=$LAST
    elif ((WORKERS > 1)); then
        run_part not-graph "${PAR[@]}" -m "not graph" "${TARGETS[@]}" "$@"
        PARTS+=(not-graph); RCS[not-graph]=$RC; SUMS[not-graph]=$LAST
        run_part graph -m graph "${TARGETS[@]}" "$@"
        PARTS+=(graph); RCS[graph]=$RC; SUMS[graph]=$LAST
    else
        run_part all "${TARGETS[@]}" "$@"; PARTS+=(all); RCS[all]=$RC; SUMS[all]=$LAST
    fi
fi

# exit code: 0 when every part passed or collected nothing (exit 5) and at least one
# part ran tests; a part's failure (1-4) is the exit code; no tests at all is a failure.
rc=0
ran=0
for p in "${PARTS[@]}"; do
    r=${RCS[$p]}
    if ((r == 0)); then ran=1
    elif ((r != 5)) && ((rc == 0)); then rc=$r
    fi
done
echo "==> [test] summary"
for p in "${PARTS[@]}"; do
    echo "    $p (exit ${RCS[$p]}): ${SUMS[$p]}"
done
if ((rc == 0 && ran == 0)); then
    echo "test.sh: FAILED: pytest collected no tests (exit code 5); a test run must run tests" >&2
    exit 1
fi
if ((rc != 0)); then
    echo "test.sh: FAILED: pytest exit code $rc" >&2
fi
exit "$rc"
