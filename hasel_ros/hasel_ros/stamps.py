"""Stamp helpers: seconds from and to ``builtin_interfaces/Time``. Imports no ROS.

Two stamp forms occur in the graph: the message field (an object with ``sec``
and ``nanosec``) and the ``(sec, nanosec)`` tuple of the raw-CDR readers
(:mod:`hasel_ros.wire`). One conversion for each.
"""
from __future__ import annotations

import math

__all__ = ["stamp_seconds", "msg_seconds", "split_seconds", "set_stamp"]


def stamp_seconds(stamp: tuple) -> float:
    """A ``(sec, nanosec)`` stamp of the raw readers in seconds."""
    return stamp[0] + stamp[1] * 1e-9


def msg_seconds(stamp) -> float:
    """A ``builtin_interfaces/Time`` (``.sec``, ``.nanosec``) in seconds."""
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def split_seconds(t_s: float) -> tuple:
    """``(sec, nanosec)`` of a time >= 0 in seconds (nanoseconds rounded, carried).

    Raises
    ------
    ValueError
        For a negative or non-finite time (a ROS stamp cannot hold it).
    """
    if not math.isfinite(t_s) or t_s < 0.0:
        raise ValueError(f"stamp time must be finite and >= 0 s, got {t_s!r}")
    total_ns = round(t_s * 1e9)
    return total_ns // 1_000_000_000, total_ns % 1_000_000_000


def set_stamp(stamp, t_s: float) -> None:
    """Write ``t_s`` (seconds) into the Time message ``stamp`` in place."""
    stamp.sec, stamp.nanosec = split_seconds(t_s)
