"""Two complete simulated rigs in two namespaces on one domain do not cross (issue 19).

Each rig is a sim (real time, 200 Hz, output disarmed at start), the truth stand-in and the
controller, all started with ``-r __ns:=/rigN`` and nothing else: the names are relative
(hasel_ros.names). Rig 1 gets a 2 cm setpoint and its output is armed; rig 2 gets 1 cm and
stays disarmed. Rig 1's controller runs and its sim's voltage rises; rig 2's controller
reports its own output disarmed (output_down) with its own setpoint, and rig 2's sim stays
at 0 V. Nothing appears under the default namespace's names.
"""
from __future__ import annotations

import math
import time

import pytest
from ros_helpers import DomainLease, launch_executable, ros_context, ros_env, spin_until

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)

RIGS = {"/rig1": 0.02, "/rig2": 0.01}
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
