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

``--load N`` starts N busy processes beside the graph first (a pure-Python busy loop
each, the graph's niceness, no real-time priority): a computer that does something
else. Each stops by itself at a deadline (the startup budget + settle + hold + 30 s),
and the script ends them at its own end too. The load averages (1 min) are printed at
the start (before the load), during the hold (mean and max of samples every 5 s) and
at the end.

The true tip: on ``--rig sim`` from the sim's ground truth (``hasel/sim/ground_truth``,
a raw subscription that parses only the tip, on the EventsExecutor; the probe runs at
nice ``PROBE_NICE`` during the hold and its own CPU time is printed); on
``--rig emulator`` from the emulator's plant itself: the emulator (the stand-in for the
rig's hardware, so at nice ``EMULATOR_NICE``, above the load, where permitted) runs inside a small
wrapper of this script (``--serve-emulator``) that samples its plant's tip every 5 ms
and writes the samples when it is stopped -- no ROS traffic, and not the laser's
reading. ``tip_within_0p5mm_pct`` is the share of the hold (time-weighted) with the
true tip within +-0.5 mm of the setpoint.

Prints the counts and ends with the key figures, one per line: ``outside_running_pct``
(the controller outside "running", % of the hold), ``tip_within_0p5mm_pct`` and
``spurious_faults: N``.

    .venv/bin/python benchmarks/output_hold.py [--rig sim|emulator] [--seconds 600] [--load 2]
