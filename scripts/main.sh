#!/usr/bin/env bash
# Set up the workspace (scripts/setup.sh), then run the main job
# (hasel_bringup.main_job): the sim plays a drawn actuator with a hidden effect
# (default charge retention), an open-loop identification run and a closed-loop run
# (EKF + IDA-PBC, three setpoints, d_u and d_a) are recorded to bags, then
# hasel-identify and hasel-diagnose find out what the nominal model gets wrong;
# out/main_<date>_<time>/report.md shows it beside the truth.
# Arguments are passed on to the main job (--help lists them; e.g. --effect none).
# Exit status: the main job's (0 ok; 1 actuator outside its band at the end,
# identification not converged or diagnosis not run; 2 a graph run failed).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"

bash scripts/setup.sh

export AMENT_PREFIX_PATH="$ROOT/.venv"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export MPLBACKEND="${MPLBACKEND:-Agg}"
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"

if "$ROOT/.venv/bin/python" -c 'import importlib.util, sys; sys.exit(importlib.util.find_spec("hasel_bringup.main_job") is None)' 2>/dev/null; then
    echo "==> [main] python -m hasel_bringup.main_job $*"
    exec "$ROOT/.venv/bin/python" -m hasel_bringup.main_job "$@"
fi
echo "main.sh: the main job (hasel_bringup.main_job) is not implemented yet; the workspace is set up, nothing else was run" >&2
exit 1
