"""hasel_controller node: IDA-PBC + integral action on state estimates.

Subscribes ``/hasel/state_estimate`` (StateEstimate); publishes
``/hasel/voltage_command`` (VoltageCommand) at ``rate_hz`` and
``/hasel/controller/status`` (ControllerStatus); serves
``/hasel/controller/set_tip_position`` (SetTipPosition). The law is
:class:`hasel_control.IdaPbcController` (pure core); this node only moves data.

Triggering (``trigger``):

* ``estimate`` (default): the law runs on the first estimate whose stamp falls
  in a new period slot ``floor(stamp * rate_hz)``, so commands follow the
  estimates at ``rate_hz`` (estimates must come at least that fast) with the
  smallest sense -> command latency, and line up with the sim's lock-step
  period. A timer at ``rate_hz`` still watches staleness.
* ``timer``: the law runs on a timer at ``rate_hz`` with the newest estimate.

Safety behaviour (each reported in the status topic's ``mode``/``reason``):

* no setpoint -> ``idle``, 0 V is commanded (keeps the output's watchdog fed);
* no estimate for longer than ``stale_timeout_s`` -> ``stale``, 0 V, integral
  state reset;
* an estimate with wrong array lengths, a wrong ``n`` or non-finite entries is
  rejected (logged, counted) and -> ``invalid_state``, 0 V, until a valid one
  arrives.

Gains (``K_b_tilde``, ``K_tilde``, ``K_phi_tilde``, ``K_Q_tilde``, ``r55``,
``K_int``, ``integral_action``) can be changed at run time; a change is
validated by :class:`hasel_control.Gains` and refused with the reason if bad.

The setpoint service computes the equilibrium (U*, x*) (50-400 ms) in its own
thread, so the control loop keeps its rate while it does: it lives on a
companion node ``hasel_controller_setpoint`` in the same process, spun by its
own SingleThreadedExecutor in a background thread, while the control node
(estimates, timer, parameters) runs on the executor that ``HASEL_EXECUTOR``
chooses (``hasel_ros.spin``; default the EventsExecutor, which is
single-threaded and takes no ``async`` callbacks).

Run::

    hasel_controller --ros-args --params-file hasel_control/config/controller.yaml
"""
from __future__ import annotations

import math
import sys
import threading

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from hasel_interfaces.msg import ControllerStatus, StateEstimate, VoltageCommand
from hasel_interfaces.srv import SetTipPosition
from hasel_model import HaselModel, HaselParameters
from hasel_ros import names, qos
from hasel_ros.params import descriptor
from hasel_ros.spin import executor_name, spin, start_node
from hasel_ros.wire import WireError, read_state_estimate, stamp_seconds

from .. import Gains, IdaPbcController
from ..errors import ControlError, InvalidStateError, UnreachableSetpointError
from ..gains import NODE_RATE_GAINS

ESTIMATE_TOPIC = names.STATE_ESTIMATE
COMMAND_TOPIC = names.VOLTAGE_COMMAND
STATUS_TOPIC = names.CONTROLLER_STATUS
SETPOINT_SERVICE = names.SET_TIP_POSITION
QOS = qos.VOLTAGE_COMMAND.pub          # commands and status: reliable, keep-last 1000
ESTIMATE_QOS = qos.STATE_ESTIMATE.sub  # the newest two estimates (hasel_ros.qos)

GAIN_PARAMS = ("K_b_tilde", "K_tilde", "K_phi_tilde", "K_Q_tilde", "r55", "K_int",
               "integral_action")

# name -> (default, description, (min, max) or None, read_only)
PARAMETERS = {
    "rate_hz": (500.0, "command rate, Hz", (1.0, 5000.0), True),
    "trigger": ("estimate", "'estimate': run on each estimate (decimated to rate_hz); "
                "'timer': run on a timer at rate_hz", None, True),
    "stale_timeout_s": (0.05, "no state estimate for longer than this -> 0 V, mode 'stale', s",
                        (0.001, 10.0), False),
    "voltage_limit_v": (10_000.0, "upper command limit; setpoints needing more are refused, V",
                        (1.0, 100_000.0), True),
    "min_voltage_v": (-10_000.0, "lower command limit, V", (-100_000.0, 0.0), True),
    "n_subsystems": (4, "number of subsystems n of the controller's model", (1, 64), True),
    "parameters_file": ("", "controller model parameters YAML; empty = "
                        "HaselParameters.default(n)", None, True),
    "reading": ("", "table reading for HaselParameters.from_table; empty = default", None,
                True),
    "status_decimation": (1, "publish the status every k-th command (and on every mode "
                          "change)", (1, 10000), False),
    "frame_id": ("hasel_rig", "frame_id of published headers", None, True),
    # gains: Gains.node_rate() (docs/control.md: the paper's sec. 5 gains do not converge
    # at the node's rate; they are K_b_tilde 10, K_Q_tilde 1000, K_int [0.5, 11, 1.2, 0.5])
    "K_b_tilde": (NODE_RATE_GAINS["K_b_tilde"], "IDA-PBC weight of theta - theta*, C/(s*rad)",
                  (1e-12, 1e12), False),
    "K_tilde": (NODE_RATE_GAINS["K_tilde"], "weight of l_p - l_p* (unused by beta), C/(s*m)",
                (1e-12, 1e12), False),
    "K_phi_tilde": (NODE_RATE_GAINS["K_phi_tilde"], "weight of phi - phi* (unused by beta), "
                    "C/(s*Wb)", (1e-12, 1e12), False),
    "K_Q_tilde": (NODE_RATE_GAINS["K_Q_tilde"], "weight of Q - Q*, 1/s per unit r55",
                  (1e-12, 1e15), False),
    "r55": (NODE_RATE_GAINS["r55"], "damping on the charge row", (1e-12, 1e12), False),
    "K_int": ([float(v) for v in np.atleast_1d(NODE_RATE_GAINS["K_int"])],
              "integral-action gains (1 or n values), 1/s per unit r55", None, False),
    "integral_action": (True, "enable the integral action (paper sec. 4.1)", None, False),
}


