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

# The pure cores: every hasel package's Python except its nodes/ (excluded in
# pyproject.toml [tool.mypy]), which are thin rclpy wiring.
CORES=()
for d in hasel_*/hasel_*; do
    [[ -f "$d/__init__.py" ]] && CORES+=("$d")
done
echo "==> [lint] mypy (pyproject.toml [tool.mypy]): ${CORES[*]}"
"$BIN/mypy" --cache-dir "$ROOT/.venv/.mypy_cache" "${CORES[@]}"
