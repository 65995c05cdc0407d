"""Rank candidate causes and name one only when the evidence is clear.

Rules (all must hold to name a cause; thresholds and reasons):

1. The baseline's validation residual is not white (Ljung-Box p < 0.01 at 20
   lags, and its structured RMS - above the sensor noise estimated from the
   raw samples - is at least 0.1 % of the tip's range). A white residual means
   no significant unmodelled effect.
2. The candidate removes at least ``MIN_POWER_REDUCTION`` = 30 % of the
   baseline's validation residual power and gains at least ``MIN_GAIN_PP`` =
   0.3 NRMSE points, or, when the baseline is closer than 0.6 pp to the noise
   floor (the fit a perfect model would reach against the sensor noise), half
   of that headroom, but never less than ``MIN_GAIN_FLOOR_PP`` = 0.1 pp. Below
   that the "gain" is within what re-fitting the base parameters with one
   more degree of freedom buys on noise (measured on null records: < 0.05 pp,
   < 5 %). The headroom rule exists because no model can gain more than the
   headroom: with 20 um noise on a 30 mm stroke the floor is ~99.7 %, so a
   baseline at 99.45 % has 0.25 pp left, and a fixed 0.3 pp bar would refuse
   any effect that small whatever its support (a 5-6 g tip load: 65-85 % of the
   residual power removed, dAIC < -2700, docs/diagnosis.md).
3. Its AIC on the estimation part is lower by at least 10 (Burnham & Anderson's
   "essentially no support" for the worse model). AIC alone is not trusted: it
   assumes white residuals and, with a coloured residual, rewards any extra
   parameter; that is why it is a necessary, not a sufficient, condition.
4. It is clearly ahead of the runner-up: the runner-up leaves at least
   ``MIN_SEPARATION`` = 1.25 times the residual power on validation. Otherwise
   two causes explain the data about equally well and naming one would be a
   guess; both are reported as plausible.
"""
from __future__ import annotations

import math

MIN_POWER_REDUCTION = 0.30
MIN_GAIN_PP = 0.3
MIN_GAIN_FLOOR_PP = 0.1
HEADROOM_SHARE = 0.5
MAX_DELTA_AIC = -10.0
MIN_SEPARATION = 1.25


def min_gain_pp(fit_baseline_pct: float, noise_floor_pct: float | None) -> float:
    """The gain a cause must bring (rule 2): MIN_GAIN_PP, or HEADROOM_SHARE of the
    headroom between the baseline and the noise floor if that is less, never below
    MIN_GAIN_FLOOR_PP."""
    if noise_floor_pct is None or math.isnan(noise_floor_pct):
        return MIN_GAIN_PP
    headroom = max(noise_floor_pct - fit_baseline_pct, 0.0)
    return max(MIN_GAIN_FLOOR_PP, min(MIN_GAIN_PP, HEADROOM_SHARE * headroom))


def rank(baseline, candidates: dict, white_before: bool, noise_floor_pct: float | None = None):
    """Score and decide.

    Parameters
    ----------
    baseline : FitResult
    candidates : {name: FitResult}
    white_before : bool
    noise_floor_pct : float, optional
        Validation fit (NRMSE, %) of a model whose only error is the sensor noise
        (see rule 2); without it the gain bar is MIN_GAIN_PP.

    Returns
    -------
    dict with ``cause`` (name or None), ``verdict`` (text), ``ranking`` (names,
    best first), ``scores`` ({name: {...}}), ``plausible`` (names).
    """
    sse_b = baseline.sse_val
    scores = {}
    for name, c in candidates.items():
        red = 1.0 - c.sse_val / sse_b if sse_b > 0 else 0.0
        scores[name] = {"gain_pct_points": c.fit_validation_pct - baseline.fit_validation_pct,
                        "power_reduction": red, "delta_aic": c.aic - baseline.aic,
                        "delta_bic": c.bic - baseline.bic, "sse_val": c.sse_val}
    order = sorted(scores, key=lambda k: scores[k]["sse_val"])
    gain_bar = min_gain_pp(baseline.fit_validation_pct, noise_floor_pct)
    passing = [k for k in order
               if scores[k]["power_reduction"] >= MIN_POWER_REDUCTION
               and scores[k]["gain_pct_points"] >= gain_bar
               and scores[k]["delta_aic"] <= MAX_DELTA_AIC]
    cause = None
    if white_before:
        verdict = ("The baseline's validation residual is white: no significant unmodelled "
                   "effect was found.")
        passing = []
    elif not passing:
        verdict = ("The baseline's residual is structured, but no candidate of the catalogue "
                   "explains it (none passes the thresholds).")
    else:
        best = passing[0]
        others = [k for k in order if k != best]
        sep = (scores[others[0]]["sse_val"] / scores[best]["sse_val"]
               if others and scores[best]["sse_val"] > 0 else float("inf"))
        scores[best]["separation"] = sep
        if sep >= MIN_SEPARATION:
            cause = best
            verdict = (f"Cause: {best} (removes {100 * scores[best]['power_reduction']:.0f} % of "
                       f"the residual power, +{scores[best]['gain_pct_points']:.2f} pp validation "
                       f"fit, dAIC {scores[best]['delta_aic']:.0f}; runner-up {others[0]} leaves "
                       f"{sep:.2f}x its residual power).")
        else:
            verdict = (f"Ambiguous: {best} and {others[0]} explain the residual about equally "
                       f"well (power ratio {sep:.2f} < {MIN_SEPARATION}); no cause is named.")
    return {"cause": cause, "verdict": verdict, "ranking": order, "scores": scores,
            "plausible": passing, "min_gain_pp": gain_bar}
