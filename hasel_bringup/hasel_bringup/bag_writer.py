"""rosbag2 (MCAP) writer fed with raw CDR bytes from a writer thread. Imports no ROS.

The recorder node hands every received message, still serialised, to
:meth:`BagWriter.put` (cheap: a queue append). A writer thread passes the
bytes to :class:`rosbags.rosbag2.Writer` unchanged, so the bag holds exactly
what was on the wire. :meth:`BagWriter.close` drains the queue and writes
Jazzy's ``metadata.yaml`` (version 9, ``storage_identifier: mcap``), with the
``ros2msg`` schemas and RIHS01 type hashes that rosbags derives from the
message definitions -- the same as ROS's own (checked by
``tests/test_graph_recording.py``).

What a kill or a full disk loses (docs/identification.md, "Cut and damaged
records"): the MCAP storage (:class:`ChunkedMcapStorage`) writes the schemas and
channels at once, outside any chunk, and closes the open chunk every
``chunk_period_s`` (and at 1 MiB), writes it to the file with its message
indexes and, with ``fsync``, asks the kernel to put it on the disk. A chunk on
the disk is complete and carries the CRC32 of its records. So a SIGKILL loses
at most the messages of the last ``chunk_period_s`` (plus what sits in the
queue), and a power loss with ``fsync`` the same; everything before is readable
by ``hasel_identification.io`` (read up to the last complete chunk; the summary,
the footer and ``metadata.yaml`` are written only by :meth:`close`).

A full disk (``ENOSPC``) or a file-size limit (``EFBIG``; ``SIGXFSZ`` is ignored
so that the write fails instead of killing the process) stops the writing: the
file is cut back to the end of its last complete chunk, no ``metadata.yaml`` is
written (the bag says it is incomplete), later messages are counted as dropped,
and :attr:`BagWriter.failure` says what happened. The writer never raises from
:meth:`put` or :meth:`close` because of the disk.

Custom types (``hasel_interfaces``) are registered from their ``.msg`` text,
found in ``<prefix>/share/<pkg>/msg`` for each prefix on ``AMENT_PREFIX_PATH``
or in the repository's source folder.
"""
from __future__ import annotations

import errno
import os
import queue
import signal
import threading
import time
import zlib
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import (
    Channel,
    McapWriter,
    PendingChunk,
    Schema,
    write_channel,
    write_record,
    write_schema,
    write_string,
    write_uint16,
    write_uint32,
    write_uint64,
)
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

__all__ = ["BagWriter", "BagWriterError", "ChunkedMcapStorage", "find_msg_file", "make_typestore",
           "CHUNK_PERIOD_S"]

_REPO_ROOT = Path(__file__).resolve().parents[2]

#: Default time between chunk flushes, s: the bound on the tail a SIGKILL loses.
CHUNK_PERIOD_S = 0.5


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


