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

How often it may say so is bounded (issue 27: the node reset its ``dt_s`` parameter
and logged it 1255 times in 10 minutes): two advices are at least ``hold_s`` of
stream time apart, and an advice that goes back to the step before (a flap: an
estimator that falls behind at one step and catches up at the other) doubles that
hold, up to ``max_hold_s``. So a stream whose rate is constant gets one advice
(none when ``dt_s`` matches), and one whose drops come and go at most about
log2(duration / hold_s) + duration / max_hold_s. The followed step is the filter's
own, not the node's ``dt_s`` parameter (docs/estimation.md, "Following the rate").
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
        Intervals in the median (at most).
    min_samples : int
        Intervals needed before any advice. The first advice comes after this many;
        later ones are decided on a full window (the hold below fills it): with
        +-15 % jitter and runs of drops the median of 32 intervals wanders by +-10 %,
        that of 256 by +-4 %, so a constant rate stays inside the tolerance.
    tolerance : float
        Relative difference between the median and the current ``dt_s`` above
        which :meth:`add` advises the median.
    resolution_s : float
        The advised step is rounded to this (a jittery median does not give a new
        step each time).
    hold_s, max_hold_s : float
        Least stream time (stamps, s) between two advices; a flap back to the step
        before doubles it, up to ``max_hold_s``; an advice that is no flap resets it.
    """

    def __init__(self, window: int = 256, min_samples: int = 32, tolerance: float = 0.1,
                 resolution_s: float = 1e-6, hold_s: float = 2.0, max_hold_s: float = 60.0):
        if not (1 <= min_samples <= window):
            raise ValueError(f"need 1 <= min_samples <= window, got {min_samples}, {window}")
        if not (math.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance must be a finite number > 0, got {tolerance!r}")
        if not (math.isfinite(hold_s) and math.isfinite(max_hold_s) and 0 <= hold_s <= max_hold_s):
            raise ValueError(f"need 0 <= hold_s <= max_hold_s (finite), got {hold_s!r}, "
                             f"{max_hold_s!r}")
        self.hold_s = self.base_hold_s = float(hold_s)
        self.max_hold_s = float(max_hold_s)
        #: advices given so far
        self.changes = 0
        self._advised_at: float | None = None     # stamp of the last advice
        self._before: float | None = None         # the step that advice replaced
        self.min_samples = int(min_samples)
        self.tolerance = float(tolerance)
        self.resolution_s = float(resolution_s)
        self._intervals: deque[float] = deque(maxlen=int(window))
        self._last: float | None = None
        # the median (a sort of the window) is evaluated every this many new intervals
        self._every = min(16, self.min_samples)
        self._new = 0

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
            self._new += 1
        if self._last is None or stamp_s > self._last:
            self._last = stamp_s
        now = self._last
        if self._advised_at is not None and now - self._advised_at < self.hold_s:
            return None
        if self._new < self._every:
            return None
        self._new = 0
        interval = self.interval_s
        if interval is None or abs(interval - dt_s) <= self.tolerance * dt_s:
            return None
        new = max(self.resolution_s, round(interval / self.resolution_s) * self.resolution_s)
        flap = self._before is not None and abs(new - self._before) <= self.tolerance * self._before
        self.hold_s = min(2.0 * self.hold_s, self.max_hold_s) if flap else self.base_hold_s
        self._before, self._advised_at = dt_s, now
        self.changes += 1
        # the next advice needs a window measured at the new step (no flapping on a
        # median that wanders about the tolerance's edge)
        self._intervals.clear()
        return new
