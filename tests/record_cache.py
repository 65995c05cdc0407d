"""An on-disk cache of generated test records (issue 28: records made once, then reused).

``cached(generate, *args, **kwargs)`` returns ``generate(*args, **kwargs)``, stored under the
folder named by the environment variable ``HASEL_RECORD_CACHE`` (tests/conftest.py sets it
to pytest's cache folder, ``.pytest_cache/d/hasel_records``, shared by the xdist workers).
Without the variable (a benchmark, a plain script) it only calls the generator.

The key is a SHA-256 of the generator's name, its arguments (HaselParameters by their
values) and the source text of the generator's module and of hasel_model (the truth's
geometry and parameter table come from there), with numpy's and scipy's versions: a change
to any of them makes a new record; nothing stale is read. Files are written atomically
(a temporary file, then os.replace), so parallel workers never read half a file. What a
generator makes is not changed: the cache stores and returns its dict as it was.
"""
from __future__ import annotations

import functools
import hashlib
import inspect
import os
import pickle
import tempfile
from pathlib import Path

import numpy as np
import scipy

ROOT = Path(__file__).resolve().parents[1]
ENV = "HASEL_RECORD_CACHE"


@functools.cache
def _source_hash(module_file: str) -> str:
    h = hashlib.sha256()
    files = [Path(module_file), *sorted((ROOT / "hasel_model" / "hasel_model").rglob("*.py"))]
    for p in files:
        h.update(str(p.relative_to(ROOT)).encode())
        h.update(p.read_bytes())
    h.update(f"numpy {np.__version__} scipy {scipy.__version__}".encode())
    return h.hexdigest()


def _plain(x):
    """A deterministic, hashable text form of an argument."""
    if hasattr(x, "values") and type(x).__name__ == "HaselParameters":
        return ("HaselParameters", _plain(dict(x.values)))
    if isinstance(x, dict):
        return tuple(sorted((str(k), _plain(v)) for k, v in x.items()))
    if isinstance(x, list | tuple):
        return tuple(_plain(v) for v in x)
    if isinstance(x, np.ndarray | np.generic):
        return ("array", np.asarray(x).dtype.str, np.asarray(x).shape, np.asarray(x).tobytes().hex())
    if x is None or isinstance(x, bool | int | float | str):
        return repr(x)
    raise TypeError(f"record_cache: cannot key an argument of type {type(x).__name__}")


def key(fn, *args, **kwargs) -> str:
    src = inspect.getsourcefile(fn)
    if src is None:
        raise TypeError(f"record_cache: {fn!r} has no source file")
    text = repr((fn.__module__, fn.__qualname__, _plain(args), _plain(kwargs), _source_hash(src)))
    return hashlib.sha256(text.encode()).hexdigest()


def cached(fn, *args, **kwargs):
    folder = os.environ.get(ENV)
    if not folder:
        return fn(*args, **kwargs)
    path = Path(folder) / f"{fn.__qualname__}-{key(fn, *args, **kwargs)[:32]}.pkl"
    if path.is_file():
        try:
            with open(path, "rb") as fh:
                return pickle.load(fh)
        except (OSError, EOFError, pickle.UnpicklingError):
            pass                                    # unreadable: make it again
    out = fn(*args, **kwargs)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "wb") as fh:
        pickle.dump(out, fh, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)
    return out
