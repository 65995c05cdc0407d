"""Parameter arrays read by the compiled kernel (:mod:`hasel_model.fast.kernel`).

The kernel takes plain float arrays, not objects: ``base_array`` holds the
per-subsystem quantities of :class:`hasel_model.HaselParameters` and its
geometry (one row each, in the order of :data:`BASE`), ``element_array`` the
parameters of the model elements the kernel knows (:data:`ELEMENT_SLOTS`,
0 meaning "absent").
"""
from __future__ import annotations

import numpy as np

from ..geometry import GeometryModel
from ..invariant_curve import curve_table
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

#: the invariant curve's table is built in hasel_model.invariant_curve (its one home)
__all__ = ["BASE", "ELEMENT_SLOTS", "STATE_ROWS", "base_array", "element_array", "curve_table"]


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
    m_L = float((elements or {}).get("tip_load.m_L", 0.0))
    r_tip = np.cumsum(P.link_length[::-1])[::-1]
    rows = {"L_v": P.L_v, "L_p": P.L_p, "L_e": P.L_e, "X_h": P.X_h,
            "c_z": geo._c_zipped, "c_u": geo._c_unzipped, "A_T": geo.A_T, "R": P.R,
            "r_L": P.r_L, "L": P.L, "K": P.K, "K_b": P.K_b, "b": P.b, "gamma1": P.gamma1,
            "gamma2": P.gamma2, "link": P.link_length,
            "grav": P.gravity_weights,
            "M_eff": P.inertia + m_L * r_tip ** 2}
    return np.ascontiguousarray(np.stack([np.broadcast_to(np.asarray(rows[k], float), (P.n,))
                                          for k in BASE]))
