"""CSV / text files: an optional header line with column names, then one sample per line.

The delimiter (comma, semicolon, tab or whitespace) is detected from the first
line; ``#`` lines are comments. Column names follow
:mod:`hasel_identification.io.columns`. A file without a header names its
columns ``0``, ``1``, ... A file without a time column needs an explicit sample
rate (``rate_hz``): t = k / rate_hz. :func:`read_paired` reads one channel per
single-column file (e.g. positions in one file, voltages in another).
"""
from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..dataset import Dataset
from ..errors import CorruptDataError, EmptyDataError, MissingChannelError
from .columns import CHANNELS, REQUIRED, resolve


def read_csv(path, columns: Mapping[str, str] | None = None, scale: Mapping[str, float] | None = None,
             name: str | None = None, role: str = "estimation", rate_hz: float | None = None,
             nan_tip: str = "error") -> Dataset:
    """Load a CSV file into a :class:`Dataset`.

    Parameters
    ----------
    path : str or Path
    columns : dict, optional
        ``{channel: header name}`` for channels whose header differs from the
        default (``t_s``, ``voltage_v``, ``tip_m``, ``current_a``).
    scale : dict, optional
        ``{channel: factor}`` to reach SI units (e.g. ``{'tip_m': 1e-3}`` for mm).
    name, role : str
        Passed to :class:`Dataset` (default name: the file name).
    rate_hz : float, optional
        Sample rate of a file without a time column (t = k / rate_hz, from 0 s).
        Refused when the file has a time column (one source of time).
    nan_tip : {'error', 'mask'}
        A NaN/empty tip field: an error that says where (default), or a masked,
        invalid sample (``Dataset.valid``; a laser out of range).
    """
    p = Path(path)
    label = name or p.name
    names, factors = resolve(columns, scale)
    header, data = read_table(p)
    if nan_tip not in ("error", "mask"):
        raise CorruptDataError(f"nan_tip must be 'error' or 'mask', got {nan_tip!r}")
    cols = {}
    assumed = []
    if names["t_s"] not in header:
        if rate_hz is None:
            raise MissingChannelError(
                f"CSV file {str(p)!r} has no column {names['t_s']!r} for t_s (time); "
                f"columns present: {header}. Name it (--columns t_s=<header name>) "
                "or give the sample rate (--rate HZ)",
                missing=names["t_s"], available=header)
        names.pop("t_s")
    elif rate_hz is not None:
        raise CorruptDataError(f"CSV file {str(p)!r} has a time column {names['t_s']!r} and a sample "
                               f"rate was given too ({rate_hz} Hz); give only one")
    for ch, col in names.items():
        if col in header:
            cols[ch] = header.index(col)
        elif ch in REQUIRED:
            raise MissingChannelError(
                f"CSV file {str(p)!r} has no column {col!r} for {ch}; columns present: {header}. "
                f"Name the column with the mapping, e.g. columns={{'{ch}': '<header name>'}} "
                f"(CLI: --columns {ch}=<header name>)", missing=col, available=header)
    ch = {c: data[:, j] * factors[c] for c, j in cols.items()}
    if "t_s" not in ch:
        ch["t_s"] = _rate_time(data.shape[0], rate_hz, p)
        assert rate_hz is not None          # no time column: refused above without a rate
        assumed.append(f"no time column: t = k / {float(rate_hz):g} Hz from 0 s")
    valid = None
    if nan_tip == "mask":
        valid = np.isfinite(ch["tip_m"])
        if not np.all(valid):
            assumed.append(f"{int(np.sum(~valid))} NaN tip sample(s) masked as invalid")
    meta = {"source": str(p), "format": "csv", "columns": {c: names[c] for c in cols},
            "scale": {c: factors[c] for c in cols}, "assumed": assumed}
    return Dataset(t_s=ch["t_s"], voltage_v=ch["voltage_v"], tip_m=ch["tip_m"],
                   current_a=ch.get("current_a"), name=label, role=role, meta=meta, valid=valid)


