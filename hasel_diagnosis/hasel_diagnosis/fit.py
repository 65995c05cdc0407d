"""Grey-box fits of the baseline and of each candidate on measured records.

The model of a fit is the base model with free parameters (default the
paper's K_b, b, L, gamma1, gamma2) plus at most one catalogue candidate whose
parameters are named ``<candidate>.<param>``. Simulation uses the reduced
simulator (:mod:`hasel_diagnosis.reduced`) on a coarse grid (default 20 ms),
the measured tip taken at the grid points; signal-chain stages
act on the full-rate voltage and on the simulated tip. The fit is
scipy.optimize.least_squares (trust-region reflective, which is
Levenberg-Marquardt-like with bounds) on log-parameters.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Generic, TypeVar

import numpy as np
from scipy.optimize import least_squares

from hasel_model import HaselParameters

from .catalogue import CATALOGUE, SignalStage
from .data import Record
from .reduced import ReducedSimulator

#: the paper's free set.
BASE_FREE = ("K_b", "b", "L", "gamma1", "gamma2")
#: relative bounds of the base parameters around their start (log-space box).
BASE_SPAN = 20.0


def nrmse_fit_pct(y, y_hat) -> float:
    """100 (1 - ||y - y_hat|| / ||y - mean(y)||), %."""
    y, y_hat = np.asarray(y, float), np.asarray(y_hat, float)
    den = np.linalg.norm(y - y.mean())
    if den == 0:
        return float("nan")
    return float(100.0 * (1.0 - np.linalg.norm(y - y_hat) / den))


@dataclass
class FitData:
    """A record prepared for fitting: estimation and validation parts on one time line."""

    record: Record
    dt_fit_s: float
    k: int                      # native samples per fit interval
    u_native: np.ndarray        # (k * (M-1),) native voltage samples used
    t_fit: np.ndarray           # (M,) fit grid
    y_fit: np.ndarray           # (M,) measured tip, window-averaged at the grid points
    est: np.ndarray             # bool (M,)
    val: np.ndarray             # bool (M,)
    t_native: np.ndarray | None = field(repr=False, default=None)


def prepare(record: Record, validation_fraction: float = 1.0 / 3.0, dt_fit_s: float = 0.02,
            validation_start_s: float | None = None) -> FitData:
    """Put a record on the fit grid and split it (validation = the last part)."""
    dt = record.dt_s
    k = max(1, int(round(dt_fit_s / dt)))
    M = (record.t_s.size - 1) // k + 1
    u = record.voltage_v[: (M - 1) * k]
    y = record.tip_m
    idx = np.arange(M) * k
    y_fit = y[idx]   # point samples: aligned with the simulated grid points
    t_fit = record.t_s[idx]
    if validation_start_s is None:
        validation_start_s = t_fit[-1] * (1.0 - validation_fraction)
    val = t_fit >= validation_start_s
    if val.sum() < 20 or (~val).sum() < 20:
        raise ValueError("estimation and validation parts need >= 20 fit samples each; "
                         f"got {(~val).sum()} and {val.sum()} (record {record.t_s[-1]:.3g} s)")
    return FitData(record, k * dt, k, u, t_fit, y_fit, ~val, val, record.t_s[: (M - 1) * k])


#: an input stage's output within this fraction of the largest |U| of the command is set
#: to the command (1 V at 10 kV: a tip change of < 10 um at full stroke).
SNAP_FRACTION = 1e-4


def snap_to_command(u_stage, u_cmd):
    """The input stage's voltage, set equal to the (piecewise constant) command where it is
    within SNAP_FRACTION of it. The simulator steps every interval whose input changes at
    the native rate; a low-pass's output changes at every sample, forever, and made an
    amplifier-bandwidth fit 20x dearer than the others. After the snap the input is
    constant again once the filter has settled."""
    u_stage = np.asarray(u_stage, float)
    tol = SNAP_FRACTION * max(1.0, float(np.max(np.abs(u_cmd))))
    return np.where(np.abs(u_stage - u_cmd) <= tol, u_cmd, u_stage)


#: the parameter class of a fit's base: HaselParameters (fit), PeanoParameters (fit_peano)
ParamsT = TypeVar("ParamsT")


@dataclass
class FitResult(Generic[ParamsT]):
    """Outcome of one fit."""

    candidate: str | None
    params: dict                 # every free parameter, SI
    base: ParamsT
    y_sim: np.ndarray            # on the fit grid
    fit_estimation_pct: float
    fit_validation_pct: float
    sse_est: float
    n_est: int
    sse_val: float
    k_params: int
    aic: float
    bic: float
    nfev: int
    success: bool
    message: str = ""

    def to_json(self) -> dict:
        return {"candidate": self.candidate, "params": {k: float(v) for k, v in self.params.items()},
                "fit_estimation_pct": self.fit_estimation_pct,
                "fit_validation_pct": self.fit_validation_pct, "aic": self.aic, "bic": self.bic,
                "k_params": self.k_params, "nfev": self.nfev, "success": self.success}


class CandidateModel:
    """Base model + at most one candidate, evaluated on a FitData's grid."""

    def __init__(self, data: FitData, base: HaselParameters, candidate: str | None,
                 free=BASE_FREE):
        self.data = data
        self.base = base
        self.candidate = candidate
        self.free_base = tuple(free)
        for f in self.free_base:
            if f not in base.values:
                raise ValueError(f"cannot free {f!r}: not a base parameter")
        self.cls = CATALOGUE[candidate] if candidate else None
        self.ext_names = tuple(f"{candidate}.{s.name}" for s in self.cls.PARAMS) if self.cls else ()
        self.names = self.free_base + self.ext_names
        #: the full fast path (inertia kept) instead of the quasi-static one: for candidates
        #: whose visible effect is inertial (a tip load's M/b is 10-20 ms, not 0.18 ms).
        self.inertial = bool(getattr(self.cls, "inertial", False))
        #: step times replayed by the full fast path (set by :meth:`freeze_steps`).
        self.steps = None
        #: the plant's last run for an output-stage candidate (its base parameters, tip).
        self._plant_key: tuple[float, ...] | None = None
        self._plant_y: np.ndarray | None = None

    def split(self, values):
        b = dict(zip(self.free_base, values[: len(self.free_base)], strict=False))
        e = dict(zip(self.ext_names, values[len(self.free_base):], strict=False))
        return b, e

    def simulate(self, values) -> np.ndarray:
        b, e = self.split(np.asarray(values, float))
        P = self.base.replace(**b)
        d = self.data
        u = d.u_native
        kind = self.cls.kind if self.cls else None
        stage = None
        if kind in ("input", "output"):
            assert self.cls is not None
            stage = self.cls(**{k.split(".", 1)[1]: v for k, v in e.items()})
        if kind == "input":
            assert isinstance(stage, SignalStage)            # kind says so
            u = snap_to_command(stage.apply(d.t_native, u), u)
        key = tuple(float(v) for v in b.values())
        if kind == "output" and key == self._plant_key:
            assert self._plant_y is not None
            y = self._plant_y   # an output stage alone moved: the plant's run is the same
        else:
            sim = ReducedSimulator(P, e if kind == "ph" else None)
            if self.inertial:
                y, self._last_steps = sim.run_full(d.t_fit, d.t_native, u, steps=self.steps)
            else:
                y = sim.run(d.dt_fit_s, u, d.k)
            if kind == "output":
                self._plant_key, self._plant_y = key, y
        if kind == "output":
            assert isinstance(stage, SignalStage)            # kind says so
            y = stage.apply(d.t_fit, y)
        return y

    def freeze_steps(self, values) -> None:
        """For an inertial model: an adaptive run at ``values`` fixes the step times that
        later simulations replay, so the output is smooth in the parameters (finite
        differences); no-op otherwise. ``freeze_steps(None)`` goes back to adaptive."""
        self.steps = None
        if self.inertial and values is not None:
            self.simulate(values)
            self.steps = self._last_steps


