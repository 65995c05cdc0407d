"""Simulating the model on a dataset's input: the cost centre of identification.

The recorded voltage is fed as zero-order-hold samples. By default the model
runs on hasel_model's compiled fast path (``hasel_model.fast``: adaptive
TR-BDF2 stopping at every change of the held input; 60 s of 1 kHz steps and
chirp in ~0.3 s at ``FAST_RTOL``), sampled at every data time. ``method="dg"`` runs the
structure-preserving integrator instead, on a grid of every k-th sample
(k = round(dt_s / data step)), each step taking the exact input mean, and
interpolates linearly onto every sample (~1000x slower).
"""
from __future__ import annotations

import numpy as np

from hasel_model import HaselModel, inputs, simulate
from hasel_model.fast import FastSimulator, elements_of

from .dataset import Dataset
from .errors import DataError

DEFAULT_DT_S = 0.01
# Local error tolerance of the fast path here, looser than hasel_model's default
# (1e-6): on 60 s of 1 kHz steps and chirp it is 1.1 um (max) and 0.15 um (rms)
# from a 1e-9 solution, well inside any sensor's noise, at ~60 % of the cost
# (docs/identification.md, "Simulation").
FAST_RTOL = 3e-6


def sim_grid(dataset: Dataset, dt_s: float) -> np.ndarray:
    """Indices of the samples at which the model is simulated (first and last included)."""
    try:
        dt = float(dt_s)
    except (TypeError, ValueError) as exc:
        raise DataError(f"dt_s must be a positive number of seconds, got {dt_s!r}") from exc
    if not np.isfinite(dt) or dt <= 0:
        raise DataError(f"dt_s must be a positive number of seconds, got {dt_s!r}")
    k = max(1, int(round(dt / dataset.dt_s)))
    idx = np.arange(0, dataset.n_samples, k)
    if idx[-1] != dataset.n_samples - 1:
        idx = np.append(idx, dataset.n_samples - 1)
    return idx


def known_input_knots(dataset: Dataset) -> dict:
    """The dataset's known inputs as ``{'d_u': (t, v), 'd_a': (t, v)}`` knots starting at t_s[0]."""
    out = {}
    t0 = float(dataset.t_s[0])
    for name, key in (("d_u_nm", "d_u"), ("d_a_v", "d_a")):
        if name not in dataset.known_inputs:
            continue
        kt, kv = dataset.known_inputs[name]
        i = int(np.searchsorted(kt, t0, side="right")) - 1          # the value held at t0
        v0 = float(kv[i]) if i >= 0 else 0.0
        later = kt > t0
        out[key] = (np.concatenate([[t0], kt[later]]), np.concatenate([[v0], kv[later]]))
    return out


def simulate_tip(model: HaselModel, dataset: Dataset, dt_s: float = DEFAULT_DT_S,
                 method: str = "fast", steps=None, return_steps: bool = False,
                 rtol: float = FAST_RTOL):
    """Simulated tip (m) at every sample of ``dataset``, from rest at ``t_s[0]``.

    Parameters
    ----------
    model : HaselModel
        Base model, or with extensions the fast kernel knows (else use ``"dg"``).
    dataset : Dataset
    dt_s : float
        Step of ``method="dg"`` (the fast path chooses its own steps).
    method : {"fast", "dg"}
    steps : array, optional
        Fast path only: step end times of an earlier run to replay (see
        ``hasel_model.fast.FastSimulator.simulate``), so that finite differences
        over the parameters see a smooth function.
    return_steps : bool
        Also return the step end times of this run (fast path; None for "dg").
    rtol : float
        Local error tolerance of the fast path.

    Returns
    -------
    tip_m : (N,) ndarray
        Model tip at the dataset's times.
    steps : int
        Integrator steps taken.
    step_times : ndarray or None
        Only with ``return_steps``.

    Raises
    ------
    hasel_model.ConvergenceError
        When the integrator fails.
    """
    known = known_input_knots(dataset)
    if method == "fast":
        fs = FastSimulator(model.params, elements_of(model), rtol=rtol)
        run = fs.simulate(dataset.t_s, (dataset.t_s, dataset.voltage_v), steps=steps, **known)
        out = (run.tip_m, run.stats["steps"])
        return out + (run.step_times_s,) if return_steps else out
    if method != "dg":
        raise DataError(f"method must be 'fast' or 'dg', got {method!r}")
    idx = sim_grid(dataset, dt_s)
    t = dataset.t_s
    u = inputs.Samples(t, dataset.voltage_v, hold="zoh")
    tg = t[idx]
    dist = {k: inputs.Samples(kt, kv, hold="zoh") for k, (kt, kv) in known.items()}
    res = simulate(model, tg, u, dt_s=float(np.max(np.diff(tg))) * (1 + 1e-9), energy=False,
                   d_u=dist.get("d_u"), d_a=dist.get("d_a"))
    out = (np.interp(t, tg, res.tip_m), res.steps)
    return out + (None,) if return_steps else out
