"""Geometry of a Peano-HASEL pouch (Kellaris et al. 2019) and of a stack of N.

One pouch: two films of length L_p, electrodes of length L_e from one end, a
liquid cross-section (per width) A. Where the electrodes have zipped a length x
the films lie flat; the unzipped films, length L = L_p - x each, bulge into two
circular arcs of half-angle alpha (a lens) holding the liquid:

    A = L^2 (alpha - sin(alpha) cos(alpha)) / (2 alpha^2)          (area)
    => L(alpha) = alpha sqrt(2 A / (alpha - sin(alpha) cos(alpha)))
    lambda(alpha) = x + L sin(alpha) / alpha                          (pouch length)

Fill (Kellaris' design rule): the fully zipped pouch (x = L_e) is a circle,
alpha = pi/2, so A = (L_p - L_e)^2 / pi. At rest (x = 0, L = L_p) alpha = alpha_0.
The stack's contraction, the generalized coordinate q of the model, is
q(alpha) = N (lambda(alpha_0) - lambda(alpha)); it increases monotonically with
alpha on [alpha_0, pi/2], so alpha(q) is its inverse on [0, q_max].

The capacitance of the N pouches in parallel (zipped: the two films, 2t), plus a
constant parasitic capacitance C_0 (unzipped electrodes across the liquid, leads),
which keeps dH/dQ finite at rest and leaves the zipping force unchanged:

    C(q) = N w eps0 eps_r x / (2t) + C_0.

Outside [0, q_max] (the zipping limits, held there by energy barriers, see
:mod:`.model`): above q_max the electrode is fully zipped (x = L_e, dx/dq = 0,
continuous since dx/dq -> 0 at alpha = pi/2); below 0, C continues C^1 with its
value and slope at rest and decays exponentially, C = C_0 exp(C'(0+) q / C_0)
(x = x_s (exp(x'(0+) q / x_s) - 1), x_s = C_0 / (N c_z)): the zipping force stays
continuous and positive where the barrier holds the loaded rest (q_rest < 0), so a
charged pouch at rest starts to zip (no trap, docs/model.md), and C stays > 0.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import brentq

from .parameters import PeanoParameters


def lens_length(alpha, A):
    """(L, dL/dalpha): film length of the lens of half-angle alpha and area A."""
    if isinstance(alpha, float):               # scalar fast path (the model's hot loop)
        sa = math.sin(alpha)
        D = alpha - sa * math.cos(alpha)
        s = math.sqrt(2.0 * A / D)
        return alpha * s, s * (1.0 - alpha * sa * sa / D)
    a = np.asarray(alpha, dtype=float)
    D = a - np.sin(a) * np.cos(a)
    s = np.sqrt(2.0 * A / D)
    return a * s, s * (1.0 - a * np.sin(a) ** 2 / D)


def pouch_length(alpha, A, L_p):
    """(lambda, dlambda/dalpha): length of one pouch along the load, m."""
    if isinstance(alpha, float):
        L, dL = lens_length(alpha, A)
        sa, ca = math.sin(alpha), math.cos(alpha)
        sinc = sa / alpha
        dsinc = (alpha * ca - sa) / (alpha * alpha)
        return L_p - L + L * sinc, -dL + dL * sinc + L * dsinc
    a = np.asarray(alpha, dtype=float)
    L, dL = lens_length(a, A)
    sinc = np.sin(a) / a
    dsinc = (a * np.cos(a) - np.sin(a)) / (a * a)
    return L_p - L + L * sinc, -dL + dL * sinc + L * dsinc


@dataclass(frozen=True)
class PeanoState:
    """Geometric quantities at a contraction q (stack), with derivatives in q."""

    alpha: float
    x: float          # zipped length of one pouch (continued/clipped outside [0, q_max]), m
    x_q: float        # dx/dq
    C: float          # stack capacitance, F
    C_q: float        # dC/dq, F/m
    q_alpha: float    # dq/dalpha of the stack, m/rad (at the nearest limit outside [0, q_max])


@lru_cache(maxsize=32)
def _rest_angle(A: float, L_p: float) -> float:
    return brentq(lambda a: float(lens_length(a, A)[0]) - L_p, 1e-6, 0.5 * np.pi, xtol=1e-15,
                  rtol=1e-15)


class PeanoGeometry:
    """The stack's geometry for one parameter set."""

    def __init__(self, params: PeanoParameters):
        p = self.params = params
        self.N = params.N
        self._L_p = float(p.L_p)
        self.A = (p.L_p - p.L_e) ** 2 / np.pi
        self.alpha0 = _rest_angle(self.A, p.L_p)
        self.alpha_max = 0.5 * np.pi
        self.lambda0 = float(pouch_length(self.alpha0, self.A, p.L_p)[0])
        self.q_max = self.q_of_alpha(self.alpha_max)
        self.c_z = p.eps0 * p.eps_r * p.w / (2.0 * p.t)   # F per m of zipped electrode
        self.x_q0 = self._x_q(self.alpha0)
        # length scale of the continuation below q = 0
        self.x_scale = p.C_0 / (self.N * self.c_z)
        tab = self.table(201)
        self._coarse = (tab[0], tab[4])
        self._last: tuple[None, None] | tuple[float, PeanoState] = (None, None)

    def q_of_alpha(self, alpha):
        """The stack's contraction at angle alpha, m."""
        return self.N * (self.lambda0 - pouch_length(alpha, self.A, self._L_p)[0])

    def q_alpha(self, alpha):
        """dq/dalpha of the stack, m/rad."""
        return -self.N * pouch_length(alpha, self.A, self._L_p)[1]

    def _x_q(self, alpha):
        """dx/dq of one pouch's zipped length: -dL/dalpha / (dq/dalpha)."""
        return -lens_length(alpha, self.A)[1] / self.q_alpha(alpha)

    def alpha_of_q(self, q: float) -> float:
        """alpha(q) on [alpha_0, pi/2] (q clipped to [0, q_max])."""
        if q <= 0.0:
            return self.alpha0
        if q >= self.q_max:
            return self.alpha_max
        # Newton from the coarse table's linear interpolation (q(alpha) is smooth and
        # monotone); Brent's method if it wanders
        qg, al = self._coarse
        a = float(np.interp(q, qg, al))
        for _ in range(30):
            step = (float(self.q_of_alpha(a)) - q) / float(self.q_alpha(a))
            a -= step
            if not (self.alpha0 <= a <= self.alpha_max):
                break
            if abs(step) < 4e-15:
                return a
        return brentq(lambda a: float(self.q_of_alpha(a)) - q, self.alpha0, self.alpha_max,
                      xtol=1e-15, rtol=1e-15)

    def evaluate(self, q: float) -> PeanoState:
        q = float(q)
        if self._last[0] == q:               # the model asks for one q several times
            return self._last[1]
        st = self._evaluate(q)
        self._last = (q, st)
        return st

    def _evaluate(self, q: float) -> PeanoState:
        p = self.params
        if q < 0.0:
            a = self.alpha0
            ex = float(np.exp(self.x_q0 * q / self.x_scale))
            x = self.x_scale * (ex - 1.0)
            x_q = self.x_q0 * ex
        elif q >= self.q_max:
            a, x, x_q = self.alpha_max, p.L_e, 0.0
        else:
            a = self.alpha_of_q(q)
            x = p.L_p - float(lens_length(a, self.A)[0])
            x_q = float(self._x_q(a))
        C = self.N * self.c_z * x + p.C_0
        return PeanoState(alpha=a, x=x, x_q=x_q, C=C, C_q=self.N * self.c_z * x_q,
                          q_alpha=float(self.q_alpha(a)))

    def capacitance(self, q: float) -> float:
        return self.evaluate(q).C

    def kellaris_force(self, alpha, voltage_v):
        """Kellaris et al. 2019's closed-form force of one pouch:
        eps0 eps_r w V^2 / (4 t) cos(alpha) / (1 - cos(alpha)), N."""
        p = self.params
        return p.eps0 * p.eps_r * p.w * voltage_v ** 2 / (4.0 * p.t) * np.cos(alpha) / (1.0 - np.cos(alpha))

    def table(self, knots: int = 2001):
        """(q grid, x, dx/dq, dq/dalpha, alpha) on a uniform grid over [0, q_max], for
        the compiled kernel (cubic Hermite in x with slope dx/dq)."""
        return _table(self.params.L_p, self.params.L_e, self.N, knots)


@lru_cache(maxsize=32)
def _table(L_p: float, L_e: float, N: int, knots: int):
    A = (L_p - L_e) ** 2 / np.pi
    a0 = _rest_angle(A, L_p)
    lam0 = float(pouch_length(a0, A, L_p)[0])
    # alpha at every knot of a uniform q grid, by inverting q(alpha)
    q_max = N * (lam0 - float(pouch_length(0.5 * np.pi, A, L_p)[0]))
    qg = np.linspace(0.0, q_max, knots)
    al = np.empty(knots)
    al[0], al[-1] = a0, 0.5 * np.pi
    for j in range(1, knots - 1):
        al[j] = brentq(lambda a, qq=qg[j]: N * (lam0 - float(pouch_length(a, A, L_p)[0])) - qq,
                       a0, 0.5 * np.pi, xtol=1e-15, rtol=1e-15)
    L, dL = lens_length(al, A)
    q_a = -N * pouch_length(al, A, L_p)[1]
    x = L_p - L
    x[0], x[-1] = 0.0, L_e
    return qg, x, -dL / q_a, q_a, al