def gains_from(values: dict) -> Gains:
    """Gains from parameter values (raises hasel_control.GainError when invalid)."""
    kw = {k: values[k] for k in GAIN_PARAMS}
    kw["K_int"] = tuple(float(v) for v in kw["K_int"])
    if len(kw["K_int"]) == 1:
        kw["K_int"] = kw["K_int"][0]
    return Gains(**kw)


class EstimateError(ValueError):
    """A StateEstimate that cannot be used as a controller state."""


def state_from_estimate(msg, n: int) -> np.ndarray:
    """The 5n state vector [theta, l_p, p, phi, Q] of a StateEstimate message (or of
    the :class:`hasel_ros.wire.StateEstimateFields` read from its bytes).

    Raises
    ------
    EstimateError
        When ``msg.n`` differs from ``n``, an array does not have n entries, or
        an entry is not finite.
    """
    if int(msg.n) != n:
        raise EstimateError(f"estimate has n = {msg.n}, the controller's model has n = {n}")
    blocks = (("theta_rad", msg.theta_rad), ("l_p_m", msg.l_p_m), ("p_nms", msg.p_nms),
              ("phi_wb", msg.phi_wb), ("q_c", msg.q_c))
    for name, arr in blocks:
        if len(arr) != n:
            raise EstimateError(f"estimate field {name} has {len(arr)} entries, expected n = {n}")
    x = np.concatenate([a for _, a in blocks]).astype(float, copy=False)
    if not np.isfinite(x).all():
        bad = [name for name, a in blocks if not np.isfinite(np.asarray(a, float)).all()]
        raise EstimateError(f"estimate has non-finite entries in {bad}")
    return x


