"""Test-only generator of "measured" records with one hidden effect (issue 9).

The truth plant is the base model of the paper plus one effect, written here
from its physics and integrated here, independently of the catalogue
(``hasel_diagnosis.catalogue``) and of the diagnosis' reduced simulator: no
code of either is imported. It keeps the momentum p as a state (the inertia the
diagnosis' simulator neglects) and treats only the nanosecond R*C charge
quasi-statically. Friction has a Stribeck hump the catalogue's friction lacks.
The integration is scipy's BDF, plateau by plateau, evaluated at the sample
times (minus the latency for the latency effect, from the solver's dense
output). Sensor noise and quantisation are added last.

Effects outside the catalogue (:data:`OUT_OF_CATALOGUE`): a chain inertia (a
mass at the tip whose gravity acts across the bending plane, the rig lying flat,
so only its inertia shows), a hysteretic (Dahl) friction with presliding
stiffness, a voltage-dependent permittivity (the electrostatic force grows like
(1 + kappa (U / 10 kV)^2) U^2) and a sensor nonlinearity (a reading that grows
quadratically with the tip, as when the spot moves along a curved tip). A
diagnosis must give "unexplained" or no cause for those, never a catalogue name.

Sensor effects (averaging, zero offset) act on the sampled reading, noise
included, as a real sensor's do.

The truth's base parameters are drawn away from the nominal table by
:func:`draw_base` (each a factor in [1 - s, 1 + s]); for nulls also the
parameters outside the identification's free set (the drift circuit's R and
r_L, the links' mass, i.e. the inertia).

Never imported by the hasel packages.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from hasel_model import HaselParameters
from hasel_model.geometry import GeometryModel

#: effect kind -> {parameter: (low, high)} drawn log-uniformly (realistic ranges, see docs/diagnosis.md)
EFFECTS = {
    "retention": {"C_r": (8e-11, 3e-10), "R_r": (1e10, 4e10)},
    "leakage": {"R_leak": (12.0, 30.0)},
    "creep": {"K_c": (0.06, 0.15), "tau_c": (0.5, 3.0)},
    "friction": {"F_c": (6e-4, 1.5e-3), "omega_s": (0.005, 0.02)},
    "tip_load": {"m_L": (5e-3, 1.5e-2)},
    "amplifier_bandwidth": {"f_c_hz": (1.0, 5.0)},
    "slew_limit": {"slew_v_per_s": (4e3, 1.5e4)},
    "sensor_latency": {"delay_s": (0.02, 0.06)},
    "sensor_averaging": {"window_s": (0.04, 0.2)},
    "sensor_offset": {"offset_m": (1e-4, 5e-4)},
}
#: effects the catalogue lacks -> parameter ranges (drawn log-uniformly).
OUT_OF_CATALOGUE = {
    "chain_inertia": {"m_x": (0.02, 0.06)},
    "dahl_friction": {"F_c": (8e-4, 2e-3), "sigma0": (0.05, 0.2)},
    "permittivity": {"kappa": (0.15, 0.4)},
    "sensor_nonlinearity": {"beta": (0.02, 0.05)},
}
ALL_EFFECTS = {**EFFECTS, **OUT_OF_CATALOGUE}
#: the identification's free set, and what lies outside it that a null may vary too.
BASE_FREE = ("K_b", "b", "L", "gamma1", "gamma2")
OUTSIDE_FREE = ("R", "r_L", "m")


def draw_base(rng, spread=0.2, names=BASE_FREE, P=None):
    """The defaults (or P) with each of ``names`` scaled by a factor uniform in
    [1 - spread, 1 + spread]. Returns (HaselParameters, {name: factor})."""
    P = P or HaselParameters.default(n=4)
    f = {k: float(rng.uniform(1 - spread, 1 + spread)) for k in names}
    vals = {}
    for k, v in f.items():
        cur = np.asarray(P.values[k], float)
        vals[k] = cur * v if cur.size > 1 else float(cur.ravel()[0]) * v
    return P.replace(**vals), f


def draw_effect(kind, rng):
    """Parameters of one effect drawn log-uniformly in its realistic range (an offset
    also gets a random sign)."""
    if kind is None:
        return {}
    out = {k: float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
           for k, (lo, hi) in ALL_EFFECTS[kind].items()}
    if kind == "sensor_offset":
        out["offset_m"] *= float(rng.choice([-1.0, 1.0]))
    return out


def excitation(rng, duration_s, dt_s=1e-3, v_max=10e3):
    """Random bipolar multi-level steps (APRBS-like): plateaus 1.5-5 s, |U| 3-10 kV or 0."""
    times, levels = [0.0], [0.0]
    t = 1.0
    sign = 1.0
    while t < duration_s:
        times.append(t)
        if rng.random() < 0.25:
            levels.append(0.0)
        else:
            if rng.random() < 0.35:
                sign = -sign
            levels.append(sign * rng.uniform(0.3, 1.0) * v_max)
        t += rng.uniform(1.5, 5.0)
    n = int(round(duration_s / dt_s)) + 1
    ts = np.arange(n) * dt_s
    u = np.asarray(levels)[np.searchsorted(times, ts, side="right") - 1]
    return ts, u, np.asarray(times), np.asarray(levels)


class TruthPlant:
    """Base model + one effect as an ODE (see module docstring)."""

    def __init__(self, P: HaselParameters, kind=None, effect=None):
        self.P, self.kind, self.e = P, kind, dict(effect or {})
        self.geo = GeometryModel(P)
        self.n = P.n
        m = P.m
        beyond = np.concatenate([np.cumsum(m[::-1])[::-1][1:], [0.0]])
        self.grav = P.g * P.link_length * (0.5 * m + beyond)
        self.M = P.m * P.link_length ** 2 / 3.0
        if kind in ("tip_load", "chain_inertia"):
            r = np.cumsum(P.link_length[::-1])[::-1]
            mass = self.e["m_L"] if kind == "tip_load" else self.e["m_x"]
            self.M = self.M + mass * r ** 2
        if kind == "tip_load":
            self.grav_tip = P.g * self.e["m_L"] * P.link_length
        # blocks: theta, l_p, p, i_L (inductor current), w (effect state: z, xi or u_amp)
        self.nb = 5

    def rest(self):
        x = np.zeros(self.nb * self.n)
        x[self.n:2 * self.n] = self.P.L_p
        return x

    def applied_voltage(self, t, x, u_seg):
        return u_seg(t)

    def rhs(self, t, x, u_seg):
        P, n, e = self.P, self.n, self.e
        th, lp, p, iL, w = (x[k * n:(k + 1) * n] for k in range(5))
        g = self.geo.evaluate(th, lp)
        U = u_seg(t)
        if self.kind == "amplifier_bandwidth":
            U_act = w[0]
        else:
            U_act = U
        ga = P.gamma1 * np.cos(P.gamma2 * th)
        G = 1.0 / e["R_leak"] if self.kind == "leakage" else 0.0
        V_node = (ga * U_act - P.R * iL) / (1.0 + P.R * G)
        dw = np.zeros(n)
        if self.kind == "retention":
            # series C(theta) and (C_r || R_r); xi = charge that has left C_r through R_r
            Cr, Rr = e["C_r"], e["R_r"]
            # Q_C = Q_r + xi, Q_C/C + Q_r/C_r = V_node
            Q_r = (V_node - w / g.C) / (1.0 / g.C + 1.0 / Cr)
            V_C = (Q_r + w) / g.C
            dw = (Q_r / Cr) / Rr
        else:
            V_C = V_node
        if self.kind == "amplifier_bandwidth":
            dw = np.full(n, 2.0 * np.pi * e["f_c_hz"] * (U - w[0]))
        phi_abs = np.cumsum(th)
        gr = self.grav * np.sin(phi_abs)
        if self.kind == "tip_load":
            gr = gr + self.grav_tip * np.sin(phi_abs)
        grav_grad = np.cumsum(gr[::-1])[::-1]
        e_half = 0.5 * V_C ** 2
        if self.kind == "permittivity":   # field-dependent permittivity: force ~ eps(U) U^2
            e_half = e_half * (1.0 + e["kappa"] * (U_act / 1e4) ** 2)
        dth_H = P.K_b * th + grav_grad - e_half * g.C_theta
        dlp_H = 0.5 * P.K * (lp - P.L_p) - e_half * g.C_lp
        omega = p / self.M
        torque = -dth_H - g.d * dlp_H - P.b * omega
        if self.kind == "creep":
            torque = torque - e["K_c"] * w
            dw = omega - w / e["tau_c"]
        if self.kind == "friction":
            Fc, Fs, ws, wst = e["F_c"], 1.3 * e["F_c"], e["omega_s"], 0.05
            torque = torque - (Fc + (Fs - Fc) * np.exp(-(omega / wst) ** 2)) * np.tanh(omega / ws)
        if self.kind == "dahl_friction":   # Dahl: presliding spring sigma0 z, saturating at F_c
            torque = torque - e["sigma0"] * w
            dw = omega * (1.0 - e["sigma0"] * w * np.sign(omega) / e["F_c"])
        di = (V_node - P.r_L * iL) / P.L
        return np.concatenate([omega, g.d * omega, torque, di, dw])

    def tip(self, th):
        return np.sin(np.cumsum(th, axis=-1)) @ self.P.link_length


def _slew_profile(t0, u_prev, u_target, slew):
    """Applied voltage of a slew-limited amplifier after a command step at t0."""
    t_ramp = abs(u_target - u_prev) / slew

    def f(t):
        if t - t0 >= t_ramp:
            return u_target
        return u_prev + np.sign(u_target - u_prev) * slew * (t - t0)
    return f, t0 + t_ramp


def generate(kind=None, effect=None, seed=0, duration_s=45.0, dt_s=1e-3, noise_m=2e-5,
             quant_m=5e-6, P=None):
    """A measured record (t_s, voltage_v, tip_m) and the truth's settings.

    Returns
    -------
    dict with t_s, voltage_v (commanded), tip_m (measured), kind, effect, tip_true_m
    """
    rng = np.random.default_rng(seed)
    P = P or HaselParameters.default(n=4)
    if effect is None:
        effect = draw_effect(kind, rng)
    ts, u, times, levels = excitation(rng, duration_s, dt_s)
    plant = TruthPlant(P, kind, effect)
    delay = effect.get("delay_s", 0.0) if kind == "sensor_latency" else 0.0
    t_query = ts - delay
    tip = np.zeros(ts.size)
    trapped = np.zeros(ts.size, bool)
    x = plant.rest()
    ends = list(times[1:]) + [ts[-1] + dt_s]
    u_prev = 0.0
    for k, (t0, t1) in enumerate(zip(times, ends, strict=False)):
        level = levels[k]
        if kind == "slew_limit":
            f, t_r = _slew_profile(t0, u_prev, level, effect["slew_v_per_s"])
            pieces = [(t0, min(t_r, t1), f), (min(t_r, t1), t1, lambda t, L=level: L)]
            u_prev = f(t1)
        else:
            pieces = [(t0, t1, lambda t, L=level: L)]
            u_prev = level
        for a, b, fu in pieces:
            if b <= a:
                continue
            sel = (t_query >= a) & (t_query < b)
            atol = np.concatenate([np.full(plant.n, 1e-9), np.full(plant.n, 1e-12),
                                   np.full(plant.n, 1e-13), np.full(plant.n, 1e-9),
                                   np.full(plant.n, 1e-14 if kind == "retention" else 1e-6)])
            sol = solve_ivp(plant.rhs, (a, b), x, method="BDF", args=(fu,), rtol=1e-7,
                            atol=atol, t_eval=np.append(t_query[sel], b))
            if sol.status != 0:
                raise RuntimeError(f"truth integration failed: {sol.message}")
            if sel.any():
                th = sol.y[:P.n, :-1].T
                tip[sel] = plant.tip(th)
                # the base model's trap (docs/model.md): a joint held bent backwards while
                # the others bend forwards under voltage
                trapped[sel] = (th.min(axis=1) < -1e-3) & (th.max(axis=1) > 1e-2)
            x = sol.y[:, -1]
    meas = tip + rng.normal(0.0, noise_m, ts.size)
    if kind == "sensor_nonlinearity":
        meas = meas + effect["beta"] * meas ** 2 / 0.03
    if kind == "sensor_averaging":   # the sensor's moving average of its raw samples
        n_avg = max(1, int(round(effect["window_s"] / dt_s)))
        c = np.concatenate([np.zeros(n_avg), np.cumsum(np.concatenate([np.full(n_avg, meas[0]),
                                                                        meas]))])
        meas = (c[2 * n_avg:] - c[n_avg:-n_avg]) / n_avg
    if kind == "sensor_offset":
        meas = meas + effect["offset_m"]
    meas = np.round(meas / quant_m) * quant_m
    return {"t_s": ts, "voltage_v": u, "tip_m": meas, "tip_true_m": tip, "kind": kind,
            "effect": effect, "seed": seed, "trapped_fraction": float(trapped.mean())}


