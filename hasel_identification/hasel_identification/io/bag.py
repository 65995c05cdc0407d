"""rosbag2 bags (MCAP or sqlite3) through ``rosbags``: no ROS installation needed.

The graph records ``hasel_interfaces/msg/RigMeasurement`` on
``/hasel/measurement`` (tip, measured voltage, current, validity flags) and
``hasel_interfaces/msg/VoltageCommand`` on ``/hasel/voltage_command``. Time is
the message header stamp (the time the sample was taken), shifted so that the
first sample is at 0 s; the original start is kept in ``meta['t0_stamp_s']``.

The custom message types are registered from their ``.msg`` text: from the
definition stored in the bag when it has one, otherwise from
``hasel_interfaces/msg/*.msg`` (found through ``HASEL_INTERFACES_MSG_DIR``,
``AMENT_PREFIX_PATH``, the Python prefix, or the source tree).
"""
from __future__ import annotations

import os
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from hasel_ros import names

from ..dataset import Dataset
from ..errors import CorruptDataError, DataError, EmptyDataError, MissingChannelError

# the graph's names in the default namespace (hasel_ros.names: one definition)
MEASUREMENT_TOPIC = names.absolute(names.MEASUREMENT)
COMMAND_TOPIC = names.absolute(names.VOLTAGE_COMMAND)
DISTURBANCE_TOPIC = names.absolute(names.DISTURBANCE)
MEASUREMENT_TYPE = names.TOPIC_TYPES[names.MEASUREMENT]
COMMAND_TYPE = names.TOPIC_TYPES[names.VOLTAGE_COMMAND]
DISTURBANCE_TYPE = names.TOPIC_TYPES[names.DISTURBANCE]
VOLTAGE_SOURCES = ("measurement", "command")


def msg_dirs() -> list:
    """Folders searched for ``hasel_interfaces`` ``.msg`` files, in order."""
    dirs = []
    env = os.environ.get("HASEL_INTERFACES_MSG_DIR")
    if env:
        dirs.append(Path(env))
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / "share" / "hasel_interfaces" / "msg")
    dirs.append(Path(sys.prefix) / "share" / "hasel_interfaces" / "msg")
    # source tree: <repo>/hasel_identification/hasel_identification/io/bag.py
    dirs.append(Path(__file__).resolve().parents[3] / "hasel_interfaces" / "msg")
    return dirs


def _msg_text(msgtype: str) -> str | None:
    short = msgtype.split("/")[-1]
    for d in msg_dirs():
        f = d / f"{short}.msg"
        if f.is_file():
            return f.read_text()
    return None


