"""Benchmark: the simulated graph in real time -- rates, sense -> command latency, drops.

Runs ``hasel_bringup/config/sim_graph.yaml`` (sim in real time, truth
stand-in or the EKF, controller, recorder), sets a setpoint of 2 cm, waits
until the controller reports mode ``running`` (its estimates arrive: discovery
of a freshly started process took up to 3 s here) and 2 s more, then measures
a window of ``--seconds`` (default 30) of wall time. Rates and latencies come
from the messages stamped inside the window; it prints

* the sim's achieved sensor rate and the controller's achieved command rate;
* the sense -> command latency through the graph: VoltageCommand.header.stamp
  (when the controller computed it) minus VoltageCommand.measurement_stamp (when
  the sim took the sample it reacts to), median and p99, from the recorded bag;
* the recorder's drops at graph rates: the messages lost on every recorded
  topic after the first one the recorder took, from the gaps in each
  publisher's DDS sequence numbers (``recorder: LOST``, counted by the
  recorder in its batched mode; until 2026-12-12 this was a 1 kHz probe topic
  published by this script, which cost ~14 % of a core of the 2 shared); and,
  for information, messages each process says it published minus messages in
  the bag (this also counts what was published before discovery matched the
  recorder);
* for information, each node's CPU use over the measured window (% of one
  core, from /proc: user + system time of the process) and the machine's load
  average at the end (the benchmark shares 2 cores with whatever else runs);
* the baseline measured in the same run: the one-way latency of one
  publish -> echo -> receive hop pair between two processes with the same
  message types (RigMeasurement in, VoltageCommand out), and the ratio of the
  graph's p99 to the baseline's p99 (the echo process spins the same executor
  kind as the graph's nodes).

The nodes run with the ``nice`` and ``rt_priority`` values of the graph
description (``sim_graph.yaml``: the latency chain sim -> estimator ->
controller under SCHED_FIFO 20, where permitted); ``--no-priorities`` runs
them at the benchmark's own priority. The header line says which.

``--pin`` pins the sim to CPU 0 and the other nodes to CPU 1 (a 2-core
tuning; the graph description pins nothing).

``--executor events|single`` sets ``HASEL_EXECUTOR`` for every node
(``hasel_ros.spin``; default: the environment's, else events).

Ends with ``p99_latency_ms: X``.

    .venv/bin/python benchmarks/graph_latency.py [--seconds 30] [--estimator truth|hasel]
        [--executor events|single] [--no-priorities] [--pin]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from hasel_ros import names

REPO = Path(__file__).resolve().parents[1]
#: the measured window starts this long after the controller first reports "running"
SETTLE_S = 2.0
sys.path.insert(0, str(REPO / "tests"))

os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

#: bag topics: the graph's names in the default namespace
MEAS, CMD = names.absolute(names.MEASUREMENT), names.absolute(names.VOLTAGE_COMMAND)
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

ECHO = r"""
import rclpy, sys
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from hasel_interfaces.msg import RigMeasurement, VoltageCommand
from hasel_ros.spin import make_executor, spin
rclpy.init()
n = Node("echo")
q = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
pub = n.create_publisher(VoltageCommand, "/bench/cmd", q)
def cb(m):
    c = VoltageCommand(); c.measurement_stamp = m.header.stamp
    c.header.stamp = n.get_clock().now().to_msg(); c.voltage_v = m.voltage_v; pub.publish(c)
n.create_subscription(RigMeasurement, "/bench/meas", cb, q)
print("ECHO READY", flush=True)
ex = make_executor(n.context)
ex.add_node(n)
try:
    spin(ex, n.context)
except BaseException:
    pass
"""


def cpu_s(pid):
    """User + system CPU time of process ``pid`` so far, s (None if gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def pct(values, q):
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q / 100 * (len(s) - 1))))]


