"""The sim's queue of scheduled disturbances. Imports no ROS.

A ``Disturbance`` message sets the torque d_u (N*m) and the input disturbance d_a (V)
at once, or when the sim reaches its header stamp if that lies in the future -- so a
scenario can schedule the step of the paper's fig. 7 exactly. The queue holds the
pending ones in time order (equal times in arrival order) and hands out those due.
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

__all__ = ["DisturbanceError", "DisturbanceQueue", "PendingDisturbance"]

#: a disturbance stamped within this of now counts as due, s
DUE_TOLERANCE_S = 1e-9
#: largest accepted |d_u|, N*m: 25 x the paper's fig. 7 torque (0.04 N*m); at 0.3 N*m the
#: tip already leaves its range, beyond 1 N*m a message is a mistake, not a scenario
MAX_ABS_D_U_NM = 1.0
#: largest accepted |d_a|, V: the amplifier's own range (a 1e9 V d_a stopped the plant's
#: integrator, and with it the sim: the fault-injection benchmark's bad-input burst)
MAX_ABS_D_A_V = 1.0e4


class DisturbanceError(ValueError):
    """A disturbance whose values or time are not finite numbers, or out of range."""


@dataclass(frozen=True)
class PendingDisturbance:
    """One scheduled disturbance: from ``at_s`` on, hold ``d_u_nm`` and ``d_a_v``."""

    at_s: float
    d_u_nm: float
    d_a_v: float


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


class DisturbanceQueue:
    """Pending disturbances, earliest first."""

    def __init__(self) -> None:
        self._items: list[tuple[float, int, PendingDisturbance]] = []
        self._seq = 0

    def __len__(self) -> int:
        return len(self._items)

    def push(self, at_s: float, d_u_nm: float, d_a_v: float) -> PendingDisturbance:
        """Schedule ``(d_u_nm, d_a_v)`` from time ``at_s`` on (0 or any past time: at once).

        Raises
        ------
        DisturbanceError
            When a value or the time is not a finite real number, or a value is beyond
            :data:`MAX_ABS_D_U_NM` / :data:`MAX_ABS_D_A_V`; nothing is queued.
        """
        if not (_finite(d_u_nm) and _finite(d_a_v)):
            raise DisturbanceError(f"d_u = {d_u_nm!r} N*m, d_a = {d_a_v!r} V must be finite "
                                   "numbers")
        if abs(d_u_nm) > MAX_ABS_D_U_NM or abs(d_a_v) > MAX_ABS_D_A_V:
            raise DisturbanceError(f"d_u = {d_u_nm!r} N*m, d_a = {d_a_v!r} V: allowed are "
                                   f"|d_u| <= {MAX_ABS_D_U_NM:g} N*m and |d_a| <= "
                                   f"{MAX_ABS_D_A_V:g} V")
        if not _finite(at_s):
            raise DisturbanceError(f"stamp {at_s!r} s must be a finite time")
        item = PendingDisturbance(float(at_s), float(d_u_nm), float(d_a_v))
        bisect.insort(self._items, (item.at_s, self._seq, item))
        self._seq += 1
        return item

    def pop_due(self, now_s: float) -> list[PendingDisturbance]:
        """Remove and return, in time order, every disturbance due at ``now_s``."""
        out = []
        while self._items and self._items[0][0] <= now_s + DUE_TOLERANCE_S:
            out.append(self._items.pop(0)[2])
        return out