def typestore(extra_defs: dict | None = None):
    """A Jazzy typestore with the hasel_interfaces messages registered.

    Parameters
    ----------
    extra_defs : dict, optional
        ``{msgtype: msg text}`` taken from a bag; used first.
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for msgtype, text in (extra_defs or {}).items():
        if msgtype.startswith("hasel_interfaces/") and text:
            types.update(get_types_from_msg(_first_definition(text), msgtype))
    for msgtype in (MEASUREMENT_TYPE, COMMAND_TYPE, DISTURBANCE_TYPE):
        if msgtype in types:
            continue
        text = _msg_text(msgtype)
        if text is not None:
            types.update(get_types_from_msg(text, msgtype))
    store.register(types)
    return store


def _first_definition(text: str) -> str:
    """The main message of a ros2msg schema (dependencies follow '=====' lines)."""
    lines = []
    for line in text.splitlines():
        if line.startswith("=" * 10):
            break
        lines.append(line)
    return "\n".join(lines)


def _stamp_ns(msg) -> int:
    st = msg.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


def read_bag(path, measurement_topic: str = MEASUREMENT_TOPIC, command_topic: str = COMMAND_TOPIC,
             voltage_source: str = "measurement", time_source: str = "header",
             name: str | None = None, role: str = "estimation",
             disturbance_topic: str = DISTURBANCE_TOPIC) -> Dataset:
    """Load a rosbag2 bag (folder, ``.mcap`` or ``.db3``) into a :class:`Dataset`.

    Parameters
    ----------
    path : str or Path
        The bag folder (with ``metadata.yaml``) or a single storage file.
    measurement_topic : str
        Topic of ``RigMeasurement`` messages (tip, voltage, current).
    command_topic : str
        Topic of ``VoltageCommand`` messages (used with ``voltage_source='command'``).
    voltage_source : {'measurement', 'command'}
        'measurement' (default): the amplifier's voltage monitor in each
        measurement. 'command': the last command at or before each measurement
        (zero-order hold; 0 V before the first).
    time_source : {'header', 'receive'}
        'header' (default): the header stamp (when the sample was taken);
        'receive': the bag's log time.
    name, role : str
        Passed to :class:`Dataset` (default name: the bag's file name).

    Samples whose ``tip_valid`` is false are kept but masked (``Dataset.valid``;
    their count is in ``meta['invalid_tip']``): their voltage still drives the
    simulation, their tip is never scored or interpolated. The current is kept
    only when every valid sample has ``current_valid``. ``Disturbance`` messages on
    ``disturbance_topic`` (the sim's d_u and d_a) become the dataset's
    ``known_inputs`` ``d_u_nm`` and ``d_a_v``, each value acting from
    max(header stamp, log time) (the sim applies a past stamp on arrival).

    Raises
    ------
    CorruptDataError, EmptyDataError, MissingChannelError, NaNSampleError, NonMonotonicTimeError
    """
    from rosbags.rosbag2 import Reader

    p = Path(path)
    label = name or p.name
    if voltage_source not in VOLTAGE_SOURCES:
        raise DataError(f"voltage_source must be one of {VOLTAGE_SOURCES}, got {voltage_source!r}")
    if time_source not in ("header", "receive"):
        raise DataError(f"time_source must be 'header' or 'receive', got {time_source!r}")
    if not p.exists():
        raise CorruptDataError(f"bag {str(p)!r} does not exist")
    try:
        reader = Reader(p)
        reader.open()
    except Exception as exc:  # rosbags raises ReaderError, FileNotFoundError, yaml errors, ...
        raise CorruptDataError(f"bag {str(p)!r} cannot be opened as a rosbag2 bag (MCAP or sqlite3): "
                               f"{type(exc).__name__}: {exc}") from exc
    try:
        conns = list(reader.connections)
        topics = sorted({c.topic for c in conns})
        if not conns or reader.message_count == 0:
            raise EmptyDataError(f"bag {str(p)!r} holds no messages (topics: {topics or 'none'})")
        meas = [c for c in conns if c.topic == measurement_topic]
        if not meas:
            raise MissingChannelError(
                f"bag {str(p)!r} has no topic {measurement_topic!r}; topics present: {topics}",
                missing=measurement_topic, available=topics)
        cmd = [c for c in conns if c.topic == command_topic]
        dist = [c for c in conns if c.topic == disturbance_topic]
        if voltage_source == "command" and not cmd:
            raise MissingChannelError(
                f"bag {str(p)!r} has no topic {command_topic!r} (voltage_source='command'); "
                f"topics present: {topics}", missing=command_topic, available=topics)
        defs = {}
        for c in meas + cmd + dist:
            text = getattr(getattr(c, "msgdef", None), "data", "") or ""
            defs[c.msgtype] = text
        store = typestore(defs)
        rows = []
        cmds = []
        dists = []
        try:
            wanted = meas + (cmd if voltage_source == "command" else []) + dist
            for conn, log_ns, raw in reader.messages(connections=wanted):
                msg = store.deserialize_cdr(raw, conn.msgtype)
                ts = _stamp_ns(msg) if time_source == "header" else int(log_ns)
                if conn.topic == measurement_topic:
                    rows.append((ts, msg.tip_m, bool(msg.tip_valid), msg.voltage_v, msg.current_a,
                                 bool(msg.current_valid)))
                elif conn.topic == disturbance_topic:
                    dists.append((max(_stamp_ns(msg), int(log_ns)), float(msg.d_u_nm), float(msg.d_a_v)))
                else:
                    cmds.append((ts, msg.voltage_v))
        except (EmptyDataError, MissingChannelError):
            raise
        except Exception as exc:
            raise CorruptDataError(f"bag {str(p)!r}: messages on {measurement_topic!r} cannot be read "
                                   f"(truncated or corrupt bag, or not {MEASUREMENT_TYPE}): "
                                   f"{type(exc).__name__}: {exc}") from exc
    finally:
        reader.close()
    if not rows:
        raise EmptyDataError(f"bag {str(p)!r}: topic {measurement_topic!r} has no messages")
    # time in integer ns until rebased (float seconds since 1970 lose ~0.2 µs)
    ns = np.array([r[0] for r in rows], dtype=np.int64)
    a = np.array([r[1:] for r in rows], dtype=float)
    valid = a[:, 1] > 0.5
    n_invalid = int(np.sum(~valid))
    if int(np.sum(valid)) < 2:
        raise EmptyDataError(f"bag {str(p)!r}: only {int(np.sum(valid))} measurement(s) with tip_valid "
                             f"(of {len(rows)}); at least 2 are needed")
    a[~valid, 0] = np.nan
    ns0 = int(ns[0])
    t = (ns - ns0).astype(float) * 1e-9
    t0 = ns0 * 1e-9
    if voltage_source == "measurement":
        v = a[:, 2]
    else:
        cmds.sort()
        c_ns = np.array([c[0] for c in cmds], dtype=np.int64)
        c_v = np.array([c[1] for c in cmds], dtype=float)
        k = np.searchsorted(c_ns, ns, side="right") - 1
        v = np.where(k >= 0, c_v[np.maximum(k, 0)], 0.0)
    current = a[:, 3] if np.all(a[valid, 4] > 0.5) and np.all(np.isfinite(a[:, 3])) else None
    known = {}
    if dists:
        dists.sort()
        d_ns = np.array([d[0] for d in dists], dtype=np.int64)
        keep = np.append(np.diff(d_ns) > 0, True)           # the last of equal stamps wins
        d_t = (d_ns[keep] - ns0).astype(float) * 1e-9
        darr = np.array([d[1:] for d in dists], dtype=float)[keep]
        for j, key in enumerate(("d_u_nm", "d_a_v")):
            if np.any(darr[:, j] != 0.0):
                known[key] = (d_t, darr[:, j])
    meta = {"source": str(p), "format": "rosbag2", "measurement_topic": measurement_topic,
            "voltage_source": voltage_source, "time_source": time_source, "t0_stamp_s": t0,
            "invalid_tip": n_invalid, "topics": topics,
            "disturbance_messages": len(dists)}
    return Dataset(t_s=t, voltage_v=v, tip_m=a[:, 0], current_a=current, name=label, role=role, meta=meta,
                   valid=valid, known_inputs=known)


def write_bag(path, dataset: Dataset, t0_stamp_s: float = 0.0, commands: Iterable | None = None,
              measurement_topic: str = MEASUREMENT_TOPIC, command_topic: str = COMMAND_TOPIC) -> Path:
    """Write a dataset as a rosbag2 MCAP bag in the graph's format.

    One ``RigMeasurement`` per sample on ``measurement_topic`` (header stamp =
    log time = ``t0_stamp_s + t``), and optionally ``VoltageCommand`` messages
    from ``commands`` = iterable of ``(t_s, voltage_v)``. Used for tests and to
    turn other recordings into bags.

    Returns
    -------
    Path
        The bag folder.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = typestore()
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    Meas = store.types[MEASUREMENT_TYPE]
    Cmd = store.types[COMMAND_TYPE]
    Dist = store.types[DISTURBANCE_TYPE]

    ns0 = int(round(t0_stamp_s * 1e9))

    def stamp(t_rel):
        ns = ns0 + int(round(t_rel * 1e9))
        return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), ns

    out = Path(path)
    has_cur = dataset.current_a is not None
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        cm = w.add_connection(measurement_topic, MEASUREMENT_TYPE, typestore=store)
        cc = w.add_connection(command_topic, COMMAND_TYPE, typestore=store) if commands is not None else None
        events: list[tuple[float, int, Any]] = []      # (time, kind, payload of the kind)
        for i, ti in enumerate(dataset.t_s):
            events.append((float(ti), 0, i))
        if commands is not None:
            for tc, vc in commands:
                events.append((float(tc), -1, float(vc)))
        known = dataset.known_inputs
        cd = w.add_connection(DISTURBANCE_TOPIC, DISTURBANCE_TYPE, typestore=store) if known else None
        if known:
            kt = np.unique(np.concatenate([k[0] for k in known.values()]))

            def held(name):
                if name not in known:
                    return np.zeros(kt.size)
                a, b = known[name]
                return b[np.maximum(np.searchsorted(a, kt, side="right") - 1, 0)] * (kt >= a[0])

            for tk, du, da in zip(kt, held("d_u_nm"), held("d_a_v"), strict=True):
                events.append((float(tk), -2, (float(du), float(da))))
        events.sort(key=lambda e: (e[0], e[1]))
        for ts, kind, val in events:
            st, ns = stamp(ts)
            if kind == -2:
                msg = Dist(header=Header(stamp=st, frame_id=""), d_u_nm=val[0], d_a_v=val[1])
                assert cd is not None                  # kind -2: known inputs only
                w.write(cd, ns, store.serialize_cdr(msg, DISTURBANCE_TYPE))
            elif kind == 0:
                i = val
                assert dataset.valid is not None       # Dataset.__post_init__ fills it
                ok = bool(dataset.valid[i])
                msg = Meas(header=Header(stamp=st, frame_id=""),
                           tip_m=float(dataset.tip_m[i]) if ok else 0.0,
                           tip_valid=ok, voltage_v=float(dataset.voltage_v[i]),
                           current_a=float(dataset.current_a[i]) if dataset.current_a is not None else 0.0,
                           current_valid=has_cur)
                w.write(cm, ns, store.serialize_cdr(msg, MEASUREMENT_TYPE))
            else:
                msg = Cmd(header=Header(stamp=st, frame_id=""), measurement_stamp=Time(sec=0, nanosec=0),
                          voltage_v=val)
                assert cc is not None                  # kind -1: commands only
                w.write(cc, ns, store.serialize_cdr(msg, COMMAND_TYPE))
    return out
