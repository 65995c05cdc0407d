"""Charge retention: a capacitor C_r parallel to a resistor R_r, in series with C(theta, l_p).

Physics
-------
Dielectric films and liquid retain charge: under a held voltage, charge drifts
into the film and its interfaces and leaves only slowly (through R_r) after the
voltage is removed, so a HASEL keeps part of its actuation after switch-off and
its stroke creeps under a constant voltage. Cisneros et al. (Mechatronics
2025) model this with a second capacitor in parallel with a resistor, in series
with the actuator's variable capacitance, replacing the inductor-based drift of
the IFAC 2024 paper; the same mechanism is why HASELs are driven with polarity
reversal (Acome et al., Science 2018; Mitchell et al., Adv. Sci. 2019). Here
it is added on top of the base circuit (the inductor branch stays).

PH form
-------
Extra state Q_r (charge on C_r, one per subsystem), energy Q_r^2 / (2 C_r),
V_r = Q_r / C_r. With grad H = [.., i_L, V_C, V_r], the rows (phi, Q, Q_r) of
J - R are [[-r_L, 1, 1], [-1, -1/R, -1/R], [-1, -1/R, -1/R - 1/R_r]] and the
input map has ga/R on both the Q and the Q_r rows. Reading the rows: the
current through R, (ga U - V_C - V_r)/R, charges C and C_r in series; R_r
bleeds C_r; the inductor branch is across the series pair. J (the +-1
entries) is skew; R = [[r_L,0,0],[0,1/R,1/R],[0,1/R,1/R+1/R_r]] is PSD
(determinant r_L / (R R_r) > 0).

Implementation coordinates
--------------------------
The element is implemented in the equivalent coordinates xi = Q - Q_r (the
charge that has left C_r through R_r), a linear change of coordinates of the
form above: Q_r = Q - xi, the retention energy is (Q - xi)^2 / (2 C_r),
dH/dQ = V_C + V_r (the node voltage) and dH/dxi = -V_r. The base rows of phi
and Q are then unchanged (phi' = -r_L i_L + V_C + V_r, Q' = -i_L - (V_C + V_r)/R
+ ga U / R), xi' = V_r / R_r = -(1/R_r) dH/dxi (R_xixi = 1/R_r > 0), and the
input stays on the Q row only. Both forms give the same trajectories (a test
checks the (phi, Q, Q_r) rows above against this form).
"""
from __future__ import annotations

import numpy as np

from hasel_model.extensions import ModelElement

from .spec import ParamSpec, check_params

BLOCK = "retention.xi"


class ChargeRetention(ModelElement):
    """Series C_r || R_r branch (see the module docstring), in (Q, xi) coordinates."""

    name = "retention"
    kind = "ph"
    electrical_blocks = (BLOCK,)
    PARAMS = (
        ParamSpec("C_r", "F", 2e-10, (1e-12, 1e-7), (3e-11, 1e-10, 3e-10, 1e-9), (8e-11, 3e-10),
                  "retention capacitance (the actuator's C is 7e-12 F unzipped, 4e-10 F zipped)"),
        ParamSpec("R_r", "ohm", 1e10, (1e8, 1e14), (3e9, 1e10, 3e10, 1e11), (1e10, 4e10),
                  "bleed resistance of the retained charge; tau_r = R_r (C_r + C)"),
    )
    scale = {BLOCK: 1e-9}

    def __init__(self, **params):
        super().__init__(**check_params(self.name, self.PARAMS, params))

    def blocks(self, n):
        return [(BLOCK, n)]

    def retained_charge(self, xs):
        """Q_r = Q - xi, C."""
        return xs["Q"] - xs[BLOCK]

    def energy(self, xs):
        return 0.5 * float(np.sum(self.retained_charge(xs) ** 2)) / self.params["C_r"]

    def add_gradient(self, xs, grad):
        v_r = self.retained_charge(xs) / self.params["C_r"]
        grad["Q"] += v_r
        grad[BLOCK] -= v_r

    def stiffness(self, xs, block):
        return np.full(self.n, 1.0 / self.params["C_r"])

    def add_structure(self, xs, JR, idx):
        xi = idx(BLOCK)
        JR[xi, xi] -= 1.0 / self.params["R_r"]

    def describe(self):
        return f"retention(C_r={self.params['C_r']:.3g} F, R_r={self.params['R_r']:.3g} ohm)"
