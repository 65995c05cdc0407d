"""Messages lost between a publisher and the recorder, from DDS sequence numbers. Pure.

In batched mode the recorder takes each message with its ``message_info``; the
publisher numbers its messages (``publication_sequence_number``) one by one, so a
jump after the first message taken is a loss, whichever side overran (a
publisher's history overwritten while the recorder was starved). A topic with
several publishers interleaves their numbers: its losses are unknown.
"""
from __future__ import annotations

__all__ = ["SequenceGaps"]


class SequenceGaps:
    """Per-topic count of sequence-number gaps (see the module docstring)."""

    def __init__(self, topics):
        self.gaps = {t: 0 for t in topics}
        self.unknown = set()
        self._last = {}

    def see(self, topic: str, seq) -> None:
        """A message of ``topic`` with publisher sequence number ``seq`` (None: unknown)."""
        if seq is None or topic in self.unknown:
            return
        prev = self._last.get(topic)
        if prev is not None and seq <= prev:
            self.unknown.add(topic)          # a second publisher interleaves
            return
        if prev is not None:
            self.gaps[topic] += seq - prev - 1
        self._last[topic] = seq

    def report(self) -> dict:
        """``{topic: lost}`` with ``"unknown: several publishers"`` where it cannot tell."""
        return {t: ("unknown: several publishers" if t in self.unknown else g)
                for t, g in self.gaps.items()}
