"""Test-only generator of "measured" Peano-HASEL records with one hidden effect.

The truth plant is the canonical PH model of a stack of N Peano pouches lifting a
load (docs/real_data.md; Kellaris et al. 2019 geometry), written and integrated
here independently of hasel_model and hasel_diagnosis (no code of either is
imported): its own lens geometry and inversion table, scipy's LSODA on
(q, p, Q, Q_r). Effects, drawn within realistic ranges:

* ``sensor_averaging``: the reading is the trailing mean of the position over a
  window (a laser sensor's averaging; the measured step record has 0.6 s);
* ``sensor_offset``: a constant offset of the reading;
* ``retention``: a C_r || R_r branch in series with the film capacitance;
* ``None``: the null record.

Noise (white, on the reading) is added last. The input is a pulse train like the
measured step record's (50 ms ramps, 9 s on / 5 s off would take too long: 2 s on,
1.5 s off, random levels 2-6 kV).

Never imported by the hasel packages.
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

EPS0 = 8.854e-12
#: effect -> {parameter: (low, high)}, drawn log-uniformly (offset: uniform, either sign)
EFFECTS = {
    "sensor_averaging": {"window_s": (0.15, 0.6)},
    "sensor_offset": {"offset_m": (1e-4, 4e-4)},
    "retention": {"C_r": (2e-8, 8e-8), "R_r": (3e8, 1.5e9)},
}


def published_like(rng=None, spread=0.0) -> dict:
    """Truth base parameters: the published stack (docs/real_data.md) with k, eps_r, b
    drawn within +-spread (relative), never the diagnosis's own start."""
    base = {"N": 14, "L_p": 9.86e-3, "L_e": 4.94e-3, "w": 0.09025, "t": 15e-6, "eps_r": 3.15,
            "C_0": 5.8e-11, "m": 0.170, "g": 9.81, "k": 458.18, "b": 3.1737e-4, "r": 1e6,
            "k_lim": 1e5}
    if rng is not None and spread > 0:
        for k in ("k", "eps_r", "b"):
            base[k] *= float(np.exp(rng.uniform(np.log(1 - spread), np.log(1 + spread))))
    return base


class PeanoTruth:
    """Geometry and dynamics of the truth plant (see the module docstring)."""

    def __init__(self, p: dict, kind=None, effect=None):
        self.p, self.kind, self.e = p, kind, dict(effect or {})
        A = (p["L_p"] - p["L_e"]) ** 2 / np.pi              # fill: a circle when fully zipped
        al = np.linspace(1e-3, 0.5 * np.pi, 40001)
        D = al - np.sin(al) * np.cos(al)
        L = al * np.sqrt(2 * A / D)                          # unzipped film length of the lens
        i0 = int(np.argmax(L <= p["L_p"]))                   # the rest angle: L = L_p
        al, L = al[i0:], L[i0:]
        lam = (p["L_p"] - L) + L * np.sin(al) / al           # pouch height along the load
        self.q_tab = p["N"] * (lam[0] - lam)                 # stack contraction
        self.x_tab = np.clip(p["L_p"] - L, 0.0, p["L_e"])    # zipped length of one pouch
        self.qa_tab = np.gradient(self.q_tab, al)            # dq/dalpha
        self.xq_tab = np.gradient(self.x_tab, self.q_tab)
        self.q_max = float(self.q_tab[-1])
        self.c_z = p["N"] * EPS0 * p["eps_r"] * p["w"] / (2 * p["t"])
        self.q_rest = -p["m"] * p["g"] / (p["k"] + p["k_lim"])
        # below q = 0 (the loaded rest hangs on the lower limit) the zipped length continues
        # smoothly with its slope at rest and saturates where C would halve (as docs/model.md)
        self.xq0 = float(self.xq_tab[1])
        self.x_s = 0.5 * p["C_0"] / self.c_z

    def geo(self, q):
        if q < 0.0:
            ex = np.exp(self.xq0 * q / self.x_s)
            return self.x_s * (ex - 1.0), self.xq0 * ex, float(self.qa_tab[0])
        qc = min(q, self.q_max)
        x = np.interp(qc, self.q_tab, self.x_tab)
        xq = np.interp(qc, self.q_tab, self.xq_tab) if 0.0 <= q <= self.q_max else 0.0
        qa = np.interp(qc, self.q_tab, self.qa_tab)
        return x, xq, qa

    def rhs(self, t, s, useg):
        p = self.p
        q, mom, Q, Qr = s
        x, xq, qa = self.geo(q)
        C = p["C_0"] + self.c_z * x
        V = Q / C
        U = useg(t)
        if self.kind == "retention":
            Vr = Qr / self.e["C_r"]
            dQ = (U - V - Vr) / p["r"]
            dQr = dQ - Vr / self.e["R_r"]
        else:
            dQ, dQr = (U - V) / p["r"], 0.0
        lim = p["k_lim"] * (min(q, 0.0) + max(q - self.q_max, 0.0))
        dHq = p["k"] * q + p["m"] * p["g"] + lim - 0.5 * V * V * self.c_z * xq
        v = mom / p["m"]
        dmom = -dHq - p["b"] / qa ** 2 * v
        return [v, dmom, dQ, dQr]


