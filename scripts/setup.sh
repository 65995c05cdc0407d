#!/usr/bin/env bash
# Set up the hasel workspace: .venv with ROS 2 Jazzy (PyPI wheels) and the
# project's pinned Python deps, hasel_interfaces built and installed into the
# venv, every hasel package installed in develop (editable) mode.
#
#   bash scripts/setup.sh          # idempotent; a warm run takes a few seconds
#
# Each step keeps a stamp (a hash of its inputs) in .venv/.hasel-stamps/ and is
# skipped when its inputs did not change. Delete .venv to start from scratch.
# Needs: python3.11 (with its headers), cmake, ninja, g++.
# Environment: HASEL_PYTHON (default python3.11) picks the interpreter.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$ROOT/.venv"
STAMPS="$VENV/.hasel-stamps"
BUILD="$VENV/build/hasel_interfaces"
BASE_PYTHON="${HASEL_PYTHON:-python3.11}"
# Python packages of the repo, in install order (those that exist are installed).
PACKAGES=(hasel_model hasel_ros hasel_driver hasel_control hasel_estimation hasel_sim
          hasel_bringup hasel_identification hasel_diagnosis hasel_batch)

STEP="start"
T0=$SECONDS
trap 'rc=$?; echo "" >&2; echo "setup.sh: FAILED in step: ${STEP} (exit code ${rc}). The workspace is NOT ready; fix the error above and re-run bash scripts/setup.sh" >&2; exit $rc' ERR
step() { STEP="$1"; echo "==> [setup] $1"; }
skip() { echo "    unchanged, skipped"; }

# hash_of FILE...: one sha256 over the names and contents of the given files.
hash_of() {
    local f
    for f in "$@"; do
        printf '%s\n' "${f#"$ROOT"/}"
        if [[ -f "$f" ]]; then sha256sum <"$f"; else echo missing; fi
    done | sha256sum | cut -d' ' -f1
}
stamp_is() { [[ -f "$STAMPS/$1" && "$(cat "$STAMPS/$1")" == "$2" ]]; }
stamp_set() { mkdir -p "$STAMPS"; printf '%s\n' "$2" >"$STAMPS/$1"; }
# A step drops its stamp before it starts, so a failed step is redone next time.
stamp_drop() { rm -f "$STAMPS/$1"; }

step "check tools (python3.11, cmake, ninja, g++)"
for tool in "$BASE_PYTHON" cmake ninja g++ sha256sum; do
    command -v "$tool" >/dev/null || { echo "setup.sh: '$tool' not found on PATH" >&2; false; }
done

mkdir -p "$VENV"
# Serialise concurrent setups in the same tree (several people run test.sh).
if command -v flock >/dev/null; then
    exec 9>"$VENV/.setup.lock"
    flock 9
fi

