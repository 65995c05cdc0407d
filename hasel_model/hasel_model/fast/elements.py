"""Element laws shared by the compiled kernels of both families (one home each).

Each function is the scalar law of one catalogue element as the kernels use it, in the
family's own mechanical coordinate (curling: a joint angle and its rate; Peano: the
stack's contraction and its rate). Absent elements (zero parameters) contribute 0.
The catalogue's PH elements (hasel_diagnosis/catalogue) write the same laws as
entries of J - R; tests compare the kernels with them.

Note: numba's on-disk cache of a kernel does not notice a change of a function it
calls from another module. After editing a law here, delete the ``__pycache__``
folders of ``hasel_model/fast`` and ``hasel_model/peano`` so the kernels recompile.
"""
from __future__ import annotations

import math

try:  # numba is an optional accelerator (as in .kernel)
    from numba import njit
except ImportError:  # pragma: no cover - exercised only without numba
    def njit(*args, **kwargs):  # type: ignore[no-redef]
        if args and callable(args[0]):
            return args[0]
        return lambda f: f


@njit(cache=True)
def leakage_conductance(R_leak):
    """1/R_leak across the capacitor (0 when absent), S."""
    if R_leak > 0.0:
        return 1.0 / R_leak
    return 0.0


@njit(cache=True)
def creep(w, z, K_c, tau_c):
    """Maxwell creep: (its force K_c z on the momentum, z_dot = w - z/tau_c); z is the
    creep deflection, w the rate of the coordinate."""
    if K_c > 0.0:
        return K_c * z, w - z / tau_c
    return 0.0, 0.0


@njit(cache=True)
def friction(w, F_c, omega_s):
    """Smoothed Coulomb friction F_c tanh(w / omega_s) against the rate w."""
    if F_c > 0.0:
        return F_c * math.tanh(w / omega_s)
    return 0.0


@njit(cache=True)
def friction_slope(w, F_c, omega_s):
    """d friction / d w."""
    if F_c > 0.0:
        tn = math.tanh(w / omega_s)
        return F_c * (1.0 - tn * tn) / omega_s
    return 0.0
