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
#: the fits' step schedule (issue 28, docs/diagnosis.md "Where a rich record's time
#: goes"): a change of the command above JUMP_FRACTION of its largest |U| is a jump, after
#: which a step spans at most 1/5 of the time since it; a smoothly varying input (a chirp)
#: is read between its samples, 5 native samples per step. Against the native schedule
#: (native rate for 100 ms after every change) on a 60 s rich record: 3.2x fewer kernel
#: CPU, tip within 2.5 um (8.6 um with K_b x3, b / 3); on the tests' APRBS steps within
#: 1.7 um. The noise is 20 um.
JUMP_FRACTION = 0.05
#: relative tolerance of the full (inertial) path's runs (a tip load's fit): on a 60 s
#: rich record with a 5 g tip load 2.2 um max (0.6 um RMS) from rtol 1e-8, against 0.5 um
#: at the fast path's 1e-6 default, in half the steps and CPU (docs/diagnosis.md).
INERTIAL_RTOL = 1e-5
GRADED = {"vary_samples": 5, "grade": 5}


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
        self._ext = ext
        self._fast = FastSimulator(params, ext)
        self._inertial: FastSimulator | None = None

    def rest(self) -> np.ndarray:
        return self._fast.rest()

    def run(self, dt_s: float, u_native, k: int = 1, fine_intervals: int = 5,
            states: bool = False, jump_v: float | None = None):
        """Tip at t = j dt_s, j = 0..N-1, from k (N-1) zero-order-hold voltage samples
        (see :meth:`hasel_model.fast.FastSimulator.quasistatic`); with ``states`` also
        the (N, 5, n) states (rows ``hasel_model.fast.STATE_ROWS``). ``jump_v``: the
        graded step schedule (changes above it are jumps; :data:`GRADED`), default the
        native one. Bad input raises ``hasel_model.InputError`` (a ValueError)."""
        if jump_v is None:
            run = self._fast.quasistatic(dt_s, u_native, k=k, fine_intervals=fine_intervals)
        else:
            run = self._fast.quasistatic(dt_s, u_native, k=k, jump_v=jump_v, **GRADED)
        return (run.tip_m, run.states) if states else run.tip_m

    def run_full(self, t_s, t_native, u_native, steps=None):
        """Tip at the times ``t_s`` from the full fast path, the inertia kept
        (:meth:`hasel_model.fast.FastSimulator.simulate`), zero-order-hold voltage samples
        ``u_native`` at ``t_native``; ``steps``: the step times of an earlier run to replay
        without error control (smooth in the parameters). Returns (tip, step times)."""
        if self._inertial is None:
            self._inertial = FastSimulator(self.params, self._ext, rtol=INERTIAL_RTOL)
        run = self._inertial.simulate(t_s, (t_native, u_native), steps=steps)
        return run.tip_m, run.step_times_s
