"""hasel_estimation node: state estimates from what the rig measures.

Subscribes ``/hasel/measurement`` (RigMeasurement, from the sim or the driver)
and publishes ``/hasel/state_estimate`` (StateEstimate) once per measurement,
with ``measurement_stamp`` = the measurement's stamp (latency figures). The
filter is :class:`hasel_estimation.ekf.HaselEKF`; its settings are ROS
parameters declared from :data:`hasel_estimation.config.PARAMETERS` (ranges in
the descriptors, validated again on every set). A change of any setting
rebuilds the filter, which restarts from the next measurement.

Run::

    hasel_estimator --ros-args --params-file hasel_estimation/config/estimator.yaml
"""
from __future__ import annotations

import os
import sys

# BLAS threads fight the filter's 20x20 algebra on small machines (10x slower).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import numpy as np
import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from hasel_interfaces.msg import RigMeasurement, StateEstimate
from hasel_model import HaselModel, HaselParameters
from hasel_ros import names, qos
from hasel_ros.spin import make_executor, spin

from ..config import PARAMETERS, ConfigError, EstimatorConfig, check_value
from ..ekf import EstimatorInputError, HaselEKF

MEASUREMENT_TOPIC = names.MEASUREMENT
ESTIMATE_TOPIC = names.STATE_ESTIMATE
QOS = qos.MEASUREMENT.sub         # reliable keep-last 200
PUB_QOS = qos.STATE_ESTIMATE.pub  # reliable keep-last 1000

#: node-only parameters: name -> (default, description)
NODE_PARAMETERS = {
    "n_subsystems": (4, "number of subsystems of the model (the paper's 4)"),
    "model_file": ("", "YAML parameter file of the model (hasel-identify output); "
                       "'' = HaselParameters.default(n_subsystems)"),
    "publish_covariance": (False, "also send the full 5n x 5n covariance"),
}


def _stamp_s(stamp) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


