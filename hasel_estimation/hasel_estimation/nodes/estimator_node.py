"""hasel_estimator node: state estimates from what the rig measures.

Subscribes ``hasel/measurement`` (RigMeasurement, from the sim or the driver) and
publishes ``hasel/state_estimate`` (StateEstimate) once per measurement, with
``measurement_stamp`` = the measurement's stamp (names: :mod:`hasel_ros.names`).
The filter is :class:`hasel_estimation.ekf.HaselEKF`; its settings are ROS
parameters declared from :data:`hasel_estimation.config.PARAMETERS` (ranges in
the descriptors, validated again on every set). A change of a setting goes on
from the filter's state (:meth:`HaselEKF.continued`); a change of ``prediction``
or ``estimate_disturbance`` restarts the filter from the next measurement.

The filter's step follows the measurement rate (``follow_measurement_rate``,
:class:`hasel_estimation.sample_rate.SampleRate`): when the measured interval
between measurements differs from ``dt_s`` by more than 10 %, ``dt_s`` is set to
it, so each measurement costs one prediction step and the estimates keep the
measurement rate (issue 19: 1 ms steps against a 457 Hz DAQ delivered 345 Hz).
How often is bounded in the core (``SampleRate``: a hold between changes that doubles
on every flap back), and the node logs the changes it makes itself at most every 30 s
(issue 27: 1255 "settings changed" lines in 10 minutes); a change set from outside is
logged every time.

Its status goes to ``diagnostics`` about once a second (:mod:`hasel_ros.diagnostics`):
the model monitor's verdict on the innovations (:mod:`hasel_estimation.monitor`) and
the filter's rate and rejected measurements.

The model: ``n_subsystems`` and ``parameters_file`` as in every model-using node
(:mod:`hasel_ros.model_params`; a file with another ``n`` is refused at start).
``model_file``, the old name of ``parameters_file``, is still read (with a warning).

Run::

    hasel_estimator --ros-args --params-file hasel_estimation/config/estimator.yaml
"""
from __future__ import annotations

import copy
import sys

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from hasel_interfaces.msg import RigMeasurement, StateEstimate
from hasel_model import HaselModel
from hasel_ros import names, qos
from hasel_ros.diagnostics import OK, WARN, DiagnosticsPublisher, RateMeter, Report
from hasel_ros.params import declare_table
from hasel_ros.spin import run
from hasel_ros.stamps import msg_seconds

from ..config import PARAMETERS, ConfigError, EstimatorConfig, check_value
from ..ekf import EstimatorInputError, HaselEKF
from ..monitor import InnovationMonitor
from ..sample_rate import SampleRate
from .estimator_params import FILTER_PARAMETERS, NODE_PARAMETERS, model_parameters, monitor_config


