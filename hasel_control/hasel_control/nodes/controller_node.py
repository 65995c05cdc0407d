"""hasel_controller node: IDA-PBC + integral action on state estimates.

Subscribes ``hasel/state_estimate`` and ``hasel/output/status``; publishes
``hasel/voltage_command``, ``hasel/controller/status`` and, about once a second,
``diagnostics`` (:class:`.controller_messages.ControllerDiagnostics`); serves
``hasel/controller/set_tip_position`` (:mod:`hasel_ros.names`). The law is
:class:`hasel_control.IdaPbcController`; modes, staleness, dt and decimation are
:class:`hasel_control.supervisor.Supervisor`. On exit it commands 0 V.

Two nodes, two threads (the EventsExecutor is single-threaded; the setpoint service's
equilibrium takes 50-400 ms, longer than the output's watchdog): this node
(``hasel_controller`` or its ``__node:=`` name) holds the parameters, the setpoint
service, the output-status subscription and the publishers, spun by a
SingleThreadedExecutor in a background thread; the loop's callbacks (estimates, timer)
sit on ``<name>_loop`` (:mod:`hasel_ros.companion`), spun by the ``HASEL_EXECUTOR``
executor. Run: ``hasel_controller --ros-args --params-file hasel_control/config/controller.yaml``
"""
from __future__ import annotations

import sys
import threading

from rcl_interfaces.msg import SetParametersResult
from rclpy.duration import Duration
from rclpy.node import Node

from hasel_interfaces.msg import ControllerStatus, OutputStatus, StateEstimate, VoltageCommand
from hasel_interfaces.srv import SetTipPosition
from hasel_model import HaselModel
from hasel_ros import names, qos
from hasel_ros.companion import make_companion
from hasel_ros.model_params import load_parameters
from hasel_ros.params import declare_table
from hasel_ros.spin import run, spin_in_thread
from hasel_ros.wire import WireError, read_state_estimate, stamp_seconds

from .. import IdaPbcController
from ..errors import ControlError, UnreachableSetpointError
from ..supervisor import EstimateError, Supervisor, state_from_estimate
from .controller_messages import ControllerDiagnostics, command_message, setpoint_response, status_message
from .controller_params import PARAMETERS, gains_from, supervisor_config_from, validate_changes


