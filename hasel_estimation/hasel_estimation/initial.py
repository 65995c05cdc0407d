"""Initial states consistent with the model's structure (no rclpy).

* l_p is not free: l_p_dot = d(theta, l_p) theta_dot, so from rest l_p stays on
  the curve dl_p/dtheta = d, l_p(0) = L_p (see hasel_model/equilibrium.py).
* Q follows the slow states within ~R*C = 1e-9 s: dQ/dt = 0 gives the
  capacitor voltage V_C = ga(theta) U - R phi / L.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from hasel_model import HaselModel, InvariantCurve

#: the uniform angle searched for a tip position, rad (the model's validity range)
UNIFORM_THETA_RANGE_RAD = (-0.3, 0.3)


#: l_p = f_i(theta) of the invariant curve through rest (its one home is hasel_model)
CurveTable = InvariantCurve


def lp_on_curve(model: HaselModel, theta) -> np.ndarray:
    """l_p on the invariant curve through the rest state, at angles theta."""
    return InvariantCurve(model)(theta)


def uniform_theta_for_tip(model: HaselModel, tip_m: float) -> np.ndarray:
    """Equal angles theta_i = a with h(theta) = tip_m (clipped to the searched range)."""
    n = model.n

    def f(a):
        return model.geometry.tip(np.full(n, a)) - float(tip_m)

    lo, hi = UNIFORM_THETA_RANGE_RAD
    if f(lo) >= 0:
        return np.full(n, lo)
    if f(hi) <= 0:
        return np.full(n, hi)
    return np.full(n, brentq(f, lo, hi, xtol=1e-12))


def slow_manifold_charge(model: HaselModel, x, voltage_v: float) -> np.ndarray:
    """Q with dQ/dt = 0 at the other states of x and voltage U: C (ga U - R phi / L)."""
    s = model.split(np.asarray(x, dtype=float))
    p = model.params
    C = model.geometry.capacitance(s["theta"], s["l_p"])
    ga, _ = model.geometry.input_gain(s["theta"])
    return C * (ga * float(voltage_v) - p.R * s["phi"] / p.L)
