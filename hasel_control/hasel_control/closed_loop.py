"""Closed-loop simulation: the controller sampled with a zero-order hold on a
hasel_model plant, with disturbance windows and setpoint schedules.

Used by the tests and by ``benchmarks/paper_scenarios.py``. Pure numpy (no rclpy).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hasel_model import FittedDiscreteGradient, HaselModel, Plant
from hasel_model.inputs import as_signal

from .controller import IdaPbcController


@dataclass
class ClosedLoopResult:
    """Samples at every control instant (after the plant advanced by one period).

    Attributes
    ----------
    t_s : (N,) time, s (t_s[0] = 0 is the initial state)
    tip_m : (N,) plant tip position, m
    setpoint_m : (N,) active setpoint, m
    voltage_v : (N,) command held over the period that ends at t_s, V (0 at t = 0)
    voltage_unsaturated_v : (N,) the law's voltage before saturation, V
    saturated : (N,) bool
    integral_state : (N, n) x_c (NaN when IA is off)
    x : (N, size) plant states, only when ``keep_states``
    """

    t_s: np.ndarray
    tip_m: np.ndarray
    setpoint_m: np.ndarray
    voltage_v: np.ndarray
    voltage_unsaturated_v: np.ndarray
    saturated: np.ndarray
    integral_state: np.ndarray
    x: np.ndarray | None = None
    x_final: np.ndarray | None = field(default=None, repr=False)
    #: with an estimator: its tip estimate at every control instant, m (NaN at t = 0)
    tip_estimate_m: np.ndarray | None = None
    #: with an estimator: its status string at every control instant ("" at t = 0)
    estimator_status: list | None = None

    def window(self, t0: float, t1: float) -> np.ndarray:
        """Boolean mask of samples with t0 <= t < t1."""
        return (self.t_s >= t0) & (self.t_s < t1)


def run_closed_loop(plant_model: HaselModel, controller: IdaPbcController, duration_s: float,
                    control_period_s: float, plant_step_s: float | None = None,
                    setpoints=((0.0, 0.02),), d_u=None, d_a=None, x0=None,
                    keep_states: bool = False, integrator_options: dict | None = None,
                    estimator=None, tip_noise_std_m: float = 0.0, voltage_noise_std_v: float = 0.0,
                    seed: int = 0, plant_method: str = "dg") -> ClosedLoopResult:
    """Run controller + plant for ``duration_s`` seconds.

    Parameters
    ----------
    plant_model : HaselModel
        The plant (may differ from the controller's model).
    controller : IdaPbcController
        Evaluated once per control period on the plant's true state; its
        command is held (ZOH) over the period.
    duration_s, control_period_s : float
        Horizon and sample period, s.
    plant_step_s : float, optional
        Largest integration step inside a period (default: the period itself;
        the integrator is exact for the fast R*C mode).
    setpoints : sequence of (t_s, tip_m)
        Setpoint schedule; each is handed to ``controller.set_setpoint`` at the
        first control instant at or after its time.
    d_u, d_a : float, callable or hasel_model.inputs.Signal, optional
        Torque disturbance on every momentum (N*m) and voltage disturbance (V),
        applied through the plant (the controller does not see them).
    integrator_options : dict, optional
        Extra keyword arguments for :class:`hasel_model.FittedDiscreteGradient`
        (its defaults otherwise).
    estimator : object with ``step(time_s, tip_m, tip_valid, voltage_v)``, optional
        A state estimator (e.g. :class:`hasel_estimation.ekf.HaselEKF`) that the
        controller then runs on instead of the true state: after every plant step
        (``plant_step_s``, the sensor period) it gets the tip plus white noise of
        ``tip_noise_std_m`` and the applied voltage (command + d_a) plus noise of
        ``voltage_noise_std_v``; its last estimate's ``x`` is the controller's state.
    seed : int
        Seed of that measurement noise.
    plant_method : {"dg", "fast"}
        The plant's integrator: ``FittedDiscreteGradient.step_robust`` (default) or
        the compiled fast path :class:`hasel_model.Plant` ``(method="fast")``, which
        is what the sim node runs (base model only; ``integrator_options`` unused).
    """
    T = float(control_period_s)
    if not math.isfinite(T) or T <= 0:
        raise ValueError(f"control_period_s must be positive, got {control_period_s!r}")
    h_max = T if plant_step_s is None else float(plant_step_s)
    m = max(1, int(math.ceil(T / h_max - 1e-9)))
    h = T / m
    N = int(round(float(duration_s) / T))
    du_sig, da_sig = as_signal(d_u), as_signal(d_a)
    sched = sorted((float(t), float(tip)) for t, tip in setpoints)
    if plant_method not in ("dg", "fast"):
        raise ValueError(f"plant_method must be 'dg' or 'fast', got {plant_method!r}")
    x = plant_model.rest_state() if x0 is None else np.array(x0, float)
    if plant_method == "fast":
        plant = Plant(plant_model, max_step_s=h, x0=x, method="fast")
    else:
        integ = FittedDiscreteGradient(plant_model, h, **(integrator_options or {}))
    n = controller.n
    tips = np.empty(N + 1)
    sp = np.full(N + 1, np.nan)
    U = np.zeros(N + 1)
    Uu = np.zeros(N + 1)
    sat = np.zeros(N + 1, bool)
    XC = np.full((N + 1, n), np.nan)
    X = np.empty((N + 1, plant_model.size)) if keep_states else None
    tips[0] = plant_model.tip_m(x)
    if X is not None:
        X[0] = x
    rng = np.random.default_rng(seed)
    tip_est = np.full(N + 1, np.nan) if estimator is not None else None
    status = [""] * (N + 1) if estimator is not None else None
    x_ctl = x
    if estimator is not None:
        e = estimator.step(0.0, tips[0] + rng.normal() * tip_noise_std_m, True,
                           rng.normal() * voltage_noise_std_v)
        x_ctl = e.x
    nxt = 0
    for k in range(N):
        t0 = k * T
        while nxt < len(sched) and sched[nxt][0] <= t0 + 1e-12:
            controller.set_setpoint(sched[nxt][1])
            nxt += 1
        out = controller.compute(x_ctl, T)
        flags = set()
        for j in range(m):
            a, b = t0 + j * h, t0 + (j + 1) * h
            # step_robust: the integrator predicts from its own history and halves a
            # step whose iteration fails (bang-bang commands of the paper's gains)
            da = da_sig.mean(a, b)
            if plant_method == "fast":
                plant.advance(out.voltage_v, h, d_u=du_sig.mean(a, b), d_a=da)
                x = plant.state
            else:
                x, _ = integ.step_robust(x, out.voltage_v, d_u=du_sig.mean(a, b), d_a=da)
            if estimator is not None:
                e = estimator.step(b, plant_model.tip_m(x) + rng.normal() * tip_noise_std_m,
                                   True, out.voltage_v + da + rng.normal() * voltage_noise_std_v)
                flags.update(e.status.split("+"))
        i = k + 1
        if estimator is not None:
            assert tip_est is not None and status is not None
            x_ctl = e.x
            tip_est[i] = e.tip_m
            if len(flags) > 1:
                flags.discard("ok")
            status[i] = "+".join(sorted(flags))
        else:
            x_ctl = x
        tips[i] = plant_model.tip_m(x)
        sp[i] = out.setpoint_m
        U[i] = out.voltage_v
        Uu[i] = out.voltage_unsaturated_v
        sat[i] = out.saturated
        if out.integral_state.size:
            XC[i] = out.integral_state
        if X is not None:
            X[i] = x
    sp[0] = sp[1] if N else np.nan
    return ClosedLoopResult(t_s=np.arange(N + 1) * T, tip_m=tips, setpoint_m=sp, voltage_v=U,
                            voltage_unsaturated_v=Uu, saturated=sat, integral_state=XC, x=X,
                            x_final=x, tip_estimate_m=tip_est, estimator_status=status)


def step_metrics(t_s, tip_m, setpoint_m: float, band: float = 0.02, t0_s: float = 0.0,
                 start_m: float = 0.0) -> dict:
    """Settling time (band around the setpoint, relative to the step size), overshoot.

    Returns
    -------
    dict with ``settling_time_s`` (NaN if never settled within the record),
    ``overshoot_pct`` (peak beyond the setpoint in % of the step),
    ``final_error_m`` (setpoint - last tip) and ``peak_m``.
    """
    t = np.asarray(t_s)
    y = np.asarray(tip_m)
    sel = t >= t0_s
    t, y = t[sel], y[sel]
    step = setpoint_m - start_m
    tol = band * abs(step)
    outside = np.abs(y - setpoint_m) > tol
    if outside[-1]:
        ts = math.nan
    else:
        idx = np.nonzero(outside)[0]
        ts = float(t[idx[-1] + 1] - t0_s) if idx.size else 0.0
    peak = float(np.max(y) if step >= 0 else np.min(y))
    over = max(0.0, (peak - setpoint_m) / step * 100.0) if step != 0 else 0.0
    return {"settling_time_s": ts, "overshoot_pct": float(over),
            "final_error_m": float(setpoint_m - y[-1]), "peak_m": peak}
