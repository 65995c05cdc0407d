"""A tolerant, sequential MCAP reader: complete files, and files cut off by a kill or a full disk.

rosbags' reader needs the MCAP footer (and a bag folder its ``metadata.yaml``); a file whose
writer was SIGKILLed, ran out of disk or lost power has neither. :func:`scan_mcap` walks the
records from the start instead, and keeps every complete record:

* a **cut** file (it does not end with the MCAP magic) is read up to its last complete
  record -- for a chunked file, its last complete chunk. What was cut is in
  :attr:`McapScan.cut` (bytes not read, why) and :meth:`McapScan.cut_text`;
* a **damaged** file gives :class:`~hasel_identification.errors.CorruptDataError` naming the
  file, the place and what was wrong: a chunk whose CRC32 does not match its records (bytes
  changed inside it), a chunk that cannot be decompressed or whose records do not fill it,
  an unknown record type, or a record that runs past the end of a file that does end with
  the MCAP magic (a damaged length). A damaged chunk is not skipped: its messages would be
  missing without the time base showing it (a voltage held over it, a disturbance lost).

Chunks written with CRC 0 (rosbags' own writer, :func:`hasel_identification.io.write_bag`)
cannot be checked; the recorder (``hasel_bringup.bag_writer``) writes real CRCs.
"""
from __future__ import annotations

import dataclasses
import struct
from pathlib import Path

from ..errors import CorruptDataError

MAGIC = b"\x89MCAP0\r\n"
# record opcodes (MCAP specification)
HEADER, FOOTER, SCHEMA, CHANNEL, MESSAGE, CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
DATA_END = 0x0F
KNOWN_OPCODES = set(range(0x01, 0x11))


@dataclasses.dataclass
class McapChannel:
    """One channel: topic, message type, its definition and metadata (``topic_type_hash``)."""

    id: int
    topic: str
    msgtype: str
    encoding: str
    definition: str
    schema_encoding: str
    metadata: dict


@dataclasses.dataclass
class McapScan:
    """What :func:`scan_mcap` found.

    Attributes
    ----------
    channels : dict
        ``{channel id: McapChannel}``.
    messages : dict
        ``{channel id: [(log_time_ns, data), ...]}`` in file order, for the wanted topics.
    complete : bool
        The file ends with its footer and MCAP magic.
    cut : dict
        Empty for a complete file; else ``size``, ``read_bytes`` (end of the last complete
        record of the data section), ``lost_bytes``, ``reason``, ``in_summary`` (True when
        the data section was complete and only the summary/footer is missing).
    chunks, chunks_unchecked : int
        Chunks read; of them, those without a CRC (not checkable).
    """

    path: Path
    size: int
    channels: dict
    messages: dict
    complete: bool
    cut: dict
    chunks: int = 0
    chunks_unchecked: int = 0
    metadata: dict = dataclasses.field(default_factory=dict)

    def last_log_time_ns(self) -> int | None:
        last = [m[-1][0] for m in self.messages.values() if m]
        return max(last) if last else None

    def cut_text(self) -> str:
        """One line saying what was cut ("" for a complete file)."""
        if not self.cut:
            return ""
        c = self.cut
        if c.get("in_summary"):
            return (f"{self.path.name}: cut in its summary ({c['reason']}); every chunk of its data "
                    f"is complete and was read ({self.chunks} chunks)")
        return (f"{self.path.name}: cut off ({c['reason']}); read up to its last complete chunk "
                f"({self.chunks} chunks, {c['read_bytes']} of {c['size']} bytes); the last "
                f"{c['lost_bytes']} bytes are an incomplete record and are not read")


def _u16(b, o):
    return struct.unpack_from("<H", b, o)[0], o + 2


def _u32(b, o):
    return struct.unpack_from("<I", b, o)[0], o + 4


def _u64(b, o):
    return struct.unpack_from("<Q", b, o)[0], o + 8


def _str(b, o):
    n, o = _u32(b, o)
    if o + n > len(b):
        raise ValueError("string runs past its record")
    return bytes(b[o:o + n]).decode("utf-8"), o + n


def _map(b, o):
    n, o = _u32(b, o)
    end = o + n
    out = {}
    while o < end:
        k, o = _str(b, o)
        v, o = _str(b, o)
        out[k] = v
    return out, end


class _Damage(Exception):
    """A record that cannot be parsed (becomes a CorruptDataError with the file's name)."""


def _records(buf, start: int, end: int):
    """``(offset, opcode, body)`` of the records in ``buf[start:end]``; stops at a partial one,
    returning its offset through StopIteration's value."""
    o = start
    while o < end:
        if o + 9 > end:
            return o
        op = buf[o]
        (length,) = struct.unpack_from("<Q", buf, o + 1)
        if op not in KNOWN_OPCODES and op < 0x80:
            raise _Damage(f"unknown record type 0x{op:02x} at byte {o}")
        if o + 9 + length > end:
            return o
        yield o, op, memoryview(buf)[o + 9:o + 9 + length]
        o += 9 + length
    return o


