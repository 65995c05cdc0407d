"""The estimator's step follows the measurement rate, and a model file of the wrong n is
refused at start by the estimator and the controller alike (issues 18, 19)."""
from __future__ import annotations

import time

import pytest
from ros_helpers import DomainLease, launch_executable, ros_context, ros_env, spin_until

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)


@pytest.mark.parametrize("exe", ["hasel_estimator", "hasel_controller"])
def test_a_parameters_file_of_another_n_is_refused_at_start(exe, tmp_path):
    from hasel_model import HaselParameters

    path = tmp_path / "n3.yaml"
    HaselParameters.default(3).save_yaml(path)
    with DomainLease() as lease:
        proc = launch_executable(ros_env(lease.domain_id), exe, [
            "--ros-args", "-p", f"parameters_file:={path}", "-p", "n_subsystems:=4"])
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        out = proc.output()
        assert proc.stop() == 1, out
        assert f"{exe}: cannot start: ModelParametersError" in out, out
        assert "has n = 3 subsystems, but n_subsystems = 4" in out and "Traceback" not in out


def test_estimator_step_follows_a_500_hz_measurement_stream():
    import rclpy
    from rcl_interfaces.srv import GetParameters
    from rclpy.executors import SingleThreadedExecutor

    from hasel_interfaces.msg import RigMeasurement, StateEstimate

    with DomainLease() as lease:
        proc = launch_executable(ros_env(lease.domain_id), "hasel_estimator",
                                 ["--ros-args", "-p", "prediction:=exponential_euler",
                                  "-p", "measurement_depth:=500"])   # every one of the burst
        try:
            proc.wait_for_line("hasel_estimator READY", timeout=120)
            with ros_context(lease.domain_id) as ctx:
                node = rclpy.create_node("rate_probe", context=ctx)
                ex = SingleThreadedExecutor(context=ctx)
                ex.add_node(node)
                got = []
                node.create_subscription(StateEstimate, "/hasel/state_estimate", got.append, 500)
                pub = node.create_publisher(RigMeasurement, "/hasel/measurement", 500)
                spin_until(ex, lambda: pub.get_subscription_count() > 0, 30, "estimator matched")
                for k in range(1, 151):                   # 2 ms apart: a 500 Hz DAQ
                    m = RigMeasurement(tip_m=0.0, tip_valid=True, voltage_v=0.0)
                    m.header.stamp.sec, m.header.stamp.nanosec = 50, k * 2_000_000
                    pub.publish(m)
                    ex.spin_once(timeout_sec=0.002)
                spin_until(ex, lambda: len(got) >= 150, 60, "150 estimates")
                cli = node.create_client(GetParameters, "/hasel_estimator/get_parameters")
                assert cli.wait_for_service(timeout_sec=30)
                fut = cli.call_async(GetParameters.Request(names=["dt_s"]))
                spin_until(ex, fut.done, 30, "dt_s")
                assert fut.result().values[0].double_value == pytest.approx(2e-3)
                node.destroy_node()
            rc = proc.stop()
            assert rc == 0, proc.output()
            assert "published 150 estimates" in proc.output() and "dt_s = 0.002 s" in proc.output()
        finally:
            proc.stop()
