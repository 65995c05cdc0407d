"""hasel_driver node: the real rig behind the same topics as the simulated plant.

Publishes ``/hasel/measurement`` (RigMeasurement) at ``rate_hz`` and
``/hasel/output/status`` (OutputStatus); subscribes ``/hasel/voltage_command``
(VoltageCommand); serves ``/hasel/output/arm``, ``/hasel/output/estop`` and
``/hasel/output/reset`` (std_srvs/Trigger).

All hardware access goes through a :class:`~hasel_driver.backend.Backend`
(default: :class:`~hasel_driver.modbus_daq.ModbusDaqBackend`); every voltage
written is the output of the :class:`~hasel_driver.safety.OutputGuard`.

Run::

    hasel_driver --ros-args --params-file hasel_driver/config/driver.yaml \
        -p daq_host:=192.0.2.10

Unless ``ROS_AUTOMATIC_DISCOVERY_RANGE`` is set, the node sets it to
``LOCALHOST`` before initialising ROS (see ``docs/security.md``).
"""

from __future__ import annotations

import os
import signal
import sys
import time

# Default to loopback-only discovery unless the operator chose otherwise.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_srvs.srv import Trigger

from hasel_interfaces.msg import OutputStatus, RigMeasurement, VoltageCommand
from hasel_ros import names, qos
from hasel_ros import spin as spin_module
from hasel_ros.params import declare_table
from hasel_ros.spin import make_executor, spin

from ..backend import Backend, BackendError
from ..modbus_daq import DaqConfig, ModbusDaqBackend
from ..safety import OutputGuard
from .output_params import GUARD_PARAMETERS, GUARD_PARAMS, guard_config_from

MEASUREMENT_TOPIC, COMMAND_TOPIC, STATUS_TOPIC = (names.MEASUREMENT, names.VOLTAGE_COMMAND,
                                                  names.OUTPUT_STATUS)
ARM_SERVICE, ESTOP_SERVICE, RESET_SERVICE = names.OUTPUT_ARM, names.OUTPUT_ESTOP, names.OUTPUT_RESET
MEASUREMENT_QOS, COMMAND_QOS, STATUS_QOS = (qos.MEASUREMENT.pub, qos.VOLTAGE_COMMAND.sub,
                                            qos.OUTPUT_STATUS.pub)

PARAMETERS = {
    "rate_hz": (500.0, "I/O loop rate: DAC write + sample + measurement publish, Hz",
                (1.0, 2000.0), True),
    "status_rate_hz": (20.0, "OutputStatus publish rate, Hz (also published on every change)",
                       (0.1, 1000.0), True),
    **GUARD_PARAMETERS,   # the output guard's (shared with the sim: output_params.py)
    "drop_commands_stamped_before_arm": (True, "ignore commands whose header stamp is older "
                                         "than the last arm (queued before arming); needs the "
                                         "command source on the same clock", None, False),
    "publisher_check_period_s": (0.5, "how often the command topic's publishers are counted, s",
                                 (0.05, 60.0), True),
    "daq_config_file": ("", "DAQ register map YAML; empty = packaged config/labjack_t7.yaml",
                        None, True),
    "daq_host": ("", "DAQ address; empty = host from the DAQ YAML", None, True),
    "daq_port": (0, "DAQ Modbus TCP port; 0 = port from the DAQ YAML", (0, 65535), True),
    "daq_timeout_s": (0.0, "per-request timeout, s (a timeout counts as link loss); 0 = "
                      "timeout_s from the DAQ YAML", (0.0, 10.0), True),
    "reconnect_period_s": (0.5, "retry period after the DAQ link is lost, s", (0.01, 60.0),
                           False),
    "exit_hold_s": (0.2, "on exit, keep writing 0 V for this long before closing the link, s",
                    (0.0, 10.0), True),
    "frame_id": ("hasel_rig", "frame_id of published headers", None, True),
}

