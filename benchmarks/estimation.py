"""Estimator benchmark (pure, no ROS): accuracy, closed loop, cost per update.

1. Open-loop chirp (U = 5 kV + 3 kV chirp 0.2 -> 5 Hz, 4 s): RMS errors of h,
   theta, p, Q and total charge against the plant's truth, after 0.5 s.
2. The paper's fig. 7 scenario (h* = 2 cm, d_u = -0.04 N*m on 3-5 s, d_a = -30 V
   on 7-9 s), closed loop with hasel_control's IDA-PBC + IA (node-rate gains):
   once on the true state, once on the estimator's output, same plant, same
   sensor noise model, same run. Prints settling time, RMS tip error in the
   disturbance windows, max |U|, and the estimator's RMS errors there.
3. Cost per update (us) at 1 kHz (dt = 1 ms, the issue-7 budget: <= 1000 us for
   n = 4), for the three predictions (``fast``, ``fitted_dg``,
   ``exponential_euler``), against one step of the model's DG integrator and one
   1 ms advance of the fast path, measured in the same run: median and minimum
   over 7 blocks of 200 updates (the machine is shared; the median is the figure).

Sensor model: laser noise 10 um, voltage-monitor noise 5 V (the estimator's
defaults); the monitor reads the voltage applied to the plant (U + d_a).
Rate: 500 Hz for plant sampling, estimator and controller (--rate 1000 for 1 kHz).

Ends with ``closed_loop_tip_error_ratio: X`` (estimator loop / true-state loop,
RMS tip error during the disturbance windows).

The accuracy parts (1, 2) run the filter with ``--prediction`` (default: the
estimator's default, ``fast``).

Usage: .venv/bin/python benchmarks/estimation.py [--rate HZ] [--quick] [--prediction P]
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # see docs/estimation.md, "Cost"

import argparse
import time

import numpy as np

from hasel_control import Gains, IdaPbcController
from hasel_control.closed_loop import step_metrics
from hasel_estimation.config import EstimatorConfig
from hasel_estimation.ekf import HaselEKF
from hasel_model import FittedDiscreteGradient, HaselModel, HaselParameters, inputs

H_STAR = 0.02
DU = (-0.04, 3.0, 5.0)
DA = (-30.0, 7.0, 9.0)


def rms(a):
    return float(np.sqrt(np.mean(np.square(a))))


def open_loop(model, cfg, voltage, duration_s, rng):
    dt = cfg.dt_s
    K = int(round(duration_s / dt))
    integ = FittedDiscreteGradient(model, dt)
    ekf = HaselEKF(model, cfg)
    x = model.rest_state()
    prev = None
    X, E, T = [], [], []
    for k in range(K):
        u = voltage.mean(k * dt, (k + 1) * dt)
        xn, _ = integ.step(x, u, x_guess=None if prev is None else 2 * x - prev)
        prev, x = x, xn
        e = ekf.step((k + 1) * dt, model.tip_m(x) + rng.normal() * cfg.tip_std_m, True,
                     u + rng.normal() * cfg.voltage_std_v)
        X.append(x)
        E.append(e)
        T.append((k + 1) * dt)
    return np.array(T), np.array(X), E


def errors(model, T, X, E, t_from):
    sl = model.layout.slices
    sel = T >= t_from
    Xh = np.array([e.x for e in E])[sel]
    Xt = X[sel]
    tip_h = np.array([e.tip_m for e in E])[sel]
    tip_t = model.geometry.tip_batch(Xt[:, sl["theta"]])
    q_t, q_h = Xt[:, sl["Q"]], Xh[:, sl["Q"]]
    return {
        "h_um": 1e6 * rms(tip_h - tip_t),
        "theta_mrad": 1e3 * rms(Xh[:, sl["theta"]] - Xt[:, sl["theta"]]),
        "p_nms": rms(Xh[:, sl["p"]] - Xt[:, sl["p"]]),
        "p_scale_nms": rms(Xt[:, sl["p"]]),
        "phi_wb": rms(Xh[:, sl["phi"]] - Xt[:, sl["phi"]]),
        "phi_scale_wb": rms(Xt[:, sl["phi"]]),
        "Q_rel_pct": 100 * rms(q_h - q_t) / max(rms(q_t), 1e-300),
        "Qtot_rel_pct": 100 * rms(q_h.sum(1) - q_t.sum(1)) / max(rms(q_t.sum(1)), 1e-300),
        "diverged_samples": int(sum(e.diverged for e in np.array(E, dtype=object)[sel])),
    }


def closed_loop(model, cfg, duration_s, rng, use_estimator):
    dt = cfg.dt_s
    K = int(round(duration_s / dt))
    integ = FittedDiscreteGradient(model, dt)   # as hasel_control.closed_loop (defaults)
    ctl = IdaPbcController(model, Gains.node_rate())
    ctl.set_setpoint(H_STAR)
    ekf = HaselEKF(model, cfg) if use_estimator else None
    du_sig, da_sig = inputs.Window(*DU), inputs.Window(*DA)
    x = model.rest_state()
    xin = x
    tips, U, T, X, E = [], [], [], [], []
    for k in range(K):
        out = ctl.compute(xin, dt)
        a, b = k * dt, (k + 1) * dt
        da = da_sig.mean(a, b)
        # as hasel_control.closed_loop: step_robust halves a step whose iteration fails
        x, _ = integ.step_robust(x, out.voltage_v, d_u=du_sig.mean(a, b), d_a=da)
        tip = model.tip_m(x)
        if ekf is not None:
            e = ekf.step(b, tip + rng.normal() * cfg.tip_std_m, True,
                         out.voltage_v + da + rng.normal() * cfg.voltage_std_v)
            xin = e.x
            E.append(e)
        else:
            xin = x
        tips.append(tip)
        U.append(out.voltage_v)
        T.append(b)
        X.append(x)
    return np.array(T), np.array(tips), np.array(U), np.array(X), E


def _blocks(fn, blocks=7, n=200):
    """(median, min) us per call of fn(k) over blocks of n calls."""
    per, k = [], 0
    for _ in range(blocks):
        t0 = time.perf_counter()
        for _ in range(n):
            fn(k)
            k += 1
        per.append(1e6 * (time.perf_counter() - t0) / n)
    return float(np.median(per)), float(np.min(per))


def cost_us(model, cfg, x_eq, tip, blocks=7, n=200):
    """Cost per update at the equilibrium for 8862 V, with sensor noise on both inputs."""
    ekf = HaselEKF(model, cfg, x0=x_eq)
    rng = np.random.default_rng(7)
    for k in range(20):
        ekf.step(k * cfg.dt_s, tip, True, 8862.0)

    def one(k):
        ekf.step((k + 20) * cfg.dt_s, tip + cfg.tip_std_m * rng.normal(), True,
                 8862.0 + cfg.voltage_std_v * rng.normal())
    return _blocks(one, blocks, n)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--quick", action="store_true", help="shorter chirp, fig. 7 to 6 s")
    ap.add_argument("--prediction", default=EstimatorConfig().prediction,
                    help="prediction of the filter in the accuracy runs")
    args = ap.parse_args()
    model = HaselModel(HaselParameters.default(4))
    cfg = EstimatorConfig(dt_s=1.0 / args.rate, prediction=args.prediction)
    rng = np.random.default_rng(0)
    print(f"# estimator: {cfg.prediction}, {args.rate:g} Hz, laser {cfg.tip_std_m * 1e6:g} um, "
          f"voltage monitor {cfg.voltage_std_v:g} V, d_u estimated: {cfg.estimate_disturbance}")
    print(f"# load average at start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")

    # --- 3. cost first (quiet machine state matters), at 1 kHz: the issue-7 budget
    from hasel_model import EquilibriumSolver
    from hasel_model.fast import FastSimulator
    eq = EquilibriumSolver(model).at_voltage(8862.0)
    ccfg = EstimatorConfig(dt_s=1e-3)
    integ = FittedDiscreteGradient(model, ccfg.dt_s)
    xs = [eq.state.copy()]

    def dg_step(k):
        xs[0], _ = integ.step(xs[0], 8862.0)
    base, base_min = _blocks(dg_step, 3, 100)
    fs = FastSimulator(model.params)
    x5 = [fs.from_full(model, eq.state)]

    def fast_step(k):
        x5[0] = fs.advance(x5[0], 8862.0, ccfg.dt_s)
    adv, adv_min = _blocks(fast_step)
    print(f"cost_dg_integrator_step_us: {base:.0f} (min {base_min:.0f})")
    print(f"cost_fast_advance_1ms_us: {adv:.0f} (min {adv_min:.0f})")
    fits = {}
    for pred in ("fast", "exponential_euler", "fitted_dg"):
        c, c_min = cost_us(model, ccfg.replace(prediction=pred), eq.state, eq.tip_m,
                           blocks=7 if pred != "fitted_dg" else 3,
                           n=200 if pred != "fitted_dg" else 100)
        fits[pred] = c <= 1000.0
        print(f"cost_update_{pred}_us: {c:.0f} (min {c_min:.0f}; ratio to one DG step "
              f"{c / base:.2f})")
    print("fits_1kHz_budget: " + ", ".join(f"{k} {v}" for k, v in fits.items()))

    # --- 1. open-loop chirp
    dur = 2.0 if args.quick else 4.0
    chirp = inputs.Constant(5000.0) + inputs.Chirp(3000.0, 0.2, 5.0, dur)
    T, X, E = open_loop(model, cfg, chirp, dur, rng)
    e = errors(model, T, X, E, 0.5)
    print("chirp_rms: " + ", ".join(f"{k}={v:.4g}" for k, v in e.items()))

    # --- 2. fig. 7 closed loop, true state vs estimator
    dur = 6.0 if args.quick else 10.0
    t0 = time.perf_counter()
    Tt, tip_t, U_t, _, _ = closed_loop(model, cfg, dur, np.random.default_rng(1), False)
    t1 = time.perf_counter()
    Te, tip_e, U_e, X_e, E_e = closed_loop(model, cfg, dur, np.random.default_rng(1), True)
    t2 = time.perf_counter()
    win = ((Tt >= DU[1]) & (Tt < DU[2] + 1.0)) | ((Tt >= DA[1]) & (Tt < min(DA[2] + 1.0, dur)))
    res = {}
    for name, T_, tip_, U_ in (("true_state", Tt, tip_t, U_t), ("estimator", Te, tip_e, U_e)):
        st = step_metrics(T_[T_ < DU[1]], tip_[T_ < DU[1]], H_STAR)
        r = rms(tip_[win] - H_STAR)
        res[name] = r
        print(f"fig7_{name}: settling_2pct_s={st['settling_time_s']:.3f}, "
              f"overshoot_pct={st['overshoot_pct']:.2f}, rms_tip_error_disturbances_mm={1e3 * r:.4f}, "
              f"max_tip_error_in_d_u_mm="
              f"{1e3 * np.max(np.abs(tip_[(T_ >= DU[1]) & (T_ < DU[2])] - H_STAR)):.3f}, "
              f"max_abs_U_v={np.max(np.abs(U_)):.0f}")
    e = errors(model, Te, X_e, E_e, 0.5)
    print("fig7_estimator_rms_after_0.5s: " + ", ".join(f"{k}={v:.4g}" for k, v in e.items()))
    du_est = np.array([x.disturbance_nm for x in E_e])
    mid = (Te > DU[1] + 0.5) & (Te < DU[2])
    print(f"fig7_disturbance_estimate_nm: mean in d_u window {du_est[mid].mean():.4f} "
          f"(true {DU[0]}), outside {du_est[(Te > 1) & (Te < DU[1])].mean():.4f}")
    statuses = {}
    for x in E_e:
        statuses[x.status] = statuses.get(x.status, 0) + 1
    print(f"fig7_estimator_statuses: {statuses}")
    print(f"wall_s: true-state loop {t1 - t0:.1f}, estimator loop {t2 - t1:.1f}")
    ratio = res["estimator"] / res["true_state"]
    print(f"# load average at end: {os.getloadavg()[0]:.2f}")
    print(f"closed_loop_tip_error_ratio: {ratio:.4f}")


if __name__ == "__main__":
    main()
