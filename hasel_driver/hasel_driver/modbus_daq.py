"""Modbus TCP backend for a LabJack T7-class DAQ. Imports no ROS.

Wiring (see ``docs/driver.md``): the laser's analog output, the Trek 610E's
voltage monitor and its current monitor go to three analog inputs; a +-10 V
DAC drives the 610E's programming input. Every address, scale and offset comes
from a :class:`DaqConfig`, normally loaded from YAML
(``hasel_driver/config/labjack_t7.yaml``).

Analog inputs and the DAC are IEEE-754 float32 values spread over two 16-bit
registers (high word first on a T7, ``word_order: big``); they are read with
function code 3 and written with function code 16.
"""

from __future__ import annotations

import logging
import math
import struct
from dataclasses import dataclass, field, fields
from pathlib import Path

from .backend import Backend, BackendError, Sample

__all__ = [
    "AnalogChannel",
    "DacChannel",
    "DaqConfig",
    "ModbusDaqBackend",
    "default_config_path",
    "decode_float32",
    "encode_float32",
]


def default_config_path() -> Path:
    """Path of the packaged T7 configuration (``config/labjack_t7.yaml``)."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parent / "config" / "labjack_t7.yaml",
                      here / "config" / "labjack_t7.yaml"):
        if candidate.exists():
            return candidate
    try:  # installed (non-editable) layout: share/hasel_driver/config
        import sys
        share = Path(sys.prefix) / "share" / "hasel_driver" / "config" / "labjack_t7.yaml"
        if share.exists():
            return share
    except Exception:  # pragma: no cover
        pass
    raise FileNotFoundError("labjack_t7.yaml not found next to the package or in share/")


def quiet_pymodbus_logging() -> None:
    """Keep pymodbus's own error dumps out of the logs unless the user set a level.

    Link failures surface as :class:`BackendError` and are logged by the driver.
    """
    logger = logging.getLogger("pymodbus")
    if logger.level == logging.NOTSET:
        logger.setLevel(logging.CRITICAL)


def encode_float32(value: float, word_order: str = "big") -> list[int]:
    """float -> two 16-bit registers."""
    hi, lo = struct.unpack(">HH", struct.pack(">f", value))
    return [hi, lo] if word_order == "big" else [lo, hi]


def decode_float32(registers, word_order: str = "big") -> float:
    """Two 16-bit registers -> float."""
    a, b = int(registers[0]), int(registers[1])
    hi, lo = (a, b) if word_order == "big" else (b, a)
    return struct.unpack(">f", struct.pack(">HH", hi, lo))[0]


def _finite(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class AnalogChannel:
    """An analog input: ``physical = scale * (volts - offset_v)``.

    Parameters
    ----------
    address : int
        Modbus address of the float32 (first of two registers). T7: AIN n at 2n.
    scale : float
        Physical units per input volt (m/V for the laser, V/V for the voltage
        monitor, A/V for the current monitor).
    offset_v : float
        Input voltage that corresponds to a physical zero, V.
    valid_min_v, valid_max_v : float
        Input voltages outside this range mark the sample invalid (the
        Keyence analog output goes to its alarm level with no target).
    """

    address: int
    scale: float
    offset_v: float = 0.0
    valid_min_v: float = -10.5
    valid_max_v: float = 10.5

    def __post_init__(self):
        if not isinstance(self.address, int) or isinstance(self.address, bool) \
                or not 0 <= self.address <= 65534:
            raise ValueError(f"address must be an int in 0..65534, got {self.address!r}")
        for f in ("scale", "offset_v", "valid_min_v", "valid_max_v"):
            object.__setattr__(self, f, _finite(f, getattr(self, f)))
        if self.scale == 0:
            raise ValueError("scale must be non-zero")
        if self.valid_min_v >= self.valid_max_v:
            raise ValueError("valid_min_v must be < valid_max_v")

    def to_physical(self, volts: float) -> float:
        return self.scale * (volts - self.offset_v)

    def from_physical(self, value: float) -> float:
        return value / self.scale + self.offset_v

    def valid(self, volts: float) -> bool:
        return math.isfinite(volts) and self.valid_min_v <= volts <= self.valid_max_v


@dataclass(frozen=True)
class DacChannel:
    """The DAC driving the amplifier: ``dac_v = offset_v + actuator_v / gain_v_per_v``.

    Parameters
    ----------
    address : int
        Modbus address of the float32 DAC value. T7: TDAC0 (LJTick-DAC, +-10 V)
        is 30000; the T7's own DAC0 (1000) is 0-5 V only.
    gain_v_per_v : float
        Amplifier programming gain, actuator V per DAC V (Trek 610E: 1000).
    offset_v : float
        DAC volts that program 0 V at the amplifier (trim), V.
    min_v, max_v : float
        DAC range, V. Every written value is clamped to it.
    """

    address: int = 30000
    gain_v_per_v: float = 1000.0
    offset_v: float = 0.0
    min_v: float = -10.0
    max_v: float = 10.0

    def __post_init__(self):
        if not isinstance(self.address, int) or isinstance(self.address, bool) \
                or not 0 <= self.address <= 65534:
            raise ValueError(f"address must be an int in 0..65534, got {self.address!r}")
        for f in ("gain_v_per_v", "offset_v", "min_v", "max_v"):
            object.__setattr__(self, f, _finite(f, getattr(self, f)))
        if self.gain_v_per_v <= 0:
            raise ValueError("gain_v_per_v must be > 0")
        if not self.min_v <= self.offset_v <= self.max_v:
            raise ValueError("offset_v must lie inside the DAC range (0 V must be programmable)")

    def to_dac(self, actuator_v: float) -> float:
        """Actuator volts -> DAC volts, clamped to the DAC range; non-finite -> 0 V."""
        if not isinstance(actuator_v, (int, float)) or not math.isfinite(actuator_v):
            actuator_v = 0.0
        dac = self.offset_v + actuator_v / self.gain_v_per_v
        return min(max(dac, self.min_v), self.max_v)

    def to_actuator(self, dac_v: float) -> float:
        return (dac_v - self.offset_v) * self.gain_v_per_v


@dataclass(frozen=True)
class DaqConfig:
    """Everything the Modbus backend (and the emulator) needs to know.

    ``current`` may be ``None`` when no current monitor is wired
    (``current_valid`` is then false in every sample).
    """

    host: str = "127.0.0.1"
    port: int = 502
    device_id: int = 1
    timeout_s: float = 0.1
    word_order: str = "big"
    tip: AnalogChannel = field(default_factory=lambda: AnalogChannel(0, 1.0e-3))
    voltage_monitor: AnalogChannel = field(default_factory=lambda: AnalogChannel(2, 1000.0))
    current_monitor: AnalogChannel | None = field(
        default_factory=lambda: AnalogChannel(4, 2.0e-4))
    dac: DacChannel = field(default_factory=DacChannel)

    def __post_init__(self):
        if not isinstance(self.port, int) or not 0 < self.port < 65536:
            raise ValueError(f"port must be 1..65535, got {self.port!r}")
        if not isinstance(self.device_id, int) or not 0 <= self.device_id <= 255:
            raise ValueError("device_id must be 0..255")
        object.__setattr__(self, "timeout_s", _finite("timeout_s", self.timeout_s))
        if self.timeout_s <= 0:
            raise ValueError("timeout_s must be > 0")
        if self.word_order not in ("big", "little"):
            raise ValueError("word_order must be 'big' or 'little'")
        spans = [(c.address, c.address + 1) for c in self.analog_channels()]
        spans.append((self.dac.address, self.dac.address + 1))
        spans.sort()
        for (_a0, a1), (b0, _b1) in zip(spans, spans[1:], strict=False):
            if b0 <= a1:
                raise ValueError(f"register addresses overlap at {b0}")

    def analog_channels(self) -> list[AnalogChannel]:
        chans = [self.tip, self.voltage_monitor]
        if self.current_monitor is not None:
            chans.append(self.current_monitor)
        return chans

    # ------------------------------------------------------------ loading
    @classmethod
    def from_dict(cls, data: dict) -> DaqConfig:
        """Build from a plain mapping (as in the YAML file); unknown keys are errors."""
        if not isinstance(data, dict):
            raise ValueError("DAQ configuration must be a mapping")
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown DAQ configuration keys: {sorted(unknown)}")
        kwargs = dict(data)
        for name in ("tip", "voltage_monitor", "current_monitor"):
            if name in kwargs and kwargs[name] is not None:
                kwargs[name] = AnalogChannel(**kwargs[name])
        if "dac" in kwargs:
            kwargs["dac"] = DacChannel(**kwargs["dac"])
        return cls(**kwargs)

    @classmethod
    def from_yaml(cls, path: str | Path | None = None, **overrides) -> DaqConfig:
        """Load a YAML file (default: the packaged T7 file); ``overrides`` replace top-level keys."""
        import yaml

        path = Path(path) if path else default_config_path()
        with open(path, encoding="utf-8") as fh:
            data = yaml.safe_load(fh) or {}
        data.update({k: v for k, v in overrides.items() if v is not None})
        return cls.from_dict(data)


class ModbusDaqBackend(Backend):
    """:class:`Backend` over Modbus TCP (pymodbus synchronous client).

    The analog inputs are read in one request when they lie within 64
    registers of each other, else one request per channel.
    """

    def __init__(self, config: DaqConfig):
        self.config = config
        self._client = None
        addrs = [c.address for c in config.analog_channels()]
        lo, hi = min(addrs), max(addrs) + 2
        self._block = (lo, hi - lo) if hi - lo <= 64 else None

    def describe(self) -> str:
        c = self.config
        return f"Modbus TCP DAQ at {c.host}:{c.port} (device {c.device_id})"

    @property
    def connected(self) -> bool:
        return self._client is not None and bool(self._client.connected)

    def connect(self) -> None:
        from pymodbus.client import ModbusTcpClient

        self.close()
        quiet_pymodbus_logging()
        c = self.config
        client = ModbusTcpClient(c.host, port=c.port, timeout=c.timeout_s, retries=0)
        try:
            ok = client.connect()
        except Exception as exc:
            client.close()
            raise BackendError(f"cannot connect to {c.host}:{c.port}: {exc}") from exc
        if not ok:
            client.close()
            raise BackendError(f"cannot connect to {c.host}:{c.port}")
        self._client = client

    def close(self) -> None:
        client, self._client = self._client, None
        if client is not None:
            try:
                client.close()
            except Exception:
                pass

    # ---------------------------------------------------------------- I/O
    def _require(self):
        if self._client is None:
            raise BackendError("not connected")
        return self._client

    def _read_regs(self, address: int, count: int) -> list[int]:
        from pymodbus.exceptions import ModbusException

        client = self._require()
        try:
            rr = client.read_holding_registers(address, count=count,
                                               device_id=self.config.device_id)
        except (ModbusException, OSError) as exc:
            self.close()
            raise BackendError(f"read failed: {exc}") from exc
        if rr.isError():
            raise BackendError(f"read of {count} registers at {address} refused: {rr}")
        regs = list(rr.registers)
        if len(regs) < count:
            raise BackendError(f"short read at {address}: {len(regs)} < {count}")
        return regs

    def _read_volts(self) -> dict[int, float]:
        wo = self.config.word_order
        if self._block is not None:
            lo, n = self._block
            regs = self._read_regs(lo, n)
            return {c.address: decode_float32(regs[c.address - lo:c.address - lo + 2], wo)
                    for c in self.config.analog_channels()}
        return {c.address: decode_float32(self._read_regs(c.address, 2), wo)
                for c in self.config.analog_channels()}

    def read(self) -> Sample:
        c = self.config
        volts = self._read_volts()
        tip_v = volts[c.tip.address]
        mon_v = volts[c.voltage_monitor.address]
        if c.current_monitor is not None:
            cur_v = volts[c.current_monitor.address]
            current_a = c.current_monitor.to_physical(cur_v)
            current_valid = c.current_monitor.valid(cur_v)
        else:
            current_a, current_valid = math.nan, False
        return Sample(
            tip_m=c.tip.to_physical(tip_v),
            tip_valid=c.tip.valid(tip_v),
            voltage_v=c.voltage_monitor.to_physical(mon_v),
            current_a=current_a,
            current_valid=current_valid,
        )

    def write_voltage(self, voltage_v: float) -> float:
        from pymodbus.exceptions import ModbusException

        client = self._require()
        dac_v = self.config.dac.to_dac(voltage_v)  # clamped again here (belt and braces)
        regs = encode_float32(dac_v, self.config.word_order)
        try:
            rr = client.write_registers(self.config.dac.address, regs,
                                        device_id=self.config.device_id)
        except (ModbusException, OSError) as exc:
            self.close()
            raise BackendError(f"DAC write failed: {exc}") from exc
        if rr.isError():
            raise BackendError(f"DAC write refused: {rr}")
        return self.config.dac.to_actuator(dac_v)