class DriverNode(Node):
    """The driver node. ``backend`` overrides the Modbus backend (tests, other hardware)."""

    def __init__(self, backend: Backend | None = None, **kwargs):
        super().__init__("hasel_driver", **kwargs)
        self.p = declare_table(self, PARAMETERS)
        self.guard = OutputGuard(guard_config_from(self.p))  # invalid config -> refuse to start
        self.add_on_set_parameters_callback(self._on_set_parameters)

        if backend is None:
            daq = DaqConfig.from_yaml(self.p["daq_config_file"] or None,
                                      host=self.p["daq_host"] or None,
                                      port=self.p["daq_port"] or None,
                                      timeout_s=self.p["daq_timeout_s"] or None)
            backend = ModbusDaqBackend(daq)
        self.backend = backend
        self._next_reconnect_s = 0.0
        self._link_up = False
        self._last_written_v: float | None = None
        self._seen_publishers = -1
        self._last_status_key = None
        self._fault_logged = False
        self._armed_at_ns = 0
        self._dropped_stale = 0

        self.pub_meas = self.create_publisher(RigMeasurement, MEASUREMENT_TOPIC, MEASUREMENT_QOS)
        self.pub_status = self.create_publisher(OutputStatus, STATUS_TOPIC, STATUS_QOS)
        self.sub_cmd = self.create_subscription(VoltageCommand, COMMAND_TOPIC, self._on_command,
                                                COMMAND_QOS)
        self.create_service(Trigger, ARM_SERVICE, self._on_arm)
        self.create_service(Trigger, ESTOP_SERVICE, self._on_estop)
        self.create_service(Trigger, RESET_SERVICE, self._on_reset)

        self.get_logger().info(
            f"backend: {self.backend.describe()}; limits +-{self.guard.config.voltage_limit_v:g} V, "
            f"slew {self.guard.config.effective_slew_v_per_s:g} V/s, watchdog "
            f"{self.guard.config.watchdog_timeout_s * 1e3:g} ms; discovery range "
            f"{os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '(unset)')}; output DISARMED")
        self._try_connect(time.monotonic())
        self.create_timer(1.0 / self.p["rate_hz"], self._on_loop)
        self.create_timer(1.0 / self.p["status_rate_hz"], self._publish_status)
        self.create_timer(self.p["publisher_check_period_s"], self._check_publishers)
        self._check_publishers()
        self._publish_status()

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params):
        changes = {p.name: p.value for p in params}
        safety = [n for n in changes if n in GUARD_PARAMS]
        if safety:
            if self.guard.armed:
                return SetParametersResult(successful=False,
                                           reason="disarm before changing output limits")
            merged = dict(self.p)
            merged.update(changes)
            try:
                cfg = guard_config_from(merged)
            except (ValueError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
            ok, msg = self.guard.reconfigure(cfg)
            if not ok:
                return SetParametersResult(successful=False, reason=msg)
            self.get_logger().info(f"output limits changed: {sorted(safety)}")
        self.p.update(changes)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------ hardware
    def _try_connect(self, now: float) -> None:
        try:
            self.backend.connect()
        except BackendError as exc:
            self._next_reconnect_s = now + self.p["reconnect_period_s"]
            if self._link_up or self._last_written_v is None:
                self.get_logger().error(f"DAQ link down: {exc}; retrying every "
                                        f"{self.p['reconnect_period_s']:g} s")
            self._link_up = False
            if not self.guard.faulted:
                self.guard.fault(f"backend: {exc}")
            return
        self._link_up = True
        self.get_logger().info(f"DAQ link up: {self.backend.describe()}")
        self._write(self.guard.update(now))  # re-assert the guard's output (0 V after a fault)

    def _link_lost(self, exc: BackendError, now: float) -> None:
        self.guard.fault(f"backend: {exc}")
        self.get_logger().error(f"DAQ link lost: {exc}; output faulted, reconnecting")
        self._link_up = False
        try:
            self.backend.close()
        except Exception:
            pass
        self._next_reconnect_s = now + self.p["reconnect_period_s"]
        self._publish_status()

    def _write(self, volts: float) -> None:
        self._last_written_v = self.backend.write_voltage(volts)

    def _log_fault_transition(self) -> None:
        if self.guard.faulted and not self._fault_logged:
            self.get_logger().error(f"output fault: {self.guard.status().fault_reason}; "
                                    "ramping to 0 V, reset required")
        self._fault_logged = self.guard.faulted

    def _on_loop(self) -> None:
        now = time.monotonic()
        out = self.guard.update(now)
        self._log_fault_transition()
        if not self._link_up:
            if now >= self._next_reconnect_s:
                self._try_connect(now)
            return
        try:
            self._write(out)
            sample = self.backend.read()
        except BackendError as exc:
            self._link_lost(exc, now)
            return
        m = RigMeasurement()
        m.header.stamp = self.get_clock().now().to_msg()
        m.header.frame_id = self.p["frame_id"]
        m.tip_m = float(sample.tip_m)
        m.tip_valid = bool(sample.tip_valid)
        m.voltage_v = float(sample.voltage_v)
        m.current_a = float(sample.current_a)
        m.current_valid = bool(sample.current_valid)
        self.pub_meas.publish(m)
        key = (self.guard.armed, self.guard.estop_latched, self.guard.faulted)
        if key != self._last_status_key:
            self._publish_status()

    # ------------------------------------------------------------ commands
    def _on_command(self, msg) -> None:
        try:
            value = msg.voltage_v
            stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        except Exception as exc:
            value, stamp_ns = exc, 0
        if (self.p["drop_commands_stamped_before_arm"] and stamp_ns
                and stamp_ns < self._armed_at_ns):
            # sent before the output was armed, delivered after: never apply it
            self._dropped_stale += 1
            self.get_logger().info(
                f"dropped voltage command stamped before arming (total {self._dropped_stale})",
                throttle_duration_sec=1.0)
            return
        res = self.guard.command(value, time.monotonic())
        if not res.accepted:
            self.get_logger().warning(
                f"rejected voltage command: {res.reason} "
                f"(total {self.guard.status().rejected_commands})",
                throttle_duration_sec=1.0)
        elif res.reason.startswith("clamped"):
            self.get_logger().warning(f"voltage command {res.reason}", throttle_duration_sec=1.0)

    def _check_publishers(self) -> None:
        n = self.count_publishers(COMMAND_TOPIC)
        if n != self._seen_publishers:
            # (rclpy forbids one call site logging at two severities: two calls)
            if n > 1:
                extra = (" -- rejecting commands (single_publisher_only)"
                         if self.guard.config.single_publisher_only
                         else " -- more than one source can drive the amplifier")
                self.get_logger().warning(f"{n} publisher(s) on {COMMAND_TOPIC}{extra}")
            else:
                self.get_logger().info(f"{n} publisher(s) on {COMMAND_TOPIC}")
            self._seen_publishers = n
        self.guard.set_command_publishers(n)

    # ------------------------------------------------------------ services
    def _on_arm(self, _req, resp):
        if not self._link_up:
            self.guard.disarm()
            resp.success, resp.message = False, "refused: DAQ link down"
        else:
            was_armed = self.guard.armed
            resp.success, resp.message = self.guard.arm(time.monotonic())
            if resp.success and not was_armed:
                self._armed_at_ns = self.get_clock().now().nanoseconds
        if resp.success:
            self.get_logger().info(f"arm: {resp.message}")
        else:
            self.get_logger().warning(f"arm: {resp.message}")
        self._publish_status()
        return resp

    def _on_estop(self, _req, resp):
        resp.success, resp.message = self.guard.estop()
        self.get_logger().warning(f"estop: {resp.message}")
        if self._link_up:
            try:
                self._write(0.0)  # do not wait for the next loop tick
            except BackendError as exc:
                self._link_lost(exc, time.monotonic())
        self._publish_status()
        return resp

    def _on_reset(self, _req, resp):
        resp.success, resp.message = self.guard.reset()
        self.get_logger().info(f"reset: {resp.message}")
        self._publish_status()
        return resp

    # ------------------------------------------------------------ status
    def _publish_status(self) -> None:
        s = self.guard.status()
        msg = OutputStatus()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.p["frame_id"]
        msg.level = s.level
        msg.armed = s.armed
        msg.estop_latched = s.estop_latched
        msg.fault = s.fault
        msg.fault_reason = s.fault_reason
        msg.requested_voltage_v = s.requested_voltage_v
        msg.output_voltage_v = (self._last_written_v if self._last_written_v is not None
                                else 0.0) if self._link_up else s.output_voltage_v
        msg.voltage_limit_v = s.voltage_limit_v
        msg.slew_limit_v_per_s = s.slew_limit_v_per_s
        msg.command_publishers = max(0, s.command_publishers)
        msg.rejected_commands = s.rejected_commands
        self._last_status_key = (s.armed, s.estop_latched, s.fault)
        try:
            self.pub_status.publish(msg)
        except Exception:
            pass

    # ------------------------------------------------------------ exit
    def safe_stop(self, reason: str) -> bool:
        """Latch 0 V, write and hold it for ``exit_hold_s``, then close the link.

        Returns True when 0 V was confirmed written to the hardware.
        """
        self.guard.estop()
        hold = float(self.p["exit_hold_s"])
        written = False
        deadline = time.monotonic() + max(hold, 0.0)
        attempts = 0
        while True:
            try:
                if not self._link_up:
                    self.backend.connect()
                    self._link_up = True
                self._write(0.0)
                written = True
            except BackendError as exc:
                self._link_up = False
                attempts += 1
                if attempts == 1:
                    self.get_logger().error(f"exit ({reason}): cannot write 0 V: {exc}")
            if time.monotonic() >= deadline and (written or attempts >= 3):
                break
            time.sleep(min(0.01, 1.0 / self.p["rate_hz"]))
        try:
            self.backend.close()
        except Exception:
            pass
        if written:
            self.get_logger().info(f"exit ({reason}): output at 0 V")
        else:
            self.get_logger().error(f"exit ({reason}): 0 V NOT confirmed -- check the amplifier")
        return written


def spin_safely(node: DriverNode, executor=None) -> int:
    """Spin ``node`` until shutdown; on any way out, drive and hold 0 V. Returns an exit code.

    Without ``executor``, the one chosen by ``HASEL_EXECUTOR`` (:mod:`.spin`)."""
    rc = 0
    reason = "shutdown"
    try:
        if executor is None:
            executor = make_executor(node.context)
            executor.add_node(node)
            spin(executor, node.context)
            reason = {signal.SIGINT: "SIGINT", signal.SIGTERM: "SIGTERM"}.get(
                spin_module.stop_signal, reason)
        else:
            executor.add_node(node)
            executor.spin()
    except KeyboardInterrupt:
        reason = "SIGINT"
    except ExternalShutdownException:
        reason = "external shutdown (SIGTERM or context shutdown)"
    except BaseException as exc:
        if not node.context.ok():
            # SIGTERM shut the context down while a callback was publishing
            reason = "external shutdown (SIGTERM or context shutdown)"
        else:
            reason = f"exception in a callback: {type(exc).__name__}: {exc}"
            node.get_logger().fatal(reason)
            rc = 1
    finally:
        if not node.safe_stop(reason):
            rc = rc or 2
    return rc


def main(args=None) -> int:
    rclpy.init(args=args)
    node = None
    rc = 0
    try:
        node = DriverNode()
    except Exception as exc:
        print(f"hasel_driver: cannot start: {exc}", file=sys.stderr)
        rc = 1
    if node is not None:
        rc = spin_safely(node)
        node.destroy_node()
    rclpy.try_shutdown()
    return rc


if __name__ == "__main__":
    sys.exit(main())
