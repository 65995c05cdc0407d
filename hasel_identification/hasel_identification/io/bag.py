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
from ..errors import CorruptDataError, DataError, EmptyDataError, MissingChannelError, TypeMismatchError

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
        The bag folder (with ``metadata.yaml``, or without it when the recording was cut
        off) or a single storage file.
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

    Samples whose ``tip_valid`` is false, or whose tip is not finite, are kept but
    masked (``Dataset.valid``; their count is in ``meta['invalid_tip']``): their
    voltage still drives the simulation, their tip is never scored or interpolated.
    Samples whose voltage is not finite are dropped (a gap in time, treated as one).
    The current is kept only when every valid sample has ``current_valid``.
    ``Disturbance`` messages on ``disturbance_topic`` (the sim's d_u and d_a) become
    the dataset's ``known_inputs`` ``d_u_nm`` and ``d_a_v``, each value acting from
    max(header stamp, log time) (the sim applies a past stamp on arrival).

    MCAP files are read by :func:`~hasel_identification.io.mcap_scan.scan_mcap`: a
    bag cut off by a kill or a full disk (no footer, no ``metadata.yaml``) is read up
    to its last complete chunk, and ``meta['cut']`` / ``meta['assumed']`` say what was
    cut. Only the topics read are decoded and checked against their recorded type
    hash (:func:`decoder`); other topics (controller status, ...) are not read.

    Raises
    ------
    CorruptDataError, TypeMismatchError, EmptyDataError, MissingChannelError,
    NaNSampleError, NonMonotonicTimeError
    """
    p = Path(path)
    label = name or p.name
    if voltage_source not in VOLTAGE_SOURCES:
        raise DataError(f"voltage_source must be one of {VOLTAGE_SOURCES}, got {voltage_source!r}")
    if time_source not in ("header", "receive"):
        raise DataError(f"time_source must be 'header' or 'receive', got {time_source!r}")
    if not p.exists():
        raise CorruptDataError(f"bag {str(p)!r} does not exist")
    wanted = [measurement_topic, disturbance_topic] + ([command_topic] if voltage_source == "command" else [])
    topics_found, info, assumed, cuts = _read_topics(p, wanted)
    if cuts and not any(msgs for _t, _d, _h, msgs in info.values()):
        raise CorruptDataError(f"bag {str(p)!r} was cut off before a complete chunk of "
                               f"{measurement_topic!r} was written: nothing to read ({cuts[0]['text']})")
    topics = sorted(topics_found)
    if not topics:
        raise EmptyDataError(f"bag {str(p)!r} holds no messages (topics: none)")
    if measurement_topic not in info:
        cut = f"; {cuts[0]['text']}" if cuts else ""
        raise MissingChannelError(
            f"bag {str(p)!r} has no topic {measurement_topic!r}; topics present: {topics}{cut}",
            missing=measurement_topic, available=topics)
    if voltage_source == "command" and command_topic not in info:
        raise MissingChannelError(
            f"bag {str(p)!r} has no topic {command_topic!r} (voltage_source='command'); "
            f"topics present: {topics}", missing=command_topic, available=topics)
    rows = []
    cmds = []
    dists = []
    for topic, (msgtype, definition, recorded, msgs) in info.items():
        store, note = decoder(p, topic, msgtype, definition, recorded)
        if note:
            assumed.append(note)
        for i_msg, (log_ns, raw) in enumerate(msgs):
            try:
                msg = store.deserialize_cdr(raw, msgtype)
                ts = _stamp_ns(msg) if time_source == "header" else int(log_ns)
                if topic == measurement_topic:
                    rows.append((ts, float(msg.tip_m), bool(msg.tip_valid), float(msg.voltage_v),
                                 float(msg.current_a), bool(msg.current_valid)))
                elif topic == disturbance_topic:
                    dists.append((max(_stamp_ns(msg), int(log_ns)), float(msg.d_u_nm), float(msg.d_a_v)))
                else:
                    cmds.append((ts, float(msg.voltage_v)))
            except Exception as exc:
                raise CorruptDataError(
                    f"bag {str(p)!r}: message {i_msg + 1} of {len(msgs)} on {topic!r} (log time "
                    f"{log_ns * 1e-9:.6f} s) cannot be decoded as {msgtype}: {type(exc).__name__}: "
                    f"{exc}. Allowed: messages serialised with the definition the bag records") from exc
    if not rows:
        cut = f" ({cuts[0]['text']})" if cuts else ""
        raise EmptyDataError(f"bag {str(p)!r} holds no messages on {measurement_topic!r}{cut}")
    # time in integer ns until rebased (float seconds since 1970 lose ~0.2 µs)
    ns = np.array([r[0] for r in rows], dtype=np.int64)
    a = np.array([r[1:] for r in rows], dtype=float)
    bad_u = ~np.isfinite(a[:, 2]) if voltage_source == "measurement" else np.zeros(len(rows), bool)
    if np.any(bad_u):
        assumed.append(f"{int(np.sum(bad_u))} measurement(s) with a non-finite voltage dropped "
                       "(a gap in time: the voltage is held across it, and a gap longer than "
                       "10 sample spacings is not scored for the settle time after it)")
        ns, a = ns[~bad_u], a[~bad_u]
    nonfinite_tip = (a[:, 1] > 0.5) & ~np.isfinite(a[:, 0])
    if np.any(nonfinite_tip):
        assumed.append(f"{int(np.sum(nonfinite_tip))} measurement(s) flagged tip_valid with a "
                       "non-finite tip masked as invalid")
    valid = (a[:, 1] > 0.5) & np.isfinite(a[:, 0])
    n_invalid = int(np.sum(~valid))
    if int(np.sum(valid)) < 2:
        raise EmptyDataError(f"bag {str(p)!r}: only {int(np.sum(valid))} measurement(s) with a valid tip "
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
    for c in cuts:
        assumed.append(c["text"])
    meta = {"source": str(p), "format": "rosbag2", "measurement_topic": measurement_topic,
            "voltage_source": voltage_source, "time_source": time_source, "t0_stamp_s": t0,
            "invalid_tip": n_invalid, "topics": topics,
            "disturbance_messages": len(dists), "assumed": assumed,
            "cut": [{k: v for k, v in c.items()} for c in cuts]}
    return Dataset(t_s=t, voltage_v=v, tip_m=a[:, 0], current_a=current, name=label, role=role, meta=meta,
                   valid=valid, known_inputs=known)


def cut_text(ds: Dataset) -> str:
    """What was cut off the bag a dataset was read from ("" when nothing was)."""
    return "; ".join(c.get("text", "") for c in ds.meta.get("cut", []) or [])


def _storage_files(p: Path):
    """``(storage_id, files, metadata or None, notes)`` of a bag folder or storage file."""
    import yaml

    if p.is_file():
        return ("sqlite3" if p.suffix.lower() == ".db3" else "mcap"), [p], None, []
    meta_file = p / "metadata.yaml"
    if meta_file.is_file():
        try:
            info = (yaml.safe_load(meta_file.read_text()) or {})["rosbag2_bagfile_information"]
            storage = str(info.get("storage_identifier", "mcap"))
            rel = [str(f) for f in info.get("relative_file_paths", [])]
        except Exception as exc:
            raise CorruptDataError(f"bag {str(p)!r} cannot be opened: its metadata.yaml cannot be read "
                                   f"({type(exc).__name__}: {exc}); allowed: rosbag2's metadata.yaml, "
                                   "or none (a cut bag)") from exc
        if info.get("compression_mode") or storage != "mcap":
            return storage, [], info, []
        files = [p / f for f in rel]
        missing = [f.name for f in files if not f.is_file()]
        files = [f for f in files if f.is_file()]
        if not files:
            raise CorruptDataError(f"bag {str(p)!r}: none of the files its metadata.yaml lists "
                                   f"({rel}) exists")
        notes = [f"{p.name}: file(s) {missing} listed in metadata.yaml are missing"] if missing else []
        return "mcap", files, info, notes
    def order(f: Path):                       # ros2 bag splits: <name>_0.mcap, _1, ..., _10
        stem, _, k = f.stem.rpartition("_")
        return (stem, int(k)) if k.isdigit() else (f.stem, -1)

    mcaps = sorted(p.glob("*.mcap"), key=order)
    own = [f for f in mcaps if f.stem == p.name or f.stem.startswith(p.name + "_")]
    files = own or mcaps
    if not files:
        if list(p.glob("*.db3")):
            raise CorruptDataError(f"bag {str(p)!r}: a sqlite3 bag without metadata.yaml is not read; "
                                   "allowed: an MCAP bag (with or without metadata.yaml) or a complete "
                                   "sqlite3 bag")
        raise CorruptDataError(f"bag {str(p)!r} is a folder with neither metadata.yaml nor an .mcap file; "
                               "allowed: a rosbag2 bag folder, .mcap, .db3, CSV or .mat")
    return "mcap", files, None, [f"{p.name}: no metadata.yaml (the recording was not closed)"]


def _read_topics(p: Path, wanted):
    """``(topics present, {topic: (msgtype, definition, recorded hash, [(log_ns, raw)])}, notes,
    cuts)`` for the wanted topics that the bag holds."""
    from .mcap_scan import scan_mcap

    storage, files, info, notes = _storage_files(p)
    hashes = {}
    for t in (info or {}).get("topics_with_message_count", []) or []:
        tm = t.get("topic_metadata", {}) if isinstance(t, dict) else {}
        if tm.get("name"):
            hashes[tm["name"]] = str(tm.get("type_description_hash", "") or "")
    if storage != "mcap":
        return _read_topics_rosbags(p, wanted)
    out: dict = {}
    found: set = set()
    cuts = []
    for f in files:
        scan = scan_mcap(f, topics=wanted)
        for cid, ch in scan.channels.items():
            found.add(ch.topic)
            if ch.topic not in wanted:
                continue
            recorded = hashes.get(ch.topic) or ch.metadata.get("topic_type_hash", "")
            entry = out.setdefault(ch.topic, (ch.msgtype, ch.definition, recorded, []))
            if entry[0] != ch.msgtype:
                raise CorruptDataError(f"bag {str(p)!r}: topic {ch.topic!r} holds two types, "
                                       f"{entry[0]} and {ch.msgtype}; one type per topic is allowed")
            entry[3].extend(scan.messages.get(cid, []))
        if scan.cut:
            last = scan.last_log_time_ns()
            text = scan.cut_text()
            if info is None:
                text = f"bag cut: {text}; no metadata.yaml"
            else:
                text = f"bag cut: {text}"
            cuts.append(dict(scan.cut, file=str(f), chunks=scan.chunks, text=text,
                             last_log_time_ns=last))
    for _t, (_m, _d, _h, msgs) in out.items():
        msgs.sort(key=lambda m: m[0])         # log-time order across chunks and files (stable)
    return found, out, notes, cuts


def _read_topics_rosbags(p: Path, wanted):
    """The same from rosbags' reader (sqlite3 bags, compressed bags)."""
    from rosbags.rosbag2 import Reader

    try:
        reader = Reader(p)
        reader.open()
    except Exception as exc:  # rosbags raises ReaderError, FileNotFoundError, yaml errors, ...
        raise CorruptDataError(f"bag {str(p)!r} cannot be opened as a rosbag2 bag (MCAP or sqlite3): "
                               f"{type(exc).__name__}: {exc}") from exc
    out: dict = {}
    try:
        conns = list(reader.connections)
        found = {c.topic for c in conns}
        use = [c for c in conns if c.topic in wanted]
        for c in use:
            text = getattr(getattr(c, "msgdef", None), "data", "") or ""
            out.setdefault(c.topic, (c.msgtype, text, str(c.digest or ""), []))
        try:
            for conn, log_ns, raw in reader.messages(connections=use):
                out[conn.topic][3].append((int(log_ns), bytes(raw)))
        except Exception as exc:
            raise CorruptDataError(f"bag {str(p)!r}: messages cannot be read (truncated or corrupt "
                                   f"bag): {type(exc).__name__}: {exc}") from exc
    finally:
        reader.close()
    return found, out, [], []


#: The fields the reader takes from each type (a definition without them cannot be used).
NEEDED_FIELDS = {MEASUREMENT_TYPE: ("header", "tip_m", "tip_valid", "voltage_v", "current_a",
                                   "current_valid"),
                 COMMAND_TYPE: ("header", "voltage_v"),
                 DISTURBANCE_TYPE: ("header", "d_u_nm", "d_a_v")}


def _definitions(msgtype: str, text: str) -> dict:
    """rosbags field definitions of a ros2msg schema: the main type and its hasel_interfaces parts."""
    from rosbags.typesys import get_types_from_msg

    types = {}
    parts = text.split("\n" + "=" * 80 + "\n") if text else []
    for k, part in enumerate(parts):
        if k == 0:
            types.update(get_types_from_msg(_first_definition(part), msgtype))
            continue
        head, _, body = part.partition("\n")
        sub = head.removeprefix("MSG: ").strip()
        if sub.startswith("hasel_interfaces/"):
            full = sub if "/msg/" in sub else sub.replace("/", "/msg/", 1)
            types.update(get_types_from_msg(body, full))
    return types


def decoder(path, topic: str, msgtype: str, definition: str, recorded_hash: str):
    """The typestore to decode ``topic`` with, and a note ("" when nothing needs saying).

    The bytes were serialised with the publisher's definition, whose RIHS01 hash is the one
    recorded with the topic (``metadata.yaml`` or the MCAP channel's ``topic_type_hash``).
    The definition stored in the bag is the recorder's and may differ. So: the definition
    (the bag's first, then this package's) whose hash equals the recorded hash decodes the
    topic; with no recorded hash, the bag's definition (else this package's). When neither
    matches the recorded hash, or the chosen definition lacks a field the reader needs,
    :class:`TypeMismatchError`.
    """
    from rosbags.typesys import Stores, get_typestore

    own = typestore()
    own_hash = own.hash_rihs01(msgtype) if msgtype in own.fielddefs else ""
    bag_store, bag_hash, bag_error = None, "", ""
    if definition:
        try:
            bag_store = get_typestore(Stores.ROS2_JAZZY)
            bag_store.register(_definitions(msgtype, definition))
            bag_hash = bag_store.hash_rihs01(msgtype)
        except Exception as exc:
            bag_store, bag_error = None, f"{type(exc).__name__}: {exc}"
    short = msgtype.split("/")[-1]
    where = f"bag {str(path)!r}: topic {topic!r} ({msgtype})"
    if recorded_hash:
        if bag_store is not None and bag_hash == recorded_hash:
            store = bag_store
        elif own_hash == recorded_hash:
            store = own
        else:
            stored = (f"the definition stored in the bag hashes to {bag_hash}" if bag_store is not None
                      else "the bag stores no usable definition" + (f" ({bag_error})" if bag_error else ""))
            raise TypeMismatchError(
                f"{where} was recorded with type hash {recorded_hash}, but {stored} and this "
                f"package's {short}.msg hashes to {own_hash or 'nothing (unknown type)'}: it was "
                f"published with another definition of {short}, so its bytes cannot be decoded "
                f"safely. Allowed: a bag whose recorded hash matches its stored definition or this "
                f"package's; record again with the same hasel_interfaces, or give the .msg it was "
                f"recorded with (HASEL_INTERFACES_MSG_DIR)", topic=topic, msgtype=msgtype,
                recorded_hash=recorded_hash)
    elif bag_store is not None:
        store = bag_store
    elif msgtype in own.fielddefs:
        store = own
    else:
        raise TypeMismatchError(f"{where}: the bag stores no usable definition of {msgtype} and this "
                                "package has none; allowed: the graph's hasel_interfaces types",
                                topic=topic, msgtype=msgtype)
    fields = [f[0] for f in store.fielddefs[msgtype][1]]
    missing = [f for f in NEEDED_FIELDS.get(msgtype, ()) if f not in fields]
    if missing:
        raise TypeMismatchError(f"{where}: its definition has no field(s) {missing} (it has {fields}); "
                                f"the reader needs {list(NEEDED_FIELDS[msgtype])}. Allowed: {short} as "
                                "defined in hasel_interfaces", topic=topic, msgtype=msgtype,
                                recorded_hash=recorded_hash)
    used_hash = store.hash_rihs01(msgtype)
    if own_hash and used_hash != own_hash:
        return store, (f"{topic}: recorded with another definition of {short} (hash {used_hash[:15]}..., "
                       f"this package's {own_hash[:15]}...); decoded with the recorded definition")
    return store, ""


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
