"""Grey-box Levenberg-Marquardt identification: :func:`identify` -> :class:`FitResult`.

The residual is simulated minus measured tip (m) at every scored sample of
every estimation dataset, each simulated from rest with the recorded voltage.
``scipy.optimize.least_squares`` minimises its sum of squares over the free
parameters (method 'lm', or 'trf' when bounds are given), in the coordinates
of :class:`~hasel_identification.spec.FitSpec` (log(theta) by default). The
Jacobian is a forward difference whose columns are simulated in parallel.

Every simulation of the fit after the first follows the step sequence of that
first (adaptive) run (``freeze_steps``): the objective is then one smooth
function of the parameters, and the Jacobian's columns are differences of it.
Adaptive steps change with the parameters and add noise at the integrator's
tolerance, on which LM crawls along the flat K_b-b-gamma1 valley (13 residual
evaluations instead of 7-8 on the benchmark's record).

Uncertainty (at the solution): with residual variance s^2 = ||r||^2 / (N - p),
cov(z) = s^2 (J^T J)^-1 and cov(theta) = D cov(z) D, D = d(theta)/dz. Standard
errors assume white measurement noise and a correct model structure; coloured
noise or model error make them optimistic. The condition number is that of J
with unit-norm columns (scale-free): large values (> 1e3) and |correlation|
near 1 flag parameters the data cannot tell apart.
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Any, cast

import numpy as np
from scipy.optimize import least_squares

from hasel_model import HaselParameters

from . import identifiability, plausibility
from . import start as start_rules
from .dataset import Dataset
from .errors import DataError, FitError, ModelMismatchError, PlausibilityError
from .evaluator import Evaluator, Problem
from .replay import replay
from .simulation import DEFAULT_DT_S
from .spec import FitSpec

CORRELATION_THRESHOLD = 0.95
#: The whitened search gets this many residual evaluations per free direction (+1); when it has
#: not converged by then (its scaling, taken at the start, went stale), LM goes on in z.
WHITENED_BUDGET_PER_PARAM = 2


@dataclasses.dataclass
class FitResult:
    """Outcome of :func:`identify`.

    Attributes
    ----------
    free : list of str
        Names of the free parameters.
    values : dict
        Fitted value of each free parameter.
    initial : dict
        Its initial value.
    std_errors : dict
        Standard error of each free parameter (same unit).
    covariance, correlation : (p, p) ndarray
        In the order of ``free``.
    condition_number : float
        Of the Jacobian with unit-norm columns.
    correlated_pairs : list of (str, str, float)
        Pairs with |correlation| >= the threshold (default 0.95).
    all_values : dict
        Every named value (free and fixed) at the solution.
    params : HaselParameters
        The fitted base parameters (save with ``params.save_yaml``).
    residual_std_m : float
        sqrt(||r||^2 / (N - p)), the noise level the fit sees.
    fit_estimation_pct : dict
        NRMSE fit (%) of each estimation dataset at the solution.
    fit_validation_pct : dict
        NRMSE fit (%) of each validation dataset.
    replays : dict
        :class:`ReplayResult` of every dataset, by name.
    n_residuals, nfev, n_simulations : int
    sim_seconds_per_run, wall_s : float
    success : bool
    message : str
    """

    free: list
    values: dict
    initial: dict
    std_errors: dict
    covariance: np.ndarray
    correlation: np.ndarray
    condition_number: float
    correlated_pairs: list
    all_values: dict
    params: HaselParameters | None
    residual_std_m: float
    fit_estimation_pct: dict
    fit_validation_pct: dict
    replays: dict
    n_residuals: int
    nfev: int
    n_simulations: int
    sim_seconds_per_run: float
    wall_s: float
    success: bool
    message: str
    method: str = "lm"
    dt_s: float = DEFAULT_DT_S
    failures: list = dataclasses.field(default_factory=list)
    parallel: str = ""
    identifiability: dict = dataclasses.field(default_factory=dict)

    def identifiability_text(self) -> list:
        """What the record determines, what it does not (held at the start), and what would pin it."""
        if not self.identifiability:
            return []
        lines = identifiability.text(self.identifiability)
        for h in self.identifiability.get("held", []):
            lines.append(f"held at the start (not determined at the start point): {h}")
        inf = self.identifiability.get("std_inflation", 1.0)
        scale = self.identifiability.get("residual_scale_m")
        if scale is not None:
            lines.insert(1, residual_scale_line(self.identifiability))
        if inf > 1.05:
            lines.append(f"standard errors inflated x{math.sqrt(inf):.3g}: the residual is not white "
                         f"(lag-1 autocorrelation {self.identifiability['residual_autocorr']:.3f}), "
                         "so the model misses something or the noise is coloured")
        return lines

    @property
    def rel_std_errors(self) -> dict:
        return {k: (self.std_errors[k] / abs(v) if v != 0 else math.inf) for k, v in self.values.items()}

    def to_dict(self) -> dict:
        """JSON-ready summary (the CLI's ``--json`` output)."""
        def f(x):
            return None if x is None or not math.isfinite(x) else float(x)

        return {
            "parameters": {k: float(v) for k, v in self.values.items()},
            "std_errors": {k: f(v) for k, v in self.std_errors.items()},
            "initial": {k: float(v) for k, v in self.initial.items()},
            "fit_estimation_pct": {k: f(v) for k, v in self.fit_estimation_pct.items()},
            "fit_validation_pct": {k: f(v) for k, v in self.fit_validation_pct.items()},
            "condition_number": f(self.condition_number),
            "correlation": {"names": list(self.free),
                            "matrix": [[f(x) for x in row] for row in self.correlation]},
            "correlated_pairs": [[a, b, float(r)] for a, b, r in self.correlated_pairs],
            "residual_std_m": f(self.residual_std_m),
            "n_residuals": self.n_residuals,
            "nfev": self.nfev,
            "n_simulations": self.n_simulations,
            "sim_seconds_per_run": f(self.sim_seconds_per_run),
            "wall_s": f(self.wall_s),
            "dt_s": self.dt_s,
            "method": self.method,
            "success": bool(self.success),
            "message": self.message,
            "failed_simulations": len(self.failures),
            "data": {k: r.dataset.hygiene() for k, r in self.replays.items()},
            "identifiability": self.identifiability,
        }


def residual_scale_line(ident: dict) -> str:
    """The scale the standard errors are computed at, and why it differs from the noise floor."""
    scale, rms = ident["residual_scale_m"], ident.get("residual_rms_m", ident["residual_scale_m"])
    inf, noise = ident.get("std_inflation", 1.0), ident.get("noise_m", math.nan)
    why = []
    if math.isfinite(noise) and rms > 1.5 * noise:
        why.append(f"the residual's rms, {rms * 1e6:.3g} µm, is {rms / noise:.3g} times the noise "
                   "floor: the model leaves more than the sensor noise")
    if inf > 1.05:
        why.append(f"times sqrt({inf:.3g}) for a residual that is not white (lag-1 autocorrelation "
                   f"{ident.get('residual_autocorr', math.nan):.3f})")
    return (f"residual scale of the fit (the standard errors' sigma, not the noise floor): "
            f"{scale * 1e6:.3g} µm" + (f"; {'; '.join(why)}" if why else
                                       ": about the noise floor (a white residual)"))


def _noise_floor(datasets) -> float:
    """The tip's white-noise std estimated from the data alone (rms over the datasets)."""
    vals = [identifiability.noise_floor(d.tip_m, d.scored) for d in datasets]
    vals = [v for v in vals if math.isfinite(v)]
    return float(np.sqrt(np.mean(np.square(vals)))) if vals else math.nan


def uncertainty(J: np.ndarray, r: np.ndarray, dtheta_dz: np.ndarray, inflation: float = 1.0):
    """Covariance, standard errors, correlation and condition number at a solution.

    Parameters
    ----------
    J : (N, p) Jacobian of the residual in fitted coordinates z.
    r : (N,) residual at the solution.
    dtheta_dz : (p,) diagonal of d(theta)/dz.
    inflation : float
        Variance factor for a residual that is not white: (1 + rho) / (1 - rho)
        for lag-1 autocorrelation rho (an AR(1) residual carries fewer independent
        samples than it has); 1 for white noise.

    Returns
    -------
    cov_theta (p, p), std (p,), corr (p, p), condition_number, s (residual std)
    """
    N, p = J.shape
    if N <= p:
        raise FitError(f"{N} residuals cannot give standard errors of {p} parameters")
    s2 = float(r @ r) / (N - p) * float(inflation)
    norms = np.linalg.norm(J, axis=0)
    safe = np.where(norms > 0, norms, 1.0)
    Jn = J / safe
    sv = np.linalg.svd(Jn, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    # (J^T J)^-1 via the normalised Jacobian (pseudo-inverse: rank-deficient -> inf below)
    JtJ_n = Jn.T @ Jn
    try:
        inv_n = np.linalg.inv(JtJ_n) if cond < 1e14 else np.linalg.pinv(JtJ_n)
    except np.linalg.LinAlgError:
        inv_n = np.linalg.pinv(JtJ_n)
    cov_z = s2 * inv_n / np.outer(safe, safe)
    cov_z[:, norms == 0] = np.inf
    cov_z[norms == 0, :] = np.inf
    D = np.asarray(dtheta_dz, dtype=float)
    cov = cov_z * np.outer(D, D)
    std = np.sqrt(np.clip(np.diag(cov), 0.0, np.inf))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(std, std)
    corr[~np.isfinite(corr)] = np.nan
    np.fill_diagonal(corr, 1.0)
    if not math.isfinite(cond):
        std = np.full(p, math.inf)
    return cov, std, corr, cond, math.sqrt(s2 / float(inflation))


def _check_datasets(datasets, role):
    out = []
    for d in datasets:
        if not isinstance(d, Dataset):
            raise DataError(f"{role} data must be Dataset objects, got {type(d).__name__}")
        out.append(d)
    names = [d.name for d in out]
    if len(set(names)) != len(names):
        raise DataError(f"{role} datasets need distinct names (reports key by name), got {names}")
    return out


def identify(datasets: Sequence[Dataset], spec: FitSpec | None = None,
             validation: Sequence[Dataset] = (), dt_s: float = DEFAULT_DT_S, workers: int = 2,
             diff_step: float = 1e-3, max_nfev: int | None = None, ftol: float = 1e-6,
             xtol: float = 1e-6, progress: Callable[[dict], None] | None = None,
             correlation_threshold: float = CORRELATION_THRESHOLD,
             freeze_steps: bool = True, family: str = plausibility.DEFAULT_FAMILY,
             check_plausible: bool = True, whiten: bool = True, start: str = "auto") -> FitResult:
    """Fit the free parameters of ``spec`` to estimation datasets.

    Parameters
    ----------
    datasets : sequence of Dataset
        Estimation data. Sampling need not be uniform (the fast path holds the
        voltage between samples); masked samples and known inputs are handled by
        the :class:`Dataset` (docs/identification.md, "Data hygiene").
    spec : FitSpec, optional
        What to fit (default: K_b, b, L, gamma1, gamma2 from the default parameters).
    validation : sequence of Dataset
        Scored with the fitted model, not fitted.
    dt_s : float
        Simulation step, s (5-20 ms is accurate; see docs/identification.md).
    workers : int
        Worker processes for the simulations (2 = both cores; 1 = serial).
    diff_step : float
        Forward-difference step in fitted coordinates (relative 1e-3 in log scale).
    max_nfev : int, optional
        Limit on residual evaluations (default: 50 * (p + 1) for 'lm', 50 for 'trf').
    ftol, xtol : float
        Tolerances of least_squares.
    progress : callable, optional
        Called with a dict (``stage``, ``evaluations``, ``cost``, ``values``,
        ``simulations``) after every batch of simulations.
    correlation_threshold : float
        |correlation| from which a pair of parameters is reported as correlated.
    freeze_steps : bool
        Simulate every point on the step sequence of the first run (see the
        module docstring); False re-adapts the steps at every residual.
    family : str
        Actuator family whose plausible ranges apply (:mod:`.plausibility`).
    check_plausible : bool
        True (default): trial points outside a plausible range are not simulated
        (they get the penalty residual, so the search backs off); a start outside,
        or a solution pinned on a range edge, raises :class:`PlausibilityError`; a
        large structured residual at the solution raises :class:`ModelMismatchError`.
    whiten : bool
        True (default, 'lm' only): analyse the Jacobian at the start
        (:mod:`.identifiability`), hold the directions the record does not
        determine, and fit the rest in whitened coordinates (no crawling along
        valleys). False: plain LM in z.
    start : {'auto', 'given', 'data'}
        'given': start at the initial guess as it is. 'data': move it along the
        gain, time-scale and drift rules of :mod:`.start` to the candidate the
        record fits best. 'auto' (default): 'given', and 'data' when that fails
        (pinned on a plausibility edge, refused as a mismatch, or not
        converged); the counts of both runs are added up.

    Returns
    -------
    FitResult
    """
    t_start = time.perf_counter()
    if start == "auto":
        kw_all: dict[str, Any] = dict(validation=validation, dt_s=dt_s, workers=workers, diff_step=diff_step,
                      max_nfev=max_nfev, ftol=ftol, xtol=xtol, progress=progress,
                      correlation_threshold=correlation_threshold, freeze_steps=freeze_steps,
                      family=family, check_plausible=check_plausible, whiten=whiten)
        first = None
        try:
            res = identify(datasets, spec, start="given", **kw_all)
            if res.success:
                res.identifiability.setdefault("start", {})["policy"] = "auto: the given start"
                return res
            first = f"the given start did not converge ({res.message})"
            spent = (res.nfev, res.n_simulations)
        except ModelMismatchError as exc:
            first = f"the given start was refused ({exc})"
            spent = (0, 0)
        res = identify(datasets, spec, start="data", **kw_all)
        res.identifiability.setdefault("start", {}).update(
            {"policy": "auto: the data start, after " + first})
        res.nfev += spent[0]
        res.n_simulations += spent[1]
        res.wall_s = time.perf_counter() - t_start
        return res
    spec = FitSpec() if spec is None else spec
    est = _check_datasets(datasets, "estimation")
    if not est:
        raise DataError("identify needs at least one estimation dataset")
    val = _check_datasets(validation, "validation")
    problem = Problem(spec=spec, datasets=est, dt_s=float(dt_s))
    p = len(spec.free)
    n_res = int(sum(int(np.sum(d.scored)) for d in est))
    if n_res <= p:
        raise DataError(f"{n_res} scored samples cannot identify {p} parameters")
    method = "trf" if spec.bounded else "lm"
    if check_plausible:
        bad = plausibility.outside(spec.values0, spec.free, family)
        if bad:
            raise PlausibilityError(f"the initial guess lies outside the plausible range of the {family} "
                                    f"family: {plausibility.describe(bad)}", bad)
    h = float(diff_step)
    cache: dict[tuple, tuple[np.ndarray, Any]] = {}      # key(z) -> (residual, steps replayed)
    state: dict[str, Any] = {"evaluations": 0, "last_J": None, "frozen": None, "implausible": 0}

    with Evaluator(problem, workers=workers) as ev:
        def report(stage, z, r):
            if progress is not None:
                vals = spec.from_z(z)
                progress({"stage": stage, "evaluations": state["evaluations"],
                          "cost": 0.5 * float(r @ r), "values": {n: vals[n] for n in spec.free},
                          "simulations": ev.n_simulations})

        def key(z):
            return tuple(np.round(np.asarray(z, dtype=float), 15))

        spec_cols: dict[tuple, dict[int, np.ndarray]] = {}
        jcache: dict[tuple, np.ndarray] = {}

        def column_point(z, j):
            """The point of column j's forward difference at z, and its step."""
            dz = h * max(1.0, abs(z[j]))
            zj = np.array(z, dtype=float)
            zj[j] += dz
            return zj, dz

        def fun(z):
            k = key(z)
            if k not in cache:
                if len(cache) > 8:
                    cache.clear()
                    spec_cols.clear()
                if check_plausible and plausibility.outside(spec.from_z(z), spec.free, family):
                    # not this actuator: no simulation, a cost far above any fit (LM backs off)
                    r = np.concatenate([problem.penalty(d) for d in range(len(est))])
                    cache[k] = (r, state["frozen"])
                    spec_cols[k] = {}
                    state["evaluations"] += 1
                    state["implausible"] += 1
                    report("implausible", z, r)
                    return r
                frozen = state["frozen"]
                # with frozen steps the first columns of the Jacobian at z can be
                # simulated now, on the cores that would idle during this residual;
                # they are used if LM accepts z (else they are wasted, not waited for)
                n_spec = min(p, ev.workers - 1) if frozen is not None else 0
                cols = [column_point(z, j) for j in range(n_spec)]
                out = ev.residuals([z] + [c for c, _ in cols], replay=frozen)
                r = out[0]
                cache[k] = (r, frozen or ev.last_step_times[0])
                spec_cols[k] = dict(enumerate(out[1:]))
                state["evaluations"] += 1
                report("residual", z, r)
            return cache[k][0]

        def jac(z):
            if key(z) in jcache:
                return jcache[key(z)]
            if len(jcache) > 4:
                jcache.clear()
            # Forward differences, every column on the base point's step sequence:
            # adaptive steps would change with the parameters and add noise at the
            # tolerance level to the differences. With frozen steps the base point's
            # residual already is such a run; else it is simulated again.
            z = np.asarray(z, dtype=float)
            f_base = fun(z)
            replay = cache[key(z)][1]
            frozen = state["frozen"] is not None
            ready = spec_cols.get(key(z), {}) if frozen else {}
            todo = [j for j in range(p) if j not in ready]
            pts = ([] if frozen else [z]) + [column_point(z, j)[0] for j in todo]
            out = ev.residuals(pts, replay=replay)
            f0, sims = (f_base, out) if frozen else (out[0], out[1:])
            cols = dict(ready)
            cols.update(zip(todo, sims, strict=False))
            J = np.column_stack([(cols[j] - f0) / column_point(z, j)[1] for j in range(p)])
            state["last_J"] = (key(z), J)
            jcache[key(z)] = J
            report("jacobian", z, f0)
            return J

        z0 = np.zeros(p)
        fun(z0)
        if ev.failures:
            raise FitError(f"the model fails at the initial guess {spec.from_z(z0)}: {ev.failures[0]}")
        if freeze_steps:
            state["frozen"] = cache[key(z0)][1]
            cache.clear()                  # z0 again, on its own replayed steps
            spec_cols.clear()
        def batch(points):
            """Residuals of several points at once (parallel), cached like fun's."""
            todo = [z for z in points if key(z) not in cache
                    and not (check_plausible and plausibility.outside(spec.from_z(z), spec.free, family))]
            if todo:
                out = ev.residuals(todo, replay=state["frozen"])
                for z, rz in zip(todo, out, strict=True):
                    cache[key(z)] = (rz, state["frozen"] or ev.last_step_times[0])
                    spec_cols[key(z)] = {}
                    state["evaluations"] += 1
                    report("start", z, rz)
            return [fun(z) for z in points]

        start_info = {"policy": start, "tried": 1}
        if start == "data":
            r_nom = fun(z0)
            y = np.concatenate([d.tip_m[d.scored] for d in est])
            c = start_rules.gain_factor(y, r_nom + y)
            names_free = list(spec.free)
            zg, gname = start_rules.gain_start(z0, c, names_free, spec.log, family)
            pts = [zg] + start_rules.candidates(zg, "time", names_free, spec.log, family)
            costs = [float(rz @ rz) for rz in batch(pts)]
            best = pts[int(np.argmin(costs))] if min(costs) < float(r_nom @ r_nom) else z0
            more = start_rules.candidates(best, "drift", names_free, spec.log, family)
            if more:
                mc = [float(rz @ rz) for rz in batch(more)]
                if min(mc) < float(fun(best) @ fun(best)):
                    best = more[int(np.argmin(mc))]
            start_info.update({"gain_factor": c, "gain_parameter": gname, "tried": 1 + len(pts) + len(more),
                               "start": {n: spec.from_z(best)[n] for n in spec.free},
                               "start_cost": 0.5 * float(fun(best) @ fun(best)),
                               "nominal_cost": 0.5 * float(r_nom @ r_nom)})
            z0 = np.array(best, dtype=float)
        elif start != "given":
            raise FitError(f"start must be 'data' or 'given', got {start!r}")
        kw = dict(method=method, ftol=ftol, xtol=xtol, gtol=1e-10, x_scale=1.0)
        if method == "trf":
            kw["bounds"] = spec.z_bounds()
            kw["max_nfev"] = max_nfev or 50
        else:
            kw["max_nfev"] = max_nfev or 50 * (p + 1)
        names = list(spec.free)
        sigma = _noise_floor(est)
        ident = None
        if method == "lm" and whiten and math.isfinite(sigma) and sigma > 0:
            ident = identifiability.analyse(jac(z0), names, sigma, family)
            keep = [k for k in range(p) if k not in ident["undetermined"]]
            if not keep:
                raise FitError("the record determines none of the free parameters: "
                               + "; ".join(identifiability.text(ident)))
            T = ident["V"][:, keep] / ident["S"][keep]

            def wfun(w):
                return fun(z0 + T @ w)

            def wjac(w):
                return jac(z0 + T @ w) @ T

            budget = cast(int, kw.pop("max_nfev"))
            before = state["evaluations"]
            sol = least_squares(wfun, np.zeros(len(keep)), jac=wjac,
                                max_nfev=min(budget, WHITENED_BUDGET_PER_PARAM * (len(keep) + 1)), **kw)
            z = z0 + T @ sol.x
            if sol.status == 0:
                # the start's scaling went stale (a start far from the solution): go on in z
                used = state["evaluations"] - before
                sol = least_squares(fun, z, jac=jac, max_nfev=max(1, budget - used), **kw)
                z = sol.x
                method = "lm (whitened, then in z)"
        else:
            sol = least_squares(fun, z0, jac=jac, **kw)
            z = sol.x
        r = fun(z)
        if check_plausible:
            tol = (plausibility.EDGE_LOG_TOL_TRIED if state["implausible"]
                   else plausibility.EDGE_LOG_TOL)
            edge = plausibility.at_edge(spec.from_z(z), spec.free, family, tol)
            if edge:
                raise PlausibilityError(
                    f"the {family} model family cannot represent this record: the fit stopped on "
                    f"the edge of the plausible range: {plausibility.describe(edge)}. The record asks "
                    "for a parameter this actuator cannot have: check the units (--scale) and "
                    "that the record is this family; "
                    "no fit is reported", edge)
        J = jac(z)
        rho = plausibility.lag1_autocorrelation(r)
        inflation = (1.0 + max(rho, 0.0)) / (1.0 - min(max(rho, 0.0), 0.99))
        cov, std, corr, cond, s = uncertainty(J, r, spec.dtheta_dz(z), inflation=inflation)
        # The standard errors are at the fit's residual scale (its rms, inflated for a residual
        # that is not white); the noise floor shown is the data's own (docs/identification.md).
        scale_m = s * math.sqrt(inflation)
        final_ident = identifiability.analyse(J, names, scale_m, family)
        final_ident["noise_m"] = float(sigma)
        final_ident["residual_scale_m"] = float(scale_m)
        final_ident["residual_rms_m"] = float(s)
        if ident is not None:
            final_ident["held"] = [ident["directions"][k]["combination"] for k in ident["undetermined"]]
            final_ident["experiments"] = list(dict.fromkeys(ident["experiments"]
                                                            + final_ident["experiments"]))
        else:
            final_ident["held"] = []
        final_ident["residual_autocorr"] = rho
        final_ident["start"] = start_info
        final_ident["std_inflation"] = inflation
        all_vals = spec.from_z(z)
        fitted_params = spec.parameters(all_vals)
        model = spec.build(all_vals)
        sims = ev.n_simulations
        sim_per = ev.sim_seconds / max(1, sims)
        failures = list(ev.failures)
        note = ev.parallel_note

    replays = {}
    for d in est + val:
        replays[d.name] = replay(d, model, dt_s=dt_s)
    fit_est = {d.name: replays[d.name].fit_pct for d in est}
    if check_plausible:
        for d in est:
            rp = replays[d.name]
            why = plausibility.mismatch_reason(rp.fit_pct, rp.residual_m[d.scored], family)
            if why:
                raise ModelMismatchError(f"dataset {d.name!r}: {why}")
    fit_val = {d.name: replays[d.name].fit_pct for d in val}
    pairs = []
    for i in range(p):
        for j in range(i + 1, p):
            if np.isfinite(corr[i, j]) and abs(corr[i, j]) >= correlation_threshold:
                pairs.append((names[i], names[j], float(corr[i, j])))
    return FitResult(
        free=names, values={n: all_vals[n] for n in names},
        initial={n: spec.values0[n] for n in names},
        std_errors={n: float(std[j]) for j, n in enumerate(names)},
        covariance=cov, correlation=corr, condition_number=cond, correlated_pairs=pairs,
        all_values=all_vals, params=fitted_params, residual_std_m=s,
        fit_estimation_pct=fit_est, fit_validation_pct=fit_val, replays=replays,
        n_residuals=n_res, nfev=state["evaluations"], n_simulations=sims,
        sim_seconds_per_run=sim_per, wall_s=time.perf_counter() - t_start,
        success=bool(sol.success), message=str(sol.message), method=method, dt_s=float(dt_s),
        failures=failures, parallel=note,
        identifiability={k: v for k, v in final_ident.items() if k not in ("V", "S")})
