"""Parameter arrays read by the compiled kernel (:mod:`hasel_model.fast.kernel`).

The kernel takes plain float arrays, not objects: ``base_array`` holds the
per-subsystem quantities of :class:`hasel_model.HaselParameters` and its
geometry (one row each, in the order of :data:`BASE`), ``element_array`` the
parameters of the model elements the kernel knows (:data:`ELEMENT_SLOTS`,
0 meaning "absent").
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.integrate import solve_ivp

from ..geometry import GeometryModel, asin_ext
from ..parameters import HaselParameters

#: rows of the base array, in kernel order.
BASE = ("L_v", "L_p", "L_e", "X_h", "c_z", "c_u", "A_T", "R", "r_L", "L", "K", "K_b", "b",
        "gamma1", "gamma2", "link", "grav", "M_eff")

#: element parameters the kernel knows, ``"element.param"``, in kernel order.
ELEMENT_SLOTS = ("retention.C_r", "retention.R_r", "leakage.R_leak", "creep.K_c",
                 "creep.tau_c", "friction.F_c", "friction.omega_s", "tip_load.m_L")
_SLOT = {k: i for i, k in enumerate(ELEMENT_SLOTS)}
#: neutral values of the slots that divide (an absent element never reads them).
_NEUTRAL = {"creep.tau_c": 1.0, "friction.omega_s": 0.01, "retention.R_r": 1.0}

#: rows of the kernel's state array (each of length n).
STATE_ROWS = ("theta", "p", "phi", "creep_z", "retention_qd")

#: theta range of the invariant-curve table, rad (as hasel_model.equilibrium's).
CURVE_RANGE_RAD = (-0.6, 1.2)
CURVE_POINTS = 3601
#: the fine table near rest, |theta| <= FINE_RANGE_RAD: there the geometry is singular
#: (a = L_v cos(theta/2) / l_p -> 1, l_p - L_v ~ L_v theta^2 / 8), and the coarse table's
#: interpolation error (~1e-11 m) is of the order of l_p - L_v itself.
FINE_RANGE_RAD = 0.02
FINE_POINTS = 8001


def element_array(values: dict | None) -> np.ndarray:
    """Kernel slots from ``{"element.param": value}``; missing elements are absent.

    Raises
    ------
    KeyError
        For a name the kernel has no slot for (the message lists the slots).
    ValueError
        For a non-finite or negative value.
    """
    e = np.zeros(len(ELEMENT_SLOTS))
    for k, v in _NEUTRAL.items():
        e[_SLOT[k]] = v
    for k, v in (values or {}).items():
        if k not in _SLOT:
            raise KeyError(f"the fast kernel has no element parameter {k!r}; "
                           f"known: {list(ELEMENT_SLOTS)}")
        fv = float(v)
        if not np.isfinite(fv) or fv < 0:
            raise ValueError(f"{k} must be finite and >= 0, got {v!r}")
        e[_SLOT[k]] = fv
    return e


def base_array(P: HaselParameters, elements: dict | None = None) -> np.ndarray:
    """The (len(BASE), n) array of per-subsystem quantities the kernel reads.

    ``M_eff`` is the link inertia ``M = m l^2 / 3`` plus, with a tip load, its
    straight-configuration share ``m_L r_i^2`` (r_i: joint i to tip), as in the
    tip-load element.
    """
    if not isinstance(P, HaselParameters):
        raise TypeError(f"P must be HaselParameters, got {type(P).__name__}")
    geo = GeometryModel(P)
    m = P.m
    beyond = np.concatenate([np.cumsum(m[::-1])[::-1][1:], [0.0]])
    m_L = float((elements or {}).get("tip_load.m_L", 0.0))
    r_tip = np.cumsum(P.link_length[::-1])[::-1]
    rows = {"L_v": P.L_v, "L_p": P.L_p, "L_e": P.L_e, "X_h": P.X_h,
            "c_z": geo._c_zipped, "c_u": geo._c_unzipped, "A_T": geo.A_T, "R": P.R,
            "r_L": P.r_L, "L": P.L, "K": P.K, "K_b": P.K_b, "b": P.b, "gamma1": P.gamma1,
            "gamma2": P.gamma2, "link": P.link_length,
            "grav": P.g * P.link_length * (0.5 * m + beyond),
            "M_eff": P.inertia + m_L * r_tip ** 2}
    return np.ascontiguousarray(np.stack([np.broadcast_to(np.asarray(rows[k], float), (P.n,))
                                          for k in BASE]))


def _d_of(theta, l_p, L_v):
    """d = 2 A_s / l_p = L_v sin(delta_1) / 2 (the geometry's, scalar)."""
    beta, _ = asin_ext(np.array([(L_v / l_p) * np.cos(0.5 * theta)]))
    return 0.5 * L_v * np.sin(0.5 * (np.pi + theta) - beta[0])


def _integrate_curve(L_v: float, L_p: float, grid: np.ndarray):
    """f on a grid that contains 0 (rest), by DOP853 outwards from rest."""
    k0 = int(np.argmin(np.abs(grid)))
    grid = grid.copy()
    grid[k0] = 0.0
    lp = np.empty(grid.size)
    for sl, end in ((slice(k0, None), grid[-1]), (slice(k0, None, -1), grid[0])):
        sol = solve_ivp(lambda th, y: [_d_of(th, y[0], L_v)], (0.0, end), [L_p], t_eval=grid[sl],
                        method="DOP853", rtol=1e-13, atol=1e-17)
        if not sol.success:
            raise RuntimeError(f"invariant curve l_p = f(theta) failed: {sol.message}")
        lp[sl] = sol.y[0]
    dl = np.array([_d_of(a, b, L_v) for a, b in zip(grid, lp, strict=False)])
    return lp, dl


@lru_cache(maxsize=64)
def _curve_one(L_v: float, L_p: float):
    coarse = _integrate_curve(L_v, L_p, np.linspace(*CURVE_RANGE_RAD, CURVE_POINTS))
    fine = _integrate_curve(L_v, L_p, np.linspace(-FINE_RANGE_RAD, FINE_RANGE_RAD, FINE_POINTS))
    return np.concatenate([coarse[0], fine[0]]), np.concatenate([coarse[1], fine[1]])


def curve_table(P: HaselParameters):
    """(CT, LPT, DLT): the invariant curve l_p = f(theta) of every subsystem, tabulated
    on a uniform coarse theta grid and a fine one near rest (see
    :func:`hasel_model.fast.kernel.curve`), f and f' = d in rows (n, G + G_f)."""
    lo, hi = CURVE_RANGE_RAD
    size = CURVE_POINTS + FINE_POINTS
    LPT = np.empty((P.n, size))
    DLT = np.empty((P.n, size))
    for i in range(P.n):
        LPT[i], DLT[i] = _curve_one(float(P.L_v[i]), float(P.L_p[i]))
    CT = np.array([lo, (hi - lo) / (CURVE_POINTS - 1), CURVE_POINTS,
                   -FINE_RANGE_RAD, 2 * FINE_RANGE_RAD / (FINE_POINTS - 1), FINE_POINTS])
    return CT, LPT, DLT
