"""Reduced simulator of the Peano-HASEL family for fits: milliseconds per record.

The model is hasel_model's Peano family (:mod:`hasel_model.peano`, its equations,
geometry table and element slots; docs/model.md, "Families"); only the
integrator differs. The model's own fast path (TR-BDF2 with a Newton Jacobian at
every 0.5 ms step) takes tens of seconds for the 440 s measured step record,
which a least-squares fit needs hundreds of times. Here:

* the electrical states (Q and the retention element's xi) take one implicit
  Euler step with C(q) held over the step (they are linear in themselves, and r C
  can be far below the step: unconditionally stable);
* the mechanical states take a semi-implicit (symplectic) Euler step, the linear
  damping d(q) = b / (dq/dalpha)^2 implicit, with the step h_s (default 1 ms)
  below 2 / omega of the zipping limits' barrier (sqrt(k_lim / m) ~ 770 1/s for
  the published stack: omega h = 0.77);
* the voltage is held from sample to sample (zero-order hold, as the fast path's
  (t, v) samples), the output sampled at the record's times.

A test checks it against :class:`hasel_model.peano.PeanoFastSimulator` on a short
record (tests/test_peano_reduced.py).
"""
from __future__ import annotations

import math

import numpy as np

from hasel_model.fast.arrays import element_array
from hasel_model.peano import PeanoGeometry, PeanoParameters
from hasel_model.peano.fast import param_array
from hasel_model.peano.kernel import geo

try:  # pragma: no cover - numba is a pinned dependency
    from numba import njit
except ImportError:  # pragma: no cover
    def njit(*args, **kwargs):  # type: ignore[no-redef]
        if args and callable(args[0]):
            return args[0]
        return lambda f: f


#: numerical floor of C / C_0: far below q = 0 the model's C decays exponentially and
#: could underflow to 0 (a fit's trial parameters that bounce the load off the lower
#: limit); the floor only acts where C < 1e-6 C_0.
C_FLOOR = 1e-6


# not cached: numba's cache of a function is keyed on its own file only, and this one
# inlines hasel_model.peano.kernel.geo; a cached copy would outlive a change of geo.
@njit(cache=False)
def _run(u, n_sub, h, P, E, T, q0, out):
    """out[j] = q at sample j (u[j] held over [t_j, t_j+1))."""
    m, grav, k, b, r, k_lim, q_max = P[0], P[1], P[2], P[3], P[4], P[5], P[6]
    Cr, Rr, Rleak, Kc, tauc, mL = E[0], E[1], E[2], E[3], E[4], E[7]
    mt = m + mL
    q, p, Q, xi, z = q0, 0.0, 0.0, 0.0, 0.0
    gl = 1.0 / Rleak if Rleak > 0.0 else 0.0
    for j in range(u.shape[0]):
        out[j] = q
        U = u[j]
        for _s in range(n_sub):
            xz, xq, qa = geo(q, P, T)
            C = max(P[7] * xz + P[8], C_FLOOR * P[8])
            # electrical: implicit Euler, C held. e = Q/C + (Q - xi)/Cr (node voltage)
            if Cr > 0.0:
                # [Q', xi'] = [(U - e)/r - g e, (Q - xi)/(Cr Rr)], e = a Q - c xi
                a = 1.0 / C + 1.0 / Cr
                c = 1.0 / Cr
                k1 = h * (1.0 / r + gl)
                # (1 + k1 a) Q - k1 c xi = Q + h U / r
                # -h/(Cr Rr) Q + (1 + h/(Cr Rr)) xi = xi
                d = h / (Cr * Rr)
                a11, a12, b1 = 1.0 + k1 * a, -k1 * c, Q + h * U / r
                a21, a22, b2 = -d, 1.0 + d, xi
                det = a11 * a22 - a12 * a21
                Q = (b1 * a22 - a12 * b2) / det
                xi = (a11 * b2 - a21 * b1) / det
            else:
                Q = (Q + h * U / r) / (1.0 + h * (1.0 / r + gl) / C)
            V = Q / C
            lim = k_lim * (min(q, 0.0) + max(q - q_max, 0.0))
            F = -(k * q + mt * grav - 0.5 * V * V * P[7] * xq + lim)
            if Kc > 0.0:
                F -= Kc * z
            dmp = b / (qa * qa)
            p = (p + h * F) / (1.0 + h * dmp / mt)
            w = p / mt
            q += h * w
            if Kc > 0.0:
                z = (z + h * w) / (1.0 + h / tauc)
    return 0


class PeanoReducedSimulator:
    """Fast, fixed-step simulation of a Peano stack on a uniformly sampled voltage.

    Parameters
    ----------
    params : PeanoParameters
    elements : dict, optional
        ``{"element.param": value}`` of the shared element slots; the Peano
        reduced simulator uses retention (C_r, R_r), leakage (R_leak), creep
        (K_c in N/m, tau_c in s, on q) and tip_load (m_L); friction is rejected.
    h_s : float
        Largest integration step, s.
    """

    def __init__(self, params: PeanoParameters, elements: dict | None = None, h_s: float = 1e-3):
        if not isinstance(params, PeanoParameters):
            raise TypeError(f"params must be PeanoParameters, got {type(params).__name__}")
        elements = dict(elements or {})
        if any(k.startswith("friction.") for k in elements):
            raise ValueError("the Peano reduced simulator has no friction element (use the model's "
                             "fast path)")
        if not (np.isfinite(h_s) and h_s > 0):
            raise ValueError(f"h_s must be a positive step in s, got {h_s!r}")
        self.params = params
        self.geometry = PeanoGeometry(params)
        self.P = param_array(params, self.geometry)
        self.E = element_array(elements)
        self.T = np.ascontiguousarray(np.stack(self.geometry.table()))
        self.h_s = float(h_s)
        m_total = params.m + float(elements.get("tip_load.m_L", 0.0))
        self.q_rest = -m_total * params.g / (params.k + params.k_lim)

    def run(self, dt_s: float, voltage_v) -> np.ndarray:
        """Displacement of the load from the loaded rest (m) at t = j dt_s, starting at
        rest; ``voltage_v[j]`` is held over [j dt_s, (j+1) dt_s)."""
        u = np.ascontiguousarray(voltage_v, dtype=float)
        if u.ndim != 1 or u.size < 2 or not np.all(np.isfinite(u)):
            raise ValueError("voltage_v must be a finite 1-D array of >= 2 samples")
        n_sub = max(1, int(math.ceil(dt_s / self.h_s - 1e-9)))
        out = np.empty(u.size)
        try:
            _run(u, n_sub, dt_s / n_sub, self.P, self.E, self.T, self.q_rest, out)
        except ZeroDivisionError as exc:
            raise FloatingPointError(f"Peano reduced simulation failed: {exc}") from exc
        if not np.all(np.isfinite(out)):
            raise FloatingPointError("Peano reduced simulation diverged")
        return out - self.q_rest
