"""Recorded input/output data of one experiment: :class:`Dataset`.

A dataset holds time (s), the applied voltage (V), the measured tip position
(m) and, optionally, the current (A). It is checked when built (shapes, NaN,
strictly increasing time) and can be resampled to a uniform step, cut to a time
window and split into estimation and validation parts.

Data hygiene (docs/identification.md, "Data hygiene"):

* ``valid`` masks tip samples that are not measurements (a laser out of range,
  ``tip_valid = false`` in a bag). Their tip may be NaN; they are never scored
  and never interpolated (:meth:`resample` marks every new sample that would lean
  on one, or on a gap, invalid).
* A **gap** is a spacing longer than :data:`GAP_FACTOR` times the median spacing.
  The voltage is held across it (zero-order hold, the only assumption that adds
  no invented transition) and the samples within :attr:`gap_settle_s` after it
  are not scored, because the input during the gap is unknown.
* ``known_inputs`` are other recorded inputs that acted on the actuator, as
  zero-order-hold knots ``{name: (t_s, values)}`` on the dataset's time base:
  ``d_u_nm`` (torque on every momentum, N*m) and ``d_a_v`` (voltage added to U, V),
  the sim's ``/hasel/sim/disturbance``. The simulation replays them; or
  :meth:`exclude_known_inputs` masks their windows instead. ``meta['known_inputs']``
  says which was done.
* Sampling need not be uniform: the fast path holds the voltage between the
  recorded samples and samples the model at the recorded times.

Simulations of a dataset always start from the actuator at rest at ``t_s[0]``.
Samples before ``score_from_s`` drive the simulation but are not scored (a
warm-up), which is how a window or a validation part taken from the middle of a
record is compared fairly: the model sees the whole input history.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from .errors import DataError, EmptyDataError, NaNSampleError, NonMonotonicTimeError, UnitError

ROLES = ("estimation", "validation")

#: Plausibility limits of the unit check (SI units).
TIP_LIMIT_M = 0.2          # a HASEL tip beyond 20 cm is not plausible: mm or µm recorded
VOLTAGE_MIN_PEAK_V = 50.0  # a HASEL needs kV: below this the record is kV or the DAQ's 0-10 V
VOLTAGE_MAX_PEAK_V = 50e3  # beyond 50 kV: mV recorded, or a wrong monitor gain
CURRENT_LIMIT_A = 1e6      # the model's current is large (kA), but not beyond this

#: A spacing longer than this many median spacings is a gap (not scored after it).
GAP_FACTOR = 10.0
#: Known inputs the simulation can replay (names of ``known_inputs``), with their units.
KNOWN_INPUTS = {"d_u_nm": "N*m, torque added to every momentum equation",
                "d_a_v": "V, added to the amplifier voltage U"}
#: Default time after a gap or an excluded window during which samples are not scored, s.
#: The model's slowest nominal mode is the drift circuit's L/(R + r_L), ~5 s; 2 s
#: leaves e^-0.4 of a drift transient but every mechanical one (b/K_b ~ 0.1 s).
SETTLE_S = 2.0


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
    valid : (N,) array_like of bool, optional
        False where the tip is not a measurement (never scored; the tip may be
        NaN there). Default: every sample valid.
    known_inputs : dict, optional
        ``{name: (t_s, values)}`` zero-order-hold knots of other recorded inputs
        (:data:`KNOWN_INPUTS`), replayed by the simulation.
    gap_settle_s : float
        Samples this long after a gap are not scored (default :data:`SETTLE_S`).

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
    valid: np.ndarray | None = None
    known_inputs: dict = dataclasses.field(default_factory=dict)
    gap_settle_s: float = SETTLE_S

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
        if self.valid is None:
            valid = np.ones(t.size, dtype=bool)
        else:
            valid = np.array(self.valid, dtype=bool).ravel()
            if valid.shape != t.shape:
                raise DataError(f"dataset {self.name!r}: valid has {valid.size} samples but t_s has "
                                f"{t.size}; the mask needs one flag per sample")
        for ch, arr in chans.items():
            bad = ~np.isfinite(arr)
            if ch == "tip_m":
                bad &= valid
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
        if not np.any(valid):
            raise EmptyDataError(f"dataset {self.name!r}: no valid tip sample (all {t.size} masked)")
        settle = float(self.gap_settle_s)
        if not (np.isfinite(settle) and settle >= 0):
            raise DataError(f"dataset {self.name!r}: gap_settle_s must be >= 0 s, got {self.gap_settle_s!r}")
        object.__setattr__(self, "gap_settle_s", settle)
        known = {}
        for k, kv in dict(self.known_inputs or {}).items():
            if k not in KNOWN_INPUTS:
                raise DataError(f"dataset {self.name!r}: unknown known input {k!r}; allowed: "
                                f"{list(KNOWN_INPUTS)}")
            try:
                kt, kval = (np.array(a, dtype=float).ravel() for a in kv)
            except (TypeError, ValueError) as exc:
                raise DataError(f"dataset {self.name!r}: known input {k!r} must be (t_s, values) "
                                "arrays") from exc
            if kt.shape != kval.shape or kt.size == 0 or not (np.all(np.isfinite(kt))
                                                              and np.all(np.isfinite(kval))):
                raise DataError(f"dataset {self.name!r}: known input {k!r} needs finite (t_s, values) "
                                f"of one length, got {kt.shape} and {kval.shape}")
            if np.any(np.diff(kt) <= 0):
                raise NonMonotonicTimeError(f"dataset {self.name!r}: known input {k!r}: its times "
                                            "must increase strictly")
            kt.setflags(write=False)
            kval.setflags(write=False)
            known[k] = (kt, kval)
        object.__setattr__(self, "known_inputs", known)
        valid.setflags(write=False)
        object.__setattr__(self, "valid", valid)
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

    def gaps(self) -> list:
        """``[(t_before_s, t_after_s), ...]``: spacings longer than GAP_FACTOR median spacings."""
        d = np.diff(self.t_s)
        k = np.flatnonzero(d > GAP_FACTOR * np.median(d))
        return [(float(self.t_s[i]), float(self.t_s[i + 1])) for i in k]

    @property
    def after_gap(self) -> np.ndarray:
        """Samples within ``gap_settle_s`` after a gap (not scored)."""
        m = np.zeros(self.n_samples, dtype=bool)
        for _a, b in self.gaps():
            m |= (self.t_s >= b) & (self.t_s < b + self.gap_settle_s)
        return m

    @property
    def scored(self) -> np.ndarray:
        """Boolean mask of the samples that are scored: valid, not warm-up, not just after a gap."""
        m = self.valid & ~self.after_gap
        if self.score_from_s is not None:
            m &= self.t_s >= self.score_from_s
        return m

    def known_input_windows(self, tol: float = 0.0) -> list:
        """``[(name, t_start_s, t_end_s), ...]`` where a known input is not zero (end inf: to the end)."""
        out = []
        for k, (kt, kv) in self.known_inputs.items():
            on = np.abs(kv) > tol
            i = 0
            while i < kv.size:
                if not on[i]:
                    i += 1
                    continue
                j = i
                while j + 1 < kv.size and on[j + 1]:
                    j += 1
                end = float(kt[j + 1]) if j + 1 < kv.size else math.inf
                out.append((k, float(kt[i]), end))
                i = j + 1
        return out

    def exclude_known_inputs(self, settle_s: float | None = None) -> Dataset:
        """Mask the windows where a known input acts (and ``settle_s`` after each) instead of replaying it.

        The known inputs are dropped (not replayed); ``meta['known_inputs']`` records
        the excluded windows. Default ``settle_s``: :attr:`gap_settle_s`.
        """
        settle = self.gap_settle_s if settle_s is None else float(settle_s)
        wins = self.known_input_windows()
        assert self.valid is not None        # __post_init__ fills it
        valid = self.valid.copy()
        for _k, a, b in wins:
            valid &= ~((self.t_s >= a) & (self.t_s < b + settle))
        meta = dict(self.meta, known_inputs={
            "policy": "excluded", "names": sorted(self.known_inputs), "settle_s": settle,
            "windows_s": [[k, a, b if math.isfinite(b) else None] for k, a, b in wins],
            "masked_samples": int(np.sum(self.valid & ~valid))})
        return self.replace(valid=valid, known_inputs={}, meta=meta)

    def hygiene(self) -> dict:
        """What was masked, held, replayed or excluded in this dataset (for reports)."""
        gaps = self.gaps()
        known = self.meta.get("known_inputs")
        if known is None:
            known = ({"policy": "replayed", "names": sorted(self.known_inputs),
                      "windows_s": [[k, a, b if math.isfinite(b) else None]
                                    for k, a, b in self.known_input_windows()]}
                     if self.known_inputs else {"policy": "none recorded"})
        assert self.valid is not None        # __post_init__ fills it
        return {"samples": self.n_samples, "scored": int(np.sum(self.scored)),
                "invalid_tip": int(np.sum(~self.valid)) - int((known or {}).get("masked_samples", 0)),
                "gaps": len(gaps), "longest_gap_s": max((b - a for a, b in gaps), default=0.0),
                "after_gap_unscored": int(np.sum(self.after_gap & self.valid)),
                "uniform": self.is_uniform, "median_dt_s": self.dt_s, "known_inputs": known}

    def hygiene_text(self) -> str:
        """One line saying what :meth:`hygiene` found."""
        h = self.hygiene()
        parts = [f"{h['scored']} of {h['samples']} samples scored"]
        if h["invalid_tip"]:
            parts.append(f"{h['invalid_tip']} invalid tip samples masked (not interpolated)")
        if h["gaps"]:
            parts.append(f"{h['gaps']} gap(s) up to {h['longest_gap_s']:.3g} s: voltage held, "
                         f"{self.gap_settle_s:g} s after each not scored")
        if not h["uniform"]:
            parts.append(f"non-uniform sampling (median {h['median_dt_s']:.3g} s) simulated as recorded")
        k = h["known_inputs"]
        if k["policy"] == "replayed":
            parts.append(f"known inputs {', '.join(k['names'])} replayed ({len(k['windows_s'])} window(s))")
        elif k["policy"] == "excluded":
            parts.append(f"known inputs {', '.join(k['names'])} excluded: {len(k['windows_s'])} window(s), "
                         f"{k['masked_samples']} samples masked")
        return "; ".join(parts)

    # --------------------------------------------------------- derivations
    def replace(self, **changes) -> Dataset:
        """A copy with some fields changed (checked again)."""
        return dataclasses.replace(self, **changes)

    def resample(self, dt_s: float | None = None) -> Dataset:
        """The data on a uniform grid t_s[0] + k*dt_s.

        The tip and current are interpolated linearly between neighbouring valid
        samples only: a new sample whose neighbours include an invalid one, or
        that falls in a gap, is invalid (masked, never interpolated). The voltage
        is interpolated within runs of samples and held (zero-order) across a gap.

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
        ts = self.t_s
        k = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, ts.size - 2)   # left neighbour
        exact = np.isclose(t, ts[k], rtol=0.0, atol=1e-9 * step) | (t <= ts[0])
        d = np.diff(ts)
        in_gap = (d[k] > GAP_FACTOR * np.median(d)) & ~exact
        assert self.valid is not None        # __post_init__ fills it
        ok_pair = self.valid[k] & (self.valid[k + 1] | exact) & ~in_gap
        tip_src = np.where(self.valid, self.tip_m, 0.0)
        tip = np.interp(t, ts, tip_src)
        tip[exact] = tip_src[k[exact]]
        valid = ok_pair
        tip[~valid] = np.nan
        u = np.interp(t, ts, self.voltage_v)
        u[in_gap] = self.voltage_v[k[in_gap]]
        cur = None
        if self.current_a is not None:
            cur = np.interp(t, ts, self.current_a)
            cur[in_gap] = self.current_a[k[in_gap]]
        meta = dict(self.meta, resampled_dt_s=step, original_samples=self.n_samples)
        if self.gaps():
            meta["gaps_s"] = [list(g) for g in self.gaps()]
        return self.replace(t_s=t, voltage_v=u, tip_m=tip, current_a=cur, meta=meta, valid=valid)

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
        assert self.valid is not None        # __post_init__ fills it
        return self.replace(t_s=t[sl], voltage_v=self.voltage_v[sl], tip_m=self.tip_m[sl],
                            current_a=None if self.current_a is None else self.current_a[sl],
                            valid=self.valid[sl], score_from_s=score, meta=dict(self.meta, window_s=[a, b]))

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
        tip = float(np.max(np.abs(self.tip_m[self.valid])))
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
