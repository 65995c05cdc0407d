"""Benchmark: a long hold at a setpoint under plain ``ros2 run`` -- do spurious faults occur?

Starts the graph as separate processes with no real-time priority, as a user's
``ros2 run`` would (issue 19):

- ``--rig sim`` (default): ``hasel_sim`` (real time, starts armed), the EKF
  (``hasel_estimator``) and ``hasel_controller``;
- ``--rig emulator``: ``hasel_daq_emulator`` (Modbus TCP on loopback, the model
  plant), ``hasel_driver`` (starts disarmed: this script arms it once), the EKF
  and the controller -- the processes ``rig.launch.py`` starts, without the recorder.

It sets the tip to ``--setpoint-m``, lets ``--settle-s`` pass, then holds for
``--seconds`` and watches the output status and the controller status (its
estimated tip, ~50-100 Hz) from a probe process. The probe does not subscribe to the
1 kHz measurements: a Python callback per sample took 37 % of a core, which a user's
graph does not pay. Nothing else stops the output in this run,
so every fault is spurious. The in-run baseline is the hold's length: faults
per minute and the fraction of the hold the controller spent outside ``running``.

Prints the counts and ends with ``spurious_faults: N``.

    .venv/bin/python benchmarks/output_hold.py [--rig sim|emulator] [--seconds 600]
"""
from __future__ import annotations

