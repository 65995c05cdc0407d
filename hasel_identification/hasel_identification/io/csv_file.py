"""CSV / text files: an optional header line with column names, then one sample per line.

The delimiter (comma, semicolon, tab or whitespace) is detected from the first
line; ``#`` lines are comments. Column names follow
:mod:`hasel_identification.io.columns`. A file without a header names its
columns ``0``, ``1``, ... A file without a time column needs an explicit sample
rate (``rate_hz``): t = k / rate_hz. :func:`read_paired` reads one channel per
single-column file (e.g. positions in one file, voltages in another).

Damaged files (docs/identification.md, "Cut and damaged records"):

* a **cut** last line (the file does not end with a newline, and the line has too few
  fields, a field that is not a number, or a last field shorter than every other in its
  column: a writer stopped mid-line) is not read; ``meta['cut']`` and ``meta['assumed']``
  say so. A wrong line anywhere else is an error naming the line;
* **NaN rows**: by default an error naming the channel, the rows and ``--mask-nan``; with
  ``nan_tip='mask'`` a NaN tip is a masked, invalid sample and a row without a time or a
  voltage is dropped (a gap in time, which the dataset holds and masks like any gap).
"""
from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..dataset import Dataset
from ..errors import CorruptDataError, EmptyDataError, MissingChannelError, NaNSampleError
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
    if nan_tip not in ("error", "mask"):
        raise CorruptDataError(f"nan_tip must be 'error' or 'mask', got {nan_tip!r}")
    assumed: list = []
    header, data = read_table(p, notes=assumed)
    cut = [{"file": str(p), "text": a} for a in assumed]
    cols = {}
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
    ch = _nan_rows(ch, nan_tip, p, assumed)
    valid = None
    if nan_tip == "mask":
        valid = np.isfinite(ch["tip_m"])
        if not np.all(valid):
            assumed.append(f"{int(np.sum(~valid))} NaN tip sample(s) masked as invalid")
    meta = {"source": str(p), "format": "csv", "columns": {c: names[c] for c in cols},
            "scale": {c: factors[c] for c in cols}, "assumed": assumed, "cut": cut}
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
    notes: list = []
    for c, f in files.items():
        header, data = read_table(Path(f), notes=notes)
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
    assumed += [f"{c} from {files[c]} times {factors[c]:g}" for c in sorted(files)] + notes
    valid = None
    if nan_tip == "mask":
        valid = np.isfinite(ch["tip_m"])
        if not np.all(valid):
            assumed.append(f"{int(np.sum(~valid))} NaN tip sample(s) masked as invalid")
    meta = {"source": {c: str(f) for c, f in files.items()}, "format": "paired text files",
            "cut": [{"file": "", "text": n} for n in notes],
            "scale": {c: factors[c] for c in files}, "rate_hz": float(rate_hz), "assumed": assumed}
    label = name or Path(files["tip_m"]).stem
    return Dataset(t_s=_rate_time(n, rate_hz, files["tip_m"]), voltage_v=ch["voltage_v"],
                   tip_m=ch["tip_m"], current_a=ch.get("current_a"), name=label, role=role,
                   meta=meta, valid=valid)


def _nan_rows(ch: dict, nan_tip: str, p: Path, assumed: list) -> dict:
    """Refuse NaN samples (default) or drop the rows without a time or voltage (``mask``)."""
    t = ch["t_s"]
    if nan_tip == "error":
        for c in ("t_s", "voltage_v", "tip_m", "current_a"):
            if c not in ch:
                continue
            bad = np.flatnonzero(~np.isfinite(ch[c]))
            if bad.size:
                where = ", ".join(f"#{i} (t={t[i]:.6g} s)" if c != "t_s" else f"#{i}" for i in bad[:5])
                more = f" and {bad.size - 5} more" if bad.size > 5 else ""
                raise NaNSampleError(
                    f"CSV file {str(p)!r}: {c} has {bad.size} NaN/empty sample(s) at {where}{more} "
                    "(#k = data line k + 1). Allowed: finite numbers; or --mask-nan (nan_tip='mask'): "
                    "NaN tips masked as invalid samples, rows without a time or voltage dropped as gaps")
        return ch
    drop = ~np.isfinite(t) | ~np.isfinite(ch["voltage_v"])
    if not np.any(drop):
        return ch
    assumed.append(f"{int(np.sum(drop))} row(s) without a time or a voltage (NaN) dropped: a gap in "
                   "time (the voltage is held across it; a gap longer than 10 spacings is not scored "
                   "for the settle time after it)")
    return {c: v[~drop] for c, v in ch.items()}


def _cut_last_line(p: Path, text: str, lines: list, split, notes: list | None) -> list:
    """Drop a last line that a writer stopped in the middle of (see the module docstring)."""
    if not lines or text.endswith(("\n", "\r")) or len(lines) < 2:
        return lines
    head = split(lines[0])
    last = split(lines[-1])
    reason = ""
    if len(last) != len(head):
        reason = f"it has {len(last)} of {len(head)} fields"
    elif not all(_is_number(f.strip()) for f in last):
        reason = "a field is not a number"
    else:
        prev = [split(ln) for ln in lines[-51:-1]]
        prev = [r for r in prev if len(r) == len(last) and all(_is_number(f.strip()) for f in r)]
        if prev and len(last[-1].strip()) < min(len(r[-1].strip()) for r in prev):
            reason = "its last field is shorter than every other in its column"
    if not reason:
        return lines
    if notes is not None:
        notes.append(f"{p.name}: cut: its last line {lines[-1][:40]!r} ends without a newline and "
                     f"{reason} (the writer was stopped mid-line); it was not read")
    return lines[:-1]


def read_table(p: Path, notes: list | None = None):
    """``(header, data)`` of a delimited text file; header ``['0', '1', ...]`` when it has none.

    A cut last line is dropped; what was dropped is appended to ``notes``.
    """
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

    lines = _cut_last_line(p, text, lines, split, notes)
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