class EstimatorNode(Node):
    """Thin rclpy shell around :class:`HaselEKF`."""

    def __init__(self, **kwargs):
        super().__init__("hasel_estimator", **kwargs)
        self.p = declare_table(self, NODE_PARAMETERS)
        self.cfg = EstimatorConfig.from_dict(declare_table(self, FILTER_PARAMETERS))
        self.model = HaselModel(model_parameters(self, self.p))
        # Compile the filter's kernels (numba) now, before READY, not on the first
        # measurement: in a lock-step graph a first sample that waits ~1-10 s for the
        # JIT stalls the loop while the sim runs on.
        warm = HaselEKF(self.model, self.cfg)
        for k in range(3):
            warm.step((k + 1) * self.cfg.dt_s, 0.0, True, 500.0 * k)
        self.ekf = HaselEKF(self.model, self.cfg)
        self._fresh = True
        self.rate = SampleRate() if self.p["follow_measurement_rate"] else None
        self.add_on_set_parameters_callback(self._on_set)
        self.pub = self.create_publisher(StateEstimate, names.STATE_ESTIMATE,
                                         qos.STATE_ESTIMATE.pub)
        sub_qos = copy.copy(qos.MEASUREMENT.sub)
        sub_qos.depth = self.p["measurement_depth"]
        self.create_subscription(RigMeasurement, names.MEASUREMENT, self._on_meas, sub_qos)
        self.count = self.rejected_messages = self.rate_changes = self._rejected_seen = 0
        self._following = False      # True while the rate follower sets dt_s
        self.monitor, self._rate = InnovationMonitor(monitor_config(self.p)), RateMeter()
        self.diagnostics = DiagnosticsPublisher(self, self._diagnostics)
        self.get_logger().info(
            f"n={self.model.n}, prediction={self.cfg.prediction}, dt={self.cfg.dt_s} s"
            f"{' (follows the measurements)' if self.rate else ''}, tip_std="
            f"{self.cfg.tip_std_m} m, use_current={self.cfg.use_current}")

    def on_exit(self) -> None:
        print(f"hasel_estimator: published {self.count} estimates, rejected "
              f"{self.rejected_messages} measurements; dt_s = {self.cfg.dt_s:g} s "
              f"({self.rate_changes} set by the rate follower)", flush=True)

    # ------------------------------------------------------------ parameters
    def _on_set(self, params):
        changes = {}
        for p in params:
            if p.name not in PARAMETERS:
                continue
            try:
                changes[p.name] = check_value(p.name, p.value)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        if changes:
            try:
                cfg = self.cfg.replace(**changes)
            except ConfigError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            try:    # the same layout and prediction: go on from the state (e.g. a new dt_s)
                self.cfg, self.ekf = cfg, self.ekf.continued(cfg)
                if self._following:
                    self.get_logger().info(f"dt_s follows the measurements: {cfg.dt_s:g} s "
                                           f"(change {self.rate_changes + 1})",
                                           throttle_duration_sec=30.0)
                else:
                    self.get_logger().info(f"settings changed ({changes}): the filter goes on")
            except EstimatorInputError:
                self.cfg, self.ekf, self._fresh = cfg, HaselEKF(self.model, cfg), True
                self.monitor.reset()
                self.get_logger().info(f"settings changed ({changes}): filter restarted")
        return SetParametersResult(successful=True)

    def _follow_rate(self, t: float) -> None:
        dt = self.rate.add(t, self.cfg.dt_s)
        if dt is not None:
            self._following = True
            try:
                result = self.set_parameters([Parameter("dt_s", value=float(dt))])[0]
            finally:
                self._following = False
            self.rate_changes += result.successful
            if not result.successful:
                self.get_logger().warning(f"dt_s cannot follow the measured interval {dt:g} s: "
                                          f"{result.reason}", throttle_duration_sec=10.0)

    # ------------------------------------------------------------ measurements
    def _on_meas(self, msg: RigMeasurement) -> None:
        t = msg_seconds(msg.header.stamp)
        if self.rate is not None:
            self._follow_rate(t)
        try:
            if self._fresh:
                tip = msg.tip_m if (msg.tip_valid and np.isfinite(msg.tip_m)) else 0.0
                volt = msg.voltage_v if np.isfinite(msg.voltage_v) else 0.0
                self.ekf.initialize_from_measurement(tip, volt, time_s=None)
                self._fresh = False
            est = self.ekf.step(t, msg.tip_m, bool(msg.tip_valid), msg.voltage_v,
                                msg.current_a, bool(msg.current_valid))
        except (EstimatorInputError, ValueError, TypeError, ArithmeticError) as exc:
            self.rejected_messages += 1
            self.get_logger().warning(f"measurement not used: {exc}", throttle_duration_sec=1.0)
            return
        self.monitor.observe(est)
        if "diverged" in est.status:
            self.get_logger().warning(f"estimator diverged at t={t:.3f} s ({est.status}); "
                                      "re-acquired from the tip", throttle_duration_sec=1.0)
        self.pub.publish(self._to_msg(est, msg))
        self.count += 1

    def _diagnostics(self) -> list[Report]:
        """The model monitor's verdict, and the filter's rate and rejected messages."""
        v = self.monitor.evaluate()
        rate = self._rate.rate(self.count)
        filt = {"estimates_per_s": rate, "estimates": self.count, "dt_s": self.cfg.dt_s,
                "rejected_measurements": self.rejected_messages,
                "dt_changes_by_rate_follower": self.rate_changes}
        new, self._rejected_seen = self.rejected_messages - self._rejected_seen, self.rejected_messages
        return [Report("model monitor", v.level, v.message, v.values),
                Report("filter", WARN if new else OK, f"{rate:.4g} estimates/s, {new} "
                       "measurement(s) rejected since the last status", filt)]

    def _to_msg(self, est, meas) -> StateEstimate:
        s = self.model.split(est.x)
        return StateEstimate(
            header=meas.header, measurement_stamp=meas.header.stamp, n=self.model.n,
            theta_rad=s["theta"].tolist(), l_p_m=s["l_p"].tolist(), p_nms=s["p"].tolist(),
            phi_wb=s["phi"].tolist(), q_c=s["Q"].tolist(), tip_m=float(est.tip_m),
            voltage_v=float(est.voltage_v), std_dev=est.std_dev.tolist(),
            covariance=est.covariance.ravel().tolist() if self.p["publish_covariance"] else [],
            tip_std_m=float(est.tip_std_m), diverged=bool(est.diverged), status=est.status)


def main(args=None) -> int:
    return run(EstimatorNode, "hasel_estimator", args)


if __name__ == "__main__":
    sys.exit(main())
