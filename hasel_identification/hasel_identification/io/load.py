"""Load any supported recording by its file type."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from ..dataset import Dataset
from ..errors import CorruptDataError
from .bag import read_bag
from .columns import CHANNELS
from .csv_file import read_csv, read_paired
from .matfile import read_mat


def paired_spec(source) -> dict | None:
    """``{'tip_m': 'x.txt', 'voltage_v': 'u.txt'}`` from a mapping or ``"tip_m=x.txt,voltage_v=u.txt"``.

    None when ``source`` is a plain path (a string naming channels only when it
    does not exist as a file).
    """
    if isinstance(source, Mapping):
        return {str(k): str(v) for k, v in source.items()}
    text = str(source)
    if Path(text).exists() or "=" not in text:
        return None
    out = {}
    for part in (x.strip() for x in text.split(",")):
        if not part:
            continue
        k, _, v = part.partition("=")
        if k.strip() not in CHANNELS or not v.strip():
            return None
        out[k.strip()] = v.strip()
    return out or None


def load(path, columns: Mapping[str, str] | None = None, scale: Mapping[str, float] | None = None,
         name: str | None = None, role: str = "estimation", rate_hz: float | None = None,
         nan_tip: str = "error", **bag_options) -> Dataset:
    """Load a bag (folder with ``metadata.yaml``, ``.mcap``, ``.db3``), ``.csv``/``.txt``, ``.mat``,
    or paired single-column files (``{'tip_m': path, 'voltage_v': path}`` or
    ``"tip_m=path,voltage_v=path"``).

    ``columns``/``scale`` apply to CSV and .mat (see
    :mod:`hasel_identification.io.columns`; ``scale`` to bags and paired files
    too); ``rate_hz`` to text files without a time column; ``bag_options`` go to
    :func:`~hasel_identification.io.bag.read_bag`.
    """
    pairs = paired_spec(path)
    if pairs is not None:
        return read_paired(pairs, rate_hz, scale=scale, name=name, role=role, nan_tip=nan_tip)
    p = Path(path)
    if p.is_dir() or p.suffix.lower() in (".mcap", ".db3"):
        ds = read_bag(p, name=name, role=role, **bag_options)
        if scale:
            from .columns import resolve
            _n, f = resolve(None, scale)
            ds = ds.replace(t_s=ds.t_s * f["t_s"], voltage_v=ds.voltage_v * f["voltage_v"],
                            tip_m=ds.tip_m * f["tip_m"],
                            current_a=None if ds.current_a is None else ds.current_a * f["current_a"])
        return ds
    suffix = p.suffix.lower()
    if suffix in (".csv", ".txt", ".tsv", ".dat"):
        return read_csv(p, columns=columns, scale=scale, name=name, role=role, rate_hz=rate_hz,
                        nan_tip=nan_tip)
    if suffix == ".mat":
        return read_mat(p, variables=columns, scale=scale, name=name, role=role)
    if not p.exists():
        raise CorruptDataError(f"data file {str(p)!r} does not exist")
    raise CorruptDataError(f"data file {str(p)!r}: unknown type {suffix!r}; allowed: a rosbag2 folder, "
                           ".mcap, .db3, .csv/.txt/.tsv/.dat, .mat, or paired single-column files "
                           "tip_m=FILE,voltage_v=FILE")
