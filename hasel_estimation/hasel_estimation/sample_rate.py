"""The filter's step follows the measurement rate. Pure Python.

The EKF predicts in whole steps of ``dt_s`` between samples (gaps are filled
with whole steps, docs/estimation.md). With ``dt_s`` at 1 ms and a DAQ at
457 Hz (2.19 ms) every sample costs two prediction steps: issue 19 measured the
filter then delivering 345 estimates a second against 457 measurements, falling
further behind with every sample, and the controller flapping between stale and
running. :class:`SampleRate` measures the interval between measurement stamps
(the median of a sliding window, robust to dropouts) and says when ``dt_s``
should become that interval, so that each measurement costs one step and the
estimates come at the measurement rate.
"""
from __future__ import annotations

import math
from collections import deque
from statistics import median

__all__ = ["MULTIPLE", "SampleRate"]

#: intervals of this many times the window's 10th percentile or more are dropouts
MULTIPLE = 1.5


class SampleRate:
    """Median interval of the recent sample stamps, and when ``dt_s`` should follow it.

    Parameters
    ----------
    window : int
        Intervals in the median.
    min_samples : int
        Intervals needed before any advice.
    tolerance : float
        Relative difference between the median and the current ``dt_s`` above
        which :meth:`add` advises the median.
    resolution_s : float
        The advised step is rounded to this (a jittery median does not give a new
        step each time).
    """

    def __init__(self, window: int = 64, min_samples: int = 32, tolerance: float = 0.1,
                 resolution_s: float = 1e-6):
        if not (1 <= min_samples <= window):
            raise ValueError(f"need 1 <= min_samples <= window, got {min_samples}, {window}")
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance must be a finite number > 0, got {tolerance!r}")
        self.min_samples = int(min_samples)
        self.tolerance = float(tolerance)
        self.resolution_s = float(resolution_s)
        self._intervals: deque[float] = deque(maxlen=int(window))
        self._last: float | None = None

    @property
    def interval_s(self) -> float | None:
        """The sample period: the median of the window's intervals, leaving out those of
        :data:`MULTIPLE` times the 10th percentile or more (None before ``min_samples``
        intervals).

        A dropped sample leaves an interval of two periods or more: a subscriber that fell
        behind drops the oldest of its queue (``qos.MEASUREMENT``), so a loaded estimator
        sees runs of them. With the plain median, a run of drops over half the window
        moved the "period" to 1.5-2 ms on a 1 kHz stream, every 50 ms of a hold (issue
        19); the filter then stepped 1.5 ms over 1 ms intervals. Jitter of +-15 % stays
        below the cut, so a jittery stream keeps its median."""
        if len(self._intervals) < self.min_samples:
            return None
        xs = sorted(self._intervals)
        cut = MULTIPLE * xs[len(xs) // 10]
        return median([x for x in xs if x < cut])

    def add(self, stamp_s: float, dt_s: float) -> float | None:
        """Record a sample stamped ``stamp_s``; return the step to use instead of
        ``dt_s`` when the measured interval differs from it by more than the
        tolerance, else None. A stamp that does not advance adds no interval."""
        if not math.isfinite(stamp_s):
            return None
        if self._last is not None and stamp_s > self._last:
            self._intervals.append(stamp_s - self._last)
        if self._last is None or stamp_s > self._last:
            self._last = stamp_s
        interval = self.interval_s
        if interval is None or abs(interval - dt_s) <= self.tolerance * dt_s:
            return None
        # the next advice needs a window measured at the new step (no flapping on a
        # median that wanders about the tolerance's edge)
        self._intervals.clear()
        return max(self.resolution_s, round(interval / self.resolution_s) * self.resolution_s)
