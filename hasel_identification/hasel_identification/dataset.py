"""Recorded input/output data of one experiment: :class:`Dataset`.

A dataset holds time (s), the applied voltage (V), the measured tip position
(m) and, optionally, the current (A). It is checked when built (shapes, NaN,
strictly increasing time) and can be resampled to a uniform step, cut to a time
window and split into estimation and validation parts.

Simulations of a dataset always start from the actuator at rest at ``t_s[0]``.
Samples before ``score_from_s`` drive the simulation but are not scored (a
warm-up), which is how a window or a validation part taken from the middle of a
record is compared fairly: the model sees the whole input history.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from .errors import DataError, EmptyDataError, NaNSampleError, NonMonotonicTimeError, UnitError

ROLES = ("estimation", "validation")

#: Plausibility limits of the unit check (SI units).
TIP_LIMIT_M = 0.2          # a HASEL tip beyond 20 cm is not plausible: mm or µm recorded
VOLTAGE_MIN_PEAK_V = 50.0  # a HASEL needs kV: below this the record is kV or the DAQ's 0-10 V
VOLTAGE_MAX_PEAK_V = 50e3  # beyond 50 kV: mV recorded, or a wrong monitor gain
CURRENT_LIMIT_A = 1e6      # the model's current is large (kA), but not beyond this


@dataclasses.dataclass(frozen=True, eq=False)
class Dataset:
    """One experiment: time, applied voltage, measured tip, optional current.

    Parameters
    ----------
    t_s : (N,) array_like
        Sample times, s, strictly increasing (uniform after :meth:`resample`).
    voltage_v : (N,) array_like
        Applied amplifier voltage, V.
    tip_m : (N,) array_like
        Measured tip position, m.
    current_a : (N,) array_like, optional
        Measured current, A.
    name : str
        Label used in reports.
    role : {'estimation', 'validation'}
        What the data is used for.
    score_from_s : float, optional
        Samples before this time drive the simulation but are not scored
        (default: score everything).
    meta : dict
        Free-form provenance (file, topics, dropped samples, ...).

    Raises
    ------
    EmptyDataError, NaNSampleError, NonMonotonicTimeError, DataError
    """

    t_s: np.ndarray
    voltage_v: np.ndarray
    tip_m: np.ndarray
    current_a: np.ndarray | None = None
    name: str = "data"
    role: str = "estimation"
    score_from_s: float | None = None
    meta: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.role not in ROLES:
            raise DataError(f"dataset {self.name!r}: role must be one of {ROLES}, got {self.role!r}")
        t = _as_1d(self.t_s, "t_s", self.name)
        if t.size < 2:
            raise EmptyDataError(f"dataset {self.name!r} has {t.size} sample(s); at least 2 are needed")
        chans = {"t_s": t}
        for ch in ("voltage_v", "tip_m", "current_a"):
            v = getattr(self, ch)
            if v is None:
                continue
            arr = _as_1d(v, ch, self.name)
            if arr.shape != t.shape:
                raise DataError(f"dataset {self.name!r}: {ch} has {arr.size} samples but t_s has "
                                f"{t.size}; every channel needs one sample per time")
            chans[ch] = arr
        for ch, arr in chans.items():
            bad = ~np.isfinite(arr)
            if np.any(bad):
                idx = np.flatnonzero(bad)
                where = ", ".join(f"#{i} (t={t[i]:.6g} s)" if ch != "t_s" else f"#{i}" for i in idx[:5])
                more = f" and {idx.size - 5} more" if idx.size > 5 else ""
                raise NaNSampleError(f"dataset {self.name!r}: {ch} has {idx.size} NaN/inf sample(s) "
                                     f"at {where}{more}; drop or fill them before identifying")
        dt = np.diff(t)
        if np.any(dt <= 0):
            k = int(np.argmax(dt <= 0))
            raise NonMonotonicTimeError(
                f"dataset {self.name!r}: time must increase strictly, but sample #{k + 1} "
                f"(t={t[k + 1]:.9g} s) does not come after sample #{k} (t={t[k]:.9g} s); "
                f"{int(np.sum(dt <= 0))} such place(s) in all")
        if self.score_from_s is not None:
            s = float(self.score_from_s)
            if not np.isfinite(s) or s >= t[-1]:
                raise DataError(f"dataset {self.name!r}: score_from_s={self.score_from_s!r} must be "
                                f"a finite time before the last sample ({t[-1]:.6g} s)")
            object.__setattr__(self, "score_from_s", s)
        for ch, arr in chans.items():
            arr.setflags(write=False)
            object.__setattr__(self, ch, arr)
        object.__setattr__(self, "meta", dict(self.meta))

    # ----------------------------------------------------------- properties
    @property
    def n_samples(self) -> int:
        return int(self.t_s.size)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def dt_s(self) -> float:
        """The median sample spacing, s (the step, once uniform)."""
        return float(np.median(np.diff(self.t_s)))

    @property
    def is_uniform(self) -> bool:
        """True when every spacing is within 1e-6 of the median spacing (relative)."""
        d = np.diff(self.t_s)
        return bool(np.max(np.abs(d - np.median(d))) <= 1e-6 * np.median(d))

    @property
    def scored(self) -> np.ndarray:
        """Boolean mask of the samples that are scored (not warm-up)."""
        if self.score_from_s is None:
            return np.ones(self.n_samples, dtype=bool)
        return self.t_s >= self.score_from_s

    # --------------------------------------------------------- derivations
    def replace(self, **changes) -> Dataset:
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)

    def resample(self, dt_s: float | None = None) -> Dataset:
        """The data on a uniform grid t_s[0] + k*dt_s (linear interpolation).

        Parameters
        ----------
        dt_s : float, optional
            The new step, s. Default: the median spacing (a no-op on uniform data).
        """
        step = self.dt_s if dt_s is None else float(dt_s)
        if not np.isfinite(step) or step <= 0:
            raise DataError(f"dataset {self.name!r}: resampling step must be a positive number "
                            f"of seconds, got {dt_s!r}")
        if dt_s is None and self.is_uniform:
            return self
        n = int(np.floor(self.duration_s / step + 1e-9)) + 1
        if n < 2:
            raise EmptyDataError(f"dataset {self.name!r}: a step of {step} s leaves fewer than 2 "
                                 f"samples in {self.duration_s} s")
        t = self.t_s[0] + step * np.arange(n)
        ch = {c: np.interp(t, self.t_s, getattr(self, c)) for c in ("voltage_v", "tip_m")}
        cur = None if self.current_a is None else np.interp(t, self.t_s, self.current_a)
        meta = dict(self.meta, resampled_dt_s=step, original_samples=self.n_samples)
        return self.replace(t_s=t, current_a=cur, meta=meta, **ch)

    def window(self, t_start_s: float | None = None, t_end_s: float | None = None,
               warmup: bool = True) -> Dataset:
        """The samples in [t_start_s, t_end_s] (times as recorded).

        Parameters
        ----------
        t_start_s, t_end_s : float, optional
            Window limits, s (default: the record's start and end).
        warmup : bool
            True (default): keep the samples before the window as unscored
            warm-up, so the simulation, which starts at rest, sees the input
            history. False: drop them (right when the actuator is at rest at
            ``t_start_s``).
        """
        t = self.t_s
        a = t[0] if t_start_s is None else float(t_start_s)
        b = t[-1] if t_end_s is None else float(t_end_s)
        if not (b > a):
            raise DataError(f"dataset {self.name!r}: window end {b} s must come after its start {a} s")
        if a > t[-1] or b < t[0]:
            raise EmptyDataError(f"dataset {self.name!r}: window [{a}, {b}] s lies outside the "
                                 f"record [{t[0]:.6g}, {t[-1]:.6g}] s")
        lo = 0 if warmup else int(np.searchsorted(t, a, side="left"))
        hi = int(np.searchsorted(t, b, side="right"))
        if hi - lo < 2:
            raise EmptyDataError(f"dataset {self.name!r}: window [{a}, {b}] s holds fewer than 2 samples")
        sl = slice(lo, hi)
        score = a if (warmup and a > t[0]) else self.score_from_s
        if score is not None and score <= t[lo]:
            score = None
        return self.replace(t_s=t[sl], voltage_v=self.voltage_v[sl], tip_m=self.tip_m[sl],
                            current_a=None if self.current_a is None else self.current_a[sl],
                            score_from_s=score, meta=dict(self.meta, window_s=[a, b]))

    def split(self, fraction: float = 0.7, t_split_s: float | None = None):
        """Split into an estimation part and a validation part.

        The estimation part is the record up to the split time. The validation
        part is the whole record with everything before the split as warm-up,
        so its simulation starts at rest like the record does.

        Parameters
        ----------
        fraction : float
            Share of the duration used for estimation, 0 < fraction < 1.
        t_split_s : float, optional
            Split time (overrides ``fraction``).

        Returns
        -------
        (Dataset, Dataset)
            ``(estimation, validation)``.
        """
        if t_split_s is None:
            if not (0.0 < float(fraction) < 1.0):
                raise DataError(f"split fraction must be strictly between 0 and 1, got {fraction!r}")
            ts = self.t_s[0] + float(fraction) * self.duration_s
        else:
            ts = float(t_split_s)
            if not (self.t_s[0] < ts < self.t_s[-1]):
                raise DataError(f"split time {ts} s must lie inside the record "
                                f"({self.t_s[0]:.6g}, {self.t_s[-1]:.6g}) s")
        est = self.window(None, ts).replace(name=f"{self.name}[est]", role="estimation")
        val = self.window(ts, None, warmup=True).replace(name=f"{self.name}[val]", role="validation")
        return est, val

    def check_units(self) -> Dataset:
        """Raise :class:`UnitError` when a channel's magnitude does not fit its SI unit.

        The limits are :data:`TIP_LIMIT_M`, :data:`VOLTAGE_MIN_PEAK_V`,
        :data:`VOLTAGE_MAX_PEAK_V` and :data:`CURRENT_LIMIT_A`. Note that the
        model's input enters only as gamma1*U: a voltage recorded in the wrong
        unit would not fail the fit, it would return gamma1 off by that factor.
        Returns the dataset itself, so calls chain.
        """
        tip = float(np.max(np.abs(self.tip_m)))
        if tip > TIP_LIMIT_M:
            hint = ("probably millimetres (divide by 1000)" if tip < 200.0 * 1.001 else
                    "probably micrometres (divide by 1e6)" if tip < 2e5 else "not a length in m")
            raise UnitError(f"dataset {self.name!r}: tip_m reaches {tip:.4g}, more than "
                            f"{TIP_LIMIT_M} m for a HASEL actuator; {hint}. The tip must be in metres")
        u = float(np.max(np.abs(self.voltage_v)))
        if u < VOLTAGE_MIN_PEAK_V:
            raise UnitError(
                f"dataset {self.name!r}: voltage_v peaks at {u:.4g}, below {VOLTAGE_MIN_PEAK_V:g} V; "
                "a HASEL is driven with kV, so this is probably kV (multiply by 1000) or the DAQ's "
                "programming voltage (0-10 V; multiply by the amplifier gain). The voltage must be "
                "the amplifier output in volts: in the model U enters only as gamma1*U, so a wrong "
                "unit would come back as gamma1 off by the same factor")
        if u > VOLTAGE_MAX_PEAK_V:
            raise UnitError(f"dataset {self.name!r}: voltage_v peaks at {u:.4g}, above "
                            f"{VOLTAGE_MAX_PEAK_V:g} V; probably millivolts or a wrong monitor gain. "
                            "The voltage must be the amplifier output in volts")
        if self.current_a is not None:
            c = float(np.max(np.abs(self.current_a)))
            if c > CURRENT_LIMIT_A:
                raise UnitError(f"dataset {self.name!r}: current_a reaches {c:.4g}, above "
                                f"{CURRENT_LIMIT_A:g} A; the current must be in amperes")
        return self

    def __repr__(self) -> str:
        return (f"Dataset({self.name!r}, role={self.role!r}, {self.n_samples} samples, "
                f"{self.duration_s:.3g} s, dt={self.dt_s:.3g} s)")


def _as_1d(values, what: str, name: str) -> np.ndarray:
    try:
        arr = np.array(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DataError(f"dataset {name!r}: {what} must be numbers, got {type(values).__name__}") from exc
    if arr.ndim != 1:
        arr = arr.squeeze()
        if arr.ndim != 1:
            raise DataError(f"dataset {name!r}: {what} must be 1-D, got shape {np.shape(values)}")
    return arr
