"""Helpers of the graph system tests (tests/test_graph_*.py).

The graph runs lock-step faster than real time (hasel_bringup's
``sim_graph_fast.yaml``) with test-sized rates so the tests stay short:
200 Hz sensor (5 ms plant steps), 100 Hz controller and lock-step period.
"""
from __future__ import annotations

import contextlib
import os
import time
from pathlib import Path

from hasel_bringup.open_loop_player import open_loop_player  # noqa: F401  (re-export)
from hasel_bringup.runner import GraphDescription, GraphRunner

REPO = Path(__file__).resolve().parents[1]
FAST_GRAPH = REPO / "hasel_bringup" / "config" / "sim_graph_fast.yaml"

#: Test-sized rates and the paper's gains with K_b_tilde = 100 (the paper's fig. 6
#: sweeps K~_b; a larger one settles faster) so that 2 cm is reached within ~2 s of
#: sim time with a smooth approach (the node's default node-rate gains settle in
#: 0.1 s); the tests compare with Gains.paper(K_b_tilde=100.0) in-process.
TEST_OVERRIDES = (
    "sim.sensor_rate_hz=200.0",
    "sim.lockstep_period_s=0.01",
    "sim.lockstep_timeout_s=0.5",
    "controller.rate_hz=100.0",
    "controller.K_b_tilde=100.0",
    "controller.K_Q_tilde=1000.0",
    "controller.K_int=[0.5, 11.0, 1.2, 0.5]",
)


def make_runner(tmp_path, env: dict, overrides=(), drop=()) -> GraphRunner:
    """A GraphRunner of the fast graph, bags in ``tmp_path/bags``; ``drop`` removes nodes."""
    ov = list(TEST_OVERRIDES) + [f"recorder.output_dir={tmp_path / 'bags'}",
                                 "recorder.bag_name=test"] + list(overrides)
    graph = GraphDescription.load(FAST_GRAPH, [o for o in ov
                                               if o.split(".")[0] not in drop])
    graph.nodes = [n for n in graph.nodes if n.name not in drop]
    if "recorder" in drop:       # nobody publishes the recorder's ready flag
        for n in graph.nodes:
            if n.name == "sim":
                n.params.pop("startup_ready_topics", None)
    return GraphRunner(graph, log_dir=tmp_path / "logs", echo=None, env=env)


def dump_logs(runner: GraphRunner) -> str:
    out = []
    for c in runner.children:
        out.append(f"----- {c.spec.name} (rc {c.popen.poll()}) -----")
        out.extend(c.lines[-80:])
    return "\n".join(out)


@contextlib.contextmanager
def sim_time_node(ctx, name: str):
    """An in-test rclpy node on sim time with its own executor."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    node = rclpy.create_node(name, context=ctx,
                             parameter_overrides=[Parameter("use_sim_time", value=True)])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        yield node, ex
    finally:
        ex.shutdown(timeout_sec=0.2)
        node.destroy_node()


def call_service(node, ex, srv_type, name: str, request, timeout: float = 30.0):
    client = node.create_client(srv_type, name)
    deadline = time.monotonic() + timeout
    while not client.wait_for_service(timeout_sec=0.1):
        ex.spin_once(timeout_sec=0.01)
        if time.monotonic() > deadline:
            raise AssertionError(f"service {name} not available within {timeout} s")
    fut = client.call_async(request)
    while not fut.done():
        ex.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise AssertionError(f"service {name} did not answer within {timeout} s")
    return fut.result()


def read_bag(path):
    """``{topic: [(log_time_ns, msg), ...]}`` of a bag, deserialised with rosbags."""
    from rosbags.rosbag2 import Reader

    from hasel_bringup.bag_writer import make_typestore

    out = {}
    with Reader(path) as reader:
        store = make_typestore([c.msgtype for c in reader.connections])
        for conn in reader.connections:
            out.setdefault(conn.topic, [])
        for conn, ts, raw in reader.messages():
            out[conn.topic].append((ts, store.deserialize_cdr(raw, conn.msgtype)))
    return out


def count_from_output(lines, pattern):
    """The integer captured by regex ``pattern`` in the last matching output line."""
    import re

    rx = re.compile(pattern)
    found = None
    for line in lines:
        m = rx.search(line)
        if m:
            found = int(m.group(1))
    if found is None:
        raise AssertionError(f"no line matches {pattern!r}")
    return found


os.environ.setdefault("MPLBACKEND", "Agg")


#: The recorder's required publishers in an open-loop graph (no estimator, no
#: controller): the sim's topics and the test's own command publisher.
OPEN_LOOP_REQUIRED = ("/hasel/measurement", "/hasel/sim/ground_truth", "/hasel/output/status",
                      "/hasel/voltage_command")


def open_loop_runner(tmp_path, env: dict, overrides=()) -> GraphRunner:
    """The fast graph without estimator and controller: the test drives the sim open
    loop (:func:`open_loop_player`); the recorder gates on the sim's topics and the
    player's commands. The sim waits for the recorder's two subscriptions it publishes
    to and for the recorder's ready flag."""
    import json

    ov = ["sim.startup_subscribers=" + json.dumps(["/hasel/measurement=2",
                                                    "/hasel/sim/ground_truth=1",
                                                    "/hasel/output/status=1", "/clock=1"]),
          "recorder.require_publishers=" + json.dumps(list(OPEN_LOOP_REQUIRED))]
    return make_runner(tmp_path, env, overrides=ov + list(overrides),
                       drop=("estimator", "controller"))


def spin_until_done(runner: GraphRunner, ex, timeout_s: float) -> str:
    """Spin the test's executor until the graph ends (or ``timeout_s``)."""
    deadline = time.monotonic() + timeout_s
    while runner.poll() is None and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    return runner.poll() or f"graph still running after {timeout_s:g} s"


def equilibrium_estimate(voltage_v: float = 8000.0):
    """A StateEstimate at the equilibrium of the table's model (n = 4) under ``voltage_v``
    (the stamps are set per message by the test)."""
    from hasel_interfaces.msg import StateEstimate
    from hasel_model import EquilibriumSolver, HaselModel, HaselParameters

    model = HaselModel(HaselParameters.default(4))
    eq = EquilibriumSolver(model).at_voltage(voltage_v)
    s = model.split(eq.state)
    return StateEstimate(n=4, theta_rad=s["theta"].tolist(), l_p_m=s["l_p"].tolist(),
                         p_nms=s["p"].tolist(), phi_wb=s["phi"].tolist(), q_c=s["Q"].tolist(),
                         tip_m=float(eq.tip_m), voltage_v=float(voltage_v))
