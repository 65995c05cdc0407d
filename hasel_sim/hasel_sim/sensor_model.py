"""Sensor model of the simulated rig: what the DAQ would read. Imports no ROS.

The real rig (paper sec. 2.1) measures the tip with a Keyence LJ-V7080 laser
profiler whose controller drives an analog output, and the amplifier's output
with the Trek 610E voltage and current monitors; a DAQ samples the three
analog signals. Each channel is modelled as

    true value --(latency)--> scale to DAQ volts --(+ white noise)-->
    clip to the DAQ range --(quantise to the ADC's LSB)--> scale back to SI

so the simulated :class:`Reading` is in the same units, with the same kind of
errors, as what :class:`hasel_driver.backend.Sample` gives on the real rig.
The defaults and their reasons are in ``docs/graph.md``.

All randomness comes from one ``numpy.random.Generator`` seeded by the
caller, so runs are reproducible.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

__all__ = ["ChannelConfig", "SensorConfig", "Reading", "SensorModel", "DelayLine"]


def _check_finite(name: str, value, *, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if nonneg and value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return value


@dataclass(frozen=True)
class ChannelConfig:
    """One analog channel: sensor -> analog signal -> DAQ input.

    Parameters
    ----------
    scale_si_per_v : float
        SI units per DAQ volt (m/V for the laser, V/V for the voltage
        monitor, A/V for the current monitor). Must be > 0.
    offset_si : float
        SI value that reads 0 V at the DAQ (e.g. where the laser's reference
        distance sits on the tip's travel), SI units.
    noise_v_rms : float
        White noise added at the DAQ input, V RMS (>= 0).
    sensor_noise_si_rms : float
        Noise of the sensor itself before the analog chain, SI units RMS
        (>= 0; the LJ-V7080's repeatability, for example).
    adc_bits : int
        ADC resolution over the input range (1..32); 0 disables quantisation.
    input_range_v : float
        The DAQ's symmetric input range, +-V (> 0).
    valid_range_v : float
        Beyond +-this many volts the reading is flagged invalid (the sensor
        is out of range, or the input clips). Must be > 0.
    latency_s : float
        Delay between the physical quantity and the DAQ sample, s (>= 0).
    """

    scale_si_per_v: float
    offset_si: float = 0.0
    noise_v_rms: float = 0.0
    sensor_noise_si_rms: float = 0.0
    adc_bits: int = 16
    input_range_v: float = 10.0
    valid_range_v: float = 10.0
    latency_s: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "scale_si_per_v",
                           _check_finite("scale_si_per_v", self.scale_si_per_v, positive=True))
        object.__setattr__(self, "offset_si", _check_finite("offset_si", self.offset_si))
        for name in ("noise_v_rms", "sensor_noise_si_rms", "latency_s"):
            object.__setattr__(self, name, _check_finite(name, getattr(self, name), nonneg=True))
        for name in ("input_range_v", "valid_range_v"):
            object.__setattr__(self, name,
                               _check_finite(name, getattr(self, name), positive=True))
        bits = self.adc_bits
        if isinstance(bits, bool) or not isinstance(bits, (int, np.integer)) or not 0 <= bits <= 32:
            raise ValueError(f"adc_bits must be an integer in 0..32 (0 = no quantisation), "
                             f"got {bits!r}")
        object.__setattr__(self, "adc_bits", int(bits))
        object.__setattr__(self, "_lsb_v", self.lsb_v)   # measure() runs 3000 times a second

    @property
    def lsb_v(self) -> float:
        """One ADC step in DAQ volts (0 when quantisation is off)."""
        if self.adc_bits == 0:
            return 0.0
        return 2.0 * self.input_range_v / (2 ** self.adc_bits)

    @property
    def lsb_si(self) -> float:
        """One ADC step in SI units."""
        return self.lsb_v * self.scale_si_per_v

    @property
    def noise_si_rms(self) -> float:
        """Total white-noise RMS in SI units (sensor and analog chain)."""
        return math.hypot(self.sensor_noise_si_rms, self.noise_v_rms * self.scale_si_per_v)

    def measure(self, value_si: float, rng: np.random.Generator) -> tuple[float, bool]:
        """One DAQ reading of ``value_si``: returns (reading in SI units, valid).

        A non-finite input (no target) gives ``(nan, False)``.
        """
        if not math.isfinite(value_si):
            return math.nan, False
        if self.sensor_noise_si_rms > 0:
            value_si = value_si + self.sensor_noise_si_rms * rng.standard_normal()
        volts = (value_si - self.offset_si) / self.scale_si_per_v
        if self.noise_v_rms > 0:
            volts += self.noise_v_rms * rng.standard_normal()
        valid = abs(volts) <= self.valid_range_v
        volts = min(max(volts, -self.input_range_v), self.input_range_v)
        lsb = self._lsb_v  # type: ignore[attr-defined]  # __post_init__'s cache: a dataclass cannot declare a non-field
        if lsb > 0:
            volts = round(volts / lsb) * lsb
        return self.offset_si + volts * self.scale_si_per_v, bool(valid)


def _laser_default() -> ChannelConfig:
    # LJ-V7080: Z range +-23 mm around its 80 mm reference distance, analog
    # output set to 2.5 mm/V (as hasel_driver/config/labjack_t7.yaml); mounted
    # so that the reference distance sits at h = 18 mm, the readable tip range
    # is then -5 mm .. +41 mm (rest 0 to beyond the 10 kV peak).
    return ChannelConfig(scale_si_per_v=2.5e-3, offset_si=0.018, noise_v_rms=1e-3,
                         sensor_noise_si_rms=0.5e-6, adc_bits=16, input_range_v=10.0,
                         valid_range_v=23e-3 / 2.5e-3, latency_s=1e-3)


def _voltage_default() -> ChannelConfig:
    # Trek 610E voltage monitor: 1 V per 1000 V; 10 kV -> 10 V.
    return ChannelConfig(scale_si_per_v=1000.0, noise_v_rms=1e-3, adc_bits=16,
                         input_range_v=10.0, valid_range_v=10.5, latency_s=0.0)


def _current_default() -> ChannelConfig:
    # Trek 610E current monitor, 0.2 mA per V (the 2 mA limit reads 10 V).
    return ChannelConfig(scale_si_per_v=2e-4, noise_v_rms=1e-3, adc_bits=16,
                         input_range_v=10.0, valid_range_v=10.5, latency_s=0.0)


@dataclass(frozen=True)
class SensorConfig:
    """The three channels of the rig and whether the current is wired.

    ``SensorConfig()`` gives the documented defaults (``docs/graph.md``);
    ``SensorConfig.ideal()`` gives exact, undelayed readings (tests).
    """

    tip: ChannelConfig = None  # type: ignore[assignment]
    voltage: ChannelConfig = None  # type: ignore[assignment]
    current: ChannelConfig = None  # type: ignore[assignment]
    current_wired: bool = True

    def __post_init__(self):
        defaults = {"tip": _laser_default, "voltage": _voltage_default,
                    "current": _current_default}
        for f in fields(self):
            if f.name in defaults:
                value = getattr(self, f.name)
                if value is None:
                    object.__setattr__(self, f.name, defaults[f.name]())
                elif not isinstance(value, ChannelConfig):
                    raise TypeError(f"{f.name} must be a ChannelConfig, got {type(value).__name__}")
        if not isinstance(self.current_wired, bool):
            raise TypeError(f"current_wired must be a bool, got {self.current_wired!r}")

    @classmethod
    def ideal(cls) -> SensorConfig:
        """No noise, no quantisation, no latency, unlimited range."""
        exact: dict[str, Any] = dict(noise_v_rms=0.0, sensor_noise_si_rms=0.0, adc_bits=0, latency_s=0.0,
                     input_range_v=1e300, valid_range_v=1e300, offset_si=0.0)
        base = cls()
        return cls(tip=replace(base.tip, **exact), voltage=replace(base.voltage, **exact),
                   current=replace(base.current, **exact))

    @classmethod
    def from_flat(cls, values: dict) -> SensorConfig:
        """Build from flat keys ``<channel>_<field>`` (the sim node's ROS parameters).

        Example: ``{"tip_noise_v_rms": 1e-3, "voltage_latency_s": 0.0,
        "current_wired": False}``. Unknown keys raise ``KeyError`` naming the
        allowed ones.
        """
        base = cls()
        chan_fields = {f.name for f in fields(ChannelConfig)}
        per: dict[str, dict[str, Any]] = {"tip": {}, "voltage": {}, "current": {}}
        wired = base.current_wired
        for key, value in values.items():
            if key == "current_wired":
                wired = value
                continue
            chan, _, field = key.partition("_")
            if chan not in per or field not in chan_fields:
                allowed = sorted(f"{c}_{f}" for c in per for f in chan_fields)
                raise KeyError(f"unknown sensor setting {key!r}; allowed: current_wired, "
                               + ", ".join(allowed))
            per[chan][field] = value
        return cls(tip=replace(base.tip, **per["tip"]),
                   voltage=replace(base.voltage, **per["voltage"]),
                   current=replace(base.current, **per["current"]), current_wired=wired)

    def to_flat(self) -> dict:
        """Inverse of :meth:`from_flat`."""
        out = {}
        for chan in ("tip", "voltage", "current"):
            cfg = getattr(self, chan)
            for f in fields(ChannelConfig):
                out[f"{chan}_{f.name}"] = getattr(cfg, f.name)
        out["current_wired"] = self.current_wired
        return out


class DelayLine:
    """Pure time delay of a sampled signal (zero-order hold on the past samples).

    ``push(t, v)`` stores a sample; ``value_at(t)`` returns the newest stored
    sample taken at or before ``t`` (the oldest one if none is that old yet).
    Samples older than needed for ``delay_s`` are dropped.
    """

    def __init__(self, delay_s: float):
        self.delay_s = _check_finite("delay_s", delay_s, nonneg=True)
        self._buf: deque = deque()

    def push(self, t_s: float, value: float) -> None:
        self._buf.append((float(t_s), float(value)))

    def delayed(self, now_s: float) -> float:
        """The signal at ``now_s - delay_s``."""
        if not self._buf:
            raise LookupError("DelayLine is empty: push() a sample first")
        target = now_s - self.delay_s + 1e-12
        while len(self._buf) > 1 and self._buf[1][0] <= target:
            self._buf.popleft()
        return self._buf[0][1]


class _NormalBlock:
    """Standard normal draws of ``rng`` taken a block at a time: the same sequence as
    one ``rng.standard_normal()`` per draw, at a tenth of the cost per draw."""

    def __init__(self, rng: np.random.Generator, size: int = 4096):
        self._rng, self._size = rng, size
        self._block: list[float] = []
        self._k = 0

    def standard_normal(self) -> float:
        if self._k >= len(self._block):
            self._block, self._k = self._rng.standard_normal(self._size).tolist(), 0
        self._k += 1
        return self._block[self._k - 1]


@dataclass(frozen=True)
class Reading:
    """One simulated DAQ sample; the fields of ``hasel_interfaces/RigMeasurement``."""

    tip_m: float
    tip_valid: bool
    voltage_v: float
    current_a: float
    current_valid: bool


class SensorModel:
    """Turns the true tip, voltage and current into DAQ readings.

    Parameters
    ----------
    config : SensorConfig, optional
        Channel settings (default: the documented defaults).
    seed : int, optional
        Seed of the noise generator.

    Examples
    --------
    >>> sm = SensorModel(SensorConfig.ideal())
    >>> sm.sample(0.0, tip_m=0.02, voltage_v=8862.0, current_a=0.0).tip_m
    0.02
    """

    def __init__(self, config: SensorConfig | None = None, seed: int | None = 0):
        self.config = config if config is not None else SensorConfig()
        if not isinstance(self.config, SensorConfig):
            raise TypeError("config must be a SensorConfig")
        self.rng = np.random.default_rng(seed)
        self._noise = _NormalBlock(self.rng)
        self._lines = {name: DelayLine(getattr(self.config, name).latency_s)
                       for name in ("tip", "voltage", "current")}

    def sample(self, t_s: float, *, tip_m: float, voltage_v: float,
               current_a: float) -> Reading:
        """Record the true values at ``t_s`` and return the DAQ reading at ``t_s``.

        Call with non-decreasing ``t_s``. Latency is resolved on the samples
        passed in, so it is rounded up to the calling period.
        """
        c = self.config
        out = {}
        for name, value in (("tip", tip_m), ("voltage", voltage_v), ("current", current_a)):
            line = self._lines[name]
            line.push(t_s, value)
            out[name] = getattr(c, name).measure(line.delayed(t_s), self._noise)
        tip, tip_ok = out["tip"]
        volt, _volt_ok = out["voltage"]
        cur, cur_ok = out["current"]
        if not c.current_wired:
            cur, cur_ok = 0.0, False
        return Reading(tip_m=tip, tip_valid=tip_ok, voltage_v=volt, current_a=cur,
                       current_valid=cur_ok)
