"""The output stage's ROS surface, once: the base of the driver node and the sim node.

Both put an :class:`~hasel_driver.safety.OutputGuard` between the voltage commands and
what applies a voltage. Shared here: the ``hasel/output/arm|estop|reset`` services, the
``hasel/output/status`` publication, the command-publisher count, command submission and
the guard's parameter reconfiguration (validated, refused while armed), and the
stage's status on ``diagnostics`` (:mod:`.output_diagnostics`, about once a second). It lives beside
the safety core it wraps and imports no backend, so pymodbus stays out of the sim's
import path (``hasel_sim/test/test_sim_imports.py``). A subclass calls
:meth:`init_output_stage` after declaring its parameters and overrides the hooks.
"""
from __future__ import annotations

import time

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from std_srvs.srv import Trigger

from hasel_interfaces.msg import OutputStatus
from hasel_ros import names, qos
from hasel_ros.diagnostics import DiagnosticsPublisher

from ..safety import OutputGuard
from .output_diagnostics import output_report, output_status_message
from .output_params import GUARD_PARAMS, guard_config_from

__all__ = ["OutputStageNode"]


class OutputStageNode(Node):
    """A node that drives the high-voltage output through an :class:`OutputGuard`."""

    def init_output_stage(self, guard: OutputGuard, params: dict, *,
                          count_publishers_on_status: bool = False) -> None:
        """Status publisher, services, parameter callback. ``params``: the node's live
        values; ``count_publishers_on_status``: count the command publishers before each
        status (else the subclass calls :meth:`check_command_publishers` on a timer)."""
        self.guard = guard
        self._count_on_status = count_publishers_on_status
        self.p = params
        self.status_published = 0
        self._last_status_key = None
        self._fault_logged = False
        self._seen_publishers = -1
        self.pub_status = self.create_publisher(OutputStatus, names.OUTPUT_STATUS,
                                                 qos.OUTPUT_STATUS.pub)
        self.create_service(Trigger, names.OUTPUT_ARM, self._on_arm)
        self.create_service(Trigger, names.OUTPUT_ESTOP, self._on_estop)
        self.create_service(Trigger, names.OUTPUT_RESET, self._on_reset)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.diagnostics = DiagnosticsPublisher(self, lambda: [
            output_report(self.guard.status(), self.diagnostic_values())])

    def quiet_on_shutdown(self, callback):
        """``callback`` for a timer, ending quietly when the context was shut down under
        it (Ctrl-C while it publishes) instead of a FATAL traceback from the executor."""
        def run(*args):
            try:
                return callback(*args)
            except Exception:
                if self.context.ok():
                    raise
        return run

    def guard_now(self) -> float:   # the guard's time base (the driver's: monotonic)
        return time.monotonic()

    def stamp_header(self, header) -> None:   # stamp and frame of a published message
        header.stamp = self.get_clock().now().to_msg()
        header.frame_id = self.p["frame_id"]

    def arm_refusal(self) -> str | None:   # why arming must be refused now (None: allowed)
        return None

    def after_arm(self) -> None:   # the output went from disarmed to armed
        pass

    def after_estop(self) -> None:   # the e-stop latched (before the status goes out)
        pass

    def status_output_v(self, status) -> float:   # the voltage reported in OutputStatus
        return status.output_voltage_v

    def check_parameters(self, changes: dict) -> str | None:   # subclass rules: why refuse
        return None

    def diagnostic_values(self) -> dict:   # the stage's own values in its diagnostics
        return {}

    def submit_command(self, value, now_s: float):
        """Pass a received command (a number, or the exception that parsing raised) to
        the guard; log a rejection or a clamp (throttled). Returns the CommandResult."""
        res = self.guard.command(value, now_s)
        if not res.accepted:
            self.get_logger().warning(f"rejected voltage command: {res.reason} (total "
                                      f"{self.guard.status().rejected_commands})",
                                      throttle_duration_sec=1.0)
        elif res.reason.startswith("clamped"):
            self.get_logger().warning(f"voltage command {res.reason}", throttle_duration_sec=1.0)
        return res

    def _on_arm(self, _req, resp):
        refusal = self.arm_refusal()
        if refusal:
            self.guard.disarm()
            resp.success, resp.message = False, refusal
        else:
            was_armed = self.guard.armed
            resp.success, resp.message = self.guard.arm(self.guard_now())
            if resp.success and not was_armed:
                self.after_arm()
        if resp.success:
            self.get_logger().info(f"arm: {resp.message}")
        else:
            self.get_logger().warning(f"arm refused: {resp.message}")
        self.publish_status()
        return resp

    def _on_estop(self, _req, resp):
        resp.success, resp.message = self.guard.estop()
        self.get_logger().warning(f"estop: {resp.message}")
        self.after_estop()
        self.publish_status()
        return resp

    def _on_reset(self, _req, resp):
        resp.success, resp.message = self.guard.reset()
        self.get_logger().info(f"reset: {resp.message}")
        self.publish_status()
        return resp

    def _on_set_parameters(self, params):
        changes = {p.name: p.value for p in params}
        reason = self.check_parameters(changes)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
        guard_changes = sorted(n for n in changes if n in GUARD_PARAMS)
        if guard_changes:
            if self.guard.armed:
                return SetParametersResult(successful=False,
                                           reason="refused: disarm before changing output limits")
            merged = dict(self.p)
            merged.update(changes)
            try:
                cfg = guard_config_from(merged)
            except (ValueError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            ok, msg = self.guard.reconfigure(cfg)
            if not ok:
                return SetParametersResult(successful=False, reason=msg)
            self.get_logger().info(f"output limits changed: {guard_changes}")
        self.p.update(changes)
        return SetParametersResult(successful=True)

    def check_command_publishers(self) -> int:
        """Count the publishers on the command topic, log a change, tell the guard."""
        n = self.count_publishers(names.VOLTAGE_COMMAND)
        if n != self._seen_publishers:
            # (rclpy forbids one call site logging at two severities: two calls)
            if n > 1:
                extra = (" -- rejecting commands (single_publisher_only)"
                         if self.guard.config.single_publisher_only
                         else " -- more than one source can drive the amplifier")
                self.get_logger().warning(f"{n} publisher(s) on {names.VOLTAGE_COMMAND}{extra}")
            else:
                self.get_logger().info(f"{n} publisher(s) on {names.VOLTAGE_COMMAND}")
            self._seen_publishers = n
        self.guard.set_command_publishers(n)
        return n

    def status_changed(self) -> bool:
        """Armed, e-stop or fault differ from the last published status."""
        g = self.guard
        return (g.armed, g.estop_latched, g.faulted) != self._last_status_key

    def log_fault_transition(self) -> None:
        """Log once when the guard enters a fault."""
        if self.guard.faulted and not self._fault_logged:
            self.get_logger().error(f"output fault: {self.guard.status().fault_reason}; "
                                    "ramping to 0 V, reset required")
        self._fault_logged = self.guard.faulted

    def publish_status(self) -> None:
        """Publish OutputStatus now (a publish on a context being shut down is dropped)."""
        if self._count_on_status:
            self.check_command_publishers()
        s = self.guard.status()
        msg = output_status_message(s, self.status_output_v(s))
        self.stamp_header(msg.header)
        self._last_status_key = (s.armed, s.estop_latched, s.fault)
        self.log_fault_transition()
        try:
            self.pub_status.publish(msg)
        except Exception:
            if self.context.ok():
                raise
            return
        self.status_published += 1