class ChunkedMcapStorage(McapWriter):
    """rosbags' MCAP storage, made to survive a kill (see the module docstring).

    Differences from :class:`rosbags.rosbag2.storage_mcap.McapWriter` (rosbags 0.11.9):
    schemas and channels are written to the file at once (outside chunks); each channel's
    metadata holds ``topic_type_hash`` next to ``offered_qos_profiles`` (as Jazzy's
    rosbag2_storage_mcap writes it); a chunk carries the CRC32 of its uncompressed records;
    the file is unbuffered and each chunk goes out in one piece by :meth:`flush`; after a
    failed write :meth:`cut_back` truncates the file to :attr:`good_end`.
    """

    def __init__(self, path: Path, compression) -> None:
        super().__init__(path, compression)
        self.bio.flush()
        self.bio = self.bio.detach()          # the raw file: nothing hides in a buffer
        self.good_end = self.bio.tell()       # end of the last complete record on the file

    def _write_all(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            n = self.bio.write(view)
            if not n:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            view = view[n:]

    def _emit(self, build: Callable[[BytesIO], None]) -> None:
        buf = BytesIO()
        build(buf)
        self._write_all(buf.getvalue())
        self.good_end = self.bio.tell()

    def add_msgtype(self, connection) -> None:
        fmt = "ros2msg" if connection.msgdef.format.name == "MSG" else "ros2idl"
        self.schemas.append(Schema(len(self.schemas) + 1, connection.msgtype, fmt,
                                   connection.msgdef.data))
        self._emit(lambda b: write_schema(b, self.schemas[-1]))

    def add_connection(self, connection, offered_qos_profiles: str) -> None:
        meta = BytesIO()
        for key, value in (("offered_qos_profiles", offered_qos_profiles),
                           ("topic_type_hash", connection.digest or "")):
            write_string(meta, key)
            write_string(meta, value)
        self.channels.append(Channel(connection.id, connection.msgtype, connection.topic,
                                     connection.ext.serialization_format, meta.getvalue()))
        self.channel_stats[connection.id] = 0
        self._emit(lambda b: write_channel(b, self.channels[-1], self.schemas))

    def close_chunk(self) -> None:
        """Write the open chunk (with its CRC32) and its message indexes in one write."""
        chunk = self.chunk
        raw = chunk.bio.getvalue()
        data = self.compressor(raw)
        rec = BytesIO()
        write_uint64(rec, chunk.message_start_time)
        write_uint64(rec, chunk.message_end_time)
        write_uint64(rec, len(raw))
        write_uint32(rec, zlib.crc32(raw))
        write_string(rec, self.compression)
        write_uint64(rec, len(data))
        rec.write(data)
        out = BytesIO()
        base = self.bio.tell()
        write_record(out, 0x06, rec)
        chunk_len = out.tell()
        offsets = []
        for cid, msgs in chunk.msgs.items():
            offsets.append((cid, base + out.tell()))
            idx = BytesIO()
            write_uint16(idx, cid)
            write_uint32(idx, len(msgs) * 16)
            for ts, offset in msgs:
                write_uint64(idx, ts)
                write_uint64(idx, offset)
            write_record(out, 0x07, idx)
        entry = BytesIO()
        write_uint64(entry, chunk.message_start_time)
        write_uint64(entry, chunk.message_end_time)
        write_uint64(entry, base)
        write_uint64(entry, chunk_len)
        write_uint32(entry, len(offsets) * 10)
        for cid, offset in offsets:
            write_uint16(entry, cid)
            write_uint64(entry, offset)
        write_uint64(entry, out.tell() - chunk_len)
        write_string(entry, self.compression)
        write_uint64(entry, len(data))
        write_uint64(entry, len(raw))
        self._write_all(out.getvalue())       # raises OSError on a full disk: nothing is counted
        self.good_end = self.bio.tell()
        self.chunks.append(entry)
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))

    @property
    def pending(self) -> bool:
        """True when the open chunk holds messages not yet on the file."""
        return bool(self.chunk.msgs)

    def flush(self, fsync: bool) -> None:
        """Close the open chunk (when it holds messages) and, with ``fsync``, sync the file."""
        if self.pending:
            self.close_chunk()
        if fsync:
            os.fsync(self.bio.fileno())

    def cut_back(self) -> None:
        """After a failed write: truncate to the last complete record and close (best effort)."""
        try:
            os.ftruncate(self.bio.fileno(), self.good_end)
        except (OSError, ValueError):         # ValueError: the file was closed already
            pass
        try:
            self.bio.close()
        except OSError:
            pass


_FLUSH = ("flush",)        # queue marker of BagWriter.flush


class _Writer(Writer):
    STORAGE_PLUGINS = {StoragePlugin.MCAP: ChunkedMcapStorage}


@dataclass
class _Stats:
    received: dict = field(default_factory=dict)
    written: dict = field(default_factory=dict)
    errors: int = 0
    max_queue: int = 0
    flushes: int = 0


def _ignore_sigxfsz() -> None:
    """A write beyond RLIMIT_FSIZE then fails with EFBIG instead of killing the process."""
    if hasattr(signal, "SIGXFSZ") and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


