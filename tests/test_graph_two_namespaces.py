"""Two complete simulated rigs in two namespaces on one domain do not cross (issue 19).

Each rig is a sim (real time, 200 Hz, output disarmed at start), the truth stand-in and the
controller, all started with ``-r __ns:=/rigN`` and nothing else: the names are relative
(hasel_ros.names). Rig 1 gets a 2 cm setpoint and its output is armed; rig 2 gets 1 cm and
stays disarmed. Rig 1's controller runs and its sim's voltage rises; rig 2's controller
reports its own output disarmed (output_down) with its own setpoint, and rig 2's sim stays
at 0 V. Nothing appears under the default namespace's names.

Under sim time (issue 27) each rig keeps its own clock: every node started with
``-r /clock:=clock`` (the rule the launch files and the graph YAMLs give every node,
tests/test_launch_files.py) reads ``<namespace>/clock``, which only its own sim publishes.
"""
from __future__ import annotations

import math
import time

import pytest
from ros_helpers import DomainLease, launch_executable, ros_context, ros_env, spin_until

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)

RIGS = {"/rig1": 0.02, "/rig2": 0.01}
# the launch files' remap (rclpy's TimeSource subscribes to the absolute /clock)
CLOCK_REMAP = ["-r", "/clock:=clock"]
SIM_ARGS = ["-p", "sensor_rate_hz:=200.0", "-p", "start_armed:=false",
            # a loaded 2-core test machine: a generous watchdog, this test is about names
            "-p", "watchdog_timeout_s:=0.5"]


def test_two_rigs_in_two_namespaces_do_not_cross():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    from hasel_interfaces.msg import ControllerStatus, RigMeasurement, VoltageCommand
    from hasel_interfaces.srv import SetTipPosition

    with DomainLease() as lease:
        env = ros_env(lease.domain_id)
        procs = []
        try:
            for ns in RIGS:
                rig = ["-r", f"__ns:={ns}"]
                procs += [launch_executable(env, "hasel_sim", ["--ros-args", *rig, *SIM_ARGS],
                                            name=f"sim{ns[1:]}"),
                          launch_executable(env, "truth_estimator", ["--ros-args", *rig],
                                            name=f"truth{ns[1:]}"),
                          launch_executable(env, "hasel_controller", ["--ros-args", *rig],
                                            name=f"ctl{ns[1:]}")]
            for p in procs:
                p.wait_for_line("READY", timeout=120)
            with ros_context(lease.domain_id) as ctx:
                node = rclpy.create_node("two_rigs_probe", context=ctx)
                ex = SingleThreadedExecutor(context=ctx)
                ex.add_node(node)
                status = {ns: [] for ns in RIGS}
                meas = {ns: [] for ns in RIGS}
                for ns in RIGS:
                    node.create_subscription(ControllerStatus, f"{ns}/hasel/controller/status",
                                             status[ns].append, 100)
                    node.create_subscription(RigMeasurement, f"{ns}/hasel/measurement",
                                             meas[ns].append, 100)
                outside = []
                node.create_subscription(VoltageCommand, "/hasel/voltage_command",
                                         outside.append, 10)
                node.create_subscription(RigMeasurement, "/hasel/measurement", outside.append, 10)

                def call(srv, name, req, timeout=60):
                    cli = node.create_client(srv, name)
                    assert cli.wait_for_service(timeout_sec=timeout), name
                    fut = cli.call_async(req)
                    spin_until(ex, fut.done, timeout, name)
                    return fut.result()

                for ns, tip in RIGS.items():
                    r = call(SetTipPosition, f"{ns}/hasel/controller/set_tip_position",
                             SetTipPosition.Request(tip_m=tip))
                    assert r.success, r.message
                # both outputs disarmed: both controllers report it
                spin_until(ex, lambda: all(s and s[-1].mode == "output_down"
                                           and s[-1].output_state == "disarmed"
                                           for s in status.values()), 60,
                           "both controllers output_down (disarmed)")
                assert call(Trigger, "/rig1/hasel/output/arm", Trigger.Request()).success

                def rig1_drives():
                    return (any(s.mode == "running" and s.output_state == "armed"
                                for s in status["/rig1"][-20:])
                            and meas["/rig1"] and meas["/rig1"][-1].voltage_v > 500.0)
                spin_until(ex, rig1_drives, 60, "rig 1 running and its voltage > 500 V")
                t_end = time.monotonic() + 1.0
                while time.monotonic() < t_end:
                    ex.spin_once(timeout_sec=0.05)
                rig2 = status["/rig2"]
                assert all(s.mode == "output_down" for s in rig2[-10:]), [s.mode for s in rig2]
                assert all(math.isclose(s.setpoint_m, RIGS["/rig2"]) for s in rig2[-10:])
                assert any(math.isclose(s.setpoint_m, RIGS["/rig1"]) for s in status["/rig1"])
                assert max(abs(m.voltage_v) for m in meas["/rig2"]) < 50.0
                assert outside == []
                node.destroy_node()
        finally:
            codes = {p.name: p.stop() for p in reversed(procs)}
        assert all(rc == 0 for rc in codes.values()), (
            codes, "\n".join(p.output()[-1500:] for p in procs))