class ControllerNode(Node):
    """The controller node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__("hasel_controller", **kwargs)
        for name, (default, desc, rng, ro) in PARAMETERS.items():
            self.declare_parameter(name, default, descriptor(name, default, desc, rng, ro))
        self.p = {name: self.get_parameter(name).value for name in PARAMETERS}
        if self.p["trigger"] not in ("estimate", "timer"):
            raise ValueError(f"trigger must be 'estimate' or 'timer', got {self.p['trigger']!r}")
        n = int(self.p["n_subsystems"])
        if self.p["parameters_file"]:
            params = HaselParameters.load_yaml(self.p["parameters_file"])
        elif self.p["reading"]:
            params = HaselParameters.from_table(n, self.p["reading"])
        else:
            params = HaselParameters.default(n=n)
        self.model = HaselModel(params)
        self.n = self.model.n
        self.ctl = IdaPbcController(self.model, gains_from(self.p),
                                    voltage_limit_v=self.p["voltage_limit_v"],
                                    min_voltage_v=self.p["min_voltage_v"])
        self.period_s = 1.0 / float(self.p["rate_hz"])
        self._lock = threading.Lock()
        self._x = None                 # latest valid state
        self._est_msg = None           # latest valid estimate message
        self._est_stamp_s = None       # its header stamp, s
        self._invalid_reason = ""      # set while the latest estimate was rejected
        self._last_used_stamp_s = -math.inf
        self._last_slot = None
        self._was_stale = True
        self._commands = 0
        self.rejected_estimates = 0
        self._last_out = None
        self._last_mode = None
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.pub_cmd = self.create_publisher(VoltageCommand, COMMAND_TOPIC, QOS)
        self.pub_status = self.create_publisher(ControllerStatus, STATUS_TOPIC, QOS)
        # raw: the callback reads the fields it needs from the bytes (wire.py), instead of
        # rclpy building a StateEstimate object 1000 times a second
        self.create_subscription(StateEstimate, ESTIMATE_TOPIC, self._on_estimate, ESTIMATE_QOS,
                                 raw=True)
        self.create_timer(self.period_s, self._on_timer)
        #: the companion node that serves the setpoint (see the module docstring)
        self.setpoint_node = Node("hasel_controller_setpoint", context=self.context,
                                  **{k: v for k, v in kwargs.items() if k == "namespace"})
        self.setpoint_node.create_service(SetTipPosition, SETPOINT_SERVICE, self._on_set_tip)
        self._setpoint_thread = None
        self._setpoint_stop = threading.Event()
        self.get_logger().info(
            f"IDA-PBC{' + IA' if self.ctl.gains.integral_action else ''}, n = {self.n}, "
            f"{self.p['rate_hz']:g} Hz ({self.p['trigger']}-triggered), stale after "
            f"{self.p['stale_timeout_s'] * 1e3:g} ms, limits [{self.ctl.min_voltage_v:g}, "
            f"{self.ctl.voltage_limit_v:g}] V; no setpoint yet (idle, 0 V)")

    # ------------------------------------------------------------ setpoint thread
    def start_setpoint_thread(self) -> None:
        """Serve the setpoint from a background thread (its own executor)."""
        ex = SingleThreadedExecutor(context=self.context)
        ex.add_node(self.setpoint_node)

        def run():
            try:
                spin(ex, self.context, stop=self._setpoint_stop)
            except BaseException:
                pass
            finally:
                ex.shutdown(timeout_sec=0.1)
        self._setpoint_thread = threading.Thread(target=run, name="setpoint", daemon=True)
        self._setpoint_thread.start()

    def destroy_node(self):
        self._setpoint_stop.set()
        t = self._setpoint_thread
        if t is not None:
            t.join(1.0)   # a service call in progress finishes first (<= ~0.4 s)
        if t is None or not t.is_alive():
            self.setpoint_node.destroy_node()
        return super().destroy_node()

    # ------------------------------------------------------------ parameters
    def _on_set_parameters(self, params):
        changes = {p.name: p.value for p in params}
        gains = [k for k in changes if k in GAIN_PARAMS]
        if gains:
            merged = dict(self.p)
            merged.update(changes)
            try:
                g = gains_from(merged)
                g.resolve(self.n)
            except (ControlError, ValueError, TypeError) as exc:
                self.get_logger().warning(f"refused gain change {changes}: {exc}")
                return SetParametersResult(successful=False, reason=str(exc))
            with self._lock:
                self.ctl.set_gains(g)
            self.get_logger().info(f"gains changed: { {k: changes[k] for k in gains} }")
        self.p.update(changes)
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------ setpoint
    def _on_set_tip(self, req, resp):
        try:
            target = self.ctl.equilibrium_for(req.tip_m)   # slow part, off the loop
            with self._lock:
                target = self.ctl.set_setpoint(req.tip_m)  # cached: fast
        except (ControlError, UnreachableSetpointError, ValueError) as exc:
            resp.success = False
            resp.message = f"refused setpoint {req.tip_m!r} m: {exc}"
            resp.equilibrium_voltage_v = math.nan
            self.get_logger().warning(resp.message)
            return resp
        resp.success = True
        resp.equilibrium_voltage_v = float(target.voltage_v)
        resp.message = (f"setpoint {target.tip_m * 100:.4g} cm accepted; equilibrium voltage "
                        f"{target.voltage_v:.1f} V")
        self.get_logger().info(resp.message)
        return resp

    # ------------------------------------------------------------ estimates
    def _on_estimate(self, data: bytes) -> None:
        try:
            msg = read_state_estimate(data)
            x = state_from_estimate(msg, self.n)
        except (WireError, EstimateError) as exc:
            self.rejected_estimates += 1
            self._invalid_reason = f"rejected state estimate: {exc}"
            self.get_logger().warning(f"{self._invalid_reason} (total {self.rejected_estimates})",
                                      throttle_duration_sec=1.0)
            return
        self._invalid_reason = ""
        self._x = x
        self._est_msg = msg
        self._est_stamp_s = stamp_seconds(msg.stamp)
        if self.p["trigger"] == "estimate":
            # Decimate on the period grid of the stamps (k * period), so that commands
            # line up with the sim's lock-step period and with a steady sensor rate.
            slot = math.floor(self._est_stamp_s / self.period_s + 1e-6)
            if slot != self._last_slot:
                self._last_slot = slot
                self._control()

    def _on_timer(self) -> None:
        if self.p["trigger"] == "timer":
            self._control()
            return
        # estimate-triggered: the timer only catches missing or bad estimates
        now = self.get_clock().now().nanoseconds * 1e-9
        if self._invalid_reason or self._est_stamp_s is None or (
                now - self._est_stamp_s > self.p["stale_timeout_s"]):
            self._control()

    # ------------------------------------------------------------ the loop
    def _control(self) -> None:
        now_msg = self.get_clock().now()
        now = now_msg.nanoseconds * 1e-9
        mode, reason = "running", ""
        voltage = 0.0
        out = None
        age = math.inf if self._est_stamp_s is None else now - self._est_stamp_s
        with self._lock:
            if self._invalid_reason:
                mode, reason = "invalid_state", self._invalid_reason + "; commanding 0 V"
            elif self._x is None or age > self.p["stale_timeout_s"]:
                mode = "stale"
                reason = ("no state estimate yet" if self._x is None else
                          f"state estimate is {age * 1e3:.1f} ms old (timeout "
                          f"{self.p['stale_timeout_s'] * 1e3:g} ms)") + "; commanding 0 V"
            elif self.ctl.target is None:
                mode, reason = "idle", "no setpoint; commanding 0 V"
            if mode != "running":
                if not self._was_stale:
                    self.ctl.reset()    # the integral restarts from the next valid state
                    self.get_logger().warning(f"{mode}: {reason}")
                self._was_stale = True
            else:
                dt = self.period_s
                if self._est_stamp_s is not None and math.isfinite(self._last_used_stamp_s):
                    dt = min(max(self._est_stamp_s - self._last_used_stamp_s,
                                 0.5 * self.period_s), 2.0 * self.period_s)
                try:
                    out = self.ctl.compute(self._x, dt_s=dt)
                    voltage = out.voltage_v
                    if self._was_stale:
                        self.get_logger().info("running: valid estimates and a setpoint")
                    self._was_stale = False
                except (InvalidStateError, ControlError) as exc:
                    mode, reason = "invalid_state", f"{exc}; commanding 0 V"
                    self._was_stale = True
            if self._est_stamp_s is not None:
                self._last_used_stamp_s = self._est_stamp_s
        cmd = VoltageCommand()
        cmd.header.stamp = now_msg.to_msg()
        cmd.header.frame_id = self.p["frame_id"]
        if self._est_msg is not None and mode != "stale":
            cmd.measurement_stamp.sec, cmd.measurement_stamp.nanosec = \
                self._est_msg.measurement_stamp
        cmd.voltage_v = float(voltage)
        self.pub_cmd.publish(cmd)
        self._commands += 1
        # every k-th command, and at once whenever the mode changes (a stale or invalid
        # estimate is reported with the first command it causes)
        if self._commands % int(self.p["status_decimation"]) == 0 or mode != self._last_mode:
            self._publish_status(cmd, mode, reason, out, age)
        self._last_mode = mode

    def _publish_status(self, cmd, mode, reason, out, age) -> None:
        s = ControllerStatus()
        s.header = cmd.header
        s.mode = mode
        s.reason = reason
        target = self.ctl.target
        s.setpoint_m = float(target.tip_m) if target is not None else math.nan
        if out is not None:
            s.tip_m = float(out.tip_m)
            s.error_m = float(out.error_m)
            s.integral_state = [float(v) for v in out.integral_state]
            s.voltage_unsaturated_v = float(out.voltage_unsaturated_v)
            s.saturated = bool(out.saturated)
        else:
            s.tip_m = float(self._est_msg.tip_m) if self._est_msg is not None else math.nan
            s.error_m = s.setpoint_m - s.tip_m
            s.voltage_unsaturated_v = 0.0
        s.voltage_v = cmd.voltage_v
        s.estimate_age_s = float(age) if math.isfinite(age) else -1.0
        self.pub_status.publish(s)


def main(args=None) -> int:
    # The setpoint service runs the equilibrium solver in its own thread; a short
    # GIL switch interval keeps the control loop's latency low meanwhile.
    sys.setswitchinterval(5e-4)
    rclpy.init(args=args)
    node, executor = start_node(ControllerNode, "hasel_controller")
    if node is None:
        return 1
    node.start_setpoint_thread()
    node.get_logger().info(f"executor: {executor_name(executor)} (setpoint service: single, "
                           "own thread)")
    print("hasel_controller READY", flush=True)
    rc = 0
    try:
        spin(executor, node.context)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:
        if rclpy.ok():
            print(f"hasel_controller: {type(exc).__name__}: {exc}", file=sys.stderr)
            rc = 1
        # else: the executor raced the SIGINT/SIGTERM shutdown ("context is not
        # valid"): the node was asked to stop, a clean exit
    finally:
        print(f"hasel_controller: published {node._commands} commands, rejected "
              f"{node.rejected_estimates} estimates", flush=True)
        try:
            executor.shutdown(timeout_sec=0.5)
            node.destroy_node()
        except Exception:
            pass
        rclpy.try_shutdown()
    return rc


if __name__ == "__main__":
    sys.exit(main())
