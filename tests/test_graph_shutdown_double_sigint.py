"""Ctrl-C of ``ros2 launch`` (issue 27): every process of the sim launch file gets the
terminal's SIGINT and, shortly after, launch's own; 10 times, each process must exit 0
with no FATAL line and no traceback, and the controller's final 0 V command (the one of
its "stopped" status) must reach a subscriber every time.

The processes are those of ``hasel_bringup/launch/sim.launch.py`` (recorder, sim, truth
stand-in, controller), built from the same nodes and parameter files as
``config/sim_graph.yaml`` by the runner's own ``NodeSpec.argv``, started side by side
(not one after the other: a round must stay short) and each in a session of its own, so
the test sends the signals a terminal and launch would. The second SIGINT comes 0 to
300 ms after the first, which covers the whole way out (spinning stops within 0.1 s;
the controller's on_exit waits for its 0 V to be acknowledged; the recorder closes its
bag last).
"""
from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from pathlib import Path

import pytest
from ros_helpers import RosProcess, ros_context

from hasel_bringup.runner import GraphDescription

pytestmark = pytest.mark.graph   # starts ROS processes / an rclpy context (conftest.py, tiers)

REPO = Path(__file__).resolve().parents[1]
SIM_GRAPH = REPO / "hasel_bringup" / "config" / "sim_graph.yaml"
ROUNDS = 10
#: delay of the second SIGINT after the first, s, per round
SECOND_SIGINT_S = [0.0, 0.005, 0.01, 0.02, 0.04, 0.08, 0.12, 0.16, 0.22, 0.3]
BAD = ("FATAL", "Traceback", "context is invalid")


def _specs(tmp_path):
    graph = GraphDescription.load(SIM_GRAPH, [f"recorder.output_dir={tmp_path / 'bags'}"])
    names = [n.exe for n in graph.nodes]
    assert names == ["hasel_recorder", "hasel_sim", "truth_estimator", "hasel_controller"], \
        "the sim launch file's processes (default estimator:=truth, record:=true)"
    return graph, [(n, n.argv(graph.base_dir, graph.use_sim_time, priorities=False))
                   for n in graph.nodes]


def test_double_sigint_ends_every_process_cleanly_with_the_final_0_v(ros_domain, ros_env,
                                                                    tmp_path):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from hasel_interfaces.msg import ControllerStatus, VoltageCommand
    from hasel_ros import names, qos

    graph, specs = _specs(tmp_path)
    env = {**ros_env, **{str(k): str(v) for k, v in graph.env.items()}}
    with ros_context(ros_domain) as ctx:
        probe = rclpy.create_node("sigint_probe", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(probe)
        lock = threading.Lock()
        cmds, stats = [], []

        def keep(store):
            def cb(msg):
                with lock:
                    store.append(msg)
            return cb
        probe.create_subscription(VoltageCommand, names.absolute(names.VOLTAGE_COMMAND),
                                  keep(cmds), qos.CONTROLLER_STATUS.sub)   # reliable, deep
        probe.create_subscription(ControllerStatus, names.absolute(names.CONTROLLER_STATUS),
                                  keep(stats), qos.CONTROLLER_STATUS.sub)
        stop = threading.Event()

        def spin():
            while not stop.is_set():
                ex.spin_once(timeout_sec=0.05)
        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
        failures = []
        try:
            for rnd, delay in enumerate(SECOND_SIGINT_S):
                with lock:
                    cmds.clear()
                    stats.clear()
                t0 = time.monotonic()
                procs = [RosProcess(argv, env, name=f"r{rnd}_{spec.name}")
                         for spec, argv in specs]
                try:
                    for (spec, _), p in zip(specs, procs, strict=True):
                        p.wait_for_line(spec.ready, timeout=90)
                    t_ready = time.monotonic()
                    # the controller is commanding (its stale/idle 0 V at 500 Hz) and the
                    # probe hears it: the exit races live timers, as under ros2 launch
                    spin_until_count(lock, cmds, 20, timeout=30)
                    for p in procs:
                        os.kill(p.pid, signal.SIGINT)          # the terminal's
                    time.sleep(delay)
                    for p in procs:
                        with contextlib.suppress(ProcessLookupError):
                            os.kill(p.pid, signal.SIGINT)      # ros2 launch's own
                    codes = {}
                    for p in procs:
                        try:
                            codes[p.name] = p.popen.wait(20)
                        except Exception:
                            codes[p.name] = None
                    print(f"round {rnd}: ready {t_ready - t0:.1f} s, stopped "
                          f"{time.monotonic() - t_ready:.1f} s later, codes {codes}")
                finally:
                    for p in procs:
                        p.stop(timeout=2.0)
                time.sleep(0.2)                                # the last messages in
                with lock:
                    stopped = [s for s in stats if s.mode == "stopped"]
                    final = [c for c in cmds if stopped
                             and c.header.stamp == stopped[-1].header.stamp]
                for p in procs:
                    out = p.output()
                    bad = [ln for ln in out.splitlines() if any(b in ln for b in BAD)]
                    if codes[p.name] != 0 or bad:
                        failures.append(f"round {rnd} (second SIGINT +{delay * 1e3:.0f} ms) "
                                        f"{p.name}: exit {codes[p.name]}, {bad[:3]}\n"
                                        f"{out[-1500:]}")
                ctl_out = procs[-1].output()
                if not stopped or not final or final[-1].voltage_v != 0.0:
                    failures.append(f"round {rnd}: no final 0 V command received (stopped "
                                    f"statuses {len(stopped)}, matching commands {len(final)})")
                if "(the last: 0 V on exit)" not in ctl_out:
                    failures.append(f"round {rnd}: the controller's exit line is missing:\n"
                                    f"{ctl_out[-1500:]}")
        finally:
            stop.set()
            spinner.join(2.0)
        assert not failures, "\n".join(failures)


def spin_until_count(lock, store, n, timeout):
    deadline = time.monotonic() + timeout
    while True:
        with lock:
            if len(store) >= n:
                return
        if time.monotonic() > deadline:
            raise AssertionError(f"fewer than {n} voltage commands within {timeout} s")
        time.sleep(0.02)

