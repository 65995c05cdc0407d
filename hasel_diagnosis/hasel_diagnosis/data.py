"""Measured records for the diagnosis: uniform samples of time, voltage and tip.

Readers: CSV (columns ``t_s, voltage_v, tip_m``), ``.npz`` with those keys, and
rosbag2 bags (a folder, ``.mcap`` or ``.db3``) and MATLAB ``.mat`` files through
hasel_identification's loaders (one reader for every tool), resampled to a uniform
step.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


class DataError(ValueError):
    """A record that cannot be diagnosed (missing, malformed, non-uniform, wrong units)."""


@dataclass
class Record:
    """One measured record, uniformly sampled.

    Attributes
    ----------
    t_s : (N,) time, s, uniform spacing
    voltage_v : (N,) applied (commanded) voltage, V, held until the next sample
    tip_m : (N,) measured tip position, m
    name : str
    """

    t_s: np.ndarray
    voltage_v: np.ndarray
    tip_m: np.ndarray
    name: str = "record"

    def __post_init__(self):
        t = np.asarray(self.t_s, float)
        u = np.asarray(self.voltage_v, float)
        y = np.asarray(self.tip_m, float)
        if t.ndim != 1 or t.size < 50 or u.shape != t.shape or y.shape != t.shape:
            raise DataError(f"{self.name}: t_s, voltage_v and tip_m must be 1-D of equal length "
                            f">= 50, got {t.shape}, {u.shape}, {y.shape}")
        for nm, a in (("t_s", t), ("voltage_v", u), ("tip_m", y)):
            if not np.all(np.isfinite(a)):
                raise DataError(f"{self.name}: {nm} has {int(np.sum(~np.isfinite(a)))} NaN/inf samples")
        dt = np.diff(t)
        if np.any(dt <= 0):
            raise DataError(f"{self.name}: time must increase strictly (first bad index "
                            f"{int(np.argmax(dt <= 0))})")
        if np.ptp(dt) > 0.01 * dt.mean():
            raise DataError(f"{self.name}: samples are not uniform (spacing {dt.min():.3g} to "
                            f"{dt.max():.3g} s); resample first (hasel-identify does)")
        if np.max(np.abs(y)) > 0.5:
            raise DataError(f"{self.name}: tip positions up to {np.max(np.abs(y)):.3g} m look "
                            "like mm or um, not m; convert to metres")
        self.t_s, self.voltage_v, self.tip_m = t - t[0], u, y

    @property
    def dt_s(self) -> float:
        return float(np.mean(np.diff(self.t_s)))

    def segment(self, t0_s: float, t1_s: float, name: str | None = None) -> Record:
        k = (self.t_s >= t0_s) & (self.t_s < t1_s)
        return Record(self.t_s[k], self.voltage_v[k], self.tip_m[k], name or self.name)

    def save_csv(self, path) -> None:
        np.savetxt(path, np.column_stack([self.t_s, self.voltage_v, self.tip_m]), delimiter=",",
                   header="t_s,voltage_v,tip_m", comments="", fmt="%.10g")


def load_record(path) -> Record:
    """Read a CSV, .npz or MCAP bag (a .mcap file or a bag folder)."""
    p = Path(path)
    if not p.exists():
        raise DataError(f"data file {str(p)!r} does not exist")
    if p.is_dir() or p.suffix.lower() in (".mcap", ".db3", ".mat"):
        from hasel_identification.errors import IdentificationError
        from hasel_identification.io.load import load

        try:
            ds = load(p)
            if not ds.is_uniform:
                ds = ds.resample()
        except IdentificationError as exc:
            raise DataError(f"{p}: {exc}") from exc
        return Record(ds.t_s, ds.voltage_v, ds.tip_m, name=ds.name or p.stem)
    if p.suffix == ".npz":
        with np.load(p) as z:
            missing = {"t_s", "voltage_v", "tip_m"} - set(z.files)
            if missing:
                raise DataError(f"{p}: lacks arrays {sorted(missing)}")
            return Record(z["t_s"], z["voltage_v"], z["tip_m"], p.stem)
    if p.suffix in (".csv", ".txt"):
        with open(p) as fh:
            header = fh.readline().strip().split(",")
        cols = [h.strip() for h in header]
        need = ["t_s", "voltage_v", "tip_m"]
        if not all(c in cols for c in need):
            raise DataError(f"{p}: CSV header must name columns {need}, got {cols}")
        try:
            arr = np.loadtxt(p, delimiter=",", skiprows=1, ndmin=2)
        except ValueError as exc:
            raise DataError(f"{p}: not a numeric CSV: {exc}") from exc
        return Record(*(arr[:, cols.index(c)] for c in need), name=p.stem)
    raise DataError(f"{p}: unknown data format {p.suffix!r}; allowed: .csv, .npz, .mcap, .db3, "
                    ".mat or a bag folder")
