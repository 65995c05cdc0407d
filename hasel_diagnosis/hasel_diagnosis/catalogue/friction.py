"""Coulomb/Stribeck friction at the joints, smoothed.

Physics
-------
A curling HASEL rubs on its mount, on the strain-limiting layer's hinge and,
in a rig, on guides or the sensor target; dry friction makes it stop short of
its equilibrium (a dead band that depends on the direction of approach) and
gives hysteresis between rising and falling voltage. The Stribeck curve
(Armstrong-Helouvry, Dupont & Canudas de Wit, Automatica 1994; Olsson et al.,
Eur. J. Control 1998) is smoothed with tanh so the model stays differentiable:
f(w) = [F_c + (F_s - F_c) exp(-(w/w_st)^2)] tanh(w / w_s), w = p / M.

PH form
-------
No new state: R_pp grows by f(w)/w >= 0 (f is odd with the sign of w), a
state-dependent dissipation; J is untouched.
"""
from __future__ import annotations

import numpy as np

from hasel_model.extensions import ModelElement

from .spec import ParamSpec, check_params


def friction_torque(w, F_c, F_s, w_s, w_st):
    """f(w), N*m (vectorised)."""
    return (F_c + (F_s - F_c) * np.exp(-(w / w_st) ** 2)) * np.tanh(w / w_s)


def friction_coefficient(w, F_c, F_s, w_s, w_st):
    """f(w)/w >= 0, N*m*s/rad; its limit F_s/w_s at w = 0."""
    w = np.asarray(w, dtype=float)
    small = np.abs(w) < 1e-9 * w_s
    safe = np.where(small, 1.0, w)
    c = friction_torque(safe, F_c, F_s, w_s, w_st) / safe
    return np.where(small, F_s / w_s, c)


class Friction(ModelElement):
    """Smoothed Stribeck friction on every joint (see the module docstring)."""

    name = "friction"
    kind = "ph"
    PARAMS = (
        ParamSpec("F_c", "N*m", 1e-3, (1e-6, 0.05), (1e-4, 4e-4, 1.5e-3, 5e-3), (6e-4, 1.5e-3),
                  "Coulomb friction torque (spring torque at 2 cm is ~0.01-0.02 N*m)"),
        ParamSpec("omega_s", "rad/s", 0.01, (1e-4, 1.0), (0.003, 0.03), (0.005, 0.02),
                  "smoothing velocity of the tanh"),
    )
    #: Stribeck hump, not fitted by default: F_s = stribeck_ratio * F_c below w_st.
    stribeck_ratio = 1.0
    omega_st = 0.05

    def __init__(self, **params):
        extra = {k: params.pop(k) for k in ("stribeck_ratio", "omega_st") if k in params}
        super().__init__(**check_params(self.name, self.PARAMS, params))
        for k, v in extra.items():
            if not np.isfinite(float(v)) or float(v) <= 0:
                raise ValueError(f"friction.{k} must be finite and > 0, got {v}")
            setattr(self, k, float(v))

    def coefficient(self, w):
        P = self.params
        return friction_coefficient(w, P["F_c"], self.stribeck_ratio * P["F_c"],
                                    P["omega_s"], self.omega_st)

    def add_structure(self, xs, JR, idx):
        p = idx("p")
        JR[p, p] -= self.coefficient(xs["p"] / self.model.M)

    def describe(self):
        return f"friction(F_c={self.params['F_c']:.3g} N*m, omega_s={self.params['omega_s']:.3g} rad/s)"
