"""Simulation of HaselModel: open-loop runs (:func:`simulate`) and a stateful
plant stepped by a caller (:class:`Plant`, used by the sim node and the DAQ
emulator)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError
from .inputs import as_signal
from .integrators import FittedDiscreteGradient
from .model import HaselModel
from .plant import Plant

__all__ = ["SimulationResult", "simulate", "Plant"]


@dataclass
class SimulationResult:
    """Samples of a simulation at the requested output times.

    Attributes
    ----------
    t_s : (N,) output times, s
    x : (N, size) states
    tip_m : (N,) tip position h, m
    voltage_v : (N,) applied voltage U + d_a (step mean ending at each sample), V
    current_a : (N,) output y = g^T dH/dx, A
    energy_j : (N,) Hamiltonian, J
    dissipated_j, supplied_j : (N,) cumulative discrete dissipation and supply, J
    """

    t_s: np.ndarray
    x: np.ndarray
    tip_m: np.ndarray
    voltage_v: np.ndarray
    current_a: np.ndarray
    energy_j: np.ndarray
    dissipated_j: np.ndarray
    supplied_j: np.ndarray
    model: HaselModel | None = field(repr=False, default=None)
    steps: int = 0

    def block(self, name: str) -> np.ndarray:
        """One state block over time, shape (N, block size)."""
        assert self.model is not None        # simulate() sets it
        return self.x[:, self.model.layout.slices[name]]


def _check_times(t_s):
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise InputError(f"output times must be a 1-D array of at least 2 times, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise InputError("output times contain NaN or inf")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise InputError(f"output times must increase strictly; t[{k}]={t[k]}, t[{k+1}]={t[k+1]}")
    return t


def _simulate_fast(model, t, voltage, x0, d_u, d_a, rtol) -> SimulationResult:
    """simulate(method="fast"): the compiled fast path (hasel_model.fast)."""
    from .fast import DEFAULT_RTOL, FastSimulator, elements_of
    fs = FastSimulator(model.params, elements_of(model), rtol=DEFAULT_RTOL if rtol is None
                       else rtol)
    if model.extensions and x0 is not None:
        raise InputError("method='fast' with extensions starts from rest only (x0=None)")
    xf = None if x0 is None else fs.from_full(model, model.layout.check(x0, "initial state"))
    run = fs.simulate(t, voltage, x0=xf, d_u=d_u, d_a=d_a)
    # the held input the kernel integrated (voltage + d_a), vectorised
    assert run.knots is not None          # FastSimulator.simulate sets them
    tu, uk, _ = run.knots
    cum = np.concatenate([[0.0], np.cumsum(uk[:-1] * np.diff(tu))])

    def integral(tt):
        k = np.maximum(np.searchsorted(tu, tt, side="right") - 1, 0)
        return cum[k] + uk[k] * (tt - tu[k])

    # voltage_v as the DG reports it: the mean over the interval ending at each sample
    V = np.empty(t.size)
    V[0] = uk[max(int(np.searchsorted(tu, t[0], side="right")) - 1, 0)]
    V[1:] = (integral(t[1:]) - integral(t[:-1])) / np.diff(t)
    # the charge follows the voltage just before each sample (the left limit at a jump);
    # at the start, rest is uncharged
    V_left = np.empty(t.size)
    V_left[0] = 0.0 if x0 is None else V[0]
    V_left[1:] = uk[np.maximum(np.searchsorted(tu, t[1:], side="left") - 1, 0)]
    obs = fs.observe(run.states, V_left)
    X = np.full((t.size, model.size), np.nan)
    sl = model.layout.slices
    X[:, sl["theta"]] = run.states[:, 0]
    X[:, sl["l_p"]] = obs[:, 3]
    X[:, sl["p"]] = run.states[:, 1]
    X[:, sl["phi"]] = run.states[:, 2]
    C = model.geometry.capacitance(run.states[:, 0], obs[:, 3])
    X[:, sl["Q"]] = C * obs[:, 1]
    cur = np.sum(obs[:, 2] * obs[:, 0] / model.params.R, axis=1)
    nan = np.full(t.size, np.nan)
    return SimulationResult(t_s=t, x=X, tip_m=run.tip_m, voltage_v=V, current_a=cur,
                            energy_j=nan, dissipated_j=nan.copy(), supplied_j=nan.copy(),
                            model=model, steps=run.stats["steps"])


def simulate(model: HaselModel, t_s, voltage, x0=None, d_u=None, d_a=None,
             dt_s: float | None = None, energy: bool = True, progress=None,
             method: str = "dg", rtol: float | None = None) -> SimulationResult:
    """Simulate the model from ``x0`` (default: rest) under a voltage input.

    Parameters
    ----------
    model : HaselModel
    t_s : array_like
        Output times (strictly increasing), s. The simulation starts at t_s[0].
    voltage : float, callable or hasel_model.inputs.Signal
        Amplifier voltage U(t), V.
    x0 : array_like, optional
        Initial state (default ``model.rest_state()``).
    d_u, d_a : float, callable or Signal, optional
        Disturbance torque on every momentum (N*m) and voltage disturbance (V).
    dt_s : float, optional
        Largest internal step. Default: the output spacing, at most 1 ms. Each
        output interval is split into equal substeps no longer than dt_s; the
        input enters each step as its exact mean over the step.
    energy : bool
        Also record H and the cumulative energy terms (costs one H per sample).
    progress : callable, optional
        Called as progress(fraction_done) now and then.
    method : {"dg", "fast"}
        ``"dg"`` (default): the structure-preserving fitted discrete gradient on the
        full state, with the discrete energy balance. ``"fast"``: the compiled
        adaptive integrator of :mod:`hasel_model.fast` (charge quasi-static, l_p on
        the invariant curve; ~1000x faster; no energy bookkeeping: energy_j etc. are
        NaN, and the blocks of extensions in ``x`` are NaN). ``dt_s`` is ignored.
    rtol : float, optional
        Relative tolerance of method="fast" (default hasel_model.fast.DEFAULT_RTOL).
    """
    t = _check_times(t_s)
    if method == "fast":
        return _simulate_fast(model, t, voltage, x0, d_u, d_a, rtol)
    if method != "dg":
        raise InputError(f"method must be 'dg' or 'fast', got {method!r}")
    u_sig, du_sig, da_sig = as_signal(voltage), as_signal(d_u), as_signal(d_a)
    x = model.rest_state() if x0 is None else model.layout.check(x0, "initial state")
    spacing = float(np.min(np.diff(t)))
    h_max = min(spacing, 1e-3) if dt_s is None else float(dt_s)
    if not np.isfinite(h_max) or h_max <= 0:
        raise InputError(f"dt_s must be a positive number of seconds, got {dt_s!r}")
    integ = FittedDiscreteGradient(model, h_max)
    N = t.size
    X = np.empty((N, model.size))
    V = np.empty(N)
    E = np.empty(N)
    D = np.zeros(N)
    S = np.zeros(N)
    X[0] = x
    V[0] = u_sig.value(t[0]) + da_sig.value(t[0])
    E[0] = model.hamiltonian(x) if energy else np.nan
    diss = sup = 0.0
    steps = 0
    report_every = max(1, N // 50)
    for k in range(N - 1):
        t0, t1 = t[k], t[k + 1]
        m = max(1, int(np.ceil((t1 - t0) / h_max - 1e-9)))
        h = (t1 - t0) / m
        integ.set_step(h)
        for j in range(m):
            a, b = t0 + j * h, t0 + (j + 1) * h
            u = u_sig.mean(a, b)
            da = da_sig.mean(a, b)
            du = du_sig.mean(a, b)
            xn, info = integ.step_robust(x, u, d_u=du, d_a=da)
            diss += info.dissipated
            sup += info.supplied
            x = xn
            steps += 1
        X[k + 1] = x
        V[k + 1] = u + da
        D[k + 1], S[k + 1] = diss, sup
        if energy:
            E[k + 1] = model.hamiltonian(x)
        if progress is not None and (k % report_every == 0):
            progress((k + 1) / (N - 1))
    if progress is not None:
        progress(1.0)
    tips = model.geometry.tip_batch(X[:, model.layout.slices["theta"]])
    cur = np.array([model.output(xx) for xx in X]) if energy else np.full(N, np.nan)
    return SimulationResult(t_s=t, x=X, tip_m=tips, voltage_v=V, current_a=cur, energy_j=E,
                            dissipated_j=D, supplied_j=S, model=model, steps=steps)
