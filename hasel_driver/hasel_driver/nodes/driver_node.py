"""hasel_driver node: the real rig behind the sim's topics. Publishes ``hasel/measurement``
at ``rate_hz``; status (also on ``diagnostics``, with the link) and arm/estop/reset come from
:mod:`.output_stage` (shared with the sim); the hardware is the Backend the ``backend``
parameter picks from :mod:`hasel_driver.backends`; every voltage written is the OutputGuard's.
:func:`main` defaults ``ROS_AUTOMATIC_DISCOVERY_RANGE`` to LOCALHOST (docs/security.md).
``hasel_driver --ros-args --params-file hasel_driver/config/driver.yaml``"""
from __future__ import annotations

import os
import signal
import sys
import time

from hasel_interfaces.msg import RigMeasurement, VoltageCommand
from hasel_ros import names, qos
from hasel_ros import spin as spin_module
from hasel_ros.params import declare_table
from hasel_ros.spin import make_executor, run, spin

from ..backend import Backend, BackendError
from ..backends import make_backend
from ..link import DacLink
from ..safety import OutputGuard
from .driver_params import PARAMETERS
from .output_params import guard_config_from
from .output_stage import OutputStageNode

__all__ = ["PARAMETERS", "DriverNode", "main", "spin_safely"]

