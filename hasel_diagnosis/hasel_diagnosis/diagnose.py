"""The whole diagnosis of one record: baseline fit, residual diagnostics, every
candidate fitted in parallel, ranking, diagnostics of the winner."""
from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from hasel_model import HaselParameters

from .catalogue import CATALOGUE
from .data import Record
from .experiments import EXPERIMENTS, experiment_for
from .fit import BASE_FREE, fit, fit_candidate, prepare
from .rank import BASE_COMPETITOR, rank, settle
from .residuals import describe_structure, diagnose_residual

#: base parameters outside the paper's free set that the base competitor refits (rank rule 6),
#: each within this factor of its table (or --baseline) value: the uncertainty of a circuit's
#: stated values. Unbounded, R and r_L reproduce any leakage exactly (the divider's depth and
#: time constant are all a tip record shows, docs/diagnosis.md), so leakage could never be named.
#: 1.2 (R/r_L may move by 1.44): at 1.1 a null whose R and r_L were 14 % off the table (0.86,
#: 1.14) was named leakage (R_leak 31 ohm) once the candidates were polished from both
#: starts; at 1.2 a 29.7 ohm leakage is "not a new effect" (docs/diagnosis.md).
CIRCUIT_FREE = ("R", "r_L")
CIRCUIT_SPAN = 1.2
#: relative cost of a candidate's fit (measured on 60 s records, docs/diagnosis.md).
COST_RANK = {"slew_limit": 9, "amplifier_bandwidth": 8, "retention": 7, "creep": 6, "friction": 5,
             "tip_load": 5, "leakage": 4}
#: at most this many plausible candidates lend their base parameters to a baseline refit.
MAX_REFITS = 3
#: the two leading candidates are polished with this many more evaluations before the
#: verdict (docs/diagnosis.md, "Polish of the leaders")
POLISH_NFEV = 30
POLISHED = 2