# Nothing to do? One hash over every input of every step below (this script, the
# requirements, the interface files, each package's setup files and the helper
# scripts) against the one a complete run left: equal means the workspace is as
# that run made it, and the whole setup is skipped (scripts/test.sh --fast).
ALL_INPUTS=("${BASH_SOURCE[0]}" "$ROOT"/requirements/*.txt "$ROOT"/scripts/*.py)
while IFS= read -r -d '' f; do ALL_INPUTS+=("$f"); done < <(
    find "$ROOT"/hasel_* -maxdepth 1 -type f \( -name setup.py -o -name setup.cfg \
         -o -name pyproject.toml -o -name package.xml -o -name CMakeLists.txt \) -print0 | sort -z)
while IFS= read -r -d '' f; do ALL_INPUTS+=("$f"); done < <(
    find "$ROOT/hasel_interfaces" -type f \( -name '*.msg' -o -name '*.srv' \) -print0 | sort -z)
# names of the installed data files (share/<pkg>/config, launch: linked file by file)
ALL_INPUTS+=("$ROOT"/hasel_*/config/* "$ROOT"/hasel_*/launch/*)
ALL_HASH="$( (hash_of "${ALL_INPUTS[@]}"; "$BASE_PYTHON" -c 'import sys; print(sys.version)') \
             | sha256sum | cut -d' ' -f1)"
if stamp_is all "$ALL_HASH" && [[ -x "$VENV/bin/python" ]]; then
    echo "==> [setup] nothing changed since the last complete setup: skipped ($((SECONDS - T0)) s)"
    exit 0
fi
stamp_drop all

step "virtual environment at .venv"
PY="$VENV/bin/python"
if [[ -x "$PY" ]] && "$PY" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null; then
    skip
else
    rm -rf "$STAMPS"
    "$BASE_PYTHON" -m venv "$VENV"
fi
PYVER="$("$PY" -c 'import sys; print(sys.version)')"
export PIP_DISABLE_PIP_VERSION_CHECK=1

step "install pinned requirements (requirements/ros.txt, requirements/python.txt)"
REQ_HASH="$(hash_of "$ROOT/requirements/ros.txt" "$ROOT/requirements/python.txt"; echo "$PYVER")"
REQ_HASH="$(echo "$REQ_HASH" | sha256sum | cut -d' ' -f1)"
if stamp_is requirements "$REQ_HASH"; then
    skip
else
    stamp_drop requirements
    "$PY" -m pip install --progress-bar off -q \
        -r "$ROOT/requirements/ros.txt" -r "$ROOT/requirements/python.txt"
    "$PY" -m pip check
    stamp_set requirements "$REQ_HASH"
fi

step "fix wheel build paths in .venv/share/*/cmake (ROS_ENV.md, fix A)"
"$PY" "$ROOT/scripts/fix_cmake_paths.py"

step "check rclpy imports"
AMENT_PREFIX_PATH="$VENV" "$PY" -c 'import rclpy, rclpy.executors; from std_srvs.srv import Trigger'

step "build and install hasel_interfaces (cmake + ninja)"
IFACE_FILES=()
while IFS= read -r -d '' f; do IFACE_FILES+=("$f"); done < <(
    find "$ROOT/hasel_interfaces" -type f \( -name '*.msg' -o -name '*.srv' -o -name '*.action' \
         -o -name 'CMakeLists.txt' -o -name 'package.xml' \) -print0 | sort -z)
IFACE_HASH="$( (hash_of "${IFACE_FILES[@]}"; echo "$REQ_HASH") | sha256sum | cut -d' ' -f1)"
if stamp_is interfaces "$IFACE_HASH" && "$PY" -c 'import hasel_interfaces.msg, hasel_interfaces.srv' 2>/dev/null; then
    skip
else
    stamp_drop interfaces
    rm -rf "$BUILD"
    mkdir -p "$BUILD"
    LOG="$VENV/build/hasel_interfaces.log"
    echo "    log: ${LOG#"$ROOT"/}"
    if ! (
        export AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" PATH="$VENV/bin:$PATH"
        set -x
        # (inside `if !` errexit is off: chain with && so any failure counts)
        cmake -S "$ROOT/hasel_interfaces" -B "$BUILD" -G Ninja \
            -DCMAKE_INSTALL_PREFIX="$VENV" -DPython3_EXECUTABLE="$PY" \
            -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release &&
        cmake --build "$BUILD" &&
        cmake --install "$BUILD"
    ) >"$LOG" 2>&1; then
        tail -n 40 "$LOG" >&2
        false
    fi
    "$PY" -c 'import hasel_interfaces.msg, hasel_interfaces.srv'
    stamp_set interfaces "$IFACE_HASH"
fi

step "install hasel packages in develop mode (pip install -e)"
# editable_mode=compat: a .pth puts each package folder on sys.path. The
# default (a meta-path finder) loses against the repo root on sys.path
# (python -m / -c from the repo root): the outer folder hasel_x/ would be
# imported as an empty namespace package instead of hasel_x/hasel_x/.
EDITABLE_MODE=compat
TO_INSTALL=()
declare -A PKG_HASH=()
for pkg in "${PACKAGES[@]}"; do
    dir="$ROOT/$pkg"
    [[ -f "$dir/setup.py" || -f "$dir/pyproject.toml" ]] || continue
    # Inputs of an editable install: metadata and entry points. (data_files are
    # symlinked by scripts/ament_link.py below, so config edits are live.)
    files=("$dir/setup.py" "$dir/setup.cfg" "$dir/pyproject.toml" "$dir/package.xml")
    h="$( (hash_of "${files[@]}"; echo "$REQ_HASH $EDITABLE_MODE") | sha256sum | cut -d' ' -f1)"
    PKG_HASH[$pkg]="$h"
    if stamp_is "pkg-$pkg" "$h"; then
        echo "    $pkg: unchanged"
    else
        echo "    $pkg: install"
        TO_INSTALL+=("$pkg")
    fi
done
if ((${#TO_INSTALL[@]})); then
    args=()
    for pkg in "${TO_INSTALL[@]}"; do args+=(-e "$ROOT/$pkg"); stamp_drop "pkg-$pkg"; done
    # --no-deps: third-party deps come pinned from requirements/python.txt.
    "$PY" -m pip install --progress-bar off -q --no-deps --no-build-isolation --use-pep517 \
        --config-settings editable_mode="$EDITABLE_MODE" "${args[@]}"
    for pkg in "${TO_INSTALL[@]}"; do stamp_set "pkg-$pkg" "${PKG_HASH[$pkg]}"; done
fi

step "ament layout of the ament_python packages in .venv (share/, lib/<pkg>/)"
pkg_dirs=()
for pkg in "${!PKG_HASH[@]}"; do pkg_dirs+=("$ROOT/$pkg"); done
"$PY" "$ROOT/scripts/ament_link.py" "${pkg_dirs[@]}"

step "check that every installed hasel package imports"
mods=()
for pkg in "${!PKG_HASH[@]}"; do mods+=("$pkg"); done
AMENT_PREFIX_PATH="$VENV" "$PY" - "${mods[@]}" <<'EOF'
import importlib, sys
for name in sys.argv[1:]:
    mod = importlib.import_module(name)
    if getattr(mod, "__file__", None) is None:  # an outer folder seen as namespace package
        sys.exit(f"{name} resolves to a namespace package {list(mod.__path__)}, not {name}/{name}/")
from hasel_interfaces.msg import StateEstimate  # noqa: F401
print("    ok: " + ", ".join(sorted(sys.argv[1:] + ["hasel_interfaces"])))
EOF

step "compile the fast-path and estimator kernels (numba cache)"
AMENT_PREFIX_PATH="$VENV" OPENBLAS_NUM_THREADS=1 "$PY" -c \
    'from hasel_model.fast import warm_up; print(f"    compiled or loaded in {warm_up():.1f} s")'
AMENT_PREFIX_PATH="$VENV" OPENBLAS_NUM_THREADS=1 "$PY" -c \
    'from hasel_estimation.compiled import warm_up; print(f"    estimator kernels compiled or loaded in {warm_up():.1f} s")'

STEP="done"
stamp_set all "$ALL_HASH"
echo "==> [setup] workspace ready in .venv ($((SECONDS - T0)) s)"
