"""What a record can determine: directions of the fitted coordinates the data pin down, and not.

The fit works in z = log(theta/theta0). Near a point the residual changes as
J dz. With the SVD J = U S V^T, a move of size 1 along the right singular vector
v_k changes the residual by S_k (m); against white noise of std sigma its
standard error is sigma / S_k (in log units: relative). Directions whose error
exceeds :data:`UNDETERMINED_LOG_STD` are not determined by the record: the fit
holds them at the start (it would otherwise crawl along them, or wander), says
which combination of parameters they are, and which separate experiment would
pin them (:data:`EXPERIMENTS`, keyed by parameter name so that another actuator
family adds its own). All other directions are fitted in whitened coordinates
w (z = z0 + V_k w_k / S_k): every w moves the residual equally at the start, so
Levenberg-Marquardt is not throttled by the stiff directions while it walks
along a long valley (the K_b-b-gamma1 valley of the curling HASEL: K_b and b
times a, gamma1 times sqrt(a) leave the steady gain gamma1^2/K_b and the time
constant b/K_b unchanged).

The noise level comes from the data alone (:func:`noise_floor`: the median
absolute second difference of the tip, robust to steps), so the decision does
not depend on how good the start is.
"""
from __future__ import annotations

import math
import re

import numpy as np

#: A direction with a standard error above this (log units: 0.5 = a factor 1.65) is not determined.
UNDETERMINED_LOG_STD = 0.5

_BASE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)")

#: Which separate experiment pins a parameter, by family and base name.
EXPERIMENTS = {
    "curling": {
        "K_b": "a static load test: a known weight or torque at the tip at 0 V gives K_b from the deflection",
        "b": "a release or tap test at 0 V: the ring-down gives the damping b (with the known inertia)",
        "gamma1": "a charge or current measurement during voltage steps: it gives the electrical gain "
                  "separately from the stiffness",
        "gamma2": "static plateaus over the full voltage range: the bend of the voltage-tip curve "
                  "gives gamma2",
        "L": "a long hold at constant voltage (at least 5 drift time constants, ~25 s) shows the drift "
             "that sets L/(R + r_L)",
        "R": "an electrical step response of the charge (current monitor) gives R",
        "r_L": "a long hold at constant voltage with the current monitor gives r_L",
    },
}


def noise_floor(tip_m, valid=None) -> float:
    """Robust white-noise std of a sampled tip: 1.4826 * MAD(second difference) / sqrt(6)."""
    y = np.asarray(tip_m, dtype=float)
    ok = np.isfinite(y) if valid is None else (np.asarray(valid, bool) & np.isfinite(y))
    d2 = y[2:] - 2.0 * y[1:-1] + y[:-2]
    m = ok[2:] & ok[1:-1] & ok[:-2]
    d2 = d2[m]
    if d2.size < 10:
        return math.nan
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


def combination(v, names, tol: float = 0.05) -> str:
    """``"K_b^1 b^1 gamma1^0.5"``: a direction in log coordinates as a product of powers."""
    v = np.asarray(v, dtype=float)
    k = int(np.argmax(np.abs(v)))
    v = v / v[k]
    return " ".join(f"{n}^{c:.2g}" for n, c in zip(names, v, strict=True) if abs(c) > tol)


def analyse(J, names, sigma, family: str = "curling", threshold: float = UNDETERMINED_LOG_STD) -> dict:
    """Singular directions of J (in log coordinates) with their standard errors at noise ``sigma``.

    Returns a dict: ``directions`` (list of {``combination``, ``vector``, ``log_std``,
    ``determined``}, stiffest first), ``V``, ``S``, ``undetermined`` (indices),
    ``experiments`` (what would pin the undetermined ones).
    """
    J = np.asarray(J, dtype=float)
    _U, S, Vt = np.linalg.svd(J, full_matrices=False)
    V = Vt.T
    dirs = []
    und = []
    for k in range(S.size):
        std = sigma / S[k] if S[k] > 0 else math.inf
        det = bool(std <= threshold)
        if not det:
            und.append(k)
        dirs.append({"combination": combination(V[:, k], names), "vector": V[:, k].tolist(),
                     "log_std": float(std), "determined": det})
    exps = []
    table = EXPERIMENTS.get(family, {})
    for k in und:
        order = np.argsort(-np.abs(V[:, k]))
        for j in order:
            m = _BASE.match(names[j])
            e = table.get(m.group(1) if m else names[j])
            if e and e not in exps:
                exps.append(e)
                break
    return {"directions": dirs, "V": V, "S": S, "undetermined": und, "experiments": exps,
            "noise_m": float(sigma), "threshold_log_std": threshold}


def text(info: dict) -> list:
    """Report lines: what the record determines and what it does not."""
    lines = [f"noise floor of the tip (from the data): {info['noise_m'] * 1e6:.3g} µm"]
    for d in info["directions"]:
        tag = "determined" if d["determined"] else "NOT determined (held at the start)"
        lines.append(f"{tag}: {d['combination']}, ± {100 * d['log_std']:.3g} % (log std {d['log_std']:.3g})")
    for e in info["experiments"]:
        lines.append(f"to pin the rest: {e}")
    return lines