import argparse
import collections
import math
import os
import socket
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from graph_helpers import call_service  # noqa: E402
from ros_helpers import DomainLease, launch_executable, ros_context, ros_env  # noqa: E402


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rig", choices=["sim", "emulator"], default="sim")
    ap.add_argument("--seconds", type=float, default=600.0, help="length of the hold, s")
    ap.add_argument("--settle-s", type=float, default=5.0, help="time to reach the setpoint, s")
    ap.add_argument("--setpoint-m", type=float, default=0.02)
    ap.add_argument("--logs", action="store_true", help="print each process's warnings at the end")
    ap.add_argument("--estimator-param", action="append", default=[], metavar="NAME:=VALUE",
                    help="an estimator parameter (repeatable), e.g. dt_s:=0.002")
    args = ap.parse_args()
    if args.seconds <= 0 or args.settle_s < 0:
        ap.error("--seconds must be > 0 and --settle-s >= 0")

    os.environ.setdefault("ROS_LOG_DIR", "/tmp/hasel-ros-log")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from std_srvs.srv import Trigger

    from hasel_interfaces.msg import ControllerStatus, OutputStatus
    from hasel_interfaces.srv import SetTipPosition
    from hasel_ros import names

    lease = DomainLease()
    env = ros_env(lease.domain_id)
    cfg = {pkg: str(ROOT / pkg / "config" / f) for pkg, f in (
        ("hasel_sim", "sim.yaml"), ("hasel_driver", "driver.yaml"),
        ("hasel_estimation", "estimator.yaml"), ("hasel_control", "controller.yaml"))}
    procs = []
    try:
        if args.rig == "sim":
            procs.append(launch_executable(env, "hasel_sim", name="sim", args=[
                "--ros-args", "--params-file", cfg["hasel_sim"]]))
        else:
            port = _free_port()
            procs.append(launch_executable(env, "hasel_daq_emulator", name="emulator",
                                           args=["--port", str(port), "--plant", "model"]))
            procs[-1].wait_for_line("hasel_daq_emulator listening", timeout=60)
            procs.append(launch_executable(env, "hasel_driver", name="driver", args=[
                "--ros-args", "--params-file", cfg["hasel_driver"], "-p", "daq_host:=127.0.0.1",
                "-p", f"daq_port:={port}"]))
        procs.append(launch_executable(env, "hasel_estimator", name="estimator", args=[
            "--ros-args", "--params-file", cfg["hasel_estimation"],
            *[a for p in args.estimator_param for a in ("-p", p)]]))
        procs.append(launch_executable(env, "hasel_controller", name="controller", args=[
            "--ros-args", "--params-file", cfg["hasel_control"]]))
        procs[-1].wait_for_line("hasel_controller READY", timeout=120)
        with ros_context(lease.domain_id) as ctx:
            import rclpy

            node = rclpy.create_node("hold_probe", context=ctx)
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            counts = collections.Counter()
            state = {"fault": False, "mode": None, "holding": False, "tips": [], "faults": [],
                     "volts": [], "ages": [], "mode_changes": collections.Counter(),
                     "not_running_s": 0.0, "t_mode": None, "t0": 0.0}

            def on_status(m):
                if m.fault and not state["fault"] and state["holding"]:
                    state["faults"].append((time.monotonic(), m.fault_reason))
                    print(f"  FAULT at {time.monotonic() - state['t0']:.1f} s of the hold: "
                          f"{m.fault_reason}", flush=True)
                state["fault"] = m.fault

            def on_ctl(m):
                now = time.monotonic()
                if state["holding"] and state["mode"] not in (None, "running") and state["t_mode"]:
                    state["not_running_s"] += now - state["t_mode"]
                if m.mode != state["mode"] and state["holding"]:
                    state["mode_changes"][m.mode] += 1
                state["mode"], state["t_mode"] = m.mode, now
                counts["ctl"] += 1
                if state["holding"] and math.isfinite(m.tip_m):
                    state["tips"].append(m.tip_m)
                    state["volts"].append(m.voltage_v)
                    if m.estimate_age_s >= 0:
                        state["ages"].append(m.estimate_age_s)
                    counts["saturated"] += bool(m.saturated)


            q = QoSProfile(depth=100)
            node.create_subscription(OutputStatus, names.absolute(names.OUTPUT_STATUS), on_status, q)
            node.create_subscription(ControllerStatus, names.absolute(names.CONTROLLER_STATUS), on_ctl, q)

            if args.rig == "emulator":
                procs[1].wait_for_line("DAQ link up", timeout=60)
                r = call_service(node, ex, Trigger, names.absolute(names.OUTPUT_ARM), Trigger.Request(), 60.0)
                print(f"arm: {r.success} {r.message}")
            req = SetTipPosition.Request()
            req.tip_m = args.setpoint_m
            r = call_service(node, ex, SetTipPosition, names.absolute(names.SET_TIP_POSITION), req, 60.0)
            print(f"setpoint {args.setpoint_m * 100:g} cm: {r.success} {r.message}")
            t_end = time.monotonic() + args.settle_s
            while time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.05)
            state["holding"] = True
            state["fault"] = False
            counts.clear()
            t0 = state["t0"] = time.monotonic()
            next_print = t0 + 60.0
            try:
                while time.monotonic() < t0 + args.seconds:
                    ex.spin_once(timeout_sec=0.05)
                    if time.monotonic() >= next_print:
                        next_print += 60.0
                        print(f"  {time.monotonic() - t0:5.0f} s: faults {len(state['faults'])}, "
                              f"controller mode {state['mode']}", flush=True)
            except KeyboardInterrupt:
                print("interrupted: the figures below are of the hold so far")
            hold_s = time.monotonic() - t0
            node.destroy_node()
    finally:
        for p in reversed(procs):
            p.stop()
        lease.release()
    if args.logs:
        for p in procs:
            lines = [ln for ln in p.output().splitlines() if "WARN" in ln or "ERROR" in ln
                     or "published" in ln or "settings changed" in ln]
            print(f"--- {p.name}: {len(lines)} warning/summary line(s), the last 12:")
            print("\n".join(lines[-12:]))
    tips = state["tips"]
    print(f"rig: {args.rig}; hold {hold_s:.0f} s at {args.setpoint_m * 100:g} cm, plain processes, "
          f"no real-time priority; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"controller status {counts['ctl'] / hold_s:.1f} Hz")
    if tips:
        err = [abs(t - args.setpoint_m) for t in tips]
        print(f"tip (the estimate's, from the controller status): mean {sum(tips) / len(tips) * 1e3:.3f} "
              f"mm, max |error| {max(err) * 1e3:.3f} mm over {len(tips)} statuses")
        mean = sum(tips) / len(tips)
        sd = math.sqrt(sum((t - mean) ** 2 for t in tips) / len(tips))
        v = state["volts"]
        print(f"tip std {sd * 1e3:.3f} mm; command mean {sum(v) / len(v):.0f} V, min {min(v):.0f} V, "
              f"max {max(v):.0f} V, saturated in {100 * counts['saturated'] / len(v):.1f} % of statuses")
    ages = sorted(state["ages"])
    if ages:
        q = [ages[min(len(ages) - 1, int(f * len(ages)))] * 1e3 for f in (0.5, 0.9, 0.99)]
        print(f"estimate age at the controller: median {q[0]:.1f} ms, p90 {q[1]:.1f} ms, "
              f"p99 {q[2]:.1f} ms, max {ages[-1] * 1e3:.1f} ms")
    print(f"controller mode changes during the hold: {dict(state['mode_changes']) or 'none'}; "
          f"outside 'running' {100 * state['not_running_s'] / hold_s:.2f} % of the hold")
    for t, why in state["faults"]:
        print(f"  fault at {t - t0:.1f} s: {why}")
    print(f"faults per minute: {len(state['faults']) / hold_s * 60:.3f}")
    print(f"spurious_faults: {len(state['faults'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
