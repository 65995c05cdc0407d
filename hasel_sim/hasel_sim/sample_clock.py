"""Header stamps of a real-time sim's samples: a DAQ's sample clock on ROS time. No ROS.

The sim's timer ticks are scheduled on the steady (monotonic) clock, in bursts when the
process was late (:class:`hasel_sim.schedule.CatchUpTimer`); a sample is stamped with the
ROS time at which its tick was *due*, as a DAQ stamps a sample with its sample clock, not
with the moment the host got round to it. The first version stamped ``ros_now -
(monotonic_now - due)``, reading the two clocks one after the other at every sample: a
preemption between the two reads (a busy machine) shifted that sample's stamp by the
preemption, and in a bag of a 2 cm hold under the fault-injection benchmark 4
samples came out earlier than the one before (one by 1.08 ms). Every reader of the
record then refuses it ("time must increase strictly"), rightly.

:class:`SampleClock` maps ``due`` through one offset between the clocks instead,
``stamp = due + offset``, so stamps are as regular as the due times. The offset is
measured at the first sample and re-measured when the two clocks drift apart by more
than ``resync_s`` (a step of the system clock); the stamp never goes back: a stamp at or
before the previous one becomes the previous one plus 1 ns.
"""
from __future__ import annotations

__all__ = ["SampleClock"]


class SampleClock:
    """Stamps (ns of ROS time) for samples due at monotonic times.

    Parameters
    ----------
    resync_s : float
        Re-measure the offset when the newest reading differs from it by more than
        this, s.
    """

    def __init__(self, resync_s: float = 0.05):
        if not resync_s > 0:
            raise ValueError(f"resync_s must be > 0, got {resync_s!r}")
        self.resync_ns = int(resync_s * 1e9)
        self.offset_ns: int | None = None
        self.last_ns: int | None = None
        #: how often the offset was measured (1 after the first sample; more: clock steps)
        self.syncs = 0

    def stamp_ns(self, ros_now_ns: int, mono_now_s: float, due_s: float | None) -> int:
        """The stamp of a sample due at monotonic ``due_s`` (None: stamp it now), given
        the two clocks read now."""
        mono_now_ns = int(mono_now_s * 1e9)
        reading = ros_now_ns - mono_now_ns
        if self.offset_ns is None or abs(reading - self.offset_ns) > self.resync_ns:
            self.offset_ns = reading
            self.syncs += 1
        t_ns = (mono_now_ns if due_s is None else min(int(due_s * 1e9), mono_now_ns)) \
            + self.offset_ns
        if self.last_ns is not None and t_ns <= self.last_ns:
            t_ns = self.last_ns + 1
        self.last_ns = t_ns
        return t_ns
