"""The estimator node as a real process: estimates per measurement, stamps echoed,
bad messages survived, parameters validated, params file agrees with the code."""
from __future__ import annotations

import os

import numpy as np
import pytest
import yaml
from ros_helpers import DomainLease, launch_executable, ros_context, ros_env, spin_until

from hasel_estimation.config import PARAMETERS

pytestmark = pytest.mark.graph  # it starts rclpy contexts (tiers: conftest.py)

HERE = os.path.dirname(os.path.abspath(__file__))
PARAMS_FILE = os.path.join(HERE, "..", "config", "estimator.yaml")


def test_params_file_matches_declared_defaults():
    data = yaml.safe_load(open(PARAMS_FILE))["/**"]["ros__parameters"]
    for name, (default, *_rest) in PARAMETERS.items():
        assert name in data, f"{name} missing from estimator.yaml"
        assert data[name] == default and type(data[name]) is type(default), name


def test_node_estimates_each_measurement_and_survives_bad_ones():
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.executors import SingleThreadedExecutor

    from hasel_interfaces.msg import RigMeasurement, StateEstimate
    from hasel_model import EquilibriumSolver, HaselModel, HaselParameters

    eq = EquilibriumSolver(HaselModel(HaselParameters.default(4))).at_voltage(8862.0)
    with DomainLease() as lease:
        proc = launch_executable(ros_env(lease.domain_id), "hasel_estimator",
                                 ["--ros-args", "--params-file", PARAMS_FILE,
                                  "-p", "prediction:=exponential_euler",
                                  "-p", "measurement_depth:=100"])   # every one of the burst
        try:
            proc.wait_for_line("READY", timeout=60)
            with ros_context(lease.domain_id) as ctx:
                node = rclpy.create_node("est_probe", context=ctx)
                ex = SingleThreadedExecutor(context=ctx)
                ex.add_node(node)
                got = []
                node.create_subscription(StateEstimate, "/hasel/state_estimate", got.append, 10)
                pub = node.create_publisher(RigMeasurement, "/hasel/measurement", 10)
                spin_until(ex, lambda: pub.get_subscription_count() > 0, 20, "estimator subscription")
                sent = []

                def send(k, tip=eq.tip_m, volt=8862.0, valid=True):
                    m = RigMeasurement()
                    m.header.stamp.sec = 100
                    m.header.stamp.nanosec = k * 1_000_000
                    m.tip_m, m.tip_valid, m.voltage_v = tip, valid, volt
                    m.current_a, m.current_valid = float("nan"), False
                    pub.publish(m)
                    sent.append(k)

                for k in range(1, 21):
                    send(k)
                    ex.spin_once(timeout_sec=0.05)
                send(21, tip=float("nan"), volt=float("inf"))        # bad values
                send(22, tip=1.0)                                     # 1 m: a glitch
                for k in range(23, 31):
                    send(k)
                spin_until(ex, lambda: len(got) >= 30, 30, "30 estimates")
                assert proc.poll() is None, proc.output()
                stamps = [g.measurement_stamp.nanosec // 1_000_000 for g in got]
                assert stamps == list(range(1, 31))
                last = got[-1]
                assert last.n == 4 and len(last.theta_rad) == 4 and len(last.std_dev) == 20
                assert abs(last.tip_m - eq.tip_m) < 1e-4
                assert np.all(np.isfinite(last.q_c)) and last.tip_std_m > 0
                assert "voltage_invalid" in got[20].status
                assert "outlier_rejected" in got[21].status
                # parameters: out of range refused, valid accepted
                cli = node.create_client(SetParameters, "/hasel_estimator/set_parameters")
                assert cli.wait_for_service(timeout_sec=10)

                def set_param(name, value):
                    p = Parameter(name=name, value=ParameterValue(
                        type=ParameterType.PARAMETER_DOUBLE, double_value=value))
                    fut = cli.call_async(SetParameters.Request(parameters=[p]))
                    spin_until(ex, fut.done, 10, "set_parameters")
                    return fut.result().results[0]

                bad = set_param("tip_std_m", -1.0)
                assert not bad.successful
                good = set_param("tip_std_m", 2e-5)
                assert good.successful, good.reason
                node.destroy_node()
            assert proc.poll() is None
        finally:
            rc = proc.stop()
        assert rc == 0, proc.output()
