"""Shared machinery of the signal-chain stages (pure functions of sample sequences)."""
from __future__ import annotations

import numpy as np

from .spec import ParamSpec, check_params


class SignalStage:
    """A stage of the input (voltage) or output (tip) chain; not a PH element.

    Subclasses set ``name``, ``kind`` ("input" or "output"), ``PARAMS`` and
    implement :meth:`apply` on uniformly sampled sequences.
    """

    name = "stage"
    kind = "input"
    PARAMS: tuple[ParamSpec, ...] = ()

    def __init__(self, **params):
        self.params = check_params(self.name, self.PARAMS, params)

    @staticmethod
    def _check(t_s, values):
        t = np.asarray(t_s, dtype=float)
        v = np.asarray(values, dtype=float)
        if t.ndim != 1 or v.shape != t.shape or t.size < 2:
            raise ValueError(f"t_s and values must be 1-D of equal length >= 2, got "
                             f"{t.shape} and {v.shape}")
        dt = np.diff(t)
        if np.any(dt <= 0) or np.ptp(dt) > 1e-6 * dt.mean() + 1e-12:
            raise ValueError("signal stages need uniformly sampled, increasing times")
        return t, v, float(dt.mean())

    def apply(self, t_s, values):
        raise NotImplementedError

    def describe(self):
        body = ", ".join(f"{k}={v:.3g}" for k, v in self.params.items())
        return f"{self.name}({body})"
