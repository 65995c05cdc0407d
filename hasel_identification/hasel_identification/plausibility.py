"""Physically plausible ranges of identified parameters, and the model-family mismatch test.

Each actuator family has a table keyed by the parameter's base name (``K_b[2]``
uses ``K_b``): ``(low, high, unit, reason)``. A family added to hasel_model adds
its own table to :data:`RANGES`; names a table lacks (extension parameters, a
custom builder's names) are not range-checked.

The ranges are wide on purpose: they do not encode what we expect, only what a
HASEL of the family can physically be. A fit that needs a value outside them is
not describing such an actuator (or the units are wrong), so it stops with a
:class:`~hasel_identification.errors.PlausibilityError` that says which
parameter, where it went and why that is not plausible.

Mismatch (:func:`mismatch_reason`): a record the family cannot represent leaves
a residual that is large (the NRMSE fit below :data:`MISMATCH_FIT_PCT`) and
structured (lag-1 autocorrelation above :data:`MISMATCH_AUTOCORR`; white noise
has ~0) at the best plausible parameters. Such a fit is refused with
:class:`~hasel_identification.errors.ModelMismatchError`, never reported as a
fit percentage. A model that is right but misses one effect (what
hasel_diagnosis looks for) fits far better than 50 %, so it is not refused.
"""
from __future__ import annotations

import math
import re

import numpy as np

#: family -> {base name: (low, high, unit, reason)}
RANGES = {
    "curling": {
        "K_b": (1e-3, 10.0, "N*m/rad",
                "torsional stiffness of a polymer-film hinge a few cm wide (paper 0.202); beyond 10 "
                "the film would be a rigid plate, below 1e-3 it could not hold its own link"),
        "b": (1e-5, 1.0, "N*m*s/rad",
              "rotational damping of the film and air (paper 0.0199); its time constant b/K_b must "
              "lie between ~1 us and ~1000 s for any K_b in range"),
        "L": (0.03, 3e4, "H",
              "the drift element's inductance: its time constant L/(R + r_L) (paper 5 s) between "
              "1 ms and ~1000 s for the paper's 30 ohm"),
        "gamma1": (0.01, 100.0, "1",
                   "input gain (paper 1.0433 with U in volts): a factor of 100 away means the voltage "
                   "is in another unit (kV, the DAQ's 0-10 V) or the record is not this actuator"),
        "gamma2": (0.1, 50.0, "1/rad",
                   "angular rate of the input gain cos(gamma2*theta) (paper 7.67): the gain vanishes "
                   "at theta = pi/(2 gamma2), between 1.8 deg and 15.7 rad"),
        "R": (1e-3, 1e9, "ohm", "series resistance of the amplifier, leads and electrodes"),
        "r_L": (1e-3, 1e9, "ohm", "resistance in series with the drift inductor"),
        "K": (1.0, 1e6, "N/m", "in-plane stiffness of the top film (paper 400)"),
        "m": (1e-5, 1.0, "kg", "mass of one link of a centimetre-scale actuator"),
    },
}
DEFAULT_FAMILY = "curling"

#: A fit below this NRMSE fit (%) with a structured residual is a family mismatch.
MISMATCH_FIT_PCT = 50.0
#: Lag-1 autocorrelation of the residual above which it counts as structured.
MISMATCH_AUTOCORR = 0.5
#: A solution within this relative distance (in log) of a range edge counts as pinned there.
EDGE_LOG_TOL = 0.01
#: The same after the search has tried trial points outside the range (it backs off from the
#: edge, so it stops short of it): within a factor e^0.3 = 1.35 of the edge.
EDGE_LOG_TOL_TRIED = 0.3

_BASE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(\[\d+\])?$")


def range_of(name: str, family: str = DEFAULT_FAMILY):
    """``(low, high, unit, reason)`` of a parameter name, or None when the family's table lacks it."""
    m = _BASE.match(name)
    if not m:
        return None
    return RANGES.get(family, {}).get(m.group(1))


def outside(values: dict, names, family: str = DEFAULT_FAMILY) -> list:
    """``[(name, value, range), ...]`` of the named values outside their plausible range."""
    out = []
    for n in names:
        r = range_of(n, family)
        if r is None:
            continue
        v = float(values[n])
        if not (math.isfinite(v) and r[0] <= v <= r[1]):
            out.append((n, v, r))
    return out


def at_edge(values: dict, names, family: str = DEFAULT_FAMILY, tol: float = EDGE_LOG_TOL) -> list:
    """``[(name, value, range), ...]`` of values on (or beyond) a range edge (within ``tol`` in log)."""
    out = []
    for n in names:
        r = range_of(n, family)
        if r is None:
            continue
        v = float(values[n])
        if not math.isfinite(v) or v <= 0:
            out.append((n, v, r))
            continue
        if math.log(v / r[0]) < tol or math.log(r[1] / v) < tol:
            out.append((n, v, r))
    return out


def describe(entries) -> str:
    """Message text for ``[(name, value, range), ...]``."""
    return "; ".join(f"{n} = {v:.4g} {r[2]} (plausible {r[0]:g} to {r[1]:g}: {r[3]})" for n, v, r in entries)


def lag1_autocorrelation(r) -> float:
    """Lag-1 autocorrelation of a residual (0 for white noise, near 1 for a smooth misfit)."""
    r = np.asarray(r, dtype=float)
    r = r - r.mean()
    den = float(r @ r)
    if r.size < 3 or den == 0.0:
        return 0.0
    return float(r[1:] @ r[:-1]) / den


def mismatch_reason(fit_pct: float, residual, family: str = DEFAULT_FAMILY) -> str | None:
    """Why a fit is a family mismatch, or None when it is not (see the module docstring)."""
    rho = lag1_autocorrelation(residual)
    if fit_pct < MISMATCH_FIT_PCT and rho > MISMATCH_AUTOCORR:
        return (f"the {family} model family cannot represent this record: at the best plausible "
                f"parameters the fit is {fit_pct:.1f} % (< {MISMATCH_FIT_PCT:g} %) and the residual is "
                f"structured (lag-1 autocorrelation {rho:.3f} > {MISMATCH_AUTOCORR:g}; white noise gives "
                "~0). No parameter values are reported. Check that the record is this actuator family, "
                "that its units are right (--scale), and that the voltage is the amplifier output")
    return None