def read_paired(files: Mapping[str, str], rate_hz: float | None,
                scale: Mapping[str, float] | None = None, name: str | None = None,
                role: str = "estimation", nan_tip: str = "error") -> Dataset:
    """One channel per single-column text file, e.g. ``{'tip_m': 'x_mm.txt', 'voltage_v': 'u.txt'}``.

    The files hold no time: ``rate_hz`` must be given (t = k / rate_hz from 0 s).
    Every file needs the same number of samples. ``scale`` converts to SI units
    (e.g. ``{'tip_m': 1e-3}`` for mm). ``meta['assumed']`` lists what was assumed.
    """
    names, factors = resolve(None, scale)
    files = dict(files)
    for c in files:
        if c not in CHANNELS or c == "t_s":
            raise CorruptDataError(f"paired files: unknown channel {c!r}; allowed: "
                                   f"{[c for c in CHANNELS if c != 't_s']}")
    missing = [c for c in ("voltage_v", "tip_m") if c not in files]
    if missing:
        raise MissingChannelError(f"paired files need a file for {missing} (given: {sorted(files)}); "
                                  "e.g. tip_m=position.txt,voltage_v=voltage.txt",
                                  missing=missing[0], available=sorted(files))
    if rate_hz is None:
        raise MissingChannelError("paired single-column files hold no time: give the sample rate "
                                  "(rate_hz, CLI --rate HZ)", missing="t_s", available=sorted(files))
    ch = {}
    for c, f in files.items():
        header, data = read_table(Path(f))
        if data.shape[1] != 1:
            raise CorruptDataError(f"paired file {str(f)!r} for {c} has {data.shape[1]} columns "
                                   f"({header}); one column per file is expected")
        ch[c] = data[:, 0] * factors[c]
    sizes = {c: v.size for c, v in ch.items()}
    if len(set(sizes.values())) != 1:
        raise CorruptDataError(f"paired files differ in length: {sizes} samples; every channel needs "
                               "one sample per time")
    n = next(iter(sizes.values()))
    assumed = [f"no time column: t = k / {float(rate_hz):g} Hz from 0 s ({n} samples, "
               f"{(n - 1) / float(rate_hz):g} s)"]
    assumed += [f"{c} from {files[c]} times {factors[c]:g}" for c in sorted(files)]
    valid = None
    if nan_tip == "mask":
        valid = np.isfinite(ch["tip_m"])
        if not np.all(valid):
            assumed.append(f"{int(np.sum(~valid))} NaN tip sample(s) masked as invalid")
    meta = {"source": {c: str(f) for c, f in files.items()}, "format": "paired text files",
            "scale": {c: factors[c] for c in files}, "rate_hz": float(rate_hz), "assumed": assumed}
    label = name or Path(files["tip_m"]).stem
    return Dataset(t_s=_rate_time(n, rate_hz, files["tip_m"]), voltage_v=ch["voltage_v"],
                   tip_m=ch["tip_m"], current_a=ch.get("current_a"), name=label, role=role,
                   meta=meta, valid=valid)


def read_table(p: Path):
    """``(header, data)`` of a delimited text file; header ``['0', '1', ...]`` when it has none."""
    p = Path(p)
    if not p.is_file():
        raise CorruptDataError(f"CSV file {str(p)!r} does not exist")
    text = p.read_text(errors="replace")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise EmptyDataError(f"CSV file {str(p)!r} is empty")
    delim = _delimiter(lines[0])

    def split(ln):
        return ln.split() if delim is None else next(csv.reader([ln], delimiter=delim))

    first = [h.strip().strip('"').strip("'") for h in split(lines[0])]
    if all(_is_number(f) for f in first):
        header = [str(j) for j in range(len(first))]
        body = lines
    else:
        header = first
        body = lines[1:]
    if not body:
        raise EmptyDataError(f"CSV file {str(p)!r} has a header but no samples")
    data = np.full((len(body), len(header)), np.nan)
    for i, ln in enumerate(body):
        fields = split(ln)
        if len(fields) != len(header):
            raise CorruptDataError(f"CSV file {str(p)!r}: data line {i + 1} has {len(fields)} fields, "
                                   f"the header has {len(header)}")
        for j, f in enumerate(fields):
            f = f.strip()
            if f.lower() in ("", "nan", "na", "null"):
                continue  # NaN: reported with its place by Dataset
            try:
                data[i, j] = float(f)
            except ValueError as exc:
                raise CorruptDataError(f"CSV file {str(p)!r}: data line {i + 1}, column "
                                       f"{header[j]!r}: {f!r} is not a number") from exc
    return header, data


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return text.lower() in ("nan", "na", "null")
    return True


def _rate_time(n: int, rate_hz, where) -> np.ndarray:
    try:
        r = float(rate_hz)
    except (TypeError, ValueError) as exc:
        raise CorruptDataError(f"{where}: sample rate must be a number of Hz, got {rate_hz!r}") from exc
    if not (np.isfinite(r) and r > 0):
        raise CorruptDataError(f"{where}: sample rate must be a positive number of Hz, got {rate_hz!r}")
    return np.arange(n) / r


def write_csv(path, dataset: Dataset) -> Path:
    """Write a dataset with the default column names (SI units)."""
    cols = ["t_s", "voltage_v", "tip_m"] + (["current_a"] if dataset.current_a is not None else [])
    arr = np.column_stack([getattr(dataset, c) for c in cols])
    np.savetxt(path, arr, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
    return Path(path)


def _delimiter(header: str):
    for d in (",", ";", "\t"):
        if d in header:
            return d
    return None
