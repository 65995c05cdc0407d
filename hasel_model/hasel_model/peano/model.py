"""The port-Hamiltonian model of a Peano-HASEL stack lifting a load.

State x = [q, p, Q] (one stack of N identical pouches; extensions append their
blocks): q the stack's contraction (m, positive lifts the load), p = m q_dot the
load's momentum, Q the charge of the N pouches in parallel.

    H = p^2 / (2m) + k q^2 / 2 + m g q + Q^2 / (2 C(q)) + H_lim(q)
    H_lim = k_lim/2 (min(q, 0)^2 + max(q - q_max, 0)^2)      (the zipping limits)

    q_dot =  dH/dp
    p_dot = -dH/dq - d(q) dH/dp + d_u,    d(q) = b / (dq/dalpha)^2
    Q_dot = -dH/dQ / r + (U + d_a) / r
    y     = g^T dH/dx = V / r,            V = Q / C(q)

d(q): the dissipated power is b alpha_dot^2 (the liquid's viscous flow follows the
shape change of the pouch, alpha_dot), written in q. Everything is canonical:
J = [[0, 1, 0], [-1, 0, 0], [0, 0, 0]], R = diag(0, d(q), 1/r) >= 0, g = [0, 0, 1/r].
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..layout import StateLayout
from .geometry import PeanoGeometry
from .parameters import PeanoParameters

BASE_BLOCKS = ("q", "p", "Q")
BASE_UNITS = {"q": "m", "p": "kg*m/s", "Q": "C"}


class PeanoModel:
    """Peano-HASEL stack PH model with optional extensions (the shared
    :class:`hasel_model.extensions.ModelElement` contract, blocks of size 1)."""

    family = "peano"

    def __init__(self, params: PeanoParameters, extensions=()):
        if not isinstance(params, PeanoParameters):
            raise TypeError(f"params must be PeanoParameters, got {type(params).__name__}")
        self.params = params
        self.n = 1
        self.geometry = PeanoGeometry(params)
        self.extensions = list(extensions)
        names = [e.name for e in self.extensions]
        if len(set(names)) != len(names):
            raise ValueError(f"extensions must have distinct names, got {names}")
        extra = [blk for e in self.extensions for blk in e.blocks(1)]
        self.layout = StateLayout(1, extra, base_blocks=BASE_BLOCKS)
        self.size = self.layout.size
        self._sl = self.layout.slices
        p = params
        # the loaded rest: weight against the lower zipping limit and the films
        self.q_rest = -p.m * p.g / (p.k + p.k_lim)
        for e in self.extensions:
            e.bind(self)

    # ------------------------------------------------------------ helpers
    def idx(self, block: str, k=None):
        return self.layout.index(block, k)

    def split(self, x):
        return self.layout.split(x)

    def rest_state(self) -> np.ndarray:
        """Uncharged, at rest under the load's weight (q = q_rest < 0, against the limit)."""
        parts = {"q": self.q_rest}
        for e in self.extensions:
            parts.update(e.rest())
        return self.layout.join(parts)

    def tip_m(self, x) -> float:
        """The measured output: the load's displacement from the loaded rest, m."""
        return float(np.asarray(x)[..., self._sl["q"]][..., 0] - self.q_rest)

    def capacitor_voltage(self, x) -> np.ndarray:
        s = self.split(np.asarray(x, float))
        return s["Q"] / self.geometry.capacitance(float(s["q"][0]))

    def _limit(self, q):
        """(H_lim, dH_lim/dq) of the zipping limits."""
        kl = self.params.k_lim
        lo = min(q, 0.0)
        hi = max(q - self.geometry.q_max, 0.0)
        return 0.5 * kl * (lo * lo + hi * hi), kl * (lo + hi)

    # ------------------------------------------------------------- energy
    def energy_parts(self, x) -> dict:
        p = self.params
        s = self.split(np.asarray(x, dtype=float))
        q, mom, Q = float(s["q"][0]), float(s["p"][0]), float(s["Q"][0])
        C = self.geometry.capacitance(q)
        parts = {"H_p": 0.5 * mom * mom / p.m, "H_k": 0.5 * p.k * q * q, "H_g": p.m * p.g * q,
                 "H_Q": 0.5 * Q * Q / C, "H_lim": self._limit(q)[0]}
        for e in self.extensions:
            parts[f"H_{e.name}"] = float(e.energy(s))
        return parts

    def hamiltonian(self, x) -> float:
        return float(sum(self.energy_parts(x).values()))

    def _grad_base(self, s, geo=None):
        p = self.params
        q, Q = float(s["q"][0]), float(s["Q"][0])
        if geo is None:
            geo = self.geometry.evaluate(q)
        v = Q / geo.C
        return {"q": p.k * q + p.m * p.g - 0.5 * v * v * geo.C_q + self._limit(q)[1],
                "p": float(s["p"][0]) / p.m, "Q": v}, geo

    def gradient(self, x) -> np.ndarray:
        """Analytic dH/dx."""
        x = np.asarray(x, dtype=float)
        s = self.split(x)
        grad = np.zeros(self.size)
        gs = self.layout.split(grad)
        base, _ = self._grad_base(s)
        for k, v in base.items():
            gs[k][...] = v
        for e in self.extensions:
            e.add_gradient(s, gs)
        return grad

    # ---------------------------------------------------------- structure
    def damping(self, q: float) -> float:
        """d(q) = b / (dq/dalpha)^2, N*s/m."""
        qa = self.geometry.evaluate(q).q_alpha
        return self.params.b / (qa * qa)

    def structure(self, x) -> np.ndarray:
        s = self.split(np.asarray(x, dtype=float))
        JR = np.zeros((self.size, self.size))
        iq, ip, iQ = self.idx("q", 0), self.idx("p", 0), self.idx("Q", 0)
        JR[iq, ip] = 1.0
        JR[ip, iq] = -1.0
        JR[ip, ip] = -self.damping(float(s["q"][0]))
        JR[iQ, iQ] = -1.0 / self.params.r
        for e in self.extensions:
            e.add_structure(s, JR, self.idx)
        return JR

    def interconnection(self, x) -> np.ndarray:
        JR = self.structure(x)
        return 0.5 * (JR - JR.T)

    def dissipation(self, x) -> np.ndarray:
        JR = self.structure(x)
        return -0.5 * (JR + JR.T)

    def input_map(self, x) -> np.ndarray:
        s = self.split(np.asarray(x, dtype=float))
        g = np.zeros(self.size)
        g[self.idx("Q", 0)] = 1.0 / self.params.r
        for e in self.extensions:
            e.add_input_map(s, g, self.idx)
        return g

    def disturbance_map(self) -> np.ndarray:
        """The column multiplying d_u (a force on the load, N)."""
        e = np.zeros(self.size)
        e[self.idx("p", 0)] = 1.0
        return e

    def output(self, x) -> float:
        """y = g^T dH/dx, the current power-conjugate to U, A."""
        return float(self.input_map(x) @ self.gradient(x))

    def rhs(self, x, u: float, d_u: float = 0.0, d_a: float = 0.0) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return (self.structure(x) @ self.gradient(x) + self.input_map(x) * (u + d_a)
                + self.disturbance_map() * d_u)

    def power_balance(self, x, u: float, d_u: float = 0.0, d_a: float = 0.0) -> dict:
        grad = self.gradient(x)
        dHdt = float(grad @ self.rhs(x, u, d_u, d_a))
        diss = float(grad @ self.dissipation(x) @ grad)
        supplied = float(self.output(x) * (u + d_a) + grad @ self.disturbance_map() * d_u)
        return {"dH_dt": dHdt, "dissipated": diss, "supplied": supplied}

    def check_structure(self, x, atol: float = 1e-12) -> None:
        JR = self.structure(x)
        R = -0.5 * (JR + JR.T)
        ev = np.linalg.eigvalsh(R)
        scale = max(1.0, float(np.max(np.abs(R))))
        if ev.min() < -atol * scale:
            raise AssertionError(f"R(x) is not positive semi-definite: min eigenvalue {ev.min():g}")

    @staticmethod
    def check_voltage(u, what="voltage"):
        try:
            fu = float(u)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{what} must be a real number in volts, got {u!r}") from exc
        if not np.isfinite(fu):
            raise InputError(f"{what} must be finite, got {fu}")
        return fu
