"""The Peano family's fast path: :class:`PeanoFastSimulator`, the same call contract
as :class:`hasel_model.fast.FastSimulator` (``simulate(t_s, voltage)`` -> a run
whose ``tip_m`` is the measured output, here the load's displacement in m).

The Peano stack has no nanosecond mode to eliminate (r C is 5 ms at rest and
0.3 s fully zipped), so the full state (q, p, Q) is integrated: fixed-step
TR-BDF2 (L-stable, second order) compiled by numba, with steps of at most
``h_max_s`` between consecutive output times and input knots.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConvergenceError, InputError
from ..fast.arrays import ELEMENT_SLOTS, element_array
from ..fast.simulator import _knots
from . import kernel
from .geometry import PeanoGeometry
from .parameters import PeanoParameters

STATE_ROWS = kernel.STATE_ROWS
#: default largest step: the limit barrier's mode (sqrt(k_lim/m) ~ 770 1/s) over 2; at 1 ms the
#: bounce on the lower limit after a release is 2-4 um off a tight reference
DEFAULT_H_MAX_S = 5e-4
#: element slots the Peano kernel reads (the shared names); mechanical ones act on q:
#: creep K_c (N/m) and tau_c (s), friction F_c (N) and omega_s (m/s), tip_load m_L (kg)
PEANO_SLOTS = ELEMENT_SLOTS


@dataclass
class PeanoRun:
    """Samples of a Peano fast-path run.

    Attributes
    ----------
    t_s : (N,) times, s
    states : (N, 5) rows ``STATE_ROWS``
    tip_m : (N,) displacement of the load from the loaded rest, m
    stats : dict (steps)
    """

    t_s: np.ndarray
    states: np.ndarray
    tip_m: np.ndarray
    stats: dict = field(default_factory=dict)
    knots: tuple | None = field(default=None, repr=False)

    def row(self, name: str) -> np.ndarray:
        return self.states[:, STATE_ROWS.index(name)]


def param_array(params: PeanoParameters, geometry: PeanoGeometry) -> np.ndarray:
    """The kernel's parameter row (kernel.PARAM_ROWS)."""
    p, g = params, geometry
    rows = {"m": p.m, "g": p.g, "k": p.k, "b": p.b, "r": p.r, "k_lim": p.k_lim, "q_max": g.q_max,
            "C_slope": g.N * g.c_z, "C_rest": p.C_0, "x_scale": g.x_scale,
            "x_q0": g.x_q0, "L_e": p.L_e}
    return np.array([float(rows[k]) for k in kernel.PARAM_ROWS])


