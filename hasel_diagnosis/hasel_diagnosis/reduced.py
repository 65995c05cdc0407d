"""The diagnosis' simulator: hasel_model's fast path, quasi-static, on the fit grid.

A diagnosis fits the baseline and every candidate, each by least squares with
tens of simulations of up to 60 s, on a coarse grid (default 20 ms). It runs
:meth:`hasel_model.fast.FastSimulator.quasistatic`: the same compiled model as
the sim node and identification (charge at its circuit's node voltage, l_p on
the invariant curve, the catalogue's PH elements through the kernel's element
slots), with the inertial mode (b/M ~ 5.7e3 1/s, invisible at a 20 ms grid) also
eliminated, by fixed-step RK4 (smooth in the parameters, as least_squares'
finite differences need). The physics lives in hasel_model only; this module
maps the catalogue's names onto the kernel's slots.
"""
from __future__ import annotations

import numpy as np

from hasel_model import HaselParameters
from hasel_model.fast import ELEMENT_SLOTS, FastSimulator

#: element-parameter slots of the kernel ("element.param"), as the catalogue names them.
EXT = ELEMENT_SLOTS


class ReducedSimulator:
    """Quasi-static fast-path simulation of base parameters plus element slots.

    Parameters
    ----------
    params : HaselParameters
    ext : dict, optional
        ``{"element.param": value}`` for the PH elements switched on.
    """

    def __init__(self, params: HaselParameters, ext: dict | None = None):
        self.params = params
        self._fast = FastSimulator(params, ext)

    def rest(self) -> np.ndarray:
        return self._fast.rest()

    def run(self, dt_s: float, u_native, k: int = 1, fine_intervals: int = 5,
            states: bool = False):
        """Tip at t = j dt_s, j = 0..N-1, from k (N-1) zero-order-hold voltage samples
        (see :meth:`hasel_model.fast.FastSimulator.quasistatic`); with ``states`` also
        the (N, 5, n) states (rows ``hasel_model.fast.STATE_ROWS``). Bad input raises
        ``hasel_model.InputError`` (a ValueError)."""
        run = self._fast.quasistatic(dt_s, u_native, k=k, fine_intervals=fine_intervals)
        return (run.tip_m, run.states) if states else run.tip_m

    def run_full(self, t_s, t_native, u_native, steps=None):
        """Tip at the times ``t_s`` from the full fast path, the inertia kept
        (:meth:`hasel_model.fast.FastSimulator.simulate`), zero-order-hold voltage samples
        ``u_native`` at ``t_native``; ``steps``: the step times of an earlier run to replay
        without error control (smooth in the parameters). Returns (tip, step times)."""
        run = self._fast.simulate(t_s, (t_native, u_native), steps=steps)
        return run.tip_m, run.step_times_s
