#!/usr/bin/env bash
# Style and type checks with the workspace's pinned tools (run scripts/setup.sh first):
# ruff over the whole tree, mypy over the pure cores (the packages' Python minus their
# ROS nodes). Configuration: the root pyproject.toml. scripts/test.sh runs this first.
#
#   bash scripts/lint.sh              # ruff + mypy
#   bash scripts/lint.sh --mypy-only  # (the pre-commit hook)
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
BIN="$ROOT/.venv/bin"

if [[ "${1:-}" != "--mypy-only" ]]; then
    echo "==> [lint] ruff check (pyproject.toml [tool.ruff])"
    "$BIN/ruff" check "$ROOT"
fi

# The pure cores (no rclpy: model, controller, estimator, identification, diagnosis,
# and the sim's and the batch's cores); their nodes/ are excluded in pyproject.toml
# [tool.mypy]: thin rclpy wiring.
CORES=()
for pkg in hasel_model hasel_control hasel_estimation hasel_identification hasel_diagnosis \
           hasel_sim hasel_batch; do
    [[ -f "$pkg/$pkg/__init__.py" ]] && CORES+=("$pkg/$pkg")
done
echo "==> [lint] mypy (pyproject.toml [tool.mypy]): ${CORES[*]}"
"$BIN/mypy" --cache-dir "$ROOT/.venv/.mypy_cache" "${CORES[@]}"
