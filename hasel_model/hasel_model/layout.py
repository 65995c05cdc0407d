"""State layout: named blocks of the state vector, in the paper's order first."""
from __future__ import annotations

import numpy as np

from .errors import StateError

BASE_BLOCKS = ("theta", "l_p", "p", "phi", "Q")
BASE_UNITS = {"theta": "rad", "l_p": "m", "p": "N*m*s", "phi": "Wb", "Q": "C"}


class StateLayout:
    """Maps block names to slices of the flat state vector.

    The base blocks are the family's (curling: ``theta, l_p, p, phi, Q``, each of
    length n, the paper's order); extensions append their own blocks after them.
    """

    def __init__(self, n: int, extra_blocks=(), base_blocks=BASE_BLOCKS):
        self.n = n
        self.blocks: list[tuple[str, int]] = [(b, n) for b in base_blocks]
        for name, size in extra_blocks:
            if name in dict(self.blocks):
                raise StateError(f"state block {name!r} is defined twice")
            self.blocks.append((name, int(size)))
        self.slices: dict[str, slice] = {}
        i = 0
        for name, size in self.blocks:
            self.slices[name] = slice(i, i + size)
            i += size
        self.size = i

    def index(self, block: str, k=None) -> np.ndarray:
        """Flat indices of a block (or of element k of it)."""
        s = self.slices[block]
        idx = np.arange(s.start, s.stop)
        return idx if k is None else idx[k]

    def split(self, x: np.ndarray) -> dict:
        """Views of the blocks of x (shape (size,) or (..., size))."""
        return {name: x[..., s] for name, s in self.slices.items()}

    def join(self, parts: dict) -> np.ndarray:
        """Inverse of :meth:`split`; missing blocks are zero."""
        x = np.zeros(self.size)
        for name, s in self.slices.items():
            if name in parts:
                x[s] = parts[name]
        return x

    def check(self, x, what: str = "state") -> np.ndarray:
        """Validate shape and finiteness; returns x as a float array."""
        try:
            arr = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as exc:
            raise StateError(f"{what} must be a numeric array of length {self.size}") from exc
        if arr.shape != (self.size,):
            raise StateError(f"{what} must have shape ({self.size},) = blocks "
                             f"{[b for b, _ in self.blocks]} x n={self.n}; got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            bad = [name for name, s in self.slices.items() if not np.all(np.isfinite(arr[s]))]
            raise StateError(f"{what} has non-finite entries in block(s) {bad}")
        return arr

    def names(self) -> list[str]:
        """Human-readable name of every state entry, e.g. 'theta[0]'."""
        return [f"{b}[{k}]" for b, size in self.blocks for k in range(size)]
