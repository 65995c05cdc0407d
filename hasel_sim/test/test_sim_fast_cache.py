"""The sim says it compiles the fast path only when numba's cache lacks it (issue 27)."""
from __future__ import annotations

from hasel_sim.fast_cache import COMPILING_TEXT, fast_path_cached


def test_fast_path_cached_reads_numbas_in_tree_cache(tmp_path):
    fast = tmp_path / "fast"
    (fast / "__pycache__").mkdir(parents=True)
    assert not fast_path_cached(fast, env={})
    (fast / "__pycache__" / "elements.creep-34.py311.nbi").write_bytes(b"")   # another module
    assert not fast_path_cached(fast, env={})
    (fast / "__pycache__" / "kernel._factor-414.py311.nbi").write_bytes(b"")
    assert fast_path_cached(fast, env={})


def test_fast_path_cached_reads_numba_cache_dir(tmp_path):
    fast, cache = tmp_path / "fast", tmp_path / "numba_cache"
    fast.mkdir()
    assert not fast_path_cached(fast, env={"NUMBA_CACHE_DIR": str(cache)})     # not made yet
    deep = cache / "site-packages" / "hasel_model" / "fast"
    deep.mkdir(parents=True)
    (deep / "kernel._step-100.py311.nbi").write_bytes(b"")
    assert fast_path_cached(fast, env={"NUMBA_CACHE_DIR": str(cache)})
    assert not fast_path_cached(fast, env={})


def test_the_workspace_has_it_compiled_and_the_text_says_once():
    # scripts/setup.sh compiles the fast path (its last step) into the in-tree cache
    assert fast_path_cached()
    assert "40 s" in COMPILING_TEXT and "once" in COMPILING_TEXT
