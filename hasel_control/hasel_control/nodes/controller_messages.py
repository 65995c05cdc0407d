"""The controller node's outgoing messages, built from what the cores returned."""
from __future__ import annotations

import math

from hasel_interfaces.msg import ControllerStatus, VoltageCommand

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
