"""Measured records for the diagnosis: a thin view of hasel_identification's one data reader.

Every format, option and check is hasel_identification's (``io.load_records``):
bags (folder, ``.mcap``, ``.db3``), CSV/text (``#`` comments, ``,`` ``;`` tab or
space delimiters), ``.mat``, paired single-column files with ``--rate``, and
``.npz`` with arrays ``t_s, voltage_v, tip_m`` (optionally ``valid``). The same
``--columns``/``--scale`` options (:func:`add_input_arguments`), the same unit
limits (tip <= 0.2 m, 50 V <= peak |U| <= 50 kV) and ONE error type:
:class:`DataError` here *is* ``hasel_identification.errors.DataError``.

A :class:`Record` is uniform (the residual analyses need it): a non-uniform
recording is resampled gap-aware, so samples in gaps or next to invalid ones are
masked (``valid`` False, tip NaN), never interpolated. Known inputs (the sim's
disturbance) are replayed or excluded as the options say; the record keeps the
:class:`~hasel_identification.Dataset` in ``dataset``.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hasel_identification.dataset import Dataset
from hasel_identification.errors import DataError
from hasel_identification.io import add_input_arguments, load_records

MIN_SAMPLES = 50

__all__ = ["DataError", "Record", "load_record", "records_from_args", "add_input_arguments",
           "load_records", "MIN_SAMPLES"]


@dataclass
class Record:
    """One measured record, uniformly sampled.

    Attributes
    ----------
    t_s : (N,) time, s, uniform spacing, from 0
    voltage_v : (N,) applied voltage, V, held until the next sample
    tip_m : (N,) measured tip position, m (NaN where not ``valid``)
    name : str
    valid : (N,) bool, False where the tip is not a measurement (never score these)
    dataset : the hasel_identification Dataset (known inputs, hygiene, meta)
    """

    t_s: np.ndarray
    voltage_v: np.ndarray
    tip_m: np.ndarray
    name: str = "record"
    valid: np.ndarray | None = None
    dataset: Dataset | None = field(default=None, repr=False)
    unit_check: bool = True

    def __post_init__(self):
        t = np.asarray(self.t_s, float)
        if t.ndim != 1 or t.size < MIN_SAMPLES:
            raise DataError(f"{self.name}: a record needs >= {MIN_SAMPLES} samples of 1-D data, "
                            f"got shape {t.shape}")
        ds = self.dataset
        if ds is None or ds.n_samples != t.size:
            ds = Dataset(t_s=t, voltage_v=self.voltage_v, tip_m=self.tip_m, name=self.name,
                         valid=self.valid)
        dt = np.diff(ds.t_s)
        if np.ptp(dt) > 0.01 * dt.mean():
            raise DataError(f"{self.name}: samples are not uniform (spacing {dt.min():.3g} to "
                            f"{dt.max():.3g} s); resample first (load_record does, gap-aware)")
        if self.unit_check:
            ds.check_units()
        self.dataset = ds
        self.t_s = ds.t_s - ds.t_s[0]
        self.voltage_v, self.tip_m, self.valid = ds.voltage_v, ds.tip_m, ds.valid

    @property
    def dt_s(self) -> float:
        return float(np.mean(np.diff(self.t_s)))

    @property
    def scored(self) -> np.ndarray:
        """Samples to score: valid, not just after a gap or excluded window (Dataset.scored)."""
        assert self.dataset is not None      # __post_init__ fills it
        return self.dataset.scored

    def segment(self, t0_s: float, t1_s: float, name: str | None = None) -> Record:
        k = (self.t_s >= t0_s) & (self.t_s < t1_s)
        assert self.valid is not None        # __post_init__ fills it
        return Record(self.t_s[k], self.voltage_v[k], self.tip_m[k], name or self.name,
                      valid=self.valid[k], unit_check=self.unit_check)

    def save_csv(self, path) -> None:
        assert self.valid is not None        # __post_init__ fills it
        tip = np.where(self.valid, self.tip_m, np.nan)
        np.savetxt(path, np.column_stack([self.t_s, self.voltage_v, tip]), delimiter=",",
                   header="t_s,voltage_v,tip_m", comments="", fmt="%.10g")


def _default_args(**overrides) -> argparse.Namespace:
    ap = add_input_arguments(argparse.ArgumentParser(add_help=False))
    args = ap.parse_args([])
    for k, v in overrides.items():
        setattr(args, k, v)
    return args


def _record(ds: Dataset, unit_check: bool) -> Record:
    if not ds.is_uniform:
        ds = ds.resample()
    return Record(ds.t_s, ds.voltage_v, ds.tip_m, name=ds.name, valid=ds.valid, dataset=ds,
                  unit_check=unit_check)


def records_from_args(paths, args, role: str = "estimation") -> list:
    """Records for ``paths`` read with the shared options (``add_input_arguments``)."""
    check = not getattr(args, "no_unit_check", False)
    return [_record(ds, check) for ds in load_records(list(paths), args, role)]


def load_record(path, args: argparse.Namespace | None = None, **options) -> Record:
    """Read one recording (any format hasel_identification reads, or ``.npz``).

    ``args``: parsed shared options (``add_input_arguments``); ``options``
    override single ones (e.g. ``scale='tip_m=1e-3'``).
    """
    args = _default_args(**options) if args is None else args
    p = Path(str(path))
    if p.suffix == ".npz":
        if not p.exists():
            raise DataError(f"data file {str(p)!r} does not exist")
        with np.load(p) as z:
            missing = {"t_s", "voltage_v", "tip_m"} - set(z.files)
            if missing:
                raise DataError(f"{p}: lacks arrays {sorted(missing)}")
            ds = Dataset(t_s=z["t_s"], voltage_v=z["voltage_v"], tip_m=z["tip_m"], name=p.stem,
                         valid=z["valid"] if "valid" in z.files else None)
        return _record(ds, not getattr(args, "no_unit_check", False))
    return records_from_args([path], args)[0]
