"""The main job (``bash scripts/main.sh``): the paper's scenario through the graph.

1. **Open-loop identification run** -- sim + recorder, lock-step sim time; an
   in-process player answers every sample with the next value of a voltage
   profile (steps of both polarities and a chirp across the range).
2. **Closed-loop run (paper fig. 7)** -- sim + estimator + controller +
   recorder; the setpoint 2 cm is set through the controller's service before
   sim time starts; d_u = -0.04 N*m on [3, 5) s and d_a = -30 V on [7, 9) s
   are sent on ``/hasel/sim/disturbance`` stamped with their sim times (the
   sim applies each when it reaches its stamp).
3. ``hasel-identify`` on the open-loop bag (validated on the closed-loop bag)
   and ``hasel-diagnose`` on the closed-loop bag, when installed.
4. A short summary with the paths.

Everything goes under ``out/main_<date>_<time>/`` (git-ignored).
Defaults are test-sized rates (200 Hz sensor, 100 Hz controller) because the
plant integrator is still slow; ``--sensor-rate-hz 1000 --control-rate-hz 500``
runs the graph's nominal rates.

    python -m hasel_bringup.main_job [--duration 10] [--estimator hasel|truth] ...
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

from hasel_ros import names

from .open_loop_player import open_loop_player
from .runner import GraphDescription, GraphError, GraphRunner

# the graph's topics in the default namespace (the main job runs there)
_MEAS, _TRUTH, _OUT_STATUS, _CMD = (names.absolute(t) for t in (
    names.MEASUREMENT, names.GROUND_TRUTH, names.OUTPUT_STATUS, names.VOLTAGE_COMMAND))


def _startup_subscribers(**counts) -> str:
    """The sim's ``startup_subscribers`` override from counts per topic."""
    topics = {"meas": _MEAS, "truth": _TRUTH, "status": _OUT_STATUS, "clock": names.CLOCK}
    return "sim.startup_subscribers=" + json.dumps([f"{topics[k]}={n}" for k, n in counts.items()])

REPO = Path(__file__).resolve().parents[2]
FAST_GRAPH = REPO / "hasel_bringup" / "config" / "sim_graph_fast.yaml"

#: Paper sec. 5 / fig. 7 disturbance schedule: (t_s, d_u_nm, d_a_v).
FIG7_DISTURBANCES = ((3.0, -0.04, 0.0), (5.0, 0.0, 0.0), (7.0, 0.0, -30.0), (9.0, 0.0, 0.0))


def open_loop_profile(duration_s: float):
    """Voltage profile of the identification run (hasel_model.inputs signals), V.

    Steps 0 -> 6 kV -> 9 kV -> 3 kV -> -8 kV -> 0 (both polarities: the Trek
    610E is bipolar), then a chirp 5 kV +- 4 kV from 0.2 to 4 Hz.
    """
    from hasel_model import inputs

    t_steps = 0.55 * duration_s
    levels = [(0.0, 6000.0), (0.2, 9000.0), (0.4, 3000.0), (0.6, -8000.0), (0.85, 0.0)]
    ts = [f * t_steps for f, _ in levels] + [t_steps]
    vs = [v for _, v in levels] + [0.0]
    steps = inputs.Samples(ts, vs, hold="zoh")
    chirp = inputs.Chirp(4000.0, 0.2, 4.0, duration_s - t_steps, offset=5000.0,
                         t_start_s=t_steps)
    return lambda t: steps.value(t) if t < t_steps else chirp.value(t)


def _stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _say(text: str) -> None:
    print(f"==> [main] {text}", flush=True)