class BagWriter:
    """A bag at ``path`` (a new folder) with one connection per topic.

    Parameters
    ----------
    path : str or Path
        Folder to create; must not exist.
    topics : dict
        ``{topic: msgtype}`` (``pkg/msg/Name``).
    chunk_period_s : float
        Close and write the open chunk at least this often (wall time), s: the bound on
        what a SIGKILL loses. 0: only at 1 MiB and on :meth:`close` (rosbags' behaviour).
    fsync : bool
        ``fsync`` the file after each chunk (a power loss then loses no more than a kill).
    on_error : callable, optional
        Called once, from the writer thread, with :attr:`failure` when writing stops.
    """

    def __init__(self, path, topics: dict, chunk_period_s: float = CHUNK_PERIOD_S,
                 fsync: bool = True, on_error: Callable[[str], None] | None = None):
        self.path = Path(path)
        if self.path.exists():
            raise BagWriterError(f"{self.path} exists already; choose another bag name")
        if not topics:
            raise BagWriterError("no topics to record")
        if not chunk_period_s >= 0:
            raise BagWriterError(f"chunk_period_s must be >= 0 s, got {chunk_period_s!r}")
        _ignore_sigxfsz()
        self.topics = dict(topics)
        self.chunk_period_s = float(chunk_period_s)
        self.fsync = bool(fsync)
        self.on_error = on_error
        self.failure = ""                     # "" while writing; else what stopped it
        self.typestore = make_typestore(self.topics.values())
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = _Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        self._storage: ChunkedMcapStorage = self._writer.storage  # type: ignore[assignment]
        self._conns = {t: self._writer.add_connection(t, mt, typestore=self.typestore)
                       for t, mt in self.topics.items()}
        self.stats = _Stats(received={t: 0 for t in self.topics},
                            written={t: 0 for t in self.topics})
        self._pending = {t: 0 for t in self.topics}   # in the open chunk, not on the file yet
        self._q: queue.SimpleQueue = queue.SimpleQueue()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="bag-writer", daemon=True)
        self._thread.start()

    @property
    def mcap_path(self) -> Path:
        return self._storage.path

    @property
    def bytes_kept(self) -> int:
        """Bytes of complete records on the file."""
        return int(self._storage.good_end)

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

    def flush(self) -> None:
        """Ask the writer thread to write the open chunk now (in queue order; returns at once)."""
        if not self._closed:
            self._q.put(_FLUSH)

    def _fail(self, exc: OSError) -> None:
        name = errno.errorcode.get(exc.errno or 0, "OSError")
        what = {"ENOSPC": "the disk is full", "EFBIG": "the file size limit is reached",
                "EDQUOT": "the disk quota is exceeded"}.get(name, "a write failed")
        self._pending = {t: 0 for t in self.topics}
        self._storage.cut_back()
        self.failure = (f"{name}: {what} ({exc.strerror or exc}); writing stopped, the bag is kept "
                        f"up to its last complete chunk ({self._storage.good_end} bytes, "
                        f"{sum(self.stats.written.values())} messages)")
        if self.on_error is not None:
            try:
                self.on_error(self.failure)
            except Exception:
                pass

    def _commit(self) -> None:
        for t, n in self._pending.items():
            self.stats.written[t] += n
            self._pending[t] = 0

    def _flush(self) -> None:
        if self.failure:
            return
        try:
            self._storage.flush(self.fsync)
        except OSError as exc:
            self._fail(exc)
            return
        self._commit()
        self.stats.flushes += 1

    def _write(self, topic, ts, data) -> None:
        chunks = len(self._storage.chunks)
        try:
            self._writer.write(self._conns[topic], ts, data)
        except OSError as exc:                 # a chunk reached 1 MiB and the disk said no
            self._fail(exc)
            return
        except Exception:
            self.stats.errors += 1
            return
        self._pending[topic] += 1
        if len(self._storage.chunks) != chunks:   # rosbags closed a full chunk: it is on the file
            self._commit()

    def _run(self) -> None:
        period = self.chunk_period_s
        next_flush = time.monotonic() + period
        while True:
            timeout = max(0.0, next_flush - time.monotonic()) if period > 0 else None
            try:
                item = self._q.get(timeout=timeout)
            except queue.Empty:
                item = ()
            if item is None:
                return
            if item is _FLUSH:
                self._flush()
                continue
            for topic, ts, data in (item if isinstance(item, list) else (item,) if item else ()):
                if not self.failure:
                    self._write(topic, ts, data)
            if period > 0 and time.monotonic() >= next_flush:
                self._flush()
                next_flush = time.monotonic() + period
            size = self._q.qsize()
            if size > self.stats.max_queue:
                self.stats.max_queue = size

    def close(self) -> dict:
        """Drain the queue, close the bag (writes metadata.yaml); return ``{topic: written}``.

        After a write failure the bag stays as it was cut (no summary, no metadata.yaml).
        """
        if not self._closed:
            self._closed = True
            self._q.put(None)
            self._thread.join()
            if not self.failure:
                try:
                    self._writer.close()
                    self._commit()
                except OSError as exc:
                    self._fail(exc)
        return dict(self.stats.written)

    @property
    def dropped(self) -> int:
        """Messages received but not written (write errors, or after the disk failed)."""
        return sum(self.stats.received.values()) - sum(self.stats.written.values())
