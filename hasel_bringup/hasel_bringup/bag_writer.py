"""rosbag2 (MCAP) writer fed with raw CDR bytes from a writer thread. Imports no ROS.

The recorder node hands every received message, still serialised, to
:meth:`BagWriter.put` (cheap: a queue append). A writer thread passes the
bytes to :class:`rosbags.rosbag2.Writer` unchanged, so the bag holds exactly
what was on the wire. :meth:`BagWriter.close` drains the queue and writes
Jazzy's ``metadata.yaml`` (version 9, ``storage_identifier: mcap``), with the
``ros2msg`` schemas and RIHS01 type hashes that rosbags derives from the
message definitions -- the same as ROS's own (checked by
``tests/test_graph_recording.py``).

Custom types (``hasel_interfaces``) are registered from their ``.msg`` text,
found in ``<prefix>/share/<pkg>/msg`` for each prefix on ``AMENT_PREFIX_PATH``
or in the repository's source folder.
"""
from __future__ import annotations

import os
import queue
import threading
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

__all__ = ["BagWriter", "BagWriterError", "find_msg_file", "make_typestore"]

_REPO_ROOT = Path(__file__).resolve().parents[2]


class BagWriterError(RuntimeError):
    """The bag cannot be created or a message type cannot be resolved."""


def find_msg_file(msgtype: str) -> Path | None:
    """The ``.msg`` file of ``pkg/msg/Name`` on the ament prefixes or in this repo."""
    pkg, kind, name = msgtype.split("/")
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    candidates = [Path(p) / "share" / pkg / kind / f"{name}.{kind}" for p in prefixes]
    candidates.append(_REPO_ROOT / pkg / kind / f"{name}.{kind}")
    for c in candidates:
        if c.is_file():
            return c
    return None


def make_typestore(msgtypes):
    """A Jazzy typestore with every type of ``msgtypes`` it does not know registered."""
    store = get_typestore(Stores.ROS2_JAZZY)
    pending = [t for t in dict.fromkeys(msgtypes) if t not in store.fielddefs]
    added = {}
    for msgtype in pending:
        path = find_msg_file(msgtype)
        if path is None:
            raise BagWriterError(f"message type {msgtype!r} is neither in rosbags' Jazzy "
                                 "typestore nor found as a .msg file on AMENT_PREFIX_PATH")
        added.update(get_types_from_msg(path.read_text(), msgtype))
    if added:
        store.register(added)
    return store


@dataclass
class _Stats:
    received: dict = field(default_factory=dict)
    written: dict = field(default_factory=dict)
    errors: int = 0
    max_queue: int = 0


class BagWriter:
    """A bag at ``path`` (a new folder) with one connection per topic.

    Parameters
    ----------
    path : str or Path
        Folder to create; must not exist.
    topics : dict
        ``{topic: msgtype}`` (``pkg/msg/Name``).
    """

    def __init__(self, path, topics: dict):
        self.path = Path(path)
        if self.path.exists():
            raise BagWriterError(f"{self.path} exists already; choose another bag name")
        if not topics:
            raise BagWriterError("no topics to record")
        self.topics = dict(topics)
        self.typestore = make_typestore(self.topics.values())
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._conns = {t: self._writer.add_connection(t, mt, typestore=self.typestore)
                       for t, mt in self.topics.items()}
        self.stats = _Stats(received={t: 0 for t in self.topics},
                            written={t: 0 for t in self.topics})
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="bag-writer", daemon=True)
        self._thread.start()

    def put(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Queue one serialised message (never blocks, never drops)."""
        if self._closed:
            return
        self.stats.received[topic] += 1
        self._q.put((topic, int(timestamp_ns), data))

    def put_many(self, items) -> None:
        """Queue a batch of ``(topic, timestamp_ns: int, data)`` (one queue item)."""
        if self._closed:
            return
        received = self.stats.received
        for topic, _, _ in items:
            received[topic] += 1
        self._q.put(list(items))

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is None:
                return
            for topic, ts, data in (item if isinstance(item, list) else (item,)):
                try:
                    self._writer.write(self._conns[topic], ts, data)
                    self.stats.written[topic] += 1
                except Exception:
                    self.stats.errors += 1
            size = self._q.qsize()
            if size > self.stats.max_queue:
                self.stats.max_queue = size

    def close(self) -> dict:
        """Drain the queue, close the bag (writes metadata.yaml); return ``{topic: written}``."""
        if not self._closed:
            self._closed = True
            self._q.put(None)
            self._thread.join()
            self._writer.close()
        return dict(self.stats.written)

    @property
    def dropped(self) -> int:
        """Messages received but not written (write errors)."""
        return sum(self.stats.received.values()) - sum(self.stats.written.values())
