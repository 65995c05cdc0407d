"""Every node's status on ``diagnostics`` (diagnostic_msgs/DiagnosticArray), built once.

A node gives a callable that returns its :class:`Report` list (task, level, message,
key-values); :class:`DiagnosticsPublisher` publishes them about once a second
(:data:`PERIOD_S`) as one DiagnosticArray, each status named ``<node name>: <task>``
as ROS's diagnostic_updater names them (rqt_robot_monitor and Foxglove group by it).
The topic is :data:`hasel_ros.names.DIAGNOSTICS` (relative: ``/diagnostics`` in the
default namespace, ``/rig2/diagnostics`` in ``/rig2``), its QoS
:data:`hasel_ros.qos.DIAGNOSTICS`.

The timer runs on the steady (wall) clock: a status must go out when sim time stands
still (a sim that stopped is when it matters); the header stamp is the node's clock
(sim time under ``use_sim_time``), so a bag's statuses line up with its samples.
The levels are diagnostic_msgs' (OK 0, WARN 1, ERROR 2, STALE 3); a value is sent as
text (``%.6g`` for a float, ``true``/``false`` for a bool). docs/graph.md, "Diagnostics".
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any, NamedTuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType

from . import names, qos

__all__ = ["OK", "WARN", "ERROR", "STALE", "PERIOD_S", "Report", "format_value", "worst",
           "status_message", "array_message", "RateMeter", "DiagnosticsPublisher"]

OK, WARN, ERROR, STALE = 0, 1, 2, 3
#: seconds between two statuses of a node (about 1 Hz, the diagnostic_updater default)
PERIOD_S = 1.0


class Report(NamedTuple):
    """One task's status: ``level`` (OK/WARN/ERROR/STALE), a one-line ``message``, and
    ``values`` (name -> number, bool or text)."""

    task: str
    level: int
    message: str
    values: Mapping[str, Any] = {}


def format_value(value: Any) -> str:
    """A key-value's text: ``%.6g`` for a float, ``true``/``false`` for a bool."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return f"{value:.6g}" if math.isfinite(value) else str(value).lower()
    return str(value)


def worst(levels: Iterable[int]) -> int:
    """The most severe of ``levels`` (OK when there are none)."""
    return max(levels, default=OK)


def status_message(name: str, report: Report, hardware_id: str = "") -> DiagnosticStatus:
    """The DiagnosticStatus of ``report``, named ``<name>: <task>``."""
    level = int(report.level)
    if level not in (OK, WARN, ERROR, STALE):
        raise ValueError(f"diagnostic level must be 0 (OK), 1 (WARN), 2 (ERROR) or 3 (STALE), "
                         f"got {report.level!r} in {report.task!r}")
    return DiagnosticStatus(
        level=bytes([level]), name=f"{name}: {report.task}", message=str(report.message),
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=format_value(v)) for k, v in report.values.items()])


def array_message(stamp, name: str, reports: Iterable[Report],
                  hardware_id: str = "") -> DiagnosticArray:
    """One DiagnosticArray stamped ``stamp`` with a status per report."""
    msg = DiagnosticArray(status=[status_message(name, r, hardware_id) for r in reports])
    msg.header.stamp = stamp
    return msg


class RateMeter:
    """Events per second of a growing count between two reports (wall clock)."""

    def __init__(self, now: Callable[[], float] = time.monotonic):
        self._now = now
        self._last: tuple[float, int] | None = None

    def rate(self, count: int) -> float:
        """Rate of ``count`` since the previous call (NaN on the first)."""
        t = self._now()
        last, self._last = self._last, (t, int(count))
        if last is None or t <= last[0]:
            return math.nan
        return (int(count) - last[1]) / (t - last[0])


class DiagnosticsPublisher:
    """Publishes ``collect()`` (a list of :class:`Report`) on :data:`names.DIAGNOSTICS`
    every ``period_s`` of wall time. A report that raises is sent as an ERROR status
    (the node goes on); a publish on a context being shut down is dropped."""

    def __init__(self, node, collect: Callable[[], list[Report]], period_s: float = PERIOD_S,
                 hardware_id: str = ""):
        self.node, self.collect, self.hardware_id = node, collect, hardware_id
        self.published = 0
        self.pub = node.create_publisher(DiagnosticArray, names.DIAGNOSTICS, qos.DIAGNOSTICS.pub)
        self.timer = node.create_timer(period_s, self.publish,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def publish(self) -> None:
        node = self.node
        try:
            reports = list(self.collect())
        except Exception as exc:     # a status must never take the node down
            reports = [Report("status", ERROR, f"status failed: {type(exc).__name__}: {exc}")]
        try:
            self.pub.publish(array_message(node.get_clock().now().to_msg(), node.get_name(),
                                           reports, self.hardware_id))
        except Exception:
            if node.context.ok():
                raise
            return
        self.published += 1