def _aic_bic(sse, n, k):
    s = max(sse / n, 1e-300)
    return float(n * np.log(s) + 2 * k), float(n * np.log(s) + k * np.log(n))


def fit(data: FitData, base: HaselParameters, candidate: str | None = None,
        start: dict | None = None, free=BASE_FREE, max_nfev: int = 15,
        n_starts: int = 1, start_ext: dict | None = None,
        spans: dict | None = None) -> FitResult[HaselParameters]:
    """Fit the free base parameters (and the candidate's) on the estimation part.

    Parameters
    ----------
    data : FitData
    base : HaselParameters
        Starting (and fixed) base parameters.
    candidate : str or None
        Catalogue name, or None for the baseline.
    start : dict, optional
        Starting values by name (e.g. a baseline fit's params).
    spans : dict, optional
        ``{name: factor}``: that base parameter stays within [start / factor, start * factor]
        (default BASE_SPAN).
    """
    model = CandidateModel(data, base, candidate, free)
    start = dict(start or {})
    x_base = np.array([float(start.get(f, base.values[f][0])) for f in model.free_base])
    span = np.array([float((spans or {}).get(f, BASE_SPAN)) for f in model.free_base])
    lo_b, hi_b = np.log(x_base / span), np.log(x_base * span)
    specs = model.cls.PARAMS if model.cls else ()
    nb = len(model.free_base)
    # fit coordinates: log(value), or value / scale for signed parameters (offsets)
    signed = np.array([False] * nb + [bool(s.signed) for s in specs], bool)
    unit = np.array([1.0] * nb + [float(s.scale) for s in specs])

    def to_z(v):
        v = np.asarray(v, float)
        return np.where(signed, v / unit, np.log(np.where(signed, 1.0, v)))

    def from_z(z):
        z = np.asarray(z, float)
        return np.where(signed, z * unit, np.exp(np.where(signed, 0.0, z)))

    lo_e = to_z([1.0] * nb + [s.fit_bounds[0] for s in specs])[nb:]
    hi_e = to_z([1.0] * nb + [s.fit_bounds[1] for s in specs])[nb:]
    lo, hi = np.concatenate([lo_b, lo_e]), np.concatenate([hi_b, hi_e])
    y = data.y_fit
    est = data.est
    scale = max(float(np.std(y[est])), 1e-9)

    def resid(z):
        try:
            ys = model.simulate(from_z(z))
        except (ValueError, FloatingPointError, ZeroDivisionError):
            return np.full(int(est.sum()), 1e3)
        r = (ys[est] - y[est]) / scale
        if not np.all(np.isfinite(r)):
            return np.full(int(est.sum()), 1e3)
        return r

    # starts pair the i-th initial value of every parameter (at most max(len) starts)
    n_st = max((len(s.initial) for s in specs), default=1)
    starts = [tuple(s.initial[i % len(s.initial)] for s in specs) for i in range(n_st)]
    starts = starts[:max(1, int(n_starts))]
    if specs and start_ext is not None:
        starts = [tuple(start_ext[f"{candidate}.{s.name}"] for s in specs)]
    best = None
    nfev = 0
    for st in starts:
        z0 = to_z(np.concatenate([x_base, np.asarray(st, float)]))
        z0 = np.clip(z0, lo + 1e-9, hi - 1e-9)
        model.freeze_steps(from_z(z0))
        sol = least_squares(resid, z0, bounds=(lo, hi), method="trf", x_scale=1.0,
                            diff_step=1e-4, xtol=1e-5, ftol=1e-5, max_nfev=max_nfev)
        nfev += sol.nfev
        if best is None or sol.cost < best.cost:
            best = sol
    assert best is not None                  # at least one start
    values = from_z(best.x)
    model.freeze_steps(None)
    ys = model.simulate(values)
    b, e = model.split(values)
    n_est = int(est.sum())
    sse = float(np.sum((ys[est] - y[est]) ** 2))
    k = len(values)
    aic, bic = _aic_bic(sse, n_est, k)
    return FitResult(candidate=candidate, params={**b, **e}, base=base.replace(**b), y_sim=ys,
                     fit_estimation_pct=nrmse_fit_pct(y[est], ys[est]),
                     fit_validation_pct=nrmse_fit_pct(y[data.val], ys[data.val]),
                     sse_est=sse, n_est=n_est, sse_val=float(np.sum((ys[data.val] - y[data.val]) ** 2)),
                     k_params=k, aic=aic, bic=bic, nfev=nfev,
                     success=bool(best.success), message=str(best.message))