def test_two_rigs_under_sim_time_keep_their_own_clocks():
    """Two sims in two namespaces under ``use_sim_time``, rig 2 started seconds after rig 1
    (so their sim times differ by that much): each rig's clock has one publisher, its own
    sim, and only its own nodes subscribe to it; nobody publishes or reads ``/clock``; each
    controller stamps its status on its own rig's time, and its estimates are young on it
    (crossed clocks made rig 2's estimate 7425 ms old, issue 27)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from hasel_interfaces.msg import ControllerStatus
    from hasel_interfaces.srv import SetTipPosition

    sim_time = ["-p", "use_sim_time:=true"]
    offset_s = 3.0
    with DomainLease() as lease:
        env = ros_env(lease.domain_id)
        procs = []
        try:
            for i, ns in enumerate(RIGS):
                rig = ["-r", f"__ns:={ns}", *CLOCK_REMAP, *sim_time]
                if i:      # rig 2 starts later: its sim time is behind rig 1's by > offset_s
                    time.sleep(offset_s)
                started = [launch_executable(env, "hasel_sim", ["--ros-args", *rig, *SIM_ARGS],
                                             name=f"sim{ns[1:]}"),
                           launch_executable(env, "truth_estimator", ["--ros-args", *rig],
                                             name=f"truth{ns[1:]}"),
                           launch_executable(env, "hasel_controller", ["--ros-args", *rig],
                                             name=f"ctl{ns[1:]}")]
                procs += started
                for p in started:
                    p.wait_for_line("READY", timeout=120)
            with ros_context(lease.domain_id) as ctx:
                node = rclpy.create_node("two_clocks_probe", context=ctx)   # wall time
                ex = SingleThreadedExecutor(context=ctx)
                ex.add_node(node)
                clock = {ns: None for ns in RIGS}
                seen = {ns: [] for ns in RIGS}    # (status stamp, own clock, other clock, age)

                def on_clock(msg, ns):
                    clock[ns] = msg.clock.sec + msg.clock.nanosec * 1e-9

                def on_status(msg, ns):
                    other = next(o for o in RIGS if o != ns)
                    if clock[ns] is not None and clock[other] is not None:
                        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
                        seen[ns].append((stamp, clock[ns], clock[other], msg.estimate_age_s))

                for ns in RIGS:
                    node.create_subscription(Clock, f"{ns}/clock",
                                             lambda m, ns=ns: on_clock(m, ns), 10)
                    node.create_subscription(ControllerStatus, f"{ns}/hasel/controller/status",
                                             lambda m, ns=ns: on_status(m, ns), 100)
                for ns, tip in RIGS.items():
                    cli = node.create_client(SetTipPosition, f"{ns}/hasel/controller/set_tip_position")
                    assert cli.wait_for_service(timeout_sec=60), ns
                    fut = cli.call_async(SetTipPosition.Request(tip_m=tip))
                    spin_until(ex, fut.done, 60, f"{ns} set_tip_position")
                    assert fut.result().success, fut.result().message
                spin_until(ex, lambda: all(len(v) >= 50 for v in seen.values()), 90,
                           "50 controller statuses of each rig with both clocks known")
                graph = {ns: node.get_subscriptions_info_by_topic(f"{ns}/clock") for ns in RIGS}
                pubs = {ns: node.get_publishers_info_by_topic(f"{ns}/clock") for ns in RIGS}
                shared = (node.count_publishers("/clock"), node.count_subscribers("/clock"))
                node.destroy_node()
        finally:
            codes = {p.name: p.stop() for p in reversed(procs)}
        logs = "\n".join(p.output()[-1500:] for p in procs)
        assert shared == (0, 0), (shared, "nobody may publish or read the shared /clock")
        for ns in RIGS:
            assert [(i.node_namespace, i.node_name) for i in pubs[ns]] == [(ns, "hasel_sim")], pubs[ns]
            readers = {(i.node_namespace, i.node_name) for i in graph[ns]
                       if i.node_name != "two_clocks_probe"}
            assert {n for _, n in readers} >= {"hasel_sim", "truth_estimator", "hasel_controller"}, readers
            assert {s for s, _ in readers} == {ns}, readers
            last = seen[ns][-30:]
            # on its own rig's time (a status is stamped when its command was computed) ...
            assert all(abs(stamp - own) < 0.5 for stamp, own, _, _ in last), (ns, last[:3])
            # ... which the other rig's clock is not: the rigs' times differ by > offset_s
            assert all(abs(stamp - other) > offset_s / 2 for stamp, _, other, _ in last), (ns, last[:3])
            assert all(abs(age) < 0.5 for *_, age in last), (ns, [a for *_, a in last])
        assert all(rc == 0 for rc in codes.values()), (codes, logs)


def test_clock_remap_resolves_in_the_namespace_of_every_node_in_rclpy():
    """rcl's rule ``/clock:=clock`` on a process's command line: rclpy's time source
    (absolute ``/clock``) of every node of the process, companions included, subscribes
    to ``<namespace>/clock``, and each node's ROS clock under ``use_sim_time`` reads its
    own rig's time. Two contexts stand for two rigs' processes; in the default namespace
    the rule resolves to ``/clock``."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    sim_time = [Parameter("use_sim_time", value=True)]
    with DomainLease() as lease:
        rigs = {"/rig1": 100.0, "/rig2": 5.0, "/": 42.0}
        ctxs, nodes, pubs = [], {}, {}
        try:
            for ns in rigs:
                ctx = Context()
                rclpy.init(args=["proc", "--ros-args", *CLOCK_REMAP], context=ctx,
                           domain_id=lease.domain_id)
                ctxs.append(ctx)
                sim = rclpy.create_node("hasel_sim", namespace=ns, context=ctx,
                                        parameter_overrides=sim_time)
                companion = rclpy.create_node("hasel_controller_loop", namespace=ns, context=ctx,
                                              parameter_overrides=sim_time)
                nodes[ns] = (sim, companion)
                pubs[ns] = sim.create_publisher(Clock, "/clock", 10)   # as hasel_sim: names.CLOCK
            assert {ns: p.topic_name for ns, p in pubs.items()} == {
                "/rig1": "/rig1/clock", "/rig2": "/rig2/clock", "/": "/clock"}
            executors = []
            for ctx, pair in zip(ctxs, nodes.values(), strict=True):
                ex = SingleThreadedExecutor(context=ctx)
                for n in pair:
                    ex.add_node(n)
                executors.append(ex)

            def clocks():
                out = {}
                for ns, pair in nodes.items():
                    out[ns] = [n.get_clock().now().nanoseconds * 1e-9 for n in pair]
                return out

            deadline = time.monotonic() + 30.0
            while time.monotonic() < deadline:
                for ns, t in rigs.items():
                    msg = Clock()
                    msg.clock.sec = int(t)
                    pubs[ns].publish(msg)
                for ex in executors:
                    ex.spin_once(timeout_sec=0.02)
                if all(v == [rigs[ns]] * 2 for ns, v in clocks().items()):
                    break
            # every node (sim and companion) on its own rig's time, never another rig's
            assert clocks() == {ns: [t, t] for ns, t in rigs.items()}
        finally:
            for pair in nodes.values():
                for n in pair:
                    n.destroy_node()
            for ctx in ctxs:
                ctx.try_shutdown()