class ControllerNode(Node):
    """The controller node (see the module docstring)."""

    def __init__(self, argv=None, **kwargs):
        super().__init__("hasel_controller", **kwargs)
        self.p = declare_table(self, PARAMETERS)
        self.sup = Supervisor(supervisor_config_from(self.p))
        self.model = HaselModel(load_parameters(self.p["n_subsystems"],
                                                self.p["parameters_file"], self.p["reading"]))
        self.n = self.model.n
        self.ctl = IdaPbcController(self.model, gains_from(self.p),
                                    voltage_limit_v=self.p["voltage_limit_v"],
                                    min_voltage_v=self.p["min_voltage_v"])
        self._lock = threading.Lock()
        self._x = self._est = None         # the latest valid state and its estimate fields
        self.rejected_estimates = 0
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.pub_cmd = self.create_publisher(VoltageCommand, names.VOLTAGE_COMMAND,
                                             qos.VOLTAGE_COMMAND.pub)
        self.pub_status = self.create_publisher(ControllerStatus, names.CONTROLLER_STATUS,
                                                qos.CONTROLLER_STATUS.pub)
        self.create_subscription(OutputStatus, names.OUTPUT_STATUS, self._on_output,
                                 qos.OUTPUT_STATUS.sub)
        self.create_service(SetTipPosition, names.SET_TIP_POSITION, self._on_set_tip)
        self.diag = ControllerDiagnostics()
        self.diag.attach(self, lambda: (self.sup, self.ctl, self.rejected_estimates, self._lock))
        self.loop = make_companion(self, "loop", sys.argv if argv is None else argv,
                                   start_parameter_services=True)   # spun: it may answer
        self.clock = self.loop.get_clock()
        self.loop.create_subscription(StateEstimate, names.STATE_ESTIMATE, self._on_estimate,
                                      qos.STATE_ESTIMATE.sub, raw=True)  # read by hasel_ros.wire
        self.loop.create_timer(self.sup.config.period_s, self._on_timer)
        self.executor_nodes = (self.loop,)     # hasel_ros.spin.start_node spins these
        self._stop, self._thread = threading.Event(), None
        self.get_logger().info(f"IDA-PBC{' + IA' if self.ctl.gains.integral_action else ''}, "
                               f"n = {self.n}, {self.p['rate_hz']:g} Hz, {self.p['trigger']}-"
                               f"triggered; loop on {self.loop.get_fully_qualified_name()}")

    # ------------------------------------------------------------ lifetime
    def on_start(self) -> None:
        """Spin this node (service, parameters, output status) in a background thread."""
        self._thread, self._bg_executor = spin_in_thread(self, self._stop, "setpoint")

    def on_exit(self) -> None:
        """Command 0 V once more (the controller must not leave a voltage behind)."""
        now = self.clock.now()
        with self._lock:
            d = self.sup.stop(now.nanoseconds * 1e-9)
        self._publish(now, d, None)
        self.pub_cmd.wait_for_all_acked(Duration(seconds=0.5))
        self._stop.set()
        if self._thread is not None:
            self._thread.join(1.0)    # a setpoint in progress finishes first (<= ~0.4 s)
            self._bg_executor.shutdown(timeout_sec=0.1)
        print(f"hasel_controller: published {self.sup.commands} commands (the last: 0 V on "
              f"exit), rejected {self.rejected_estimates} estimates", flush=True)

    def destroy_node(self):
        self.loop.destroy_node()
        return super().destroy_node()

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params):
        changes = {p.name: p.value for p in params}
        try:
            gains, cfg = validate_changes(self.p, changes, self.n)
        except (ControlError, ValueError, TypeError) as exc:
            self.get_logger().warning(f"refused parameter change {changes}: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        with self._lock:
            if gains is not None:
                self.ctl.set_gains(gains)
            if cfg is not None:
                self.sup.config = cfg
            self.p.update(changes)
        self.get_logger().info(f"parameters changed: {changes}")
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------ inputs
    def _on_set_tip(self, req, resp):
        try:
            self.ctl.equilibrium_for(req.tip_m)              # slow part, off the loop
            with self._lock:
                resp = setpoint_response(resp, req.tip_m, self.ctl.set_setpoint(req.tip_m))
        except (ControlError, UnreachableSetpointError, ValueError) as exc:
            resp = setpoint_response(resp, req.tip_m, error=exc)
        if resp.success:
            self.get_logger().info(resp.message)
        else:
            self.get_logger().warning(resp.message)
        return resp

    def _on_output(self, msg: OutputStatus) -> None:
        with self._lock:
            self.sup.output_status(msg.armed, msg.fault, msg.estop_latched, msg.fault_reason)

    def _on_estimate(self, data: bytes) -> None:
        try:
            msg = read_state_estimate(data)
            x = state_from_estimate(msg, self.n)
        except (WireError, EstimateError) as exc:
            self.rejected_estimates += 1
            with self._lock:
                self.sup.reject(f"rejected state estimate: {exc}")
            self.get_logger().warning(f"rejected state estimate: {exc} (total "
                                      f"{self.rejected_estimates})", throttle_duration_sec=1.0)
            return
        with self._lock:
            self._x, self._est = x, msg
            due = self.sup.estimate(stamp_seconds(msg.stamp))
        if due:
            self._control()

    def _on_timer(self) -> None:
        if self.sup.timer_due(self.clock.now().nanoseconds * 1e-9):
            self._control()

    # ------------------------------------------------------------ the loop
    def _control(self) -> None:
        now = self.clock.now()
        out = None
        with self._lock:
            d = self.sup.decide(now.nanoseconds * 1e-9, self.ctl.target is not None)
            if d.run_law:
                try:
                    out = self.ctl.compute(self._x, dt_s=d.dt_s)
                except ControlError as exc:            # InvalidStateError among them
                    d = self.sup.law_failed(d, str(exc))
            if d.reset:                # (hold and ramp_down keep it frozen: not called)
                self.ctl.reset()       # the integral restarts from the next valid state
        if d.log and d.run_law:
            self.get_logger().info(d.log)
        elif d.log:
            self.get_logger().warning(d.log)
        self._publish(now, d, out)

    def _publish(self, now, d, out) -> None:
        cmd = command_message(now.to_msg(), self.p["frame_id"],
                              out.voltage_v if out is not None else d.voltage_v, self._est,
                              d.mode)
        self.pub_cmd.publish(cmd)
        self.diag.command(d, out, cmd.voltage_v)
        if self.sup.commanded(d.mode, cmd.voltage_v):
            self.pub_status.publish(status_message(cmd, d, out, self.ctl.target, self._est,
                                                   self.sup))


def main(args=None) -> int:
    # The setpoint service runs the equilibrium solver in its own thread; a short
    # GIL switch interval keeps the control loop's latency low meanwhile.
    sys.setswitchinterval(5e-4)
    return run(lambda: ControllerNode(argv=args), "hasel_controller", args)


if __name__ == "__main__":
    sys.exit(main())