def _decompress(body, where: str) -> tuple[bytes, bool]:
    """A chunk's records (checked against its CRC32); ``(records, crc_checked)``."""
    from rosbags.rosbag2.storage_mcap import decompress

    o = 0
    _start, o = _u64(body, o)
    _end, o = _u64(body, o)
    size, o = _u64(body, o)
    crc, o = _u32(body, o)
    compression, o = _str(body, o)
    n, o = _u64(body, o)
    if o + n > len(body):
        raise _Damage(f"{where}: its compressed data ({n} bytes) runs past the chunk record")
    try:
        raw = decompress(bytes(body[o:o + n]), compression, size, crc)
    except Exception as exc:       # rosbags ReaderError (CRC, size), zstd/lz4 errors
        raise _Damage(f"{where}: {exc} (bytes inside it were changed)") from exc
    return raw, crc != 0


def scan_mcap(path, topics=None) -> McapScan:
    """Read an MCAP file (complete or cut, see the module docstring).

    Parameters
    ----------
    path : str or Path
    topics : collection of str, optional
        Keep the messages of these topics only (default: every topic).

    Raises
    ------
    CorruptDataError
        Not an MCAP file, or damaged (what and where in the message).
    """
    p = Path(path)
    try:
        buf = p.read_bytes()
    except OSError as exc:
        raise CorruptDataError(f"bag file {str(p)!r} cannot be read: {exc}") from exc
    size = len(buf)
    if size <= len(MAGIC) and MAGIC.startswith(bytes(buf)):
        raise CorruptDataError(f"bag file {str(p)!r} was cut off before anything was written "
                               f"({size} bytes): nothing to read")
    if size < len(MAGIC) or buf[:8] != MAGIC:
        raise CorruptDataError(f"bag file {str(p)!r} is not an MCAP file (it does not start with the "
                               "MCAP magic); allowed: a rosbag2 bag (MCAP or sqlite3), CSV or .mat")
    ends_with_magic = size >= 16 and buf[-8:] == MAGIC
    schemas: dict = {}
    channels: dict = {}
    messages: dict = {}
    wanted = None if topics is None else set(topics)
    keep: dict = {}
    scan = McapScan(p, size, channels, messages, complete=False, cut={})

    def handle(op, body, where):
        if op == SCHEMA:
            sid, o = _u16(body, 0)
            name, o = _str(body, o)
            enc, o = _str(body, o)
            n, o = _u32(body, o)
            schemas[sid] = (name, enc, bytes(body[o:o + n]).decode("utf-8", errors="replace"))
        elif op == CHANNEL:
            cid, o = _u16(body, 0)
            sid, o = _u16(body, o)
            topic, o = _str(body, o)
            enc, o = _str(body, o)
            meta, o = _map(body, o)
            name, senc, text = schemas.get(sid, ("", "", ""))
            channels[cid] = McapChannel(cid, topic, name, enc, text, senc, meta)
            keep[cid] = wanted is None or topic in wanted
            if keep[cid]:
                messages.setdefault(cid, [])
        elif op == MESSAGE:
            if len(body) < 22:
                raise _Damage(f"{where}: a message record of {len(body)} bytes (at least 22)")
            cid, _ = _u16(body, 0)
            log_ns, _ = _u64(body, 6)
            if keep.get(cid):
                messages[cid].append((log_ns, bytes(body[22:])))

    read_end = 8
    in_summary = False
    try:
        gen = _records(buf, 8, size)
        while True:
            try:
                off, op, body = next(gen)
            except StopIteration as stop:
                read_end = stop.value if stop.value is not None else size
                break
            except _Damage:
                if not in_summary:
                    raise
                ends_with_magic = False       # damage after the data section: every message is read
                break
            where = f"the record at byte {off}"
            if op == FOOTER:
                scan.complete = ends_with_magic and off + 9 + len(body) + 8 == size
                read_end = off
                break
            if op == DATA_END:
                in_summary = True
                continue
            if in_summary:
                continue                        # summary: repeats of what the data section holds
            try:
                if op == CHUNK:
                    where = f"chunk {scan.chunks + 1} (at byte {off})"
                    raw, checked = _decompress(body, where)
                    inner = _records(raw, 0, len(raw))
                    while True:
                        try:
                            _o, iop, ibody = next(inner)
                        except StopIteration as stop:
                            if stop.value != len(raw):
                                raise _Damage(f"{where}: its records do not fill it") from None
                            break
                        handle(iop, ibody, where)
                    scan.chunks += 1
                    scan.chunks_unchecked += 0 if checked else 1
                else:
                    handle(op, body, where)
            except (struct.error, ValueError, UnicodeDecodeError) as exc:
                raise _Damage(f"{where} cannot be parsed: {exc}") from exc
            read_end = off + 9 + len(body)
    except _Damage as exc:
        raise CorruptDataError(f"bag file {str(p)!r} is damaged: {exc}. Allowed: a complete bag, or "
                               "one cut off at its end (read up to its last complete chunk); a "
                               "damaged chunk inside a bag is not skipped (its data would be "
                               "missing unseen)") from exc
    if not scan.complete:
        if ends_with_magic and not in_summary:
            raise CorruptDataError(
                f"bag file {str(p)!r} is damaged: it ends with the MCAP magic but the record at "
                f"byte {read_end} runs past the end of the file (a damaged record length). Allowed: "
                "a complete bag, or one cut off at its end")
        reason = ("no MCAP footer: the writer was stopped (killed, disk full or power lost)"
                  if not ends_with_magic else "its footer is damaged")
        scan.cut = {"size": size, "read_bytes": read_end, "lost_bytes": size - read_end,
                    "reason": reason, "in_summary": in_summary}
    return scan
