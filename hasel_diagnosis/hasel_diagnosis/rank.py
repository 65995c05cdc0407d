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
   guess; the verdict is "ambiguous between A and B", and the experiment that
   would separate them is named (:mod:`hasel_diagnosis.experiments`).
5. The candidate leaves no structure a person should worry about
   (:func:`settle`, applied once the winner's residual is known): its
   validation residual is white (Ljung-Box p >= 0.01, or its structured RMS is
   below 0.1 % of the tip's range) *and* it removes at least
   ``MIN_STRUCTURE_REMOVED`` = 50 % of the baseline's structured residual power
   (the power above the sensor noise). Otherwise the best candidate explains
   part of the misfit at most, and the verdict is "unexplained": no name, and a
   description of what the leftover residual correlates with.
6. It beats the base model with its fixed circuit parameters refitted too
   (``R``, ``r_L``: outside the paper's free set, so a truth whose circuit
   differs from the table leaves a slow misfit that a slow candidate such as
   retention would otherwise take): that competitor must leave at least
   ``MIN_SEPARATION`` times the candidate's residual power. Its R and r_L stay
   within a factor 1.2 of the table's (``diagnose.CIRCUIT_SPAN``): unbounded, they
   reproduce any leakage exactly.

Gains are measured against the best baseline found (the first fit, or a refit
from a candidate's base parameters, :func:`hasel_diagnosis.diagnose.run`), so a
candidate cannot "gain" by having found a better minimum of the base
parameters: ``gain_pct_points`` is the effect's, not the first baseline's
failure.
"""
from __future__ import annotations

import math

MIN_POWER_REDUCTION = 0.30
MIN_GAIN_PP = 0.3
MIN_GAIN_FLOOR_PP = 0.1
HEADROOM_SHARE = 0.5
MAX_DELTA_AIC = -10.0
MIN_SEPARATION = 1.25
MIN_STRUCTURE_REMOVED = 0.5
#: name of the base-family competitor (rule 6) in rankings; never a cause.
BASE_COMPETITOR = "base+circuit"


def min_gain_pp(fit_baseline_pct: float, noise_floor_pct: float | None) -> float:
    """The gain a cause must bring (rule 2): MIN_GAIN_PP, or HEADROOM_SHARE of the
    headroom between the baseline and the noise floor if that is less, never below
    MIN_GAIN_FLOOR_PP."""
    if noise_floor_pct is None or math.isnan(noise_floor_pct):
        return MIN_GAIN_PP
    headroom = max(noise_floor_pct - fit_baseline_pct, 0.0)
    return max(MIN_GAIN_FLOOR_PP, min(MIN_GAIN_PP, HEADROOM_SHARE * headroom))


def rank(baseline, candidates: dict, white_before: bool, noise_floor_pct: float | None = None,
         competitor=None):
    """Score and decide.

    Parameters
    ----------
    baseline : FitResult
    candidates : {name: FitResult}
    white_before : bool
    noise_floor_pct : float, optional
        Validation fit (NRMSE, %) of a model whose only error is the sensor noise
        (see rule 2); without it the gain bar is MIN_GAIN_PP.
    competitor : FitResult, optional
        The base model with its fixed circuit parameters freed (rule 6).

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
    cause, status, amb = None, None, []
    if white_before:
        verdict = ("The baseline's validation residual is white: no significant unmodelled "
                   "effect was found.")
        passing, status = [], "white"
    elif not passing:
        verdict = ("Unexplained: the baseline's residual is structured, but no candidate of the "
                   "catalogue explains it (none passes the thresholds).")
        status = "no_candidate"
    else:
        best = passing[0]
        others = [k for k in order if k != best]
        sep = (scores[others[0]]["sse_val"] / scores[best]["sse_val"]
               if others and scores[best]["sse_val"] > 0 else float("inf"))
        scores[best]["separation"] = sep
        comp_ratio = (competitor.sse_val / scores[best]["sse_val"]
                      if competitor is not None and scores[best]["sse_val"] > 0 else float("inf"))
        scores[best]["separation_from_base_circuit"] = comp_ratio
        if sep < MIN_SEPARATION:
            close = [k for k in others if scores[k]["sse_val"] < MIN_SEPARATION * scores[best]["sse_val"]]
            amb = [best, *close]
            status = "ambiguous"
            verdict = (f"Ambiguous between {' and '.join(amb)}: they explain the residual about "
                       f"equally well (power ratio {sep:.2f} < {MIN_SEPARATION}); no cause is named.")
        elif comp_ratio < MIN_SEPARATION:
            status = "base_parameters"
            verdict = (f"Not a new effect: {best} fits about as well as the base model with its "
                       f"fixed circuit parameters (R, r_L) refitted (power ratio {comp_ratio:.2f} < "
                       f"{MIN_SEPARATION}); the record differs from the parameter table, and no "
                       "cause is named.")
        else:
            cause, status = best, "named"
            verdict = (f"Cause: {best} (removes {100 * scores[best]['power_reduction']:.0f} % of "
                       f"the residual power, +{scores[best]['gain_pct_points']:.2f} pp validation "
                       f"fit, dAIC {scores[best]['delta_aic']:.0f}; runner-up {others[0] if others else '-'} "
                       f"leaves {sep:.2f}x its residual power).")
    return {"cause": cause, "verdict": verdict, "ranking": order, "scores": scores,
            "plausible": passing, "min_gain_pp": gain_bar, "status": status,
            "ambiguous_with": amb}


def structured_power(d: dict) -> float:
    """Residual power above the sensor noise (m^2) of a :func:`diagnose_residual` result."""
    return float(d["structured_rms_m"]) ** 2


def settle(decision: dict, diag_before: dict, diag_after: dict, leftover: str) -> dict:
    """Rule 5: keep a named cause only if it leaves a white residual and removes at least
    MIN_STRUCTURE_REMOVED of the baseline's structured power; otherwise "unexplained".
    ``diag_after`` is the diagnostics of the best candidate's residual (named or not), and
    ``leftover`` a sentence on what that residual correlates with. Returns the decision
    updated (``structure_removed``, ``misfit_remains``)."""
    out = dict(decision)
    sb, sa = structured_power(diag_before), structured_power(diag_after)
    removed = 1.0 - sa / sb if sb > 0 else 0.0
    white_after = bool(diag_after["whiteness"]["white"])
    out["structure_removed"] = removed
    out["misfit_remains"] = not white_after
    if out["status"] == "white":
        out["misfit_remains"] = False
        return out
    if out["cause"] is not None and (not white_after or removed < MIN_STRUCTURE_REMOVED):
        best = out["cause"]
        why = ("its residual is still structured" if not white_after else
               f"it removes only {100 * removed:.0f} % of the structured residual power "
               f"(< {100 * MIN_STRUCTURE_REMOVED:.0f} %)")
        out["verdict"] = (f"Unexplained: the best candidate, {best}, improves the fit "
                          f"(+{out['scores'][best]['gain_pct_points']:.2f} pp) but {why}; it is "
                          f"not named. Leftover residual: {leftover}.")
        out["cause"], out["status"], out["partial"] = None, "unexplained", best
    elif out["cause"] is None and out["status"] in ("no_candidate",):
        out["verdict"] += f" Residual: {leftover}."
    return out
