"""CSV files: one header line with column names, then one sample per line.

The delimiter (comma, semicolon, tab or whitespace) is detected from the header.
Column names follow :mod:`hasel_identification.io.columns`.
"""
from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..dataset import Dataset
from ..errors import CorruptDataError, EmptyDataError, MissingChannelError
from .columns import REQUIRED, resolve


def read_csv(path, columns: Mapping[str, str] | None = None, scale: Mapping[str, float] | None = None,
             name: str | None = None, role: str = "estimation") -> Dataset:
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
    """
    p = Path(path)
    label = name or p.name
    names, factors = resolve(columns, scale)
    if not p.is_file():
        raise CorruptDataError(f"CSV file {str(p)!r} does not exist")
    text = p.read_text(errors="replace")
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise EmptyDataError(f"CSV file {str(p)!r} is empty")
    header_line = lines[0]
    delim = _delimiter(header_line)
    header = [h.strip().strip('"').strip("'") for h in
              (header_line.split() if delim is None else next(csv.reader([header_line], delimiter=delim)))]
    if len(lines) < 2:
        raise EmptyDataError(f"CSV file {str(p)!r} has a header but no samples")
    cols = {}
    for ch, col in names.items():
        if col in header:
            cols[ch] = header.index(col)
        elif ch in REQUIRED:
            raise MissingChannelError(
                f"CSV file {str(p)!r} has no column {col!r} for {ch}; columns present: {header}. "
                f"Name the column with the mapping, e.g. columns={{'{ch}': '<header name>'}} "
                f"(CLI: --columns {ch}=<header name>)", missing=col, available=header)
    data = np.full((len(lines) - 1, len(header)), np.nan)
    for i, ln in enumerate(lines[1:]):
        fields = ln.split() if delim is None else next(csv.reader([ln], delimiter=delim))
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
    ch = {c: data[:, j] * factors[c] for c, j in cols.items()}
    meta = {"source": str(p), "format": "csv", "columns": {c: names[c] for c in cols},
            "scale": {c: factors[c] for c in cols}}
    return Dataset(t_s=ch["t_s"], voltage_v=ch["voltage_v"], tip_m=ch["tip_m"],
                   current_a=ch.get("current_a"), name=label, role=role, meta=meta)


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