class PeanoFastSimulator:
    """Compiled simulation of a Peano stack (with the shared element slots).

    Parameters
    ----------
    params : PeanoParameters
    elements : dict, optional
        ``{"element.param": value}`` of the kernel slots (``PEANO_SLOTS``).
    h_max_s : float
        Largest step, s.
    """

    def __init__(self, params: PeanoParameters, elements: dict | None = None,
                 h_max_s: float = DEFAULT_H_MAX_S, knots: int = 2001):
        if not isinstance(params, PeanoParameters):
            raise TypeError(f"params must be PeanoParameters, got {type(params).__name__}")
        if not (np.isfinite(h_max_s) and h_max_s > 0):
            raise InputError(f"h_max_s must be a positive number of seconds, got {h_max_s!r}")
        self.params = params
        self.n = 1
        self.elements = dict(elements or {})
        self.E = element_array(self.elements)
        self.geometry = PeanoGeometry(params)
        self.P = param_array(params, self.geometry)
        self.T = np.ascontiguousarray(np.stack(self.geometry.table(knots)))
        self.h_max_s = float(h_max_s)
        self.m_total = params.m + float(self.elements.get("tip_load.m_L", 0.0))
        self.q_rest = -self.m_total * params.g / (params.k + params.k_lim)
        self.scale = np.array([1e-3, self.m_total * 1e-2, 1e-6, 1e-6, 1e-3])
        self._dx = np.empty(kernel.S)

    def rest(self) -> np.ndarray:
        x = np.zeros(kernel.S)
        x[0] = self.q_rest
        return x

    def check_state(self, x) -> np.ndarray:
        a = np.asarray(x, dtype=float)
        if a.shape != (kernel.S,) or not np.all(np.isfinite(a)):
            raise InputError(f"a Peano fast state is a finite array of shape ({kernel.S},) = rows "
                             f"{list(STATE_ROWS)}, got shape {a.shape}")
        return a

    def tip_m(self, x) -> float:
        return float(x[0] - self.q_rest)

    def derivative(self, x, voltage_v: float, d_u: float = 0.0):
        """(x_dot, capacitor voltage V)."""
        V = kernel.rhs(self.check_state(x), float(voltage_v), float(d_u), self.P, self.E, self.T,
                       self._dx)
        return self._dx.copy(), V

    def current_a(self, x, voltage_v: float) -> float:
        """y = V_node / r, the PH output (power-conjugate to U), A."""
        x = self.check_state(x)
        V = kernel.rhs(x, float(voltage_v), 0.0, self.P, self.E, self.T, self._dx)
        Cr = self.E[0]
        return (V + ((x[2] - x[3]) / Cr if Cr > 0 else 0.0)) / self.params.r

    # ------------------------------------------------- full state of PeanoModel
    def from_full(self, model, x) -> np.ndarray:
        s = model.split(model.layout.check(x))
        out = np.zeros(kernel.S)
        out[0], out[1], out[2] = s["q"][0], s["p"][0], s["Q"][0]
        if "retention.xi" in s:
            out[3] = s["retention.xi"][0]
        return out

    def full_state_and_current(self, model, x, voltage_v: float) -> tuple:
        full = model.layout.join({"q": x[0], "p": x[1], "Q": x[2]})
        if "retention.xi" in model.layout.slices:
            full[model.layout.slices["retention.xi"]] = x[3]
        return full, self.current_a(x, voltage_v)

    # ------------------------------------------------------------ simulation
    def simulate(self, t_s, voltage, x0=None, d_u=None, d_a=None, steps=None) -> PeanoRun:
        """Run from ``x0`` (default the loaded rest) at ``t_s[0]``; sample at every
        ``t_s``. Inputs as for FastSimulator.simulate (number, ``(t, v)`` zero-order-hold
        samples, or a Signal). ``steps`` is accepted for the contract and ignored
        (the steps are fixed, so results are smooth in the parameters anyway)."""
        t = np.asarray(t_s, dtype=float)
        if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError("t_s must be a strictly increasing finite 1-D array of >= 2 times")
        x = self.rest() if x0 is None else self.check_state(x0)
        tu, u, du, _brk = _knots(float(t[0]), float(t[-1]), voltage, d_u, d_a, 0.0)
        X = np.empty((t.size, kernel.S))
        n = kernel.integrate(t, tu, u, du, x, self.P, self.E, self.T, self.scale, self.h_max_s, X)
        if n < 0:
            j = -1 - n
            raise ConvergenceError(f"Peano fast integrator: Newton failed between t = {t[j - 1]:.6g} s "
                                   f"and {t[j]:.6g} s (state before: {X[j - 1].tolist()})")
        return PeanoRun(t_s=t, states=X, tip_m=X[:, 0] - self.q_rest, stats={"steps": int(n)},
                        knots=(tu, u, du))

    def advance(self, x, voltage_v: float, duration_s: float, d_u: float = 0.0) -> np.ndarray:
        """The state after holding ``voltage_v`` and ``d_u`` for ``duration_s``."""
        x = self.check_state(x)
        X = np.empty((2, kernel.S))
        n = kernel.integrate(np.array([0.0, float(duration_s)]), np.array([0.0]),
                             np.array([float(voltage_v)]), np.array([float(d_u)]), x, self.P,
                             self.E, self.T, self.scale, self.h_max_s, X)
        if n < 0:
            raise ConvergenceError(f"Peano fast integrator: Newton failed in a {duration_s:g} s advance")
        return X[1].copy()
