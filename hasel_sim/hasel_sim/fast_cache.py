"""Whether hasel_model's compiled fast path is in numba's cache yet. Imports no ROS.

The fast path (``hasel_model.fast``, ``@njit(cache=True)``) compiles once per install:
about 40 s on a busy 2-core machine, then numba loads it from its cache in about a
second. ``scripts/setup.sh`` compiles it for the workspace; a fresh ``colcon build``
does not, so the first sim started from that install compiles it, and says so first
(:data:`COMPILING_TEXT`) rather than sit silent for 40 s (docs/ros.md, "Build").

numba keeps the cache beside the sources (``fast/__pycache__``) when that folder is
writable, under ``NUMBA_CACHE_DIR`` when set; an index file ``kernel.<function>-<line>
.py<ver>.nbi`` per compiled function of ``kernel.py``.
"""
from __future__ import annotations

import os
from pathlib import Path

__all__ = ["COMPILING_TEXT", "fast_path_cached"]

COMPILING_TEXT = ("compiling hasel_model's fast path (numba), about 40 s, once: later starts "
                  "load it from numba's cache")


def fast_path_cached(fast_dir: Path | None = None, env=None) -> bool:
    """True when an index of the compiled ``kernel.py`` of ``fast_dir`` (default:
    ``hasel_model.fast``) is in numba's in-tree cache or under ``NUMBA_CACHE_DIR``."""
    env = os.environ if env is None else env
    if fast_dir is None:
        import hasel_model.fast as fast
        fast_dir = Path(fast.__file__).resolve().parent
    if any((fast_dir / "__pycache__").glob("kernel.*.nbi")):
        return True
    user = env.get("NUMBA_CACHE_DIR", "")
    return bool(user) and Path(user).is_dir() and any(Path(user).rglob("kernel.*.nbi"))