def pulses(rng, n_pulses=10, dt_s=0.01, on_s=2.0, off_s=1.5, ramp_s=0.05, v_lo=2000.0, v_hi=6000.0):
    """A pulse train like the measured step record's: 0 V, then pulses of random level."""
    levels = rng.uniform(v_lo, v_hi, n_pulses)
    t_end = 1.0 + n_pulses * (on_s + off_s)
    t = np.arange(int(round(t_end / dt_s))) * dt_s
    u = np.zeros_like(t)
    for k, lv in enumerate(levels):
        t0 = 1.0 + k * (on_s + off_s)
        u += lv * np.clip((t - t0) / ramp_s, 0, 1) * np.clip((t0 + on_s + ramp_s - t) / ramp_s, 0, 1)
    return t, u


def draw_effect(kind, rng) -> dict:
    if kind is None:
        return {}
    out = {}
    for k, (lo, hi) in EFFECTS[kind].items():
        v = float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
        if kind == "sensor_offset":
            v *= rng.choice([-1.0, 1.0])
        out[k] = v
    return out


def generate(kind, seed, n_pulses=10, noise_m=5e-6, spread=0.15) -> dict:
    """A record: t_s, voltage_v (held per sample), y_m (the reading), truth and effect."""
    rng = np.random.default_rng(seed)
    base = published_like(rng, spread)
    effect = draw_effect(kind, rng)
    t, u = pulses(rng, n_pulses)
    plant = PeanoTruth(base, kind, effect)
    dt = t[1] - t[0]
    x0 = [plant.q_rest, 0.0, 0.0, 0.0]
    def held(tt):                                # zero-order hold of the voltage samples
        return u[min(int((tt + 1e-9) / dt), u.size - 1)]

    sol = solve_ivp(plant.rhs, (t[0], t[-1]), x0, args=(held,), method="LSODA", t_eval=t,
                    rtol=1e-7, atol=[1e-9, 1e-9, 1e-13, 1e-13], max_step=dt / 4)
    if not sol.success:
        raise RuntimeError(f"truth plant: {sol.message}")
    y = sol.y[0] - plant.q_rest
    if kind == "sensor_averaging":
        n = effect["window_s"] / dt
        k = int(np.floor(n))
        pad = np.concatenate([np.full(k, y[0]), y])          # y[0] held before the start
        cs = np.concatenate([[0.0], np.cumsum(pad)])
        j = np.arange(y.size)
        full = cs[j + k + 1] - cs[j + 1]                       # y[j-k+1] + ... + y[j]
        y = (full + (n - k) * pad[j]) / n                      # + a fraction of y[j-k]
    elif kind == "sensor_offset":
        y = y + effect["offset_m"]
    y = y + rng.normal(0.0, noise_m, y.size)
    return {"t_s": t, "voltage_v": u, "y_m": y, "base": base, "effect": effect, "kind": kind}
