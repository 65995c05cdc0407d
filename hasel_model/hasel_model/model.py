"""The port-Hamiltonian model of eq. (eqModel), for n subsystems, with extensions.

State order (the paper's): x = [theta, l_p, p, phi, Q], each a block of n,
followed by the blocks of any extensions.

    H = H_theta + H_lp + H_g + H_p + H_phi + H_Q  (+ extension energies)
    x_dot = (J(x) - R(x)) dH/dx + g(x) (U + d_a) + e_p d_u
    y = g(x)^T dH/dx   (the current power-conjugate to U)
"""
from __future__ import annotations

import numpy as np

from .errors import InputError
from .geometry import GeometryModel
from .layout import StateLayout
from .parameters import HaselParameters


def _sinc_half(dphi):
    """sin(dphi/2)/(dphi/2), safe at 0."""
    return np.sinc(dphi / (2.0 * np.pi))


class HaselModel:
    """Curling HASEL PH model (section 2.4) with optional extensions.

    Parameters
    ----------
    params : HaselParameters
        Validated parameters (n subsystems).
    extensions : sequence of ModelElement, optional
        Extra PH elements (see ``hasel_model.extensions``).
    """

    family = "curling"

    def __init__(self, params: HaselParameters, extensions=()):
        if not isinstance(params, HaselParameters):
            raise TypeError(f"params must be HaselParameters, got {type(params).__name__}")
        self.params = params
        self.n = n = params.n
        self.geometry = GeometryModel(params)
        self.extensions = list(extensions)
        names = [e.name for e in self.extensions]
        if len(set(names)) != len(names):
            raise ValueError(f"extensions must have distinct names, got {names}")
        extra = [blk for e in self.extensions for blk in e.blocks(n)]
        self.layout = StateLayout(n, extra)
        self.size = self.layout.size
        self.M = params.inertia
        self._grav = params.gravity_weights
        self._K_half = 0.5 * params.K
        self._sl = self.layout.slices
        for e in self.extensions:
            e.bind(self)

    # ------------------------------------------------------------ helpers
    def idx(self, block: str, k=None):
        return self.layout.index(block, k)

    def split(self, x):
        return self.layout.split(x)

    def rest_state(self) -> np.ndarray:
        """The uncharged, straight actuator at rest: l_p = L_p, all else 0."""
        parts = {"l_p": np.array(self.params.L_p, dtype=float)}
        for e in self.extensions:
            parts.update(e.rest())
        return self.layout.join(parts)

    def tip_m(self, x) -> float:
        """Tip position h(theta) of eq. (h), m."""
        return self.geometry.tip(np.asarray(x)[..., self._sl["theta"]])

    def capacitor_voltage(self, x) -> np.ndarray:
        """Q_i / C_i of each subsystem, V."""
        s = self.split(x)
        return s["Q"] / self.geometry.capacitance(s["theta"], s["l_p"])

    # ------------------------------------------------------------- energy
    def energy_parts(self, x) -> dict:
        """Every energy term of eq. (DE20_2), J."""
        p = self.params
        s = self.split(np.asarray(x, dtype=float))
        th, lp = s["theta"], s["l_p"]
        C = self.geometry.capacitance(th, lp)
        parts = {
            "H_theta": 0.5 * float(np.sum(p.K_b * th ** 2)),
            "H_lp": 0.25 * float(np.sum(p.K * (lp - p.L_p) ** 2)),
            "H_g": float(np.sum(self._grav * (1.0 - np.cos(np.cumsum(th))))),
            "H_p": 0.5 * float(np.sum(s["p"] ** 2 / self.M)),
            "H_phi": 0.5 * float(np.sum(s["phi"] ** 2 / p.L)),
            "H_Q": 0.5 * float(np.sum(s["Q"] ** 2 / C)),
        }
        for e in self.extensions:
            parts[f"H_{e.name}"] = float(e.energy(s))
        return parts

    def hamiltonian(self, x) -> float:
        """Total energy H(x), J."""
        return float(sum(self.energy_parts(x).values()))

    def _grad_parts(self, s, geo=None):
        p = self.params
        th, lp, Q = s["theta"], s["l_p"], s["Q"]
        if geo is None:
            geo = self.geometry.evaluate(th, lp)
        v = Q / geo.C
        half_v2 = 0.5 * v * v
        grav = np.cumsum((self._grav * np.sin(np.cumsum(th)))[::-1])[::-1]
        return {
            "theta": p.K_b * th + grav - half_v2 * geo.C_theta,
            "l_p": self._K_half * (lp - p.L_p) - half_v2 * geo.C_lp,
            "p": s["p"] / self.M,
            "phi": s["phi"] / p.L,
            "Q": v,
        }

    def gradient(self, x) -> np.ndarray:
        """Analytic dH/dx (flat, state order)."""
        x = np.asarray(x, dtype=float)
        s = self.split(x)
        grad = np.zeros(self.size)
        gs = self.layout.split(grad)
        for k, v in self._grad_parts(s).items():
            gs[k][...] = v
        for e in self.extensions:
            e.add_gradient(s, gs)
        return grad

    def discrete_gradient(self, x, x2) -> np.ndarray:
        """A symmetric discrete gradient: dg . (x2 - x) = H(x2) - H(x) exactly.

        Quadratic terms use the midpoint; H_g uses the exact chord of each
        cos(phi_k); H_Q = 1/2 Q^2 a(theta, l_p), a = 1/C, is split exactly into
        a Q part (Q_mid * mean(a)) and an (theta, l_p) part (mean(Q^2)/2 times a
        symmetrised Itoh-Abe discrete gradient of a).
        """
        p = self.params
        s1, s2 = self.split(np.asarray(x, float)), self.split(np.asarray(x2, float))
        dg = np.zeros(self.size)
        d = self.layout.split(dg)
        th1, th2, lp1, lp2 = s1["theta"], s2["theta"], s1["l_p"], s2["l_p"]
        thm, lpm = 0.5 * (th1 + th2), 0.5 * (lp1 + lp2)
        # gravity: chord of cos on phi = cumsum(theta)
        ph1, ph2 = np.cumsum(th1), np.cumsum(th2)
        w = self._grav * np.sin(0.5 * (ph1 + ph2)) * _sinc_half(ph2 - ph1)
        grav = np.cumsum(w[::-1])[::-1]
        # H_Q
        cap = self.geometry.capacitance
        a11, a22 = 1.0 / cap(th1, lp1), 1.0 / cap(th2, lp2)
        a21, a12 = 1.0 / cap(th2, lp1), 1.0 / cap(th1, lp2)
        dth, dlp = th2 - th1, lp2 - lp1
        # Below these increments the difference quotients lose more to
        # cancellation than the midpoint derivative errs (O(dx^2)); the discrete
        # gradient identity then holds to O(dx^3), far below round-off of H.
        small_th = np.abs(dth) < 1e-7
        small_lp = np.abs(dlp) < 1e-9 * np.maximum(np.abs(lpm), 1e-300)
        if np.any(small_th) or np.any(small_lp):
            geo = self.geometry.evaluate(thm, lpm)
            a_th_mid = -geo.C_theta / geo.C ** 2
            a_lp_mid = -geo.C_lp / geo.C ** 2
        safe_th = np.where(small_th, 1.0, dth)
        safe_lp = np.where(small_lp, 1.0, dlp)
        ga_th = 0.5 * ((a21 - a11) + (a22 - a12)) / safe_th
        ga_lp = 0.5 * ((a12 - a11) + (a22 - a21)) / safe_lp
        if np.any(small_th):
            ga_th = np.where(small_th, a_th_mid, ga_th)
        if np.any(small_lp):
            ga_lp = np.where(small_lp, a_lp_mid, ga_lp)
        Q1, Q2 = s1["Q"], s2["Q"]
        q2mean_half = 0.25 * (Q1 * Q1 + Q2 * Q2)
        d["theta"][...] = p.K_b * thm + grav + q2mean_half * ga_th
        d["l_p"][...] = self._K_half * (lpm - p.L_p) + q2mean_half * ga_lp
        d["p"][...] = 0.5 * (s1["p"] + s2["p"]) / self.M
        d["phi"][...] = 0.5 * (s1["phi"] + s2["phi"]) / p.L
        d["Q"][...] = 0.5 * (Q1 + Q2) * 0.5 * (a11 + a22)
        for e in self.extensions:
            e.add_discrete_gradient(s1, s2, d)
        return dg

    # ---------------------------------------------------------- structure
    def structure(self, x) -> np.ndarray:
        """The matrix J(x) - R(x) of eq. (eqModel), dense (size x size)."""
        p = self.params
        s = self.split(np.asarray(x, dtype=float))
        geo = self.geometry.evaluate(s["theta"], s["l_p"])
        JR = np.zeros((self.size, self.size))
        i = self.idx
        th, lp, pp, ph, q = i("theta"), i("l_p"), i("p"), i("phi"), i("Q")
        JR[th, pp] = 1.0
        JR[lp, pp] = geo.d
        JR[pp, th] = -1.0
        JR[pp, lp] = -geo.d
        JR[pp, pp] = -p.b
        JR[ph, ph] = -p.r_L
        JR[ph, q] = 1.0
        JR[q, ph] = -1.0
        JR[q, q] = -1.0 / p.R
        for e in self.extensions:
            e.add_structure(s, JR, self.idx)
        return JR

    def interconnection(self, x) -> np.ndarray:
        """J(x): the skew-symmetric part of :meth:`structure`."""
        JR = self.structure(x)
        return 0.5 * (JR - JR.T)

    def dissipation(self, x) -> np.ndarray:
        """R(x): minus the symmetric part of :meth:`structure` (PSD)."""
        JR = self.structure(x)
        return -0.5 * (JR + JR.T)

    def input_map(self, x) -> np.ndarray:
        """g(x): the column multiplying U (only the Q rows: ga(theta)/R)."""
        s = self.split(np.asarray(x, dtype=float))
        g = np.zeros(self.size)
        ga, _ = self.geometry.input_gain(s["theta"])
        g[self._sl["Q"]] = ga / self.params.R
        for e in self.extensions:
            e.add_input_map(s, g, self.idx)
        return g

    def disturbance_map(self) -> np.ndarray:
        """The column multiplying d_u: ones on the momentum rows."""
        e = np.zeros(self.size)
        e[self._sl["p"]] = 1.0
        return e

    def output(self, x) -> float:
        """y = g(x)^T dH/dx, the current power-conjugate to U (the paper's i_e), A."""
        return float(self.input_map(x) @ self.gradient(x))

    # ------------------------------------------------------------ dynamics
    def rhs(self, x, u: float, d_u: float = 0.0, d_a: float = 0.0) -> np.ndarray:
        """x_dot = (J - R) dH/dx + g (u + d_a) + e_p d_u."""
        x = np.asarray(x, dtype=float)
        if not self.extensions:
            return self._rhs_base(x, u + d_a, d_u)
        return (self.structure(x) @ self.gradient(x) + self.input_map(x) * (u + d_a)
                + self.disturbance_map() * d_u)

    def _rhs_base(self, x, U, d_u):
        p = self.params
        s = self.split(x)
        geo = self.geometry.evaluate(s["theta"], s["l_p"])
        gp = self._grad_parts(s, geo)
        ga, _ = self.geometry.input_gain(s["theta"])
        out = np.empty(self.size)
        o = self.split(out)
        o["theta"][...] = gp["p"]
        o["l_p"][...] = geo.d * gp["p"]
        o["p"][...] = -gp["theta"] - geo.d * gp["l_p"] - p.b * gp["p"] + d_u
        o["phi"][...] = -p.r_L * gp["phi"] + gp["Q"]
        o["Q"][...] = -gp["phi"] - gp["Q"] / p.R + ga * U / p.R
        return out

    def power_balance(self, x, u: float, d_u: float = 0.0, d_a: float = 0.0) -> dict:
        """dH/dt, the dissipation grad^T R grad and the supplied power, W."""
        grad = self.gradient(x)
        dHdt = float(grad @ self.rhs(x, u, d_u, d_a))
        diss = float(grad @ self.dissipation(x) @ grad)
        supplied = float(self.output(x) * (u + d_a) + grad @ self.disturbance_map() * d_u)
        return {"dH_dt": dHdt, "dissipated": diss, "supplied": supplied}

    def check_structure(self, x, atol: float = 1e-12) -> None:
        """Raise AssertionError unless J is skew and R symmetric PSD at x."""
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
