"""The invariant curve l_p = f(theta): the one home of this equation.

l_p_dot = d(theta, l_p) theta_dot for every subsystem (d = 2 A_s / l_p =
L_v sin(delta_1) / 2, section 2.3), so from rest l_p stays on the curve

    df/dtheta = d(theta, f),   f(0) = L_p        (docs/model.md)

It is integrated once per geometry (L_v, L_p) by DOP853 at rtol 1e-13 on a uniform
coarse grid over CURVE_RANGE_RAD and a fine grid near rest, and evaluated by cubic
Hermite interpolation (f and f' = d at the knots), linearly extrapolated beyond the
coarse grid (:func:`hasel_model.fast.kernel.curve`, compiled). The fast path reads the
table (:func:`curve_table`); the equilibria and the estimator call :class:`InvariantCurve`.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp

from .geometry import asin_ext

#: theta range of the table, rad
CURVE_RANGE_RAD = (-0.6, 1.2)
CURVE_POINTS = 3601
#: the fine table near rest, |theta| <= FINE_RANGE_RAD: there the geometry is singular
#: (a = L_v cos(theta/2) / l_p -> 1, l_p - L_v ~ L_v theta^2 / 8), and the coarse table's
#: interpolation error (~1e-11 m) is of the order of l_p - L_v itself.
FINE_RANGE_RAD = 0.02
FINE_POINTS = 8001


def curve_slope(theta, l_p, L_v):
    """d = df/dtheta = 2 A_s / l_p = L_v sin(delta_1) / 2 (scalar or array), m."""
    beta, _ = asin_ext(np.atleast_1d((L_v / l_p) * np.cos(0.5 * theta)))
    d = 0.5 * L_v * np.sin(0.5 * (np.pi + theta) - beta)
    return d if np.ndim(theta) or np.ndim(l_p) else float(d[0])


def _integrate_curve(L_v: float, L_p: float, grid: np.ndarray):
    """f on a grid that contains 0 (rest), by DOP853 outwards from rest."""
    k0 = int(np.argmin(np.abs(grid)))
    grid = grid.copy()
    grid[k0] = 0.0
    lp = np.empty(grid.size)
    for sl, end in ((slice(k0, None), grid[-1]), (slice(k0, None, -1), grid[0])):
        sol = solve_ivp(lambda th, y: [curve_slope(th, y[0], L_v)], (0.0, end), [L_p],
                        t_eval=grid[sl], method="DOP853", rtol=1e-13, atol=1e-17)
        if not sol.success:
            raise RuntimeError(f"invariant curve l_p = f(theta) failed: {sol.message}")
        lp[sl] = sol.y[0]
    return lp, curve_slope(grid, lp, L_v)


@lru_cache(maxsize=64)
def _curve_one(L_v: float, L_p: float):
    coarse = _integrate_curve(L_v, L_p, np.linspace(*CURVE_RANGE_RAD, CURVE_POINTS))
    fine = _integrate_curve(L_v, L_p, np.linspace(-FINE_RANGE_RAD, FINE_RANGE_RAD, FINE_POINTS))
    return np.concatenate([coarse[0], fine[0]]), np.concatenate([coarse[1], fine[1]])


def curve_table(P):
    """(CT, LPT, DLT): f and f' = d of every subsystem of ``P`` (HaselParameters) in
    rows (n, G + G_f), coarse grid then fine grid; CT = [theta_0, dtheta, G, theta_f0,
    dtheta_f, G_f] (read by :func:`hasel_model.fast.kernel.curve`)."""
    lo, hi = CURVE_RANGE_RAD
    size = CURVE_POINTS + FINE_POINTS
    LPT = np.empty((P.n, size))
    DLT = np.empty((P.n, size))
    for i in range(P.n):
        LPT[i], DLT[i] = _curve_one(float(P.L_v[i]), float(P.L_p[i]))
    CT = np.array([lo, (hi - lo) / (CURVE_POINTS - 1), CURVE_POINTS,
                   -FINE_RANGE_RAD, 2 * FINE_RANGE_RAD / (FINE_POINTS - 1), FINE_POINTS])
    return CT, LPT, DLT


class InvariantCurve:
    """l_p = f_i(theta_i) from rest, for every subsystem (vectorised over n).

    Parameters
    ----------
    source : HaselParameters or HaselModel
    """

    def __init__(self, source):
        P = getattr(source, "params", source)
        self.n = P.n
        self.CT, self.LPT, self.DLT = curve_table(P)
        self._th = np.empty((1, self.n))
        self._out = np.empty((1, self.n))

    def __call__(self, theta) -> np.ndarray:
        """f(theta) per subsystem, shape (n,): the compiled fast path's evaluation
        (:func:`hasel_model.fast.kernel.curve`) of the same table."""
        from .fast.kernel import curve_batch
        self._th[0] = np.asarray(theta, dtype=float).reshape(self.n)
        curve_batch(self._th, self.CT, self.LPT, self.DLT, self._out)
        return self._out[0].copy()
