"""Load any supported recording by its file type."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from ..dataset import Dataset
from ..errors import CorruptDataError
from .bag import read_bag
from .csv_file import read_csv
from .matfile import read_mat


def load(path, columns: Mapping[str, str] | None = None, scale: Mapping[str, float] | None = None,
         name: str | None = None, role: str = "estimation", **bag_options) -> Dataset:
    """Load a bag (folder with ``metadata.yaml``, ``.mcap``, ``.db3``), ``.csv`` or ``.mat``.

    ``columns``/``scale`` apply to CSV and .mat (see
    :mod:`hasel_identification.io.columns`); ``bag_options`` go to
    :func:`~hasel_identification.io.bag.read_bag`.
    """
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
    if suffix in (".csv", ".txt", ".tsv"):
        return read_csv(p, columns=columns, scale=scale, name=name, role=role)
    if suffix == ".mat":
        return read_mat(p, variables=columns, scale=scale, name=name, role=role)
    if not p.exists():
        raise CorruptDataError(f"data file {str(p)!r} does not exist")
    raise CorruptDataError(f"data file {str(p)!r}: unknown type {suffix!r}; allowed: a rosbag2 folder, "
                           ".mcap, .db3, .csv/.txt/.tsv, .mat")
