"""Helpers of the cut-bag and damaged-record tests: bags written the recorder's way.

:func:`write_recorder_bag` writes a dataset as the graph's recorder does (through
``hasel_bringup.bag_writer.BagWriter``: CRC'd chunks, channels outside chunks,
``topic_type_hash``), one chunk per ``chunk_samples`` measurements. :data:`KILL_CHILD`
is a writer process to SIGKILL: it records RigMeasurement k with header stamp k * 2 ms
and log time = its wall clock, and prints ``WRITING`` once it has started.
"""
from __future__ import annotations

import struct
from pathlib import Path

MEAS = "/hasel/measurement"
CMD = "/hasel/voltage_command"
STATUS = "/hasel/controller/status"
MEAS_TYPE = "hasel_interfaces/msg/RigMeasurement"
CMD_TYPE = "hasel_interfaces/msg/VoltageCommand"
STATUS_TYPE = "hasel_interfaces/msg/ControllerStatus"


def measurement_cdr(store, t_ns: int, tip_m: float, voltage_v: float, valid: bool = True) -> bytes:
    T = store.types
    msg = T[MEAS_TYPE](header=T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000),
        frame_id=""), tip_m=tip_m, tip_valid=valid, voltage_v=voltage_v, current_a=0.0,
        current_valid=False)
    return bytes(store.serialize_cdr(msg, MEAS_TYPE))


def write_recorder_bag(path, ds, chunk_samples: int = 100, t0_ns: int = 1_700_000_000_000_000_000,
                       status_topic: bool = True) -> Path:
    """``ds`` (a hasel_identification Dataset) as a recorder bag; returns the bag folder."""
    from hasel_bringup.bag_writer import BagWriter

    topics = {MEAS: MEAS_TYPE, CMD: CMD_TYPE}
    if status_topic:
        topics[STATUS] = STATUS_TYPE
    w = BagWriter(path, topics, chunk_period_s=0.0, fsync=False)
    for k, (t, u, x) in enumerate(zip(ds.t_s, ds.voltage_v, ds.tip_m, strict=True)):
        ns = t0_ns + int(round(float(t) * 1e9))
        w.put(MEAS, ns, measurement_cdr(w.typestore, ns, float(x), float(u)))
        if (k + 1) % chunk_samples == 0:
            w.flush()
    w.close()
    assert w.dropped == 0 and not w.failure
    return Path(path)


def chunk_ends(mcap_file) -> list:
    """``[(end offset of chunk k's record, messages in chunks 0..k)]`` of a complete MCAP file."""
    from mcap.reader import make_reader

    with open(mcap_file, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    out, n = [], 0
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        n += sum(len(v) for v in _index_counts(mcap_file, ci).values())
        out.append((ci.chunk_start_offset + ci.chunk_length, n))
    return out


def _index_counts(mcap_file, ci) -> dict:
    """``{channel: [entries]}`` of a chunk's message indexes (read from the file)."""
    data = Path(mcap_file).read_bytes()
    out = {}
    for cid, off in ci.message_index_offsets.items():
        (length,) = struct.unpack_from("<Q", data, off + 1)
        body = data[off + 9:off + 9 + length]
        (n_bytes,) = struct.unpack_from("<I", body, 2)
        out[cid] = list(range(n_bytes // 16))
    return out


KILL_CHILD = r'''
import sys, time
from hasel_bringup.bag_writer import BagWriter
sys.path.insert(0, {tests!r})
from bag_cut_helpers import MEAS, MEAS_TYPE, CMD, CMD_TYPE, measurement_cdr
w = BagWriter({path!r}, {{MEAS: MEAS_TYPE, CMD: CMD_TYPE}}, chunk_period_s={period!r}, fsync=False)
k = 0
t_next = time.monotonic()
print("WRITING", flush=True)
while True:
    now = time.time_ns()
    w.put(MEAS, now, measurement_cdr(w.typestore, k * 2_000_000, 1e-3 * (k % 50), 100.0))
    k += 1
    t_next += 0.002
    time.sleep(max(0.0, t_next - time.monotonic()))
'''