def within_grid(candidate: str, ext: dict) -> dict:
    """Candidate parameters clipped into the span of the catalogue's starting grid.

    With the base held, stage 1 often switches an effect off (a tip load to its 1e-5 kg
    bound: the held base has absorbed part of it); a short joint polish that starts there
    crawls back over decades in log space (m_L 1e-5 -> 1e-3 kg in 12 evaluations, the truth
    5.6e-3 kg). From the grid's end it needs one factor of a few. The polish result is kept
    only when it beats stage 1, so a clip never makes a fit worse."""
    out = dict(ext)
    for s in CATALOGUE[candidate].PARAMS:
        key = f"{candidate}.{s.name}"
        if key in out and not s.signed:
            out[key] = float(np.clip(out[key], min(s.initial), max(s.initial)))
    return out


def _grid_scan(data, held, candidate):
    """Step 1 of :func:`fit_candidate` with the base parameters ``held``: the best point of
    the catalogue's starting grid, as ({name: value}, sse_est), or None if none simulates."""
    y, est = data.y_fit, data.est
    model = CandidateModel(data, held, candidate, free=())
    specs = model.cls.PARAMS
    best_pt, best_sse = None, np.inf
    for pt in itertools.product(*[s.initial for s in specs]):
        try:
            ys = model.simulate(np.asarray(pt, float))
        except (ValueError, FloatingPointError, ZeroDivisionError):
            continue
        sse = float(np.sum((ys[est] - y[est]) ** 2))
        if np.isfinite(sse) and sse < best_sse:
            best_pt, best_sse = pt, sse
    if best_pt is None:
        return None
    return {f"{candidate}.{s.name}": v for s, v in zip(specs, best_pt, strict=False)}, best_sse


