"""The output stage's two status messages (driver and sim alike), from the guard's
:class:`~hasel_driver.safety.GuardStatus`: ``hasel/output/status`` (OutputStatus) and its
report on ``diagnostics``. No node here: the levels are the guard's own (ERROR while the
e-stop is latched or a fault is active, WARN after a rejected or clamped command), raised
to WARN when a link is down."""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from hasel_interfaces.msg import OutputStatus
from hasel_ros.diagnostics import WARN, Report

__all__ = ["output_report", "output_status_message"]


def output_status_message(s, output_voltage_v: float) -> OutputStatus:
    """The OutputStatus of guard status ``s`` (the header is the caller's)."""
    return OutputStatus(
        level=s.level, armed=s.armed, estop_latched=s.estop_latched, fault=s.fault,
        fault_reason=s.fault_reason, requested_voltage_v=float(s.requested_voltage_v),
        output_voltage_v=float(output_voltage_v), voltage_limit_v=float(s.voltage_limit_v),
        slew_limit_v_per_s=float(s.slew_limit_v_per_s),
        command_publishers=max(0, int(s.command_publishers)),
        rejected_commands=int(s.rejected_commands))


def output_report(s, extra: Mapping[str, Any] | None = None) -> Report:
    """The ``output`` report of guard status ``s``; ``extra``: the stage's own values
    (the driver's ``link_up`` among them)."""
    extra = dict(extra or {})
    level = int(s.level)
    if s.estop_latched:
        what = "e-stop latched (reset required)"
    elif s.fault:
        what = f"fault: {s.fault_reason}"
    elif s.armed:
        what = f"armed, {s.output_voltage_v:.0f} V out"
    else:
        what = "disarmed"
    if extra.get("link_up") is False:
        level = max(level, WARN)
        what += "; link down"
    values = {"armed": bool(s.armed), "estop_latched": bool(s.estop_latched),
              "fault": bool(s.fault), "fault_reason": s.fault_reason,
              "requested_voltage_v": float(s.requested_voltage_v),
              "output_voltage_v": float(s.output_voltage_v),
              "voltage_limit_v": float(s.voltage_limit_v),
              "slew_limit_v_per_s": float(s.slew_limit_v_per_s),
              "command_publishers": int(s.command_publishers),
              "rejected_commands": int(s.rejected_commands), **extra}
    return Report("output", level, what, values)
