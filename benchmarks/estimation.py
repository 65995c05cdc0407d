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
0. The estimator's cost per sample (issue 27): one whole ``HaselEKF.step`` (prediction,
   linearisation, covariance, update, lift) with the defaults (``fast``, compiled,
   ``linearization_reuse_steps``) at 1 kHz, on a hold at 2 cm and on a 3 kV chirp (where
   the discretisation is renewed at most steps), wall-clock median of blocks and
   its ratio to the 1 ms sample period; the old path (the numpy reference,
   ``compiled=False``, a discretisation every step) measured in the same run as the
   baseline; beside them the truth stand-in's cost per message (``hasel_sim``'s
   ``truth_estimator``: relabel and publish one serialized ground truth) and the
   estimator node's (``_on_meas``: step, message, publish), both in-process on a
   private ROS context (domain 231, namespace ``/hasel_cost_probe``, nothing listens).
   CPU-time medians (``process_time``) are printed beside the wall-clock ones: on a
   loaded machine the wall clock also counts the time the process waited for a core.

Sensor model: laser noise 10 um, voltage-monitor noise 5 V (the estimator's
defaults); the monitor reads the voltage applied to the plant (U + d_a).
Rate: 500 Hz for plant sampling, estimator and controller (--rate 1000 for 1 kHz).

Ends with ``closed_loop_tip_error_ratio: X`` (estimator loop / true-state loop,
RMS tip error during the disturbance windows).

The accuracy parts (1, 2) run the filter with ``--prediction`` (default: the
estimator's default, ``fast``).

Usage: .venv/bin/python benchmarks/estimation.py [--rate HZ] [--quick] [--cost-only]
       [--prediction P] [--blocks N] [--block-size N]

``--quick``: shorter chirp, fig. 7 to 6 s, and 3 blocks of cost; ``--cost-only``: part 0
only (about 30 s).
"""
from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")   # see docs/estimation.md, "Cost"

import argparse
import tempfile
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


def _blocks2(fn, blocks, n):
    """(wall median, wall min, CPU median) us per call of fn(k) over blocks of n calls."""
    wall, cpu, k = [], [], 0
    for _ in range(blocks):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(n):
            fn(k)
            k += 1
        wall.append(1e6 * (time.perf_counter() - t0) / n)
        cpu.append(1e6 * (time.process_time() - c0) / n)
    return float(np.median(wall)), float(np.min(wall)), float(np.median(cpu))


def step_cost_us(model, cfg, x_eq, tip, blocks, n, compiled=None, chirp=False):
    """Cost of one whole HaselEKF.step at 1 kHz: on the hold at x_eq, or (chirp) on a
    3 kV chirp of the fast path's truth; returns (_blocks2, counts)."""
    from hasel_model.fast import FastSimulator
    ekf = HaselEKF(model, cfg, x0=x_eq, compiled=compiled)
    rng = np.random.default_rng(7)
    K = blocks * n + 20
    dt = cfg.dt_s
    if chirp:
        fs = FastSimulator(model.params)
        t = np.arange(K + 1) * dt
        u = 5000.0 + 3000.0 * np.sin(2 * np.pi * (0.2 * t[:-1] + 1.6 * t[:-1] ** 2))
        tips = fs.simulate(t, (t[:-1], u), x0=fs.from_full(model, x_eq)).tip_m[1:]
    else:
        u, tips = np.full(K, 8862.0), np.full(K, tip)
    noise = rng.normal(size=(K, 2)) * [cfg.tip_std_m, cfg.voltage_std_v]
    for k in range(20):
        ekf.step((k + 1) * dt, tips[k] + noise[k, 0], True, u[k] + noise[k, 1])

    def one(k):
        k += 20
        ekf.step((k + 1) * dt, tips[k] + noise[k, 0], True, u[k] + noise[k, 1])
    return _blocks2(one, blocks, n), dict(ekf.counts)


def ros_costs_us(model, x_eq, tip, blocks, n):
    """Per-message cost of the truth stand-in and of the estimator node, in-process on a
    private context (domain 231, namespace /hasel_cost_probe); None without rclpy."""
    os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="hasel-bench-rosl."))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    try:
        import rclpy
        from rclpy.serialization import serialize_message

        from hasel_estimation.nodes.estimator_node import EstimatorNode
        from hasel_interfaces.msg import RigMeasurement, StateEstimate
        from hasel_sim.nodes.truth_estimator import TRUTH_STATUS, TruthEstimator
    except ImportError as exc:
        print(f"# no ROS costs: {exc}")
        return None
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=231,
               args=["--ros-args", "-r", "__ns:=/hasel_cost_probe", "--log-level", "warn"])
    try:
        truth = TruthEstimator(context=ctx)
        s = model.split(x_eq)
        msg = StateEstimate(n=model.n, theta_rad=s["theta"].tolist(), l_p_m=s["l_p"].tolist(),
                            p_nms=s["p"].tolist(), phi_wb=s["phi"].tolist(), q_c=s["Q"].tolist(),
                            tip_m=float(tip), voltage_v=8862.0, std_dev=[0.0] * model.size,
                            status=TRUTH_STATUS)
        raw = serialize_message(msg)
        relay = _blocks2(lambda k: truth._on_truth(raw), blocks, n)
        assert truth.slow == 0, "the stand-in took its slow path"
        est = EstimatorNode(context=ctx)
        rng = np.random.default_rng(3)
        meas = []
        for k in range(blocks * n + 20):
            m = RigMeasurement(tip_m=float(tip + 1e-5 * rng.normal()), tip_valid=True,
                               voltage_v=float(8862.0 + 5.0 * rng.normal()))
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(1_000_000_000 + k * 1_000_000,
                                                                1_000_000_000)
            meas.append(m)
        est.ekf.reset(x_eq)
        est._fresh = False
        for k in range(20):
            est._on_meas(meas[k])
        node = _blocks2(lambda k: est._on_meas(meas[k + 20]), blocks, n)
        truth.destroy_node()
        est.destroy_node()
        return relay, node
    finally:
        rclpy.shutdown(context=ctx)