def baseline_hop_ms(env, n=2000):
    """One hop (sample stamp -> echo's command stamp) between two processes, ms."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from hasel_interfaces.msg import RigMeasurement, VoltageCommand

    proc = subprocess.Popen([sys.executable, "-c", ECHO], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    assert "ECHO READY" in proc.stdout.readline()
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("bench", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    q = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(RigMeasurement, "/bench/meas", q)
    lat = []

    def cb(c):
        lat.append((c.header.stamp.sec - c.measurement_stamp.sec) * 1e3
                   + (c.header.stamp.nanosec - c.measurement_stamp.nanosec) * 1e-6)
    node.create_subscription(VoltageCommand, "/bench/cmd", cb, q)
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() < 1 or node.count_publishers("/bench/cmd") < 1:
        ex.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise SystemExit("baseline echo did not match")
    time.sleep(0.5)
    for _ in range(n):
        m = RigMeasurement()
        m.header.stamp = node.get_clock().now().to_msg()
        pub.publish(m)
        got = len(lat)
        t_end = time.monotonic() + 0.5
        while len(lat) == got and time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.01)
        time.sleep(0.001)
    proc.terminate()
    proc.wait(5)
    ex.shutdown()
    node.destroy_node()
    ctx.try_shutdown()
    return lat


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--estimator", choices=("truth", "hasel"), default="truth")
    ap.add_argument("--sensor-rate-hz", type=float, default=1000.0)
    ap.add_argument("--control-rate-hz", type=float, default=500.0)
    ap.add_argument("--executor", choices=("events", "single"), default=None,
                    help="HASEL_EXECUTOR for every node (default: the environment's, else "
                    "events)")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                    help="extra parameter override for the graph (repeatable); printed in "
                    "the header line")
    ap.add_argument("--no-priorities", action="store_true",
                    help="ignore the nodes' nice values in the graph description")
    ap.add_argument("--pin", action="store_true",
                    help="pin the sim to CPU 0 and every other node to CPU 1 (the graph "
                    "description itself pins nothing; docs/graph.md compares both)")
    args = ap.parse_args()
    from hasel_ros.spin import EXECUTOR_ENV, executor_kind
    if args.executor:
        os.environ[EXECUTOR_ENV] = args.executor
    kind = executor_kind()

    from graph_helpers import read_bag
    from ros_helpers import DomainLease, ros_env

    from hasel_bringup.runner import GraphDescription, GraphRunner, rt_allowed
    from hasel_ros.names import DEFAULT_RECORDED

    lease = DomainLease()
    env = ros_env(lease.domain_id, {"ROS_LOG_DIR": tempfile.mkdtemp(prefix="hasel-bench-"),
                                    EXECUTOR_ENV: kind})
    tmp = Path(tempfile.mkdtemp(prefix="hasel-graph-latency-"))
    ov = [f"sim.sensor_rate_hz={args.sensor_rate_hz}", f"controller.rate_hz={args.control_rate_hz}",
          f"recorder.output_dir={tmp}", "recorder.bag_name=bench",
          "recorder.topics=" + json.dumps(DEFAULT_RECORDED),
          *args.set]
    graph = GraphDescription.load(REPO / "hasel_bringup" / "config" / "sim_graph.yaml", ov)
    for node in graph.nodes:
        if node.name == "estimator" and args.estimator == "hasel":
            node.exe, node.ready = "hasel_estimator", "READY"
            node.params = {"dt_s": 1.0 / args.sensor_rate_hz}
        if args.pin:
            node.cpus = "0" if node.name == "sim" else "1"
    runner = GraphRunner(graph, log_dir=tmp / "logs", echo=None, env=env,
                         priorities=not args.no_priorities)
    nice = ("priorities off" if args.no_priorities else "nice " + ", ".join(
        f"{n.name} {n.nice}" for n in graph.nodes) + "; SCHED_FIFO " + (", ".join(
            f"{n.name} {n.rt_priority}" for n in graph.nodes if n.rt_priority) or "none") + (
        "" if all(rt_allowed(n.rt_priority) for n in graph.nodes if n.rt_priority)
        else " (NOT PERMITTED here: normal scheduling)")) + (
        "; pinned: sim on CPU 0, the rest on CPU 1" if args.pin else "")

    import rclpy
    from rclpy.context import Context

    from hasel_interfaces.srv import SetTipPosition

    print(f"graph_latency: {args.seconds:g} s window of real time (from {SETTLE_S:g} s after the "
          f"controller runs), sensor {args.sensor_rate_hz:g} Hz, "
          f"controller {args.control_rate_hz:g} Hz, estimator {args.estimator}, executor {kind}, "
          f"{nice}" + (f"; overrides {', '.join(args.set)}" if args.set else ""), flush=True)
    try:
        runner.start()
        ctx = Context()
        rclpy.init(context=ctx, domain_id=lease.domain_id)
        node = rclpy.create_node("bench_setpoint", context=ctx)
        cli = node.create_client(SetTipPosition, names.SET_TIP_POSITION)
        cli.wait_for_service(timeout_sec=30)
        req = SetTipPosition.Request()
        req.tip_m = 0.02
        fut = cli.call_async(req)
        from rclpy.executors import SingleThreadedExecutor
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.spin_until_future_complete(fut, timeout_sec=30)
        # The window starts once the loop runs (the controller reports mode "running":
        # the estimates reach it; discovery of a new process took up to 3 s here) plus
        # SETTLE_S, so that it measures the steady graph, not its start-up.
        from hasel_interfaces.msg import ControllerStatus
        running = []
        node.create_subscription(ControllerStatus, names.CONTROLLER_STATUS,
                                 lambda m: running.append(1) if m.mode == "running" else None,
                                 10)
        deadline = time.monotonic() + 60.0
        while not running and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        if not running:
            print("graph_latency: FAILED: the controller never reported mode 'running'")
            runner.stop()
            return 1
        settle_end = time.monotonic() + SETTLE_S
        while time.monotonic() < settle_end:
            ex.spin_once(timeout_sec=0.05)
        ex.remove_node(node)          # nothing of the benchmark's runs during the window
        t_start = time.time()
        procs = {c.spec.name: c.popen.pid for c in runner.children}
        procs["benchmark"] = os.getpid()
        cpu0, wall0 = {k: cpu_s(v) for k, v in procs.items()}, time.monotonic()
        why = runner.wait(timeout_s=args.seconds)
        cpu1, wall1 = {k: cpu_s(v) for k, v in procs.items()}, time.monotonic()
        t_end = time.time()
        time.sleep(0.2)
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()
    finally:
        codes = runner.stop()
    if not why.startswith("ok"):
        print(f"graph_latency: FAILED: {why}")
        return 1
    bag = read_bag(runner.bag_path())

    def t(st):
        return st.sec + st.nanosec * 1e-9
    def inside(stamp):
        return t_start <= t(stamp) <= t_end
    cmds = [m for _, m in bag[CMD]
            if t(m.measurement_stamp) > 0 and inside(m.measurement_stamp)]
    lat_ms = [(t(m.header.stamp) - t(m.measurement_stamp)) * 1e3 for m in cmds]
    # the rate counts the commands computed inside the window (header stamps), the
    # latency the commands reacting to samples taken inside it (measurement stamps);
    # the rate's commands are selected and spanned by the same stamp
    cmd_t = sorted(t(m.header.stamp) for _, m in bag[CMD]
                   if t(m.measurement_stamp) > 0 and inside(m.header.stamp))
    meas_t = [t(m.header.stamp) for _, m in bag[MEAS] if inside(m.header.stamp)]
    span_c = cmd_t[-1] - cmd_t[0] if len(cmd_t) > 1 else float("nan")
    span_m = meas_t[-1] - meas_t[0] if len(meas_t) > 1 else float("nan")
    rate_c = (len(cmd_t) - 1) / span_c
    rate_m = (len(meas_t) - 1) / span_m

    def said(name, pattern):
        found = [re.search(pattern, line) for line in runner.output(name)]
        found = [int(m.group(1)) for m in found if m]
        return found[-1] if found else None
    published = {MEAS: said("sim", r"after (\d+) measurements"),
                 CMD: said("controller", r"published (\d+) commands")}
    drops = {k: (v - len(bag[k])) if v is not None else None for k, v in published.items()}

    lost_line = [line for line in runner.output("recorder") if "recorder: LOST" in line]
    lost = json.loads(lost_line[-1].split("LOST", 1)[1]) if lost_line else None
    counted = {k: v for k, v in (lost or {}).items() if isinstance(v, int)}
    recorded = sum(len(bag.get(k, [])) for k in counted)
    base = baseline_hop_ms(env)
    lease.release()
    print(f"sim achieved sensor rate: {rate_m:.2f} Hz (target {args.sensor_rate_hz:g})")
    print(f"controller achieved rate: {rate_c:.2f} Hz (target {args.control_rate_hz:g}): "
          f"{len(cmd_t)} commands computed in the {t_end - t_start:.2f} s window; latency "
          f"over the {len(cmds)} reacting to samples taken in it")
    print(f"sense->command latency: median {statistics.median(lat_ms):.3f} ms, "
          f"p99 {pct(lat_ms, 99):.3f} ms, max {max(lat_ms):.3f} ms")
    print(f"baseline (1 hop pub->echo between two processes, same run): median "
          f"{statistics.median(base):.3f} ms, p99 {pct(base, 99):.3f} ms over {len(base)}")
    print(f"ratio graph p99 / baseline p99: {pct(lat_ms, 99) / pct(base, 99):.2f} "
          "(the graph has 2 hops: sim -> estimator -> controller)")
    total_lost = sum(counted.values()) if lost is not None else None
    print(f"recorder drops: {total_lost} lost of {recorded} recorded on {len(counted)} topics "
          f"(publisher sequence gaps after each topic's first message; per topic {lost}); "
          f"published - recorded incl. before discovery: {drops}; exit codes {codes}")
    cpu = ", ".join(f"{k} {100 * (cpu1[k] - cpu0[k]) / (wall1 - wall0):.0f}%" for k in procs
                    if cpu0[k] is not None and cpu1[k] is not None)
    print(f"CPU over the window (% of one core): {cpu}; load average "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())} on {os.cpu_count()} cores")
    print(f"p99_latency_ms: {pct(lat_ms, 99):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
