"""An archive of records: a folder of bags/CSV/.mat, or a manifest YAML with metadata.

A folder is scanned (not recursively into bags): every ``.csv``/``.txt``/``.tsv``,
``.mat``, ``.mcap``, ``.db3`` file and every rosbag2 folder (one with a
``metadata.yaml``, or a cut one without it that holds only its own ``.mcap`` files) is one
record. Sub-folders that are not bags are scanned too,
and their name becomes the record's actuator id when the file gives none.

A manifest (docs/batch.md)::

    defaults:            # optional, applied to every record
      family: curling
    records:
      - path: unit_a/2026-03-01_steps.csv     # relative to the manifest's folder
        actuator: A
        date: 2026-03-01
        family: curling
        name: a-steps-0301                    # optional, default: the file's stem
        validate: [unit_a/2026-03-01_chirp.csv]   # optional validation records
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import hashlib
from pathlib import Path

import yaml

RECORD_SUFFIXES = (".csv", ".txt", ".tsv", ".mat", ".mcap", ".db3", ".npz")
MANIFEST_KEYS = {"path", "actuator", "date", "family", "name", "validate"}


class ArchiveError(ValueError):
    """The archive or its manifest cannot be read as given (the message says what is allowed)."""


@dataclasses.dataclass(frozen=True)
class RecordEntry:
    """One record of the archive and its metadata.

    Attributes
    ----------
    name : str
        Unique name in the archive (the table's key).
    path : Path
        The record (file or bag folder).
    actuator, date, family : str
        Metadata ("" when not given). ``date`` is ISO ``YYYY-MM-DD`` when known.
    validate : tuple of Path
        Validation records of the same run (diagnosis/identification score on them).
    """

    name: str
    path: Path
    actuator: str = ""
    date: str = ""
    family: str = ""
    validate: tuple = ()

    @property
    def files(self) -> tuple:
        return (self.path, *self.validate)


def is_bag_folder(p: Path) -> bool:
    """A rosbag2 folder: with a ``metadata.yaml``, or -- a bag cut off by a kill or a full disk,
    which has none -- holding only its own MCAP files (``<folder>.mcap``, ``<folder>_<k>.mcap``)."""
    if not p.is_dir():
        return False
    if (p / "metadata.yaml").is_file():
        return True
    files = [f for f in p.iterdir() if not f.name.startswith(".") and f.name != "metadata.yaml.tmp"]
    return bool(files) and all(f.is_file() and f.suffix.lower() == ".mcap"
                               and (f.stem == p.name or f.stem.startswith(p.name + "_")) for f in files)


def _date_from_name(stem: str) -> str:
    """An ISO date at the start of a file name (2026-03-01_x, 20260301-x), else ""."""
    for text, fmt in ((stem[:10], "%Y-%m-%d"), (stem[:8], "%Y%m%d")):
        try:
            return _dt.datetime.strptime(text, fmt).date().isoformat()
        except ValueError:
            continue
    return ""


def scan_folder(root) -> list[RecordEntry]:
    """The records of a folder (see the module docstring), sorted by path."""
    root = Path(root)
    if not root.is_dir():
        raise ArchiveError(f"archive folder {str(root)!r} does not exist")
    found = []

    def walk(d: Path):
        for p in sorted(d.iterdir()):
            if p.name.startswith("."):
                continue
            if is_bag_folder(p):
                found.append(p)
            elif p.is_dir():
                walk(p)
            elif p.suffix.lower() in RECORD_SUFFIXES:
                found.append(p)

    walk(root)
    entries = []
    for p in found:
        rel = p.relative_to(root)
        actuator = rel.parts[0] if len(rel.parts) > 1 else ""
        entries.append(RecordEntry(name=str(rel.with_suffix("")) if p.is_file() else str(rel), path=p,
                                   actuator=actuator, date=_date_from_name(p.stem)))
    return _unique(entries, f"folder {root}")


def read_manifest(path) -> list[RecordEntry]:
    """The records a manifest YAML lists (see the module docstring)."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ArchiveError(f"manifest {str(path)!r} cannot be read: {exc}") from exc
    if isinstance(data, list):
        data = {"records": data}
    if not isinstance(data, dict) or not isinstance(data.get("records"), list):
        raise ArchiveError(f"manifest {str(path)!r} must hold a mapping with a list 'records' "
                           "(each with path, actuator, date, family)")
    defaults = data.get("defaults") or {}
    if not isinstance(defaults, dict) or set(defaults) - (MANIFEST_KEYS - {"path", "name"}):
        raise ArchiveError(f"manifest {str(path)!r}: 'defaults' may set actuator, date, family, validate; "
                           f"got {defaults!r}")
    base = path.parent
    entries = []
    for i, raw in enumerate(data["records"]):
        if isinstance(raw, str):
            raw = {"path": raw}
        if not isinstance(raw, dict) or "path" not in raw:
            raise ArchiveError(f"manifest {str(path)!r}: record {i} needs at least 'path', got {raw!r}")
        unknown = set(raw) - MANIFEST_KEYS
        if unknown:
            raise ArchiveError(f"manifest {str(path)!r}: record {i} has unknown keys {sorted(unknown)}; "
                               f"allowed: {sorted(MANIFEST_KEYS)}")
        r = {**defaults, **raw}
        p = (base / str(r["path"])).resolve()
        date = r.get("date", "")
        if isinstance(date, (_dt.date, _dt.datetime)):
            date = date.isoformat()[:10]
        elif date:
            try:
                date = _dt.date.fromisoformat(str(date)).isoformat()
            except ValueError as exc:
                raise ArchiveError(f"manifest {str(path)!r}: record {i} date {date!r} is not "
                                   "YYYY-MM-DD") from exc
        val = r.get("validate") or []
        if isinstance(val, str):
            val = [val]
        entries.append(RecordEntry(
            name=str(r.get("name") or _default_name(Path(str(r["path"])))), path=p,
            actuator=str(r.get("actuator", "") or ""), date=str(date or ""),
            family=str(r.get("family", "") or ""), validate=tuple((base / str(v)).resolve() for v in val)))
    return _unique(entries, f"manifest {path}")


def _default_name(rel: Path) -> str:
    """A manifest path relative to its folder without suffix; an absolute one's stem."""
    return rel.name if rel.is_absolute() and not rel.suffix else (
        rel.stem if rel.is_absolute() else str(rel.with_suffix("")))


def load_archive(path) -> list[RecordEntry]:
    """A folder (scanned) or a manifest ``.yaml``/``.yml`` (read)."""
    p = Path(path)
    if p.is_file() and p.suffix.lower() in (".yaml", ".yml"):
        return read_manifest(p)
    if p.is_dir():
        return scan_folder(p)
    raise ArchiveError(f"archive {str(p)!r} is neither a folder nor a manifest .yaml/.yml file")


def _unique(entries, where):
    seen = {}
    for e in entries:
        if e.name in seen:
            raise ArchiveError(f"{where}: two records named {e.name!r} ({seen[e.name]} and {e.path}); "
                               "give them distinct names")
        seen[e.name] = e.path
    return entries


def content_hash(paths) -> str:
    """sha256 over the bytes of the given files (bag folders: every file in them, by relative path).

    A path that does not exist hashes as "missing" (its task fails and says so).
    """
    h = hashlib.sha256()
    for p in paths:
        p = Path(p)
        files = sorted(f for f in p.rglob("*") if f.is_file()) if p.is_dir() else [p]
        h.update(b"record\0")
        for f in files:
            h.update((str(f.relative_to(p)) if p.is_dir() else "").encode() + b"\0")
            if not f.exists():
                h.update(b"missing\0")
                continue
            with open(f, "rb") as fh:
                for block in iter(functools.partial(fh.read, 1 << 20), b""):
                    h.update(block)
            h.update(b"\0")
    return h.hexdigest()
