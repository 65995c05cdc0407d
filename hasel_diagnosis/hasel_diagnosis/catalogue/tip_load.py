"""A load at the tip: an extra mass m_L carried by the last link's end.

Physics
-------
Rigs hang a sensor target, a reflector or a payload on the actuator's tip;
the paper's own disturbance d_u stands for an unknown mass load. A point mass
at the tip adds the potential g m_L sum_k l_k (1 - cos phi_k), phi_k the
absolute angle of link k (the same convention as the base model's gravity),
and inertia. Kellaris et al. (Sci. Robot. 2018) characterise HASEL stroke
against load; the strain-stiffening it produces at large angles is the
signature (the sin(phi) torque grows with bending, a spring does not).

PH form
-------
Energy only (J and R unchanged): the gravity term above, with the exact
chord discrete gradient (like the base model's gravity), and the inertia in
its diagonal, straight-configuration form: link i sees the extra inertia
m_L r_i^2 about its joint, r_i the distance from joint i to the tip, so the
kinetic energy becomes p_i^2 / (2 (M_i + m_L r_i^2)); the element adds the
(negative) difference to the base p_i^2 / (2 M_i), quadratic in p, so the
midpoint discrete gradient is exact. The configuration dependence of the
inertia is left out: the actuator is overdamped (b/M ~ 5.7e3 1/s), so inertia
barely shows in the tip.
"""
from __future__ import annotations

import numpy as np

from hasel_model.extensions import ModelElement

from .spec import ParamSpec, check_params


class TipLoad(ModelElement):
    """Point mass m_L at the tip (see the module docstring)."""

    name = "tip_load"
    kind = "ph"
    #: its inertia shows: M/b grows from 0.18 ms to ~M_L r^2/b = 10-20 ms for 15-30 g, a
    #: lag the quasi-static fit simulator eliminates; fits keep the inertia (fit.py).
    inertial = True
    PARAMS = (
        ParamSpec("m_L", "kg", 5e-3, (1e-5, 0.2), (1e-3, 4e-3, 1.5e-2, 5e-2), (5e-3, 1.5e-2),
                  "tip mass (the actuator weighs 0.047 kg)"),
    )

    def __init__(self, **params):
        super().__init__(**check_params(self.name, self.PARAMS, params))

    def bind(self, model):
        super().bind(model)
        p = model.params
        self._w = p.g * self.params["m_L"] * p.link_length          # g m_L l_k
        r = np.cumsum(p.link_length[::-1])[::-1]
        self._dinv = 1.0 / (model.M + self.params["m_L"] * r ** 2) - 1.0 / model.M

    def energy(self, xs):
        phi = np.cumsum(xs["theta"])
        return float(np.sum(self._w * (1.0 - np.cos(phi))) + 0.5 * np.sum(self._dinv * xs["p"] ** 2))

    def add_gradient(self, xs, grad):
        w = self._w * np.sin(np.cumsum(xs["theta"]))
        grad["theta"] += np.cumsum(w[::-1])[::-1]
        grad["p"] += self._dinv * xs["p"]

    def add_discrete_gradient(self, xs, xs2, dg):
        ph1, ph2 = np.cumsum(xs["theta"]), np.cumsum(xs2["theta"])
        w = self._w * np.sin(0.5 * (ph1 + ph2)) * np.sinc((ph2 - ph1) / (2.0 * np.pi))
        dg["theta"] += np.cumsum(w[::-1])[::-1]
        dg["p"] += self._dinv * 0.5 * (xs["p"] + xs2["p"])

    def describe(self):
        return f"tip_load(m_L={self.params['m_L']:.3g} kg)"