"""
from __future__ import annotations

import argparse
import collections
import math
import os
import resource
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from graph_helpers import call_service  # noqa: E402
from ros_helpers import (  # noqa: E402
    DomainLease,
    RosProcess,
    launch_executable,
    ros_context,
    ros_env,
)

# one busy process: a pure-Python loop until its deadline (CLOCK_MONOTONIC, argv[1])
_BUSY = "import sys, time\nend = float(sys.argv[1])\nwhile time.monotonic() < end:\n    pass\n"
STARTUP_BUDGET_S = 240.0     # the graph's start-up under load, within the busy deadline
MARGIN_S = 30.0


def start_load(n: int, seconds: float) -> list:
    """``n`` busy processes (nice 0, normal scheduling) that stop by themselves after
    ``seconds``."""
    end = time.monotonic() + seconds
    return [subprocess.Popen([sys.executable, "-S", "-c", _BUSY, repr(end)],
                             stdin=subprocess.DEVNULL, start_new_session=True)
            for _ in range(n)]


def stop_load(procs: list) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(5.0)
        except subprocess.TimeoutExpired:
            p.kill()


def serve_emulator(port: int, out_path: str) -> int:
    """The DAQ emulator (as ``hasel_daq_emulator --plant model``), sampling its plant's
    true tip every 5 ms; the samples ``t_monotonic_s tip_m`` go to ``out_path`` when
    SIGINT/SIGTERM stops it."""
    from hasel_driver.emulator import DaqEmulator
    from hasel_driver.modbus_daq import DaqConfig

    try:    # before the plant's child process is spawned: it inherits the niceness
        os.nice(EMULATOR_NICE)
        print(f"emulator (the rig's DAQ and actuator) at nice {EMULATOR_NICE}", flush=True)
    except PermissionError:
        print(f"emulator at nice 0: nice {EMULATOR_NICE} needs privileges; its answers then "
              "compete with the load like the graph's", flush=True)
    emu = DaqEmulator(DaqConfig.from_yaml(None), "model", port=port).start()
    print(f"hasel_daq_emulator listening on 127.0.0.1:{emu.port}", flush=True)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    samples = []
    while not stop.wait(0.005):
        samples.append((time.monotonic(), float(emu.plant.tip_m)))
    with open(out_path, "w", encoding="utf-8") as fh:     # before the plant process ends
        fh.writelines(f"{t:.6f} {tip:.9g}\n" for t, tip in samples)
    emu.stop()
    return 0


def within_pct(samples, t0: float, t1: float, setpoint: float, tol: float = 5e-4) -> float:
    """Time-weighted % of [t0, t1] with ``|tip - setpoint| <= tol``; ``samples`` are
    ``(t_s, tip_m)`` in time order, each held until the next (nan: no samples)."""
    inside = total = 0.0
    pts = [(t, tip) for t, tip in samples if t0 <= t <= t1]
    if not pts:
        return math.nan
    for (ta, tip), (tb, _) in zip(pts, [*pts[1:], (t1, math.nan)], strict=True):
        total += tb - ta
        inside += (tb - ta) * (abs(tip - setpoint) <= tol)
    return 100.0 * inside / total if total > 0 else math.nan


#: niceness added to the probe (this process) for the hold; the graph and the load run at 0
PROBE_NICE = 5
#: niceness of the emulator on ``--rig emulator``: it stands for the rig's hardware (the DAQ
#: and the actuator), which on a real rig does not share the computer's cores with the
#: load; at nice 0 it was starved once in a 600 s hold under --load 2 (a Modbus answer
#: later than the driver's 0.1 s timeout: the driver's link-loss fault)
EMULATOR_NICE = -5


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
    ap.add_argument("--load", type=int, default=0, metavar="N",
                    help="N busy processes beside the graph (bounded; default 0)")
    ap.add_argument("--serve-emulator", nargs=2, metavar=("PORT", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.serve_emulator:
        return serve_emulator(int(args.serve_emulator[0]), args.serve_emulator[1])
    if args.seconds <= 0 or args.settle_s < 0 or not 0 <= args.load <= 64:
        ap.error("--seconds must be > 0, --settle-s >= 0 and --load in 0..64")

    os.environ.setdefault("ROS_LOG_DIR", "/tmp/hasel-ros-log")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    from hasel_ros.shm_clean import clean  # killed processes' files hang a new node
    print(f"stale Fast DDS shared-memory files removed: {clean()}")
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile
    from std_srvs.srv import Trigger

    from hasel_interfaces.msg import ControllerStatus, OutputStatus, StateEstimate
    from hasel_interfaces.srv import SetTipPosition
    from hasel_ros import names, qos
    from hasel_ros.wire import read_state_estimate

    lease = DomainLease()
    env = ros_env(lease.domain_id)
    cfg = {pkg: str(ROOT / pkg / "config" / f) for pkg, f in (
        ("hasel_sim", "sim.yaml"), ("hasel_driver", "driver.yaml"),
        ("hasel_estimation", "estimator.yaml"), ("hasel_control", "controller.yaml"))}
    procs, truth_file = [], f"/tmp/hasel-hold-truth-{os.getpid()}.txt"
    load_avg = {"start": os.getloadavg()[0], "during": []}
    load = start_load(args.load, STARTUP_BUDGET_S + args.settle_s + args.seconds + MARGIN_S)
    if load:
        print(f"load: {len(load)} busy process(es), nice {os.getpriority(os.PRIO_PROCESS, 0)} "
              f"(as the graph), each ends by itself within "
              f"{STARTUP_BUDGET_S + args.settle_s + args.seconds + MARGIN_S:.0f} s", flush=True)
    try:
        if args.rig == "sim":
            procs.append(launch_executable(env, "hasel_sim", name="sim", args=[
                "--ros-args", "--params-file", cfg["hasel_sim"]]))
        else:
            port = _free_port()
            procs.append(RosProcess([sys.executable, str(Path(__file__).resolve()),
                                     "--serve-emulator", str(port), truth_file], env,
                                    name="emulator"))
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
            try:    # the probe's 1 kHz ground-truth callbacks cost several times less here
                from rclpy.experimental import EventsExecutor
                ex = EventsExecutor(context=ctx)
            except ImportError:
                ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            counts = collections.Counter()
            truth: list = []          # (t_s, true tip_m): the sim's stamps on the sim rig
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
                    state["not_running_s"] += now - max(state["t_mode"], state["t0"])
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


            def on_truth(data):
                f = read_state_estimate(data)
                truth.append((f.stamp[0] + f.stamp[1] * 1e-9, f.tip_m, time.monotonic()))

            q = QoSProfile(depth=100)
            if args.rig == "sim":
                node.create_subscription(StateEstimate, names.absolute(names.GROUND_TRUTH),
                                         on_truth, qos.GROUND_TRUTH.sub, raw=True)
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
            # the probe is the instrument, not part of the graph: during the hold it runs at
            # nice PROBE_NICE, so that it takes its CPU from the load's share, not the graph's
            os.nice(PROBE_NICE)
            state["holding"] = True
            state["fault"] = False
            counts.clear()
            t0 = state["t0"] = time.monotonic()
            cpu0 = resource.getrusage(resource.RUSAGE_SELF)
            next_print, next_load = t0 + 60.0, t0 + 5.0
            try:
                while time.monotonic() < t0 + args.seconds:
                    ex.spin_once(timeout_sec=0.05)
                    if time.monotonic() >= next_load:
                        next_load += 5.0
                        load_avg["during"].append(os.getloadavg()[0])
                    if time.monotonic() >= next_print:
                        next_print += 60.0
                        print(f"  {time.monotonic() - t0:5.0f} s: faults {len(state['faults'])}, "
                              f"controller mode {state['mode']}", flush=True)
            except KeyboardInterrupt:
                print("interrupted: the figures below are of the hold so far")
            hold_s = time.monotonic() - t0
            if state["mode"] not in (None, "running") and state["t_mode"]:   # up to the end
                state["not_running_s"] += t0 + hold_s - max(state["t_mode"], t0)
            elif state["t_mode"] is None or state["t_mode"] < t0:   # no status in the hold
                state["not_running_s"] = hold_s
            cpu1 = resource.getrusage(resource.RUSAGE_SELF)
            probe_cpu = (cpu1.ru_utime + cpu1.ru_stime - cpu0.ru_utime - cpu0.ru_stime) / hold_s
            load_avg["end"] = os.getloadavg()[0]
            node.destroy_node()
    finally:
        for p in reversed(procs):
            p.stop()
        stop_load(load)
        lease.release()
    if args.rig == "sim":
        # the sim's stamps (its sample clock) of the samples received during the hold
        held = [(t, tip) for t, tip, rx in truth if t0 <= rx <= t0 + hold_s]
        truth_pct = within_pct(held, held[0][0], held[-1][0], args.setpoint_m) if held else math.nan
        truth_src = (f"the sim's ground truth, {len(held)} samples; probe CPU "
                     f"{100 * probe_cpu:.1f} % of a core")
    else:
        try:
            with open(truth_file, encoding="utf-8") as fh:
                held = [tuple(map(float, ln.split())) for ln in fh if ln.strip()]
            os.unlink(truth_file)
        except OSError as exc:
            held = []
            print(f"no samples of the emulator's plant: {exc}")
        truth_pct = within_pct(held, t0, t0 + hold_s, args.setpoint_m)
        n_held = sum(t0 <= t <= t0 + hold_s for t, _ in held)
        truth_src = (f"the emulator's plant, {n_held} samples ({n_held / hold_s:.0f} Hz; asked "
                     "every 5 ms)")
    if args.logs:
        for p in procs:
            lines = [ln for ln in p.output().splitlines() if "WARN" in ln or "ERROR" in ln
                     or "published" in ln or "settings changed" in ln]
            print(f"--- {p.name}: {len(lines)} warning/summary line(s), the last 12:")
            print("\n".join(lines[-12:]))
    tips = state["tips"]
    during = load_avg["during"] or [math.nan]
    print(f"rig: {args.rig}; hold {hold_s:.0f} s at {args.setpoint_m * 100:g} cm, plain processes, "
          f"no real-time priority; --load {args.load} on {os.cpu_count()} cores")
    print(f"load average (1 min): start {load_avg['start']:.2f}, during mean "
          f"{sum(during) / len(during):.2f} max {max(during):.2f}, end {load_avg.get('end', math.nan):.2f}")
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
    print(f"controller mode changes during the hold: {dict(state['mode_changes']) or 'none'}")
    for t, why in state["faults"]:
        print(f"  fault at {t - t0:.1f} s: {why}")
    print(f"faults per minute: {len(state['faults']) / hold_s * 60:.3f}")
    print(f"true tip from {truth_src}")
    print(f"outside_running_pct: {100 * state['not_running_s'] / hold_s:.2f}")
    print(f"tip_within_0p5mm_pct: {truth_pct:.2f}")
    print(f"spurious_faults: {len(state['faults'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
