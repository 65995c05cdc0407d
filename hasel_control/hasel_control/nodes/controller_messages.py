"""The controller node's outgoing messages, built from what the cores returned, and its
status on ``diagnostics`` (:class:`ControllerDiagnostics`)."""
from __future__ import annotations

import math
from contextlib import AbstractContextManager, nullcontext

from hasel_interfaces.msg import ControllerStatus, VoltageCommand
from hasel_ros.diagnostics import OK, WARN, DiagnosticsPublisher, Report

from ..supervisor import STALE_REACTIONS

#: ControllerStatus counter field -> the mode whose entries it counts
EPISODE_FIELDS = {"hold_episodes": "hold", "ramp_down_episodes": "ramp_down",
                  "stale_episodes": "stale", "invalid_state_episodes": "invalid_state",
                  "output_down_episodes": "output_down"}


def command_message(stamp, frame_id: str, voltage_v: float, estimate, mode: str):
    """The VoltageCommand; ``measurement_stamp`` is the used estimate's (zero when the
    command is not computed from the estimate: stale, hold, ramp_down)."""
    cmd = VoltageCommand(voltage_v=float(voltage_v))
    cmd.header.stamp = stamp
    cmd.header.frame_id = frame_id
    if estimate is not None and mode not in STALE_REACTIONS:
        cmd.measurement_stamp.sec, cmd.measurement_stamp.nanosec = estimate.measurement_stamp
    return cmd


def status_message(cmd, decision, out, target, estimate, supervisor) -> ControllerStatus:
    """The ControllerStatus of a command: the decision, the law's output (None when
    it did not run), the setpoint target, the estimate used and the supervisor."""
    s = ControllerStatus(header=cmd.header, mode=decision.mode, reason=decision.reason,
                         voltage_v=cmd.voltage_v, output_state=supervisor.output,
                         stale_timeout_s=float(supervisor.stale_timeout_s))
    s.setpoint_m = float(target.tip_m) if target is not None else math.nan
    if out is not None:
        s.tip_m, s.error_m = float(out.tip_m), float(out.error_m)
        s.integral_state = [float(v) for v in out.integral_state]
        s.voltage_unsaturated_v = float(out.voltage_unsaturated_v)
        s.saturated = bool(out.saturated)
    else:
        s.tip_m = float(estimate.tip_m) if estimate is not None else math.nan
        s.error_m = s.setpoint_m - s.tip_m
    age = decision.age_s
    s.estimate_age_s = float(age) if math.isfinite(age) else -1.0
    for field, mode in EPISODE_FIELDS.items():
        setattr(s, field, int(supervisor.episodes[mode]))
    return s


def setpoint_response(resp, tip_m: float, target=None, error=None):
    """Fill a SetTipPosition response: accepted ``target`` or the refusal ``error``."""
    if error is not None:
        resp.success, resp.equilibrium_voltage_v = False, math.nan
        resp.message = f"refused setpoint {tip_m!r} m: {error}"
    else:
        resp.success, resp.equilibrium_voltage_v = True, float(target.voltage_v)
        resp.message = (f"setpoint {target.tip_m * 100:.4g} cm accepted; equilibrium voltage "
                        f"{target.voltage_v:.1f} V")
    return resp


#: modes whose entry since the last status makes it a WARN (the loop was not in control)
WARN_MODES = ("ramp_down", "stale", "invalid_state")


class ControllerDiagnostics:
    """The commands between two statuses (how many, how many saturated) and the
    controller's report: mode and reason, setpoint, voltage, saturation, integral
    state, episode counters.

    Level WARN when, since the last status, the loop entered ramp_down, stale or
    invalid_state (:data:`WARN_MODES`), every command was saturated (the setpoint needs
    more than the voltage limit), or the output is faulted or its e-stop latched; else OK
    (idle, running, a hold ride-through, a disarmed output)."""

    def __init__(self):
        self.commands = self.saturated = 0
        self.mode, self.reason, self.voltage_v = "none", "no command yet", 0.0
        self.last_saturated, self.error_m = False, math.nan
        self._episodes: dict = {}

    def command(self, decision, out, voltage_v: float) -> None:
        """One published command (``out``: the law's output, None when it did not run)."""
        self.commands += 1
        self.mode, self.reason, self.voltage_v = decision.mode, decision.reason, voltage_v
        self.last_saturated = bool(out is not None and out.saturated)
        self.saturated += self.last_saturated
        self.error_m = float(out.error_m) if out is not None else math.nan

    def attach(self, node, read) -> DiagnosticsPublisher:
        """Publish :meth:`report` of ``read()`` = (supervisor, controller, rejected
        estimates, lock) on ``node``'s diagnostics."""
        self.publisher = DiagnosticsPublisher(node, lambda: self.report(*read()))
        return self.publisher

    def report(self, supervisor, controller, rejected_estimates: int,
               lock: AbstractContextManager | None = None) -> list[Report]:
        """The ``control`` report (read under ``lock``); the counts start again."""
        with lock if lock is not None else nullcontext():
            episodes = dict(supervisor.episodes)
            target = controller.target
            integral = [float(v) for v in controller.integral_state]
            output = supervisor.output
        entered = [m for m in WARN_MODES if episodes[m] > self._episodes.get(m, 0)]
        self._episodes = episodes
        n, sat = self.commands, self.saturated
        self.commands = self.saturated = 0
        why = [f"entered {', '.join(entered)}"] if entered else []
        if n and sat == n:
            why.append(f"all {n} commands saturated")
        if output in ("faulted", "estop"):
            why.append(f"output {output}")
        values = {"mode": self.mode, "reason": self.reason, "output_state": output,
                  "setpoint_m": float(target.tip_m) if target is not None else math.nan,
                  "error_m": self.error_m, "voltage_v": float(self.voltage_v),
                  "saturated": self.last_saturated, "commands_since_last": n,
                  "saturated_since_last": sat,
                  "integral_state_c": "[" + ", ".join(f"{v:.6g}" for v in integral) + "]",
                  "rejected_estimates": int(rejected_estimates)}
        values.update({f"{m}_episodes": int(k) for m, k in episodes.items()})
        text = self.mode + (f" ({self.reason})" if self.reason else "")
        return [Report("control", WARN if why else OK, "; ".join(why + [text]), values)]