def noise_rms(y):
    """White sensor noise RMS from the raw samples: robust (MAD) second differences / sqrt(6)."""
    d2 = np.diff(np.asarray(y, float), 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def join_validation(record: Record, validation: list, gap_s: float = 30.0) -> tuple:
    """One time line: the record, then each validation record after a gap_s rest at 0 V."""
    dt = record.dt_s
    t, u, y = [record.t_s], [record.voltage_v], [record.tip_m]
    t_end = record.t_s[-1]
    val_start = None
    for v in validation:
        if abs(v.dt_s - dt) > 1e-3 * dt:
            raise ValueError(f"validation record {v.name} has spacing {v.dt_s} s, the data {dt} s")
        ng = int(round(gap_s / dt))
        tg = t_end + dt * np.arange(1, ng + 1)
        t.append(tg)
        u.append(np.zeros(ng))
        y.append(np.full(ng, np.nan))
        t0 = tg[-1] + dt
        if val_start is None:
            val_start = t0
        t.append(t0 + v.t_s)
        u.append(v.voltage_v)
        y.append(v.tip_m)
        t_end = t[-1][-1]
    return np.concatenate(t), np.concatenate(u), np.concatenate(y), val_start


def _fit_one(args):
    data, baseline, name, free, nominal = args
    t0 = time.perf_counter()
    res = fit_candidate(data, baseline, name, free=free, nominal=nominal)
    return name, res, time.perf_counter() - t0


def _polish(args):
    """A longer joint fit of one candidate from its own fitted parameters."""
    data, res, free, nfev = args
    ext = {k: v for k, v in res.params.items() if "." in k}
    out = fit(data, res.base, res.candidate, start={}, free=free, max_nfev=nfev, start_ext=ext)
    out.nfev += res.nfev
    return out if out.sse_est < res.sse_est else res


def _refit(args):
    data, P0, start, free, nfev = args
    spans = {f: CIRCUIT_SPAN for f in CIRCUIT_FREE if f in free and f not in start}
    return fit(data, P0, None, start=start, free=free, max_nfev=nfev, spans=spans)


def run(record: Record, baseline_params: HaselParameters | None = None, validation=(),
        candidates=None, workers: int = 2, free=BASE_FREE, dt_fit_s: float = 0.02,
        refit_baseline: bool = True, progress=None, fit_when_white: bool = False,
        validation_fraction: float = 1.0 / 3.0) -> dict:
    """Diagnose one record. Returns a dict with the JSON summary and the fit objects.

    When the baseline's residual is white no cause can be named (rank rule 1), so the
    candidates are not fitted unless ``fit_when_white`` (the report says so). Without
    ``validation``, the last ``validation_fraction`` of the record validates."""
    t_start = time.perf_counter()
    say = progress or (lambda msg: None)
    P0 = baseline_params or HaselParameters.default(n=4)
    sigma = noise_rms(record.tip_m)
    if validation:
        t, u, y, vstart = join_validation(record, list(validation))
        # the gap has no measurement: fill with the model's own output later (masked out)
        rec = Record.__new__(Record)
        rec.t_s, rec.voltage_v, rec.tip_m, rec.name = t, u, np.nan_to_num(y), record.name
        data = prepare(rec, validation_start_s=vstart, dt_fit_s=dt_fit_s)
        gap = np.isnan(y[::data.k][: data.t_fit.size])
        data.est &= ~gap
        data.val &= ~gap
    else:
        data = prepare(record, validation_fraction=validation_fraction, dt_fit_s=dt_fit_s)
    names = list(candidates) if candidates is not None else list(CATALOGUE)
    for nme in names:
        if nme not in CATALOGUE:
            raise KeyError(f"unknown candidate {nme!r}; catalogue: {sorted(CATALOGUE)}")
    say("fitting the baseline")
    t0 = time.perf_counter()
    if refit_baseline:
        base = fit(data, P0, None, free=free, max_nfev=40)
    else:
        base = fit(data, P0, None, free=free, max_nfev=1)
    t_base = time.perf_counter() - t0
    u_val = data.u_native[::data.k]
    u_val = np.append(u_val, u_val[-1])[: data.t_fit.size][data.val]
    diag_before = diagnose_residual(data.t_fit[data.val], u_val, data.y_fit[data.val],
                                    base.y_sim[data.val], noise_rms_m=sigma)
    results, times = {}, {}
    skipped = bool(diag_before["whiteness"]["white"]) and not fit_when_white
    if skipped:
        say("the baseline's residual is white: no candidate can be named, none is fitted")
    else:
        say(f"fitting {len(names)} candidates on {workers} worker(s)")
    # the dearest fits first, so that the two workers finish together
    order = sorted(names, key=lambda nme: -COST_RANK.get(nme, 0))
    jobs: list[tuple] = [] if skipped else [(data, base, nme, free, P0) for nme in order]
    if workers > 1 and len(jobs) > 1:
        with ProcessPoolExecutor(max_workers=workers) as ex:
            for nme, res, dt in ex.map(_fit_one, jobs):
                results[nme], times[nme] = res, dt
                say(f"  {nme}: validation fit {res.fit_validation_pct:.2f} %")
    else:
        for job in jobs:
            nme, res, dt = _fit_one(job)
            results[nme], times[nme] = res, dt
            say(f"  {nme}: validation fit {res.fit_validation_pct:.2f} %")
    white_before = diag_before["whiteness"]["white"]
    first_base_pct = base.fit_validation_pct
    # the validation fit of a model whose only error is the sensor noise
    y_val = data.y_fit[data.val]
    spread = float(np.linalg.norm(y_val - y_val.mean()))
    floor = 100.0 * (1.0 - sigma * np.sqrt(y_val.size) / spread) if spread > 0 else float("nan")
    decision = rank(base, results, white_before, noise_floor_pct=floor)
    # A candidate fitted from the nominal start may have found a better minimum of the
    # base parameters, not a better model: refit the baseline from each plausible
    # candidate's base parameters, and rank against the better baseline (not when the
    # baseline is pinned: refit_baseline=False). The gains are then the effects', not
    # the first baseline's failure.
    refits, tried = [], set()
    extra = tuple(f for f in CIRCUIT_FREE if f not in free)
    competitor = None
    pool = ProcessPoolExecutor(max_workers=workers) if workers > 1 else None
    try:
        for _ in range(2 if refit_baseline else 0):
            todo = [nme for nme in decision["plausible"][:MAX_REFITS] if nme not in tried]
            if not todo:
                break
            tried.update(todo)
            jobs = [(data, P0, {f: results[nme].params[f] for f in free}, free, 20) for nme in todo]
            # rule 6's competitor from the leading candidate's base parameters, alongside
            if competitor is None and extra:
                jobs.append((data, P0, {f: results[todo[0]].params[f] for f in free},
                             tuple(free) + extra, 12))
            fits = list(pool.map(_refit, jobs)) if pool else [_refit(j) for j in jobs]
            if competitor is None and extra:
                competitor = fits.pop()
            improved = False
            for nme, b2 in zip(todo, fits, strict=True):
                refits.append({"from": nme, "sse_est": b2.sse_est, "kept": b2.sse_est < base.sse_est,
                               "fit_validation_pct": b2.fit_validation_pct})
                if b2.sse_est < base.sse_est:
                    base, improved = b2, True
            if not improved:
                break
            say("the baseline improved from a candidate's base parameters; ranking again")
            diag_before = diagnose_residual(data.t_fit[data.val], u_val, data.y_fit[data.val],
                                            base.y_sim[data.val], noise_rms_m=sigma)
            white_before = diag_before["whiteness"]["white"]
            decision = rank(base, results, white_before, noise_floor_pct=floor)
        # The candidate fits end after a 6-evaluation joint polish (the 60 s budget of a
        # whole diagnosis): enough to rank, not to judge the winner's leftover residual
        # (rule 5). The two leaders, winner and runner-up alike, go on from where they
        # stopped, so that their separation (rule 4) is measured between equals.
        lead = [nme for nme in decision["ranking"][:POLISHED] if nme in results]
        if lead and not skipped:
            jobs = [(data, results[nme], free, POLISH_NFEV) for nme in lead]
            polished = list(pool.map(_polish, jobs)) if pool else [_polish(j) for j in jobs]
            for nme, res in zip(lead, polished, strict=True):
                if res is not results[nme]:
                    say(f"  {nme} polished: validation fit {res.fit_validation_pct:.2f} %")
                results[nme] = res
            decision = rank(base, results, white_before, noise_floor_pct=floor)
        # rule 6: the base model with its fixed circuit parameters refitted too
        if decision["cause"] and extra and refit_baseline:
            if competitor is None:
                competitor = _refit((data, P0, {f: results[decision["cause"]].params[f]
                                                for f in free}, tuple(free) + extra, 12))
            decision = rank(base, results, white_before, noise_floor_pct=floor,
                            competitor=competitor)
    finally:
        if pool:
            pool.shutdown()
    best = decision["cause"] or (decision["ranking"][0] if decision["ranking"] else None)
    ext = results[best] if best else base
    diag_after = diagnose_residual(data.t_fit[data.val], u_val, data.y_fit[data.val],
                                   ext.y_sim[data.val], noise_rms_m=sigma)
    decision = settle(decision, diag_before, diag_after, describe_structure(diag_after))
    chosen = results[decision["cause"]] if decision["cause"] else base
    experiment = None
    if len(decision["ambiguous_with"]) >= 2:
        a, b = decision["ambiguous_with"][:2]
        nm = experiment_for(a, b)
        experiment = {"separates": [a, b], "name": nm, "what": EXPERIMENTS[nm][0],
                      "how": EXPERIMENTS[nm][1]}
        decision["verdict"] += (f" To separate {a} from {b}, run: {EXPERIMENTS[nm][0]} "
                                f"(signal file {nm}.csv in the report).")
    summary = {
        "cause": decision["cause"],
        "status": decision["status"],
        "verdict": decision["verdict"],
        "plausible": decision["plausible"],
        "ranking": decision["ranking"],
        "ambiguous_with": decision["ambiguous_with"],
        "experiment": experiment,
        "partial": decision.get("partial"),
        "candidates_fitted": not skipped,
        "candidates": {nme: {"fit_validation_pct": r.fit_validation_pct,
                             "fit_estimation_pct": r.fit_estimation_pct, "aic": r.aic,
                             "bic": r.bic, "params": {k: float(v) for k, v in r.params.items()},
                             **{k: float(v) for k, v in decision["scores"][nme].items()},
                             "fit_time_s": times[nme]}
                       for nme, r in results.items()},
        "baseline": {"params": {k: float(v) for k, v in base.params.items()},
                     "fit_estimation_pct": base.fit_estimation_pct, "aic": base.aic,
                     "bic": base.bic, "refitted": bool(refit_baseline),
                     "start": "the --baseline file" if baseline_params is not None
                     else "the paper's table"},
        BASE_COMPETITOR: (None if competitor is None else
                          {"params": {k: float(v) for k, v in competitor.params.items()},
                           "fit_validation_pct": competitor.fit_validation_pct}),
        "fit_first_baseline_pct": first_base_pct,
        "fit_baseline_pct": base.fit_validation_pct,
        "fit_extended_pct": chosen.fit_validation_pct,
        "gain_pct_points": chosen.fit_validation_pct - base.fit_validation_pct,
        "best_candidate": best,
        "best_candidate_gain_pct_points": (ext.fit_validation_pct - base.fit_validation_pct
                                           if best else 0.0),
        "structure_removed": decision.get("structure_removed"),
        "misfit_remains": bool(decision.get("misfit_remains")),
        "residual_white_before": bool(white_before),
        "residual_white_after": bool(diag_after["whiteness"]["white"]
                                     if decision["cause"] else white_before),
        "noise_rms_m": sigma,
        "noise_floor_fit_pct": floor,
        "min_gain_pct_points": decision["min_gain_pp"],
        "compared_candidate": best,
        "baseline_refits": refits,
        "timing_s": {"baseline": t_base, "total": time.perf_counter() - t_start,
                     "candidates_sum": float(sum(times.values())), "workers": workers},
    }
    return {"summary": summary, "data": data, "baseline": base, "results": results,
            "diag_before": diag_before, "diag_after": diag_after, "u_val": u_val}


def default_workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))
