"""Grey-box fits and the diagnosis of one record for the Peano-HASEL family.

The same procedure as the curling family's (:mod:`hasel_diagnosis.fit`,
:mod:`hasel_diagnosis.diagnose`): a baseline fit of the free base parameters on
the estimation part, then each candidate (the base model plus one element)
fitted on the same part, scored on the validation part and ranked by
:func:`hasel_diagnosis.rank.rank` (the same rules), with the residual
diagnostics of :func:`hasel_diagnosis.residuals.diagnose_residual`. The model is
hasel_model's Peano family simulated by :class:`.peano_reduced.PeanoReducedSimulator`.

Candidates (``PEANO_CANDIDATES``), with ranges in the family's own coordinates
(q in m, forces in N):

* ``sensor_averaging`` (output): the recorded position is the trailing mean of
  the true one over ``window_s`` (a laser sensor's internal averaging);
* ``sensor_offset`` (output): a constant offset ``offset_m`` of the reading;
  (both applied by the catalogue's stages, :mod:`hasel_diagnosis.catalogue`; the
  ranges here are the family's);
* ``retention`` (PH, electrical): a C_r || R_r branch in series with C(q), the
  charge retained after the voltage falls (incomplete return);
* ``creep`` (PH, mechanical): a viscoelastic Maxwell branch K_c, tau_c on q.

The fit is scipy.optimize.least_squares (trust-region reflective) on
log-parameters (linear for signed ones), from each candidate's starting grid.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from hasel_model.peano import PeanoParameters

from .catalogue import CATALOGUE, SignalStage
from .fit import FitResult, _aic_bic, nrmse_fit_pct
from .peano_reduced import PeanoReducedSimulator
from .rank import rank, settle
from .residuals import describe_structure, diagnose_residual

#: base parameters freed by default, with their fit bounds (SI): the films'
#: stiffness, the permittivity (the electrostatic gain), the shape-change damping
#: and the series resistance.
BASE_BOUNDS = {"k": (5.0, 5000.0), "eps_r": (1.0, 30.0), "b": (1e-7, 1.0), "r": (1e3, 1e9),
               "m": (0.02, 1.0)}
BASE_FREE = ("k", "eps_r", "b", "r")
#: default integration step of the fits, s (PeanoData.h_s): below 2 / omega of the
#: zipping limits' barrier (omega h = 0.77 for the published stack). The step's error
#: must stay below the effects sought: on a synthetic record that rings at 8 Hz with
#: zeta ~ 0.1 the true parameters fit 97.9 % at 2 ms, 99.1 % at 1 ms, 99.6 % at 0.5 ms
#: (the model's own fast path: 99.6 %); an integrator error that large is "explained"
#: by a short sensor average. The measured step is averaged over 0.6 s by its sensor
#: (1 ms and 2 ms differ by 0.03 pp there).
FIT_STEP_S = 1e-3
#: series resistance of the "fast circuit" start of the candidates' second base start.
DYNAMIC_RESET_R_OHM = 1e5
#: rank's status -> the summary's ``verdict_kind`` (rank.settle's "unexplained" included).
VERDICT_KIND = {"named": "cause", "ambiguous": "ambiguous", "white": "no discovery",
                "no_candidate": "unexplained", "unexplained": "unexplained",
                "base_parameters": "unexplained"}


@dataclass(frozen=True)
class Spec:
    """A candidate parameter: name, unit, fit bounds, starting values, signed."""

    name: str
    unit: str
    bounds: tuple
    starts: tuple
    signed: bool = False
    doc: str = ""


#: name -> (kind, (Spec, ...)); kind "output" acts on the simulated position,
#: "ph" sets the shared element slots of the model.
PEANO_CANDIDATES: dict[str, tuple[str, tuple[Spec, ...]]] = {
    "sensor_averaging": ("output", (Spec("window_s", "s", (0.011, 2.0), (0.1, 0.5),
                                         doc="length of the sensor's trailing moving average"),)),
    "sensor_offset": ("output", (Spec("offset_m", "m", (-2e-3, 2e-3), (5e-5,), signed=True,
                                      doc="reading of the sensor with the stack at rest"),)),
    "retention": ("ph", (Spec("C_r", "F", (1e-10, 1e-5), (1e-8, 1e-7),
                              doc="retention capacitance in series with C(q) (C is 0.3-6 nF)"),
                         Spec("R_r", "ohm", (1e6, 1e13), (3e8, 1e10),
                              doc="bleed resistance of the retained charge"))),
    "creep": ("ph", (Spec("K_c", "N/m", (1.0, 1e4), (30.0, 300.0),
                          doc="stiffness of the Maxwell branch on q"),
                     Spec("tau_c", "s", (0.05, 200.0), (1.0, 10.0),
                          doc="relaxation time of the Maxwell branch"))),
}


@dataclass
class PeanoData:
    """One record prepared for a Peano fit: voltage and position on a uniform step,
    with the estimation and validation masks (samples scored)."""

    dt_s: float
    voltage_v: np.ndarray
    y_m: np.ndarray
    est: np.ndarray
    val: np.ndarray
    name: str = "record"
    h_s: float = FIT_STEP_S

    def __post_init__(self):
        self.voltage_v = np.asarray(self.voltage_v, float)
        self.y_m = np.asarray(self.y_m, float)
        self.est = np.asarray(self.est, bool)
        self.val = np.asarray(self.val, bool)
        n = self.voltage_v.size
        for nm, a in (("y_m", self.y_m), ("est", self.est), ("val", self.val)):
            if a.shape != (n,):
                raise ValueError(f"{self.name}: {nm} has shape {a.shape}, the voltage ({n},)")
        if np.any(self.est & self.val):
            raise ValueError(f"{self.name}: estimation and validation samples overlap")
        if self.est.sum() < 50 or self.val.sum() < 50:
            raise ValueError(f"{self.name}: need >= 50 estimation and validation samples, got "
                             f"{int(self.est.sum())} and {int(self.val.sum())}")
        if not (np.all(np.isfinite(self.voltage_v)) and np.all(np.isfinite(self.y_m[self.est | self.val]))):
            raise ValueError(f"{self.name}: voltage and scored positions must be finite")
        self.t_s = np.arange(n) * self.dt_s
        last = int(np.flatnonzero(self.est)[-1]) + 1
        self.n_est_span = last      # estimation fits simulate only up to here


class PeanoCandidateModel:
    """Base Peano model + at most one candidate, as a function of the free values."""

    def __init__(self, data: PeanoData, base: PeanoParameters, candidate: str | None, free=BASE_FREE):
        self.data, self.base, self.candidate = data, base, candidate
        for f in free:
            if f not in BASE_BOUNDS:
                raise ValueError(f"cannot free {f!r}; free base parameters: {sorted(BASE_BOUNDS)}")
        if candidate is not None and candidate not in PEANO_CANDIDATES:
            raise KeyError(f"unknown Peano candidate {candidate!r}; candidates: {sorted(PEANO_CANDIDATES)}")
        self.free = tuple(free)
        self.kind: str | None
        self.specs: tuple[Spec, ...]
        self.kind, self.specs = PEANO_CANDIDATES[candidate] if candidate else (None, ())
        self.ext_names = tuple(f"{candidate}.{s.name}" for s in self.specs)
        self.names = self.free + self.ext_names

    def split(self, values):
        values = np.asarray(values, float)
        b = dict(zip(self.free, values[: len(self.free)], strict=True))
        e = dict(zip(self.ext_names, values[len(self.free):], strict=True))
        return b, e

    def simulate(self, values, n: int | None = None) -> np.ndarray:
        b, e = self.split(values)
        P = self.base.replace(**b)
        d = self.data
        sim = PeanoReducedSimulator(P, e if self.kind == "ph" else None, h_s=d.h_s)
        y = sim.run(d.dt_s, d.voltage_v[: n or d.voltage_v.size])
        if self.kind == "output":   # the catalogue's measurement-chain stage (one home)
            assert self.candidate is not None
            stage = CATALOGUE[self.candidate](**{k.split(".", 1)[1]: v for k, v in e.items()})
            assert isinstance(stage, SignalStage)               # an "output" candidate
            y = stage.apply(d.t_s[: y.size], y)
        return y

    # transforms between values and the optimiser's coordinates
    def bounds(self):
        lo = [np.log(BASE_BOUNDS[f][0]) for f in self.free]
        hi = [np.log(BASE_BOUNDS[f][1]) for f in self.free]
        for s in self.specs:
            lo.append(s.bounds[0] / _lin(s) if s.signed else np.log(s.bounds[0]))
            hi.append(s.bounds[1] / _lin(s) if s.signed else np.log(s.bounds[1]))
        return np.array(lo), np.array(hi)

    def to_z(self, values):
        z = []
        for i, v in enumerate(values):
            s = self.specs[i - len(self.free)] if i >= len(self.free) else None
            z.append(v / _lin(s) if (s and s.signed) else np.log(v))
        return np.array(z)

    def from_z(self, z):
        out = []
        for i, zi in enumerate(z):
            s = self.specs[i - len(self.free)] if i >= len(self.free) else None
            out.append(zi * _lin(s) if (s and s.signed) else np.exp(zi))
        return np.array(out)


def _lin(spec) -> float:
    """Scale of a signed parameter in the optimiser (its largest bound / 10)."""
    return max(abs(spec.bounds[0]), abs(spec.bounds[1])) / 10.0


def fit_peano(data: PeanoData, base: PeanoParameters, candidate: str | None = None,
              free=BASE_FREE, start: dict | None = None, max_nfev: int = 15,
              starts_ext=None, scan_nfev: int = 3, base_starts=None) -> FitResult[PeanoParameters]:
    """Fit the free base parameters (and the candidate's) on the estimation samples.

    Parameters
    ----------
    data : PeanoData
    base : PeanoParameters
        Start of the free base parameters and value of the fixed ones.
    candidate : str or None
        A name of ``PEANO_CANDIDATES`` or None (the baseline).
    start : dict, optional
        Starting values of base parameters by name.
    starts_ext : list of tuple, optional
        Starting values of the candidate's parameters (default: its grid). Every start
        (grid point x base start) gets a short joint fit of ``scan_nfev`` evaluations;
        the best one is polished with ``max_nfev``.
    base_starts : list of dict, optional
        Further starts of base parameters (by name, the others from ``start``/``base``).
    """
    model = PeanoCandidateModel(data, base, candidate, free)
    start = dict(start or {})
    xb = [float(start.get(f, base.values[f])) for f in model.free]
    lo, hi = model.bounds()
    y, est = data.y_m, data.est
    n_sim = data.n_est_span
    est_s = est[:n_sim]
    scale = max(float(np.std(y[est])), 1e-9)

    def resid(z):
        try:
            ys = model.simulate(model.from_z(z), n=n_sim)
        except (ValueError, FloatingPointError, ZeroDivisionError):
            return np.full(int(est_s.sum()), 1e3)
        r = (ys[est_s] - y[:n_sim][est_s]) / scale
        return r if np.all(np.isfinite(r)) else np.full(int(est_s.sum()), 1e3)

    nfev = 0
    if model.specs:
        # every point of the candidate's grid gets a short joint fit (the base parameters
        # have bent to absorb the effect, so a scan with them held picks the wrong point)
        # the i-th start of every parameter together (not their product: fits are dear)
        n_st = max(len(s.starts) for s in model.specs)
        grid = starts_ext or [tuple(s.starts[i % len(s.starts)] for s in model.specs) for i in range(n_st)]
        xbs = [xb] + [[float(bs.get(f, v)) for f, v in zip(model.free, xb, strict=True)]
                      for bs in (base_starts or ())]
        sol = None
        for pt, xb_i in itertools.product(grid, xbs):
            z = np.clip(model.to_z(np.array(xb_i + list(pt))), lo + 1e-9, hi - 1e-9)
            s1 = least_squares(resid, z, bounds=(lo, hi), method="trf", diff_step=1e-3,
                               max_nfev=scan_nfev)
            nfev += s1.nfev
            if sol is None or s1.cost < sol.cost:
                sol = s1
        assert sol is not None               # the scan has at least one point
        z0 = sol.x
    else:
        z0 = np.clip(model.to_z(np.array(xb)), lo + 1e-9, hi - 1e-9)
    sol = least_squares(resid, z0, bounds=(lo, hi), method="trf", diff_step=1e-3, xtol=1e-6,
                        ftol=1e-6, max_nfev=max_nfev)
    nfev += sol.nfev
    values = model.from_z(sol.x)
    failed = ""
    try:
        ys = model.simulate(values)
    except (ValueError, FloatingPointError, ZeroDivisionError) as exc:
        # fitted on the estimation span, it fails beyond it: scored as a model that
        # predicts the rest (0), never as a good one
        ys, failed = np.zeros(data.y_m.size), f"; simulation of the whole record failed: {exc}"
    b, e = model.split(values)
    n_est = int(est.sum())
    sse = float(np.sum((ys[est] - y[est]) ** 2))
    aic, bic = _aic_bic(sse, n_est, len(values))
    return FitResult(candidate=candidate, params={**b, **e}, base=base.replace(**b), y_sim=ys,
                     fit_estimation_pct=nrmse_fit_pct(y[est], ys[est]),
                     fit_validation_pct=nrmse_fit_pct(y[data.val], ys[data.val]),
                     sse_est=sse, n_est=n_est, sse_val=float(np.sum((ys[data.val] - y[data.val]) ** 2)),
                     k_params=len(values), aic=aic, bic=bic, nfev=nfev,
                     success=bool(sol.success) and not failed, message=str(sol.message) + failed)


def noise_rms(y, mask=None) -> float:
    """White sensor noise RMS: robust (MAD) second differences / sqrt(6), on the scored samples."""
    y = np.asarray(y, float)
    d2 = np.diff(y, 2)
    if mask is not None:
        m = np.asarray(mask, bool)
        d2 = d2[m[2:] & m[1:-1] & m[:-2]]
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / np.sqrt(6.0))


def diagnose_peano(data: PeanoData, base: PeanoParameters, candidates=None, free=BASE_FREE,
                   max_nfev: int = 15, baseline_nfev: int = 25, progress=None) -> dict:
    """Baseline, every candidate, ranking; the same summary keys as :func:`hasel_diagnosis.diagnose.run`."""
    import time

    say = progress or (lambda msg: None)
    names = list(candidates) if candidates is not None else list(PEANO_CANDIDATES)
    for nm in names:
        if nm not in PEANO_CANDIDATES:
            raise KeyError(f"unknown Peano candidate {nm!r}; candidates: {sorted(PEANO_CANDIDATES)}")
    # The baseline gets the same two base starts as every candidate (the given base and
    # its dynamics reset, see below), so that a candidate's gain is never the gain of a
    # better start.
    reset = {"b": base.b, "r": DYNAMIC_RESET_R_OHM}
    t0 = time.perf_counter()
    basefit = fit_peano(data, base, None, free=free, max_nfev=baseline_nfev)
    b2 = fit_peano(data, base, None, free=free, start=reset, max_nfev=baseline_nfev)
    if b2.sse_est < basefit.sse_est:
        basefit = b2
    times = {"baseline": time.perf_counter() - t0}
    say(f"baseline: validation fit {basefit.fit_validation_pct:.2f} %")
    sigma = noise_rms(data.y_m, data.est | data.val)
    val = data.val
    diag_before = diagnose_residual(data.t_s[val], data.voltage_v[val], data.y_m[val],
                                    basefit.y_sim[val], noise_rms_m=sigma)
    # Two base starts for every candidate: the baseline fit, and the baseline's statics
    # with the dynamics reset. The statics (k, eps_r) are pinned by the record's plateaus;
    # the dynamics (b, r) are what a baseline bends to mimic an unmodelled lag or filter
    # (on the measured step: r 1e7 ohm, r C ~ 60 ms, and an overdamped b), and from there
    # the true cause does not fit (docs/real_data.md). Reset: the nominal b and a fast
    # circuit (r = DYNAMIC_RESET_R_OHM, r C < 1 ms).
    results = {}
    for nm in names:
        t1 = time.perf_counter()
        results[nm] = fit_peano(data, basefit.base, nm, free=free, max_nfev=max_nfev,
                                base_starts=[reset])
        times[nm] = time.perf_counter() - t1
        say(f"  {nm}: validation fit {results[nm].fit_validation_pct:.2f} %")
    yv = data.y_m[val]
    spread = float(np.linalg.norm(yv - yv.mean()))
    floor = 100.0 * (1.0 - sigma * np.sqrt(yv.size) / spread) if spread > 0 else float("nan")
    white = bool(diag_before["whiteness"]["white"])
    decision = rank(basefit, results, white, noise_floor_pct=floor)
    # A candidate may have found a better minimum of the base parameters, not a better
    # model: refit the baseline from the best plausible candidate's base parameters and
    # rank again against the better baseline (as hasel_diagnosis.diagnose does).
    refits = []
    for nm in decision["plausible"][:1]:
        t1 = time.perf_counter()
        b3 = fit_peano(data, base, None, free=free, max_nfev=max_nfev,
                       start={f: results[nm].params[f] for f in free})
        times["baseline_refit"] = time.perf_counter() - t1
        refits.append({"from": nm, "sse_est": b3.sse_est, "kept": b3.sse_est < basefit.sse_est})
        if b3.sse_est < basefit.sse_est:
            basefit = b3
            say(f"baseline refitted from {nm}'s base parameters: validation fit "
                f"{basefit.fit_validation_pct:.2f} %; ranking again")
            diag_before = diagnose_residual(data.t_s[val], data.voltage_v[val], data.y_m[val],
                                            basefit.y_sim[val], noise_rms_m=sigma)
            white = bool(diag_before["whiteness"]["white"])
            decision = rank(basefit, results, white, noise_floor_pct=floor)
    best = decision["cause"] or (decision["ranking"][0] if decision["ranking"] else None)
    ext = results[best] if best else basefit
    diag_after = diagnose_residual(data.t_s[val], data.voltage_v[val], data.y_m[val],
                                   ext.y_sim[val], noise_rms_m=sigma)
    # rule 5 (rank.settle), as on the curling path: a cause is named only when it leaves a
    # white residual and removes at least half of the structured residual power
    decision = settle(decision, diag_before, diag_after, describe_structure(diag_after))
    chosen = results[decision["cause"]] if decision["cause"] else basefit
    verdict_kind = VERDICT_KIND.get(decision["status"], "unexplained")
    return {
        "cause": decision["cause"], "verdict": decision["verdict"], "verdict_kind": verdict_kind,
        "ranking": decision["ranking"], "plausible": decision["plausible"], "scores": decision["scores"],
        "baseline": basefit, "results": results, "extended": chosen, "compared": best,
        "fit_baseline_pct": basefit.fit_validation_pct, "fit_extended_pct": chosen.fit_validation_pct,
        "gain_pct_points": chosen.fit_validation_pct - basefit.fit_validation_pct,
        "residual_white_before": white,
        "residual_white_after": bool(diag_after["whiteness"]["white"]) if decision["cause"] else white,
        "diag_before": diag_before, "diag_after": diag_after, "noise_rms_m": sigma,
        "noise_floor_fit_pct": floor, "times_s": times, "baseline_refits": refits,
        "status": decision["status"], "partial": decision.get("partial"),
        "structure_removed": decision.get("structure_removed"),
    }


def spec_of(name: str) -> dict:
    """{param: Spec} of a candidate (for units in reports)."""
    return {s.name: s for s in PEANO_CANDIDATES[name][1]}
