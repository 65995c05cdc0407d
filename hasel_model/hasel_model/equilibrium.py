"""Equilibria: the steady state at a constant voltage, and (U*, x*) for a tip h*.

Structural fact used here (docs/model.md): l_p_dot = d(theta, l_p) * theta_dot
for every subsystem, so l_p is not free: along any motion from rest it stays on
the curve l_p = f(theta) solving dl_p/dtheta = d(theta, l_p), f(0) = L_p. At an
equilibrium p = 0, and force balance is required only along that curve:
    dH/dtheta + d * dH/dl_p = 0   (n equations in theta).
The electrical steady state is i_L = V_C / r_L with V_C = r_L/(R + r_L) ga U.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, root

from .errors import ConvergenceError, InputError, UnreachableSetpointError
from .invariant_curve import InvariantCurve
from .model import HaselModel

# residual accepted for a steady state with backward-bent joints, relative to the
# chain's weight torque (see EquilibriumSolver._solve)
KINK_RESIDUAL = 1e-4


@dataclass(frozen=True)
class Equilibrium:
    """A steady state: voltage, state vector and tip position."""

    voltage_v: float
    state: np.ndarray
    tip_m: float
    capacitor_voltage_v: np.ndarray


class EquilibriumSolver:
    """Steady states of a base HaselModel (extensions are not supported here)."""

    def __init__(self, model: HaselModel):
        if model.extensions:
            raise InputError("EquilibriumSolver supports the base model only; "
                             f"got extensions {[e.name for e in model.extensions]}")
        self.model = model
        self.curve = InvariantCurve(model)
        self._last: tuple[float, np.ndarray] | None = None

    def _residual(self, theta, U):
        m = self.model
        p = m.params
        lp = self.curve(theta)
        ga, _ = m.geometry.input_gain(theta)
        vc = p.r_L / (p.R + p.r_L) * ga * U
        geo = m.geometry.evaluate(theta, lp)
        x = m.rest_state()
        s = m.split(x)
        s["theta"][...] = theta
        s["l_p"][...] = lp
        s["Q"][...] = geo.C * vc
        s["phi"][...] = p.L * vc / p.r_L
        gp = m._grad_parts(s, geo)
        return gp["theta"] + geo.d * gp["l_p"], x, vc

    def _solve(self, U, guess, allow_negative=False):
        """A root near ``guess``, or None.

        ``allow_negative``: accept joints bent backwards (theta < 0), where nothing
        zips. Only for guesses on the branch from rest (a simulation from rest,
        :meth:`_simulated`, or an earlier such solution): in a long hanging chain the
        base joints bend backwards under the weight of the curled links beyond them
        (n >= 32 with the default links). Elsewhere a theta < 0 root at U != 0 is spurious.
        """
        guess = np.asarray(guess, float)
        tol = 1e-10 * max(1.0, float(np.max(self.model.params.K_b)))
        if allow_negative:
            # Least squares: where a joint sits at the kink of the one-sided zipping
            # torque there may be no exact root, only a settled state whose residual is
            # tiny against the torques the chain carries (its weight times its length).
            sol = root(lambda th: self._residual(th, U)[0], guess, method="lm",
                       options={"xtol": 1e-14, "ftol": 1e-14})
            p = self.model.params
            weight_nm = float(p.g) * float(np.sum(p.m)) * float(np.sum(p.L_p))
            if (np.all(np.isfinite(sol.x)) and np.max(np.abs(self._residual(sol.x, U)[0]))
                    <= KINK_RESIDUAL * max(weight_nm, float(np.max(p.K_b)))):
                return sol.x
            return None
        for g in (guess, 0.5 * guess + 5e-4, np.full(self.model.n, 1e-3)):
            sol = root(lambda th: self._residual(th, U)[0], g, method="hybr",
                       options={"xtol": 1e-13})
            if np.all(np.isfinite(sol.x)) and np.all(sol.x > -1e-12):
                th = np.maximum(sol.x, 0.0)
                # at theta <= 0 nothing zips, so a root there is spurious when U != 0:
                # the residual is re-checked at theta clipped to >= 0 (one-sided torque)
                if np.max(np.abs(self._residual(th, U)[0])) <= tol:
                    return th
        return None

    def at_voltage(self, voltage_v: float, theta_guess=None) -> Equilibrium:
        """The steady state reached from rest under a constant voltage.

        The branch followed is the one connected to rest: a warm start from the
        previous solve when its voltage is close, else a continuation in U from 0.
        Torque depends on U^2, so U and -U give the same state (up to the sign
        of the charge and flux).
        """
        U = self.model.check_voltage(voltage_v)
        Ua = abs(U)
        th = None
        if theta_guess is not None:
            th = self._solve(Ua, theta_guess)
        if th is None and self._last is not None and abs(self._last[0] - Ua) <= 0.05 * max(Ua, 1e-300):
            th = self._solve(Ua, self._last[1], allow_negative=bool(np.any(self._last[1] < 0)))
        if th is None:
            th = self._direct(Ua)
        if th is None:
            th = self._simulated(Ua)
        if th is None:
            th = self._continuation(Ua)
        self._last = (Ua, th.copy())
        res, x, vc = self._residual(th, U)
        return Equilibrium(voltage_v=U, state=x, tip_m=self.model.tip_m(x), capacitor_voltage_v=vc)

    def _direct(self, U):
        """Solve from a ladder of uniform guesses; keep the smallest-angle root
        (the branch connected to rest)."""
        found = []
        for g in (1e-3, 0.01, 0.03, 0.06, 0.1, 0.15, 0.2):
            th = self._solve(U, np.full(self.model.n, g))
            if th is not None:
                found.append(th)
                if len(found) >= 2 and np.allclose(found[-1], found[-2], rtol=1e-9, atol=1e-12):
                    break
        if not found:
            return None
        return min(found, key=lambda t: float(np.sum(t)))

    def _simulated(self, U):
        """The state a fast-path simulation from rest settles to, polished by a root
        solve that accepts backward-bent joints; None if it does not settle.

        For long chains, whose base joints bend backwards (theta < 0, where nothing
        zips), the equilibria are not unique: a quasi-static continuation in U can
        follow another branch than the motion from rest (n = 32 at 3 kV: tip 1.46 cm
        against 2.65 cm reached from rest). The simulation is the definition of
        "reached from rest".
        """
        from .fast import FastSimulator
        p = self.model.params
        t_settle = 30.0 * float(np.max(p.L / (p.R + p.r_L)) + np.max(p.b / p.K_b))
        fs = FastSimulator(p)
        run = fs.simulate(np.array([0.0, 0.5 * t_settle, t_settle]), U)
        th_end = run.states[-1, 0, :]
        if np.max(np.abs(th_end - run.states[-2, 0, :])) > 1e-5 * max(1e-3, float(np.max(np.abs(th_end)))):
            return None
        return self._solve(U, th_end, allow_negative=True)

    def _continuation(self, U):
        """Follow the branch from rest to U, halving the voltage step on failure."""
        if U == 0.0:
            return np.zeros(self.model.n)
        th = np.full(self.model.n, 1e-4)
        u, step = 0.0, U / 16.0
        while u < U:
            nxt_u = min(U, u + step)
            nxt = self._solve(nxt_u, np.maximum(th, 1e-4))
            if nxt is None:
                step *= 0.5
                if step < 1e-6 * U:
                    raise ConvergenceError(f"steady-state continuation failed at U = {nxt_u:g} V "
                                           f"(target {U:g} V)")
                continue
            u, th = nxt_u, nxt
            step *= 1.5
        return th

    def reachable_range(self, voltage_limit_v: float) -> tuple:
        """(min, max) steady tip position for |U| <= voltage_limit_v, m."""
        eq = self.at_voltage(abs(float(voltage_limit_v)))
        return 0.0, eq.tip_m

    def for_tip(self, tip_m: float, voltage_limit_v: float = 10_000.0) -> Equilibrium:
        """The voltage U* >= 0 and state x* whose steady tip is ``tip_m``.

        Raises
        ------
        UnreachableSetpointError
            When tip_m is outside the range reachable with |U| <= voltage_limit_v
            (the message states that range).
        """
        h = self.model.check_voltage(tip_m, what="tip position (m)")
        lo, hi = self.reachable_range(voltage_limit_v)
        if not (lo <= h <= hi):
            raise UnreachableSetpointError(
                f"tip position {h * 100:.4g} cm is not reachable: with |U| <= {voltage_limit_v:g} V "
                f"the steady tip ranges over [{lo * 100:.4g}, {hi * 100:.4g}] cm",
                tip_m=h, reachable_m=(lo, hi))
        if h == 0.0:
            return self.at_voltage(0.0)
        Umax = abs(float(voltage_limit_v))
        U = brentq(lambda u: self.at_voltage(u).tip_m - h, 0.0, Umax, xtol=1e-10 * Umax, rtol=1e-14)
        return self.at_voltage(U)
