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
# Environment: HASEL_TEST_WORKERS (default 1 = serial: the graph system tests are
#              timing-sensitive under CPU contention on 2 cores; 2 = xdist),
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

TIER=()
if ((FAST)); then TIER=(-m "not graph and not slow"); fi

WORKERS="${HASEL_TEST_WORKERS:-1}"
PAR=()
if [[ "$WORKERS" =~ ^[0-9]+$ ]] && ((WORKERS > 1)); then
    PAR=(-n "$WORKERS" --dist loadfile)
fi

echo "==> [test] pytest ${PAR[*]} ${TIER[*]} (per-test timeout ${HASEL_TEST_TIMEOUT:-180} s)"
set +e
"$ROOT/.venv/bin/python" -m pytest "${PAR[@]}" "${TIER[@]}" --timeout="${HASEL_TEST_TIMEOUT:-180}" \
    "${TARGETS[@]}" "$@"
rc=$?
set -e
if ((rc == 5)); then
    echo "test.sh: FAILED: pytest collected no tests (exit code 5); a test run must run tests" >&2
    exit 1
fi
if ((rc != 0)); then
    echo "test.sh: FAILED: pytest exit code $rc" >&2
fi
exit "$rc"