class DriverNode(OutputStageNode):
    """The driver node. ``backend`` overrides the configured one (tests, other hardware)."""

    def __init__(self, backend: Backend | None = None, **kwargs):
        super().__init__("hasel_driver", **kwargs)
        p = declare_table(self, PARAMETERS)
        self.init_output_stage(OutputGuard(guard_config_from(p)), p)  # bad limits: no start
        self.backend = backend if backend is not None else make_backend(p["backend"], p)
        self.link = DacLink(self.backend, p["reconnect_period_s"], p["link_ride_through_s"])
        self._ridden_logged = self._armed_at_ns = self._dropped_stale = 0
        self.exit_reason, self._failed = "shutdown", False
        self.pub_meas = self.create_publisher(RigMeasurement, names.MEASUREMENT, qos.MEASUREMENT.pub)
        self.sub_cmd = self.create_subscription(VoltageCommand, names.VOLTAGE_COMMAND,
                                                self._on_command, qos.VOLTAGE_COMMAND.sub)
        c = self.guard.config
        self.get_logger().info(
            f"backend: {self.backend.describe()}; limits +-{c.voltage_limit_v:g} V, slew "
            f"{c.effective_slew_v_per_s:g} V/s, watchdog {c.watchdog_timeout_s * 1e3:g} ms from "
            f"the first command; discovery range "
            f"{os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '(unset)')}; output DISARMED")
        self._try_connect(time.monotonic())
        self.create_timer(1.0 / p["rate_hz"], self.quiet_on_shutdown(self._on_loop))
        self.create_timer(1.0 / p["status_rate_hz"], self.publish_status)
        self.create_timer(p["publisher_check_period_s"], self.check_command_publishers)
        self.check_command_publishers()
        self.publish_status()

    # ------------------------------------------------------------ output-stage hooks
    def arm_refusal(self) -> str | None:
        return None if self.link.up else "refused: DAQ link down"

    def after_arm(self) -> None:
        self._armed_at_ns = self.get_clock().now().nanoseconds

    def after_estop(self) -> None:
        if self.link.up:
            try:
                self.link.write(0.0)  # do not wait for the next loop tick
            except BackendError as exc:
                self._link_lost(exc, time.monotonic())

    def diagnostic_values(self) -> dict:   # in the output's status on diagnostics
        return {"link_up": self.link.up, "backend": self.backend.describe(),
                "late_answers_ridden_through": self.link.ridden_through}

    def status_output_v(self, status) -> float:
        if not self.link.up:
            return status.output_voltage_v
        return self.link.last_written_v if self.link.last_written_v is not None else 0.0

    # ------------------------------------------------------------ hardware
    def _try_connect(self, now: float) -> None:
        was_up = self.link.up
        err = self.link.connect(now)
        if err is not None:
            if was_up or self.link.last_written_v is None:
                self.get_logger().error(f"DAQ link down: {err}; retrying every "
                                        f"{self.link.reconnect_period_s:g} s")
            if not self.guard.faulted:
                self.guard.fault(f"backend: {err}")
            return
        self.get_logger().info(f"DAQ link up: {self.backend.describe()}")
        try:    # re-assert the guard's output (0 V after a fault)
            self.link.write(self.guard.update(now))
        except BackendError as exc:   # connected, but the DAQ does not answer (in time)
            self._link_lost(exc, now)

    def _link_lost(self, exc: BackendError, now: float) -> None:
        self.guard.fault(f"backend: {exc}")
        self.get_logger().error(f"DAQ link lost: {exc}; output faulted, reconnecting")
        self.link.drop(now)
        self.publish_status()

    def _on_loop(self) -> None:
        now = time.monotonic()
        out = self.guard.update(now)
        self.log_fault_transition()
        if not self.link.up:
            if self.link.reconnect_due(now):
                self._try_connect(now)
            return
        try:
            sample = self.link.exchange(out)
        except BackendError as exc:
            self._link_lost(exc, now)
            return
        if self.link.ridden_through != self._ridden_logged:
            self._ridden_logged = self.link.ridden_through
            self.get_logger().warning(
                f"DAQ answer late ({self.link.last_miss}); sent again on a new connection "
                f"within {self.link.ride_through_s * 1e3:g} ms: output held, no fault (total "
                f"{self._ridden_logged})", throttle_duration_sec=1.0)
        m = RigMeasurement(tip_m=float(sample.tip_m), tip_valid=bool(sample.tip_valid),
                           voltage_v=float(sample.voltage_v), current_a=float(sample.current_a),
                           current_valid=bool(sample.current_valid))
        self.stamp_header(m.header)
        self.pub_meas.publish(m)
        if self.status_changed():
            self.publish_status()

    def _on_command(self, msg) -> None:
        try:
            value = msg.voltage_v
            stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        except Exception as exc:
            value, stamp_ns = exc, 0
        if self.p["drop_commands_stamped_before_arm"] and 0 < stamp_ns < self._armed_at_ns:
            # sent before the output was armed, delivered after: never apply it
            self._dropped_stale += 1
            self.get_logger().info(f"dropped voltage command stamped before arming (total "
                                   f"{self._dropped_stale})", throttle_duration_sec=1.0)
            return
        self.submit_command(value, time.monotonic())

    # ------------------------------------------------------------ exit
    def safe_stop(self, reason: str) -> bool:
        """Latch the e-stop, write and hold 0 V for ``exit_hold_s``, close the link; True
        when 0 V is confirmed (:func:`hasel_driver.link.drive_zero_and_close`)."""
        self.guard.estop()
        out = self.link.stop(self.p["exit_hold_s"], min(0.01, 1.0 / self.p["rate_hz"]))
        if out.first_error:
            self.get_logger().error(f"exit ({reason}): cannot write 0 V: {out.first_error}")
        if out.zero_confirmed:
            self.get_logger().info(out.message(reason))
        else:
            self.get_logger().error(out.message(reason))
        return out.zero_confirmed

    def spin_until_stopped(self, executor) -> None:
        """Spin until shutdown, noting why it ended (``exit_reason``) for :meth:`on_exit`."""
        try:
            spin(executor, self.context)
            self.exit_reason = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}.get(
                spin_module.stop_signal, "shutdown")
        except KeyboardInterrupt:
            self.exit_reason = "SIGINT"
            raise
        except BaseException as exc:
            if self.context.ok():
                self.exit_reason = f"exception in a callback: {type(exc).__name__}: {exc}"
                self._failed = True
                self.get_logger().fatal(self.exit_reason)
            else:   # SIGTERM shut the context down while a callback was publishing
                self.exit_reason = "external shutdown (SIGTERM or context shutdown)"
            raise

    def on_exit(self) -> int:
        """Drive and hold 0 V on any way out; exit code 2 when 0 V is not confirmed."""
        return 0 if self.safe_stop(self.exit_reason) or self._failed else 2


def spin_safely(node: DriverNode, executor=None) -> int:
    """Spin until shutdown, then drive and hold 0 V; the exit code (0; 1 after an
    exception in a callback; 2 when 0 V is not confirmed). For tests and embedding."""
    executor = executor if executor is not None else make_executor(node.context)
    executor.add_node(node)
    try:
        node.spin_until_stopped(executor)
    except BaseException:
        pass
    return node.on_exit() or int(node._failed)


def main(args=None) -> int:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # before rclpy.init
    return run(DriverNode, "hasel_driver", args,
               spin_with=lambda node, executor: node.spin_until_stopped(executor))


if __name__ == "__main__":
    sys.exit(main())
