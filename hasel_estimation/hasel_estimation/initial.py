"""Initial states consistent with the model's structure (no rclpy).

* l_p is not free: l_p_dot = d(theta, l_p) theta_dot, so from rest l_p stays on
  the curve dl_p/dtheta = d, l_p(0) = L_p (see hasel_model/equilibrium.py).
* Q follows the slow states within ~R*C = 1e-9 s: dQ/dt = 0 gives the
  capacitor voltage V_C = ga(theta) U - R phi / L.
"""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from hasel_model import HaselModel

#: the uniform angle searched for a tip position, rad (the model's validity range)
UNIFORM_THETA_RANGE_RAD = (-0.3, 0.3)


class CurveTable:
    """l_p = f_i(theta) of the invariant curve through rest, tabulated per subsystem.

    Built once by RK4 marching on a uniform angle grid (all subsystems at once);
    evaluated by linear interpolation (error ~ f'' dtheta^2 / 8 ~ 1e-9 m at the
    default 1 mrad grid).

    Parameters
    ----------
    model : HaselModel
    theta_range_rad : (float, float)
        Tabulated angle range; outside it the end values are held.
    step_rad : float
        Grid spacing.
    """

    def __init__(self, model: HaselModel, theta_range_rad=(-0.6, 1.2), step_rad: float = 1e-3):
        lo, hi = float(theta_range_rad[0]), float(theta_range_rad[1])
        if not (lo < 0.0 < hi):
            raise ValueError(f"theta_range_rad must contain 0 (the rest state), got {theta_range_rad}")
        if not (0 < step_rad < hi - lo):
            raise ValueError(f"step_rad must be in (0, {hi - lo}), got {step_rad}")
        n = model.n
        geo = model.geometry
        L_p = np.array(model.params.L_p, dtype=float)
        halves = []
        for end in (lo, hi):
            k = int(np.ceil(abs(end) / step_rad))
            hstep = np.full(n, end / k)
            t = np.zeros(n)
            lp = L_p.copy()
            out = [lp.copy()]
            for _ in range(k):
                k1 = geo.evaluate(t, lp).d
                k2 = geo.evaluate(t + 0.5 * hstep, lp + 0.5 * hstep * k1).d
                k3 = geo.evaluate(t + 0.5 * hstep, lp + 0.5 * hstep * k2).d
                k4 = geo.evaluate(t + hstep, lp + hstep * k3).d
                lp = lp + hstep * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
                t = t + hstep
                out.append(lp.copy())
            halves.append((np.linspace(0.0, end, k + 1), np.array(out)))
        (t_lo, l_lo), (t_hi, l_hi) = halves
        self.theta = np.concatenate([t_lo[::-1], t_hi[1:]])
        self.lp = np.concatenate([l_lo[::-1], l_hi[1:]], axis=0)   # (K, n)
        self.n = n

    def __call__(self, theta) -> np.ndarray:
        th = np.asarray(theta, dtype=float)
        return np.array([np.interp(th[i], self.theta, self.lp[:, i]) for i in range(self.n)])


def lp_on_curve(model: HaselModel, theta, steps: int = 16) -> np.ndarray:
    """l_p on the invariant curve through the rest state, at angles theta (RK4)."""
    th = np.asarray(theta, dtype=float)
    lp = np.array(model.params.L_p, dtype=float)
    geo = model.geometry
    hstep = th / steps
    t = np.zeros_like(th)
    for _ in range(steps):
        k1 = geo.evaluate(t, lp).d
        k2 = geo.evaluate(t + 0.5 * hstep, lp + 0.5 * hstep * k1).d
        k3 = geo.evaluate(t + 0.5 * hstep, lp + 0.5 * hstep * k2).d
        k4 = geo.evaluate(t + hstep, lp + hstep * k3).d
        lp = lp + hstep * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
        t = t + hstep
    return lp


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
