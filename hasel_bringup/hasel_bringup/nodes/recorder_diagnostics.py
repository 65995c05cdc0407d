"""The recorder's status on ``diagnostics``: messages received and written, dropped (not
written: the disk) and lost (sequence gaps, batched mode), the writer's queue, and
whether every required publisher is matched. No node here.

Level ERROR once the disk stopped the bag (the writer's failure); WARN while a required
publisher is missing, or once a message was dropped or lost; else OK."""
from __future__ import annotations

from hasel_ros.diagnostics import ERROR, OK, WARN, RateMeter, Report

__all__ = ["recorder_report"]


def recorder_report(writer, gaps, unmatched: list, rate: RateMeter, batched: bool) -> Report:
    """The ``bag`` report of a :class:`hasel_bringup.bag_writer.BagWriter` (``writer``) and
    a :class:`hasel_bringup.sequence_gaps.SequenceGaps` (``gaps``, counted when
    ``batched``); ``unmatched``: required topics without a publisher; ``rate``: the
    meter of the messages received."""
    received = sum(writer.stats.received.values())
    rate_per_s = rate.rate(received)
    written = sum(writer.stats.written.values())
    dropped = int(writer.dropped)
    lost = sum(v for v in gaps.report().values() if isinstance(v, int)) if batched else 0
    why = []
    level = OK
    if writer.failure:
        level, why = ERROR, [f"NOT WRITING: {writer.failure}"]
    if dropped or lost:
        level = max(level, WARN)
        why.append(f"{dropped} dropped, {lost} lost")
    if unmatched:
        level = max(level, WARN)
        why.append(f"waiting for publishers on {', '.join(unmatched)}")
    why.append(f"{written} messages written ({rate_per_s:.4g}/s received)")
    values = {"received": received, "written": written, "dropped": dropped,
              "lost": lost if batched else "not counted (callback mode)",
              "received_per_s": rate_per_s, "writer_queue_max": int(writer.stats.max_queue),
              "failure": writer.failure or "", "unmatched_required": ", ".join(unmatched)}
    return Report("bag", level, "; ".join(why), values)