def fit_candidate(data: FitData, baseline: FitResult[HaselParameters], candidate: str, free=BASE_FREE,
                  stage1_nfev: int = 10, stage2_nfev: int = 6,
                  nominal: HaselParameters | None = None) -> FitResult[HaselParameters]:
    """Candidate fit in three steps: a scan of the catalogue's starting grid with the
    base parameters held, a fit of the candidate's own parameters from the best grid
    point, then a joint polish of all free parameters together.

    Steps 1-2 run with the base held at the fitted baseline and, when ``nominal`` is
    given (the parameters the baseline fit itself started from), at those too; the
    joint polish runs from both (its start's candidate parameters clipped into the
    grid's span, :func:`within_grid`) and the lower estimation error wins. The second start
    is needed because a baseline fitted to data with an unmodelled effect has bent its
    free parameters to absorb it (a leakage divider halves gamma1, friction cuts K_b by
    five): from there the true cause does not fit, since the base parameters must first
    walk back, which a 6-evaluation polish cannot do (docs/diagnosis.md, "Two starts").
    """
    starts = [baseline.base]
    if nominal is not None:
        starts.append(nominal)
    # steps 1-3 from each start; the better polished one is the result. (Choosing the start
    # by step 2 lost every leakage draw at +-20 % base spread: from the baseline, which has
    # absorbed the leakage into K_b and gamma1, stage 2 is the baseline itself and beats the
    # nominal start, whose polish alone finds the leakage: 99.76 against 98.04 %,
    # docs/diagnosis.md "Polish from both starts". Choosing by the grid scan alone lost a
    # retention draw.)
    done = []
    for base in starts:
        sc = _grid_scan(data, base, candidate)
        if sc is None:
            continue
        st1 = fit(data, base, candidate, start={}, free=(), max_nfev=stage1_nfev, start_ext=sc[0])
        done.append((base, st1))
    if not done:
        raise ValueError(f"{candidate}: no point of the starting grid could be simulated")
    polished = [_joint(data, held, stage1, candidate, free, stage2_nfev) for held, stage1 in done]
    best = min(polished, key=lambda r: r.sse_est)
    best.nfev = sum(r.nfev for r in polished)
    return best


def _joint(data, held, stage1, candidate, free, stage2_nfev):
    """Step 3 from one start: the joint polish, or stage 1 when the polish is no better."""
    nfev = stage1.nfev
    ext = {k: v for k, v in stage1.params.items() if "." in k}
    res = fit(data, held, candidate, start={}, free=free, max_nfev=stage2_nfev,
              start_ext=within_grid(candidate, ext))
    res.nfev += nfev
    if stage1.sse_est < res.sse_est:  # the joint polish never makes it worse
        stage1.k_params = res.k_params
        stage1.aic, stage1.bic = _aic_bic(stage1.sse_est, stage1.n_est, res.k_params)
        stage1.params = {**{k: float(held.values[k][0]) for k in free}, **ext}
        stage1.base = held
        stage1.nfev = res.nfev
        return stage1
    return res
