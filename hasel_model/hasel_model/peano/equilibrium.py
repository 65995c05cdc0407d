"""Steady states of the Peano stack at a constant voltage, and U* for a displacement.

At a steady state p = 0, the current through r stops, so the capacitor sits at the
node voltage V = U R_leak/(r + R_leak) (V = U without leakage), and the force
balance is one equation in q:

    F(q) = -dH/dq = (1/2) V^2 C'(q) - k q - m g - dH_lim/dq = 0.

The branch followed from rest is the first root above the loaded rest: F > 0 just
above q_rest for any V > 0 (the barrier holds the weight there), and the load rises
while F stays positive. The root is bracketed on a grid over [q_rest, q_max + the
barrier's reach] and polished by Brent's method.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..errors import InputError, UnreachableSetpointError
from .model import PeanoModel


@dataclass(frozen=True)
class PeanoEquilibrium:
    voltage_v: float
    state: np.ndarray
    tip_m: float
    capacitor_voltage_v: float


class PeanoEquilibriumSolver:
    """Equilibria of a base PeanoModel (no extensions), the same interface as
    :class:`hasel_model.EquilibriumSolver` (``at_voltage``, ``for_tip``,
    ``reachable_range``)."""

    def __init__(self, model: PeanoModel, grid: int = 801):
        if model.extensions:
            raise InputError("PeanoEquilibriumSolver supports the base model only; "
                             f"got extensions {[e.name for e in model.extensions]}")
        self.model = model
        g = model.geometry
        p = model.params
        top = g.q_max + (p.m * p.g + p.k * g.q_max) / p.k_lim + 1e-9
        self._grid = np.concatenate([[model.q_rest], np.linspace(0.0, top, grid)])

    def force(self, q: float, V: float) -> float:
        """F(q) = -dH/dq at p = 0 and Q = C(q) V, N."""
        m = self.model
        geo = m.geometry.evaluate(q)
        x = m.layout.join({"q": q, "Q": geo.C * V})
        return -float(m.gradient(x)[m.idx("q", 0)])

    def at_voltage(self, voltage_v: float) -> PeanoEquilibrium:
        U = self.model.check_voltage(voltage_v)
        V = abs(U)
        m = self.model
        if V == 0.0:
            q = m.q_rest
        else:
            F = np.array([self.force(q, V) for q in self._grid])
            neg = np.nonzero(F[1:] <= 0.0)[0]
            if neg.size == 0:
                q = self._grid[-1]
            else:
                j = int(neg[0]) + 1
                a, b = self._grid[j - 1], self._grid[j]
                q = b if F[j] == 0.0 else brentq(lambda s: self.force(s, V), a, b, xtol=1e-15,
                                                 rtol=1e-14)
        C = m.geometry.capacitance(q)
        x = m.layout.join({"q": q, "Q": np.sign(U) * C * V if U != 0 else 0.0})
        return PeanoEquilibrium(voltage_v=U, state=x, tip_m=m.tip_m(x), capacitor_voltage_v=V)

    def reachable_range(self, voltage_limit_v: float) -> tuple:
        return 0.0, self.at_voltage(abs(float(voltage_limit_v))).tip_m

    def for_tip(self, tip_m: float, voltage_limit_v: float = 10_000.0) -> PeanoEquilibrium:
        h = self.model.check_voltage(tip_m, what="displacement (m)")
        lo, hi = self.reachable_range(voltage_limit_v)
        if not (lo <= h <= hi):
            raise UnreachableSetpointError(
                f"displacement {h * 1e3:.4g} mm is not reachable: with |U| <= {voltage_limit_v:g} V "
                f"the steady displacement ranges over [{lo * 1e3:.4g}, {hi * 1e3:.4g}] mm",
                tip_m=h, reachable_m=(lo, hi))
        if h == 0.0:
            return self.at_voltage(0.0)
        Umax = abs(float(voltage_limit_v))
        U = brentq(lambda u: self.at_voltage(u).tip_m - h, 0.0, Umax, xtol=1e-10 * Umax, rtol=1e-14)
        return self.at_voltage(U)