def _graph(args, run_dir: Path, bag_name: str, drop=(), sim_extra=()):
    ov = [f"sim.sensor_rate_hz={args.sensor_rate_hz}",
          f"sim.lockstep_period_s={1.0 / args.control_rate_hz}",
          f"sim.duration_s={args.duration if bag_name == 'closed_loop' else args.open_loop_s}",
          f"controller.rate_hz={args.control_rate_hz}",
          *(["controller.K_b_tilde=10.0", "controller.K_Q_tilde=1000.0",
             "controller.K_int=[0.5, 11.0, 1.2, 0.5]"] if args.gains == "paper" else []),
          f"recorder.output_dir={run_dir}", f"recorder.bag_name={bag_name}", *sim_extra]
    graph = GraphDescription.load(FAST_GRAPH, [o for o in ov if o.split(".")[0] not in drop])
    graph.nodes = [n for n in graph.nodes if n.name not in drop]
    for node in graph.nodes:
        if node.name == "estimator" and args.estimator == "hasel":
            node.exe = "hasel_estimator"
            node.ready = "READY"
            node.ready_timeout_s = 60.0
            node.params = {"dt_s": 1.0 / args.sensor_rate_hz, "prediction": "fast"}
    return graph


def _ros_node(name: str):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(name, context=ctx,
                             parameter_overrides=[Parameter("use_sim_time", value=True)])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    return ctx, node, ex


def run_open_loop(args, run_dir: Path) -> Path:
    """Sim + recorder driven by the in-process profile player; returns the bag path."""
    graph = _graph(args, run_dir, "open_loop", drop=("estimator", "controller"), sim_extra=[
        _startup_subscribers(meas=2, truth=1, clock=2),
        # no estimator and no controller: the player (this process) publishes the commands
        "recorder.require_publishers=" + json.dumps([_MEAS, _TRUTH, _OUT_STATUS, _CMD])])
    runner = GraphRunner(graph, log_dir=run_dir / "logs_open_loop", echo=None)
    profile = open_loop_profile(args.open_loop_s)
    period = 1.0 / args.control_rate_hz
    ctx, node, ex = _ros_node("hasel_open_loop_player")
    open_loop_player(node, profile, period)
    try:
        runner.start()
        _say(f"open loop: {args.open_loop_s:g} s of steps (+-) and a chirp; bag "
             f"{runner.bag_path()}")
        while runner.poll() is None:
            ex.spin_once(timeout_sec=0.05)
        why = runner.poll()
    finally:
        codes = runner.stop()
        ex.shutdown(timeout_sec=0.2)
        node.destroy_node()
        ctx.try_shutdown()
    if not why.startswith("ok"):
        raise GraphError(f"open-loop run failed: {why}; exit codes {codes}; logs in "
                         f"{runner.log_dir}")
    bad = {k: v for k, v in codes.items() if v}
    if bad:
        _say(f"WARNING: open-loop run complete, but at shutdown these exited non-zero: {bad} "
             f"(logs in {runner.log_dir})")
    return Path(runner.bag_path())


