"""Viscoelastic creep of the films: a standard linear solid per link.

Physics
-------
The shell films (BOPP, Mylar) and the elastomeric strain-limiting layer are
viscoelastic: under a held load they creep and after unloading they recover
slowly. A standard linear solid (Zener) model puts a Maxwell arm (spring K_c in
series with a damper b_c) in parallel with the bending spring K_b: the
actuator is stiffer (K_b + K_c) for fast changes and relaxes to K_b with
tau_c = b_c / K_c. This is the standard model for polymer actuators' creep
(e.g. Kiefer's and Vogel's treatments of dielectric elastomer viscoelasticity;
Wissler & Mazza, Sens. Actuators A 2007; Gu et al., IEEE/ASME TMech 2017),
and HASEL stroke creep under constant voltage is reported by Kellaris et al.
(Sci. Robot. 2018) and Mitchell et al. (Adv. Sci. 2019).

PH form
-------
State z (the Maxwell spring's deflection, rad, one per link), energy
K_c z^2 / 2. J couples z and p: dz/dt = dH/dp - dH/dz / b_c and the torque
-K_c z enters dp/dt (J_zp = 1, J_pz = -1); R_zz = 1/b_c > 0.
"""
from __future__ import annotations

import numpy as np

from hasel_model.extensions import ModelElement

from .spec import ParamSpec, check_params

BLOCK = "creep.z"


class ViscoelasticCreep(ModelElement):
    """Maxwell arm K_c, b_c = K_c tau_c per link (see the module docstring)."""

    name = "creep"
    kind = "ph"
    PARAMS = (
        ParamSpec("K_c", "N*m/rad", 0.06, (1e-4, 10.0), (0.02, 0.06, 0.2), (0.06, 0.15),
                  "stiffness of the Maxwell arm (K_b = 0.202 N*m/rad)"),
        ParamSpec("tau_c", "s", 2.0, (0.02, 200.0), (0.3, 1.0, 3.0, 10.0), (0.5, 3.0),
                  "relaxation time b_c / K_c"),
    )
    scale = {BLOCK: 1e-4}

    def __init__(self, **params):
        super().__init__(**check_params(self.name, self.PARAMS, params))

    @property
    def b_c(self):
        return self.params["K_c"] * self.params["tau_c"]

    def blocks(self, n):
        return [(BLOCK, n)]

    def energy(self, xs):
        return 0.5 * self.params["K_c"] * float(np.sum(xs[BLOCK] ** 2))

    def add_gradient(self, xs, grad):
        grad[BLOCK] += self.params["K_c"] * xs[BLOCK]

    def block_stiffness(self, xs, block):
        return np.full(self.n, self.params["K_c"])

    def add_structure(self, xs, JR, idx):
        z, p = idx(BLOCK), idx("p")
        JR[z, p] += 1.0
        JR[p, z] -= 1.0
        JR[z, z] -= 1.0 / self.b_c

    def describe(self):
        return f"creep(K_c={self.params['K_c']:.3g} N*m/rad, tau_c={self.params['tau_c']:.3g} s)"