def whole_step_costs(model, x_eq, tip, blocks, n):
    """Part 0: the estimator's cost per sample and its baselines (see the docstring)."""
    cfg = EstimatorConfig(dt_s=1e-3)
    new, c_new = step_cost_us(model, cfg, x_eq, tip, blocks, n)
    old, c_old = step_cost_us(model, cfg.replace(linearization_reuse_steps=1), x_eq, tip,
                              blocks, n, compiled=False)
    nore, _ = step_cost_us(model, cfg.replace(linearization_reuse_steps=1), x_eq, tip,
                           blocks, n)
    chirp, c_chirp = step_cost_us(model, cfg, x_eq, tip, blocks, n, chirp=True)
    chirp_old, _ = step_cost_us(model, cfg.replace(linearization_reuse_steps=1), x_eq, tip,
                                blocks, n, compiled=False, chirp=True)
    print(f"ekf_step_cost_us: {new[0]:.1f} (min {new[1]:.1f}, CPU {new[2]:.1f}; hold at 2 cm, "
          f"fast, compiled, {c_new['discretizations']} discretisations in "
          f"{c_new['steps']} steps)")
    print(f"ekf_step_cost_ratio_to_1ms: {new[0] / 1000.0:.4f}")
    print(f"ekf_step_cost_old_path_us: {old[0]:.1f} (min {old[1]:.1f}, CPU {old[2]:.1f}; numpy "
          f"reference, {c_old['discretizations']} discretisations in {c_old['steps']} steps)")
    print(f"ekf_step_cost_ratio_old_to_new: {old[0] / new[0]:.2f} (CPU {old[2] / new[2]:.2f})")
    print(f"ekf_step_cost_compiled_no_reuse_us: {nore[0]:.1f} (min {nore[1]:.1f}, "
          f"CPU {nore[2]:.1f})")
    print(f"ekf_step_cost_chirp_us: {chirp[0]:.1f} (min {chirp[1]:.1f}, CPU {chirp[2]:.1f}; "
          f"{c_chirp['discretizations']} discretisations in {c_chirp['steps']} steps; old "
          f"path {chirp_old[0]:.1f}, ratio {chirp_old[0] / chirp[0]:.2f}; "
          f"ratio to 1 ms {chirp[0] / 1000.0:.4f})")
    ros = ros_costs_us(model, x_eq, tip, blocks, n)
    if ros is not None:
        relay, node = ros
        print(f"truth_stand_in_cost_per_message_us: {relay[0]:.1f} (min {relay[1]:.1f}, "
              f"CPU {relay[2]:.1f}; relabel + publish)")
        print(f"ekf_node_cost_per_message_us: {node[0]:.1f} (min {node[1]:.1f}, "
              f"CPU {node[2]:.1f}; step + message + publish; ratio to the stand-in "
              f"{node[0] / relay[0]:.1f}; ratio to 1 ms {node[0] / 1000.0:.4f})")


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
    ap.add_argument("--quick", action="store_true",
                    help="shorter chirp, fig. 7 to 6 s, 3 blocks of cost")
    ap.add_argument("--cost-only", action="store_true",
                    help="only the cost per sample of a whole step (part 0)")
    ap.add_argument("--blocks", type=int, default=None,
                    help="blocks of the whole-step cost (default 7, --quick 3)")
    ap.add_argument("--block-size", type=int, default=200, help="steps per block")
    ap.add_argument("--prediction", default=EstimatorConfig().prediction,
                    help="prediction of the filter in the accuracy runs")
    args = ap.parse_args()
    model = HaselModel(HaselParameters.default(4))
    cfg = EstimatorConfig(dt_s=1.0 / args.rate, prediction=args.prediction)
    rng = np.random.default_rng(0)
    print(f"# estimator: {cfg.prediction}, {args.rate:g} Hz, laser {cfg.tip_std_m * 1e6:g} um, "
          f"voltage monitor {cfg.voltage_std_v:g} V, d_u estimated: {cfg.estimate_disturbance}")
    print(f"# load average at start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")

    # --- 0. the whole step's cost per sample, first (quiet machine state matters)
    from hasel_model import EquilibriumSolver
    from hasel_model.fast import FastSimulator
    eq = EquilibriumSolver(model).at_voltage(8862.0)
    blocks = args.blocks if args.blocks is not None else (3 if args.quick else 7)
    whole_step_costs(model, eq.state, eq.tip_m, blocks, args.block_size)
    if args.cost_only:
        print(f"# load average at end: {os.getloadavg()[0]:.2f}")
        return

    # --- 3. cost per update at 1 kHz: the issue-7 budget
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