def run_closed_loop(args, run_dir: Path) -> Path:
    """The fig. 7 scenario through sim + estimator + controller; returns the bag path."""
    from rosgraph_msgs.msg import Clock

    from hasel_interfaces.msg import Disturbance
    from hasel_interfaces.srv import SetTipPosition
    from hasel_ros import qos

    if args.estimator == "hasel":
        sim_extra = [_startup_subscribers(meas=2, truth=1, status=1, clock=4)]
    else:
        sim_extra = [_startup_subscribers(meas=1, truth=2, status=1, clock=4)]
    graph = _graph(args, run_dir, "closed_loop", sim_extra=sim_extra)
    runner = GraphRunner(graph, log_dir=run_dir / "logs_closed_loop", echo=None)
    ctx, node, ex = _ros_node("hasel_fig7_scenario")
    # (subscribed so that the sim's startup gate counts this node among /clock's users)
    node.create_subscription(Clock, names.CLOCK, lambda _c: None, qos.CLOCK.sub)
    pub = node.create_publisher(Disturbance, names.DISTURBANCE, qos.DISTURBANCE.pub)
    try:
        runner.start(only=["recorder", "estimator", "controller"])
        client = node.create_client(SetTipPosition, names.SET_TIP_POSITION)
        deadline = time.monotonic() + 60
        while not client.wait_for_service(timeout_sec=0.1):
            if time.monotonic() > deadline:
                raise GraphError("the controller's setpoint service did not appear")
        req = SetTipPosition.Request()
        req.tip_m = args.setpoint_m
        fut = client.call_async(req)
        while not fut.done():
            ex.spin_once(timeout_sec=0.05)
        resp = fut.result()
        _say(f"setpoint {args.setpoint_m * 100:g} cm: {resp.message}")
        if not resp.success:
            raise GraphError(resp.message)
        runner.start()
        _say(f"closed loop: {args.duration:g} s, d_u = -0.04 N*m on [3, 5) s, d_a = -30 V on "
             f"[7, 9) s; bag {runner.bag_path()}")
        # The sim applies a disturbance when sim time reaches its stamp: send the
        # whole schedule once the sim (and the recorder) have matched us.
        deadline = time.monotonic() + 60
        while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        for t, du, da in FIG7_DISTURBANCES:
            if t >= args.duration:
                continue
            m = Disturbance()
            ns = int(round(t * 1e9))
            m.header.stamp.sec, m.header.stamp.nanosec = ns // 10**9, ns % 10**9
            m.d_u_nm, m.d_a_v = du, da
            pub.publish(m)
        while runner.poll() is None:
            ex.spin_once(timeout_sec=0.05)
        why = runner.poll()
    finally:
        codes = runner.stop()
        ex.shutdown(timeout_sec=0.2)
        node.destroy_node()
        ctx.try_shutdown()
    if not why.startswith("ok"):
        raise GraphError(f"closed-loop run failed: {why}; exit codes {codes}; logs in "
                         f"{runner.log_dir}")
    bad = {k: v for k, v in codes.items() if v}
    if bad:
        _say(f"WARNING: closed-loop run complete, but at shutdown these exited non-zero: {bad} "
             f"(logs in {runner.log_dir})")
    return Path(runner.bag_path())


def summarise_closed_loop(bag: Path, setpoint_m: float) -> list:
    """Lines of figures from the closed-loop bag (ground truth and commands)."""
    from rosbags.rosbag2 import Reader

    from .bag_writer import make_typestore

    truth, volts = [], []
    with Reader(bag) as reader:
        store = make_typestore([c.msgtype for c in reader.connections])
        for conn, _ts, raw in reader.messages():
            if conn.topic == _TRUTH:
                m = store.deserialize_cdr(raw, conn.msgtype)
                truth.append((_stamp_s(m.header.stamp), m.tip_m, m.voltage_v))
            elif conn.topic == _CMD:
                volts.append(store.deserialize_cdr(raw, conn.msgtype).voltage_v)

    def tip_at(t):
        return min(truth, key=lambda r: abs(r[0] - t))[1]

    def window(t0, t1):
        return [r[1] for r in truth if t0 <= r[0] < t1]

    lines = []
    t_end = truth[-1][0]
    band = 0.02 * setpoint_m
    entered = next((r[0] for r in truth if abs(r[1] - setpoint_m) < band), math.nan)
    at3 = f"tip at 3 s {tip_at(3.0) * 100:.3f} cm, " if t_end >= 3.0 else ""
    lines.append(f"tip enters the 2 % band at t = {entered:.2f} s; {at3}at the end "
                 f"({t_end:.2f} s) {truth[-1][1] * 100:.3f} cm")
    for (t0, t1, name) in ((3.0, 5.0, "d_u"), (7.0, 9.0, "d_a")):
        w = window(t0, t1)
        if w:
            dev = max(abs(v - setpoint_m) for v in w)
            after = window(t1 - 0.2, t1)
            lines.append(f"during {name} [{t0:g}, {t1:g}) s: max |tip - h*| {dev * 1e3:.3f} mm, "
                         f"|error| at the window's end {abs(after[-1] - setpoint_m) * 1e3:.3f} mm")
    lines.append(f"max |U| commanded {max(abs(v) for v in volts):.0f} V (paper: stays below "
                 f"10 kV); {len(truth)} ground-truth samples")
    return lines