class EstimatorNode(Node):
    """Thin rclpy shell around :class:`HaselEKF`."""

    def __init__(self):
        super().__init__("hasel_estimator")
        for name, (default, lo, hi, unit, doc) in PARAMETERS.items():
            desc = ParameterDescriptor(description=f"{doc} [{unit}]" if unit else doc)
            if isinstance(default, bool) or isinstance(default, str):
                pass
            elif isinstance(default, int):
                desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=1)]
            else:
                desc.floating_point_range = [FloatingPointRange(from_value=float(lo),
                                                                to_value=float(hi), step=0.0)]
            self.declare_parameter(name, default, desc)
        for name, (default, doc) in NODE_PARAMETERS.items():
            desc = ParameterDescriptor(description=doc, read_only=True)
            if name == "n_subsystems":
                desc.integer_range = [IntegerRange(from_value=1, to_value=64, step=1)]
            self.declare_parameter(name, default, desc)
        self.add_on_set_parameters_callback(self._on_set)
        n = int(self.get_parameter("n_subsystems").value)
        path = str(self.get_parameter("model_file").value)
        params = HaselParameters.load_yaml(path) if path else HaselParameters.default(n=n)
        if params.n != n and path:
            self.get_logger().warn(f"model_file has n = {params.n}; using it instead of "
                                   f"n_subsystems = {n}")
        self.model = HaselModel(params)
        self.publish_cov = bool(self.get_parameter("publish_covariance").value)
        self.cfg = EstimatorConfig.from_dict(
            {k: self.get_parameter(k).value for k in PARAMETERS})
        # Compile the filter's kernels (numba) now, before READY, not on the first
        # measurement: in a lock-step graph a first sample that waits ~1-10 s for the
        # JIT stalls the loop while the sim runs on.
        warm = HaselEKF(self.model, self.cfg)
        for k in range(3):
            warm.step((k + 1) * self.cfg.dt_s, 0.0, True, 500.0 * k)
        self.ekf = HaselEKF(self.model, self.cfg)
        self._fresh = True
        self.pub = self.create_publisher(StateEstimate, ESTIMATE_TOPIC, PUB_QOS)
        self.sub = self.create_subscription(RigMeasurement, MEASUREMENT_TOPIC, self._on_meas, QOS)
        self.rejected_messages = 0
        self.get_logger().info(
            f"READY: n={self.model.n}, prediction={self.cfg.prediction}, dt={self.cfg.dt_s} s, "
            f"tip_std={self.cfg.tip_std_m} m, use_current={self.cfg.use_current}")

    # ------------------------------------------------------------ parameters
    def _on_set(self, params):
        changes = {}
        for p in params:
            if p.name in NODE_PARAMETERS:
                return SetParametersResult(successful=False,
                                           reason=f"{p.name} is read-only (set it at start-up)")
            if p.name not in PARAMETERS:
                continue
            try:
                changes[p.name] = check_value(p.name, p.value)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if changes and hasattr(self, "ekf"):
            try:
                cfg = self.cfg.replace(**changes)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            self.cfg = cfg
            self.ekf = HaselEKF(self.model, cfg)
            self._fresh = True
            self.get_logger().info(f"settings changed ({sorted(changes)}): filter restarted")
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------ measurements
    def _on_meas(self, msg: RigMeasurement) -> None:
        try:
            t = _stamp_s(msg.header.stamp)
            if self._fresh:
                tip = msg.tip_m if (msg.tip_valid and np.isfinite(msg.tip_m)) else 0.0
                volt = msg.voltage_v if np.isfinite(msg.voltage_v) else 0.0
                self.ekf.initialize_from_measurement(tip, volt, time_s=None)
                self._fresh = False
            est = self.ekf.step(t, msg.tip_m, bool(msg.tip_valid), msg.voltage_v,
                                msg.current_a, bool(msg.current_valid))
        except (EstimatorInputError, ValueError, TypeError, ArithmeticError) as exc:
            self.rejected_messages += 1
            self.get_logger().warn(f"measurement not used: {exc}",
                                   throttle_duration_sec=1.0)
            return
        if "diverged" in est.status:
            self.get_logger().warn(f"estimator diverged at t={t:.3f} s ({est.status}); "
                                   "re-acquired from the tip", throttle_duration_sec=1.0)
        self.pub.publish(self._to_msg(est, msg))

    def _to_msg(self, est, meas) -> StateEstimate:
        m = self.model
        s = m.split(est.x)
        out = StateEstimate()
        out.header.stamp = meas.header.stamp
        out.header.frame_id = meas.header.frame_id
        out.measurement_stamp = meas.header.stamp
        out.n = m.n
        out.theta_rad = s["theta"].tolist()
        out.l_p_m = s["l_p"].tolist()
        out.p_nms = s["p"].tolist()
        out.phi_wb = s["phi"].tolist()
        out.q_c = s["Q"].tolist()
        out.tip_m = float(est.tip_m)
        out.voltage_v = float(est.voltage_v)
        out.std_dev = est.std_dev.tolist()
        out.covariance = est.covariance.ravel().tolist() if self.publish_cov else []
        out.tip_std_m = float(est.tip_std_m)
        out.diverged = bool(est.diverged)
        out.status = est.status
        return out


def main(args=None) -> int:
    rclpy.init(args=args)
    node = None
    executor = None
    rc = 0
    try:
        node = EstimatorNode()
        executor = make_executor(node.context)
        executor.add_node(node)
        spin(executor, node.context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:
        if node is not None and not rclpy.ok():
            # a callback raced the SIGINT/SIGTERM shutdown ("publisher's context is
            # invalid"): the node was asked to stop, so this is a clean exit
            pass
        else:
            print(f"hasel_estimator: {type(exc).__name__}: {exc}", file=sys.stderr)
            rc = 1
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=0.1)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return rc


if __name__ == "__main__":
    sys.exit(main())
