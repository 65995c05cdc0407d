"""Shared helpers of the estimator's unit tests: truth runs and filter runs (no ROS)."""
from __future__ import annotations

import numpy as np

from hasel_estimation.config import EstimatorConfig
from hasel_estimation.ekf import HaselEKF
from hasel_model import ConvergenceError, FittedDiscreteGradient, HaselModel, HaselParameters

MODEL = HaselModel(HaselParameters.default(n=4))


def truth_run(voltage, duration_s, dt_s, x0=None, d_u=None, model=MODEL):
    """Integrate the plant with the model's own integrator.

    voltage, d_u: callables of the step index k (input held over step k -> k+1).
    Returns times (K+1,), states (K+1, 5n), tips (K+1,), voltages (K+1,) where
    voltages[k] is the voltage held over the interval ending at sample k.
    """
    K = int(round(duration_s / dt_s))
    # tol 1e-7: at 1e-9 (default) the Newton loop stagnates near 1e-5 on some
    # perturbed states and raises ConvergenceError (reported to the model owner)
    integ = FittedDiscreteGradient(model, dt_s, tol=1e-7)
    x = model.rest_state() if x0 is None else np.array(x0, float)
    X = np.empty((K + 1, model.size))
    V = np.zeros(K + 1)
    X[0] = x
    prev = None
    for k in range(K):
        u = float(voltage(k))
        du = 0.0 if d_u is None else float(d_u(k))
        guess = None if prev is None else 2 * x - prev
        try:
            xn, _ = integ.step(x, u, d_u=du, x_guess=guess)
        except ConvergenceError:
            # the extrapolated guess sometimes sends the Newton loop astray; retry cold
            integ._newton = None
            xn, _ = integ.step(x, u, d_u=du)
        prev, x = x, xn
        X[k + 1] = x
        V[k + 1] = u
    t = dt_s * np.arange(K + 1)
    tips = model.geometry.tip_batch(X[:, model.layout.slices["theta"]])
    return t, X, tips, V


def filter_run(ekf: HaselEKF, t, tips, volts, rng, cfg: EstimatorConfig, tip_valid=None,
               tip_offset=None):
    """Feed noisy samples 1..K to the filter; returns the list of estimates."""
    out = []
    for k in range(1, len(t)):
        h = tips[k] + rng.normal() * cfg.tip_std_m
        if tip_offset is not None:
            h += tip_offset[k]
        u = volts[k] + rng.normal() * cfg.voltage_std_v
        valid = True if tip_valid is None else bool(tip_valid[k])
        out.append(ekf.step(t[k], h if valid else float("nan"), valid, u))
    return out