def _run_cli(name: str, argv: list, log: Path, timeout_s: float) -> str:
    exe = shutil.which(name) or (str(Path(sys.executable).parent / name)
                                 if (Path(sys.executable).parent / name).exists() else None)
    if exe is None:
        return f"{name}: MISSING (not installed; its package does not provide the CLI yet)"
    _say(f"{name} {' '.join(argv)}")
    try:
        with open(log, "w") as f:
            rc = subprocess.run([exe, *argv], stdout=f, stderr=subprocess.STDOUT,
                                timeout=timeout_s).returncode
    except subprocess.TimeoutExpired:
        return f"{name}: TIMED OUT after {timeout_s:g} s (log {log})"
    tail = log.read_text().strip().splitlines()[-6:]
    for line in tail:
        print(f"    [{name}] {line}")
    return f"{name}: exit code {rc} (log {log})"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="hasel_bringup.main_job", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out", help="output folder (default out/)")
    ap.add_argument("--duration", type=float, default=10.0, help="closed-loop sim time, s")
    ap.add_argument("--open-loop-s", type=float, default=6.0, help="open-loop sim time, s "
                    "(0 skips the identification run)")
    ap.add_argument("--setpoint-m", type=float, default=0.02)
    ap.add_argument("--sensor-rate-hz", type=float, default=200.0)
    ap.add_argument("--control-rate-hz", type=float, default=100.0)
    ap.add_argument("--gains", choices=("node_rate", "paper"), default="node_rate",
                    help="controller gains: Gains.node_rate() (the node's defaults) or the "
                    "paper's fig. 7 gains (which do not converge within 3 s at this rate)")
    ap.add_argument("--estimator", choices=("hasel", "truth"), default="hasel",
                    help="hasel_estimator (EKF) or the truth stand-in")
    ap.add_argument("--identify-timeout-s", type=float, default=1200.0)
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    run_dir = Path(args.out).resolve() / time.strftime("main_%Y%m%d_%H%M%S")
    run_dir.mkdir(parents=True)
    _say(f"output in {run_dir}")
    t0 = time.monotonic()
    summary = []
    try:
        ol_bag = run_open_loop(args, run_dir) if args.open_loop_s > 0 else None
        if ol_bag:
            summary.append(f"open-loop bag: {ol_bag}")
        cl_bag = run_closed_loop(args, run_dir)
        summary.append(f"closed-loop bag: {cl_bag}")
        summary += summarise_closed_loop(cl_bag, args.setpoint_m)
    except GraphError as exc:
        print(f"main_job: FAILED: {exc}", file=sys.stderr)
        return 1
    t_graph = time.monotonic() - t0
    if ol_bag:
        summary.append(_run_cli("hasel-identify",
                                [str(ol_bag), "--validate", str(cl_bag),
                                 "--out", str(run_dir / "identified.yaml"),
                                 "--report", str(run_dir / "identification")],
                                run_dir / "identify.log", args.identify_timeout_s))
    # diagnosis of the open-loop record against the identified baseline: the sim ran
    # the base model, so the expected answer is "no significant unmodelled effect"
    # (the closed-loop record carries the fig. 7 torque d_u, which is not an input
    # the bag records, and would be diagnosed as structure)
    diag_data = ol_bag or cl_bag
    diag_args = [str(diag_data), "--report", str(run_dir / "diagnosis"),
                 "--json", str(run_dir / "diagnosis.json")]
    if ol_bag and (run_dir / "identified.yaml").exists():
        diag_args += ["--baseline", str(run_dir / "identified.yaml")]
    summary.append(_run_cli("hasel-diagnose", diag_args, run_dir / "diagnose.log",
                            args.identify_timeout_s))
    print("\n==> [main] summary")
    for line in summary:
        print(f"    {line}")
    print(f"    graph runs took {t_graph:.0f} s wall; everything in {run_dir}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
