"""A start from the data, not from the nominal parameters alone.

The nominal parameters are only the first guess. From the record itself the fit
estimates how far the nominal model is off along the directions every record
shows clearly, and starts from there:

* **gain**: the least-squares factor c between the measured tip and the nominal
  model's tip (y ~ c * y_nom over the scored samples). The tip of a curling
  HASEL scales like gamma1^2 U^2 / K_b at small angles, so the start moves
  gamma1 by c^(1/2). (Moving K_b and b by 1/c instead was tried: worse, 73
  residual evaluations against 60 on the 20 s benchmark record.)
* **time scale**: the mechanical time constant b/K_b: candidates with b times
  1/1.6, 1, 1.6 on the gain-corrected start.
* **drift**: L times 1/2.5, 1, 2.5 on the best of those.

Every candidate costs one simulation (run in parallel, on the nominal run's step
sequence); the data start is the one with the lowest cost. The rules are a table
keyed by parameter name (:data:`RULES`) so that another family adds its own.

How it is used (``identify(start='auto')``, the default): the fit runs from the
given start first, and from the data start when that fails (pinned on a
plausibility edge, refused as a mismatch, or not converged). Measured: with the
truth up to a factor 2 from nominal the nominal start walked the K_b-b-gamma1
valley to the K_b edge and the data start recovered the truth (within 0.34
standard errors); but on the benchmark's record (truth within 15 %) LM from the
data start crawled (60 residual evaluations on its first 20 s against 14 from
nominal), so the data start is the second start, not the first. Making it the
first needs an optimiser that does not crawl from anywhere in the valley. (Since
the whitened search hands over to LM in z when it stalls, the nominal start also
recovers the factor-2 record, so 'auto' rarely needs the second start.)
"""
from __future__ import annotations

import math

import numpy as np

#: family -> rule -> [(parameter, exponent of the factor), ...] (first free one is used)
RULES = {
    "curling": {
        "gain": [("gamma1", 0.5)],
        "time": [("b", 1.0)],
        "drift": [("L", 1.0)],
    },
}
TIME_FACTORS = (1.0 / 1.6, 1.6)
DRIFT_FACTORS = (1.0 / 2.5, 2.5)
#: The gain factor is clipped to this range (a start, not a fit).
GAIN_LIMITS = (1e-2, 1e2)


def gain_factor(measured, nominal) -> float:
    """Least-squares c in measured ~ c * nominal (1 when undefined)."""
    y = np.asarray(measured, float)
    s = np.asarray(nominal, float)
    den = float(s @ s)
    if den <= 0 or not math.isfinite(den):
        return 1.0
    c = float(y @ s) / den
    if not (math.isfinite(c) and c > 0):
        return 1.0
    return float(np.clip(c, *GAIN_LIMITS))


def _rule(family, rule, free, log_names):
    """(index, exponent) of the first free log-scaled parameter of a rule, or None."""
    for name, expo in RULES.get(family, {}).get(rule, []):
        if name in free and name in log_names:
            return free.index(name), expo
    return None


def moved(z, j, log_factor):
    out = np.array(z, dtype=float)
    out[j] += log_factor
    return out


def gain_start(z0, c, free, log_names, family="curling"):
    """z0 moved by the factor c along every free parameter of the gain rule (together); and their names."""
    z = np.array(z0, dtype=float)
    used = []
    if c == 1.0:
        return z, None
    for name, expo in RULES.get(family, {}).get("gain", []):
        if name in free and name in log_names:
            z[list(free).index(name)] += expo * math.log(c)
            used.append(name)
    return z, (",".join(used) or None)


def candidates(z, rule, free, log_names, family="curling"):
    """Points around z along one rule (time or drift), z itself excluded."""
    r = _rule(family, rule, list(free), log_names)
    if r is None:
        return []
    j, expo = r
    factors = TIME_FACTORS if rule == "time" else DRIFT_FACTORS
    return [moved(z, j, expo * math.log(f)) for f in factors]
