"""Modbus backend and DAQ emulator, without ROS (real TCP on loopback)."""
import math
import time
from pathlib import Path

import pytest

from hasel_driver.backend import BackendError
from hasel_driver.emulator import DaqEmulator, FirstOrderPlant
from hasel_driver.modbus_daq import (
    AnalogChannel,
    DacChannel,
    DaqConfig,
    ModbusDaqBackend,
    decode_float32,
    encode_float32,
)

YAML = Path(__file__).resolve().parents[1] / "config" / "labjack_t7.yaml"


def poll(condition, timeout_s=10.0, period_s=0.01):
    """Call ``condition()`` until it returns something truthy; return that value.

    Raises AssertionError after ``timeout_s`` (a loaded machine only makes it slower,
    never makes it pass or fail differently, unlike a fixed sleep)."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        assert time.monotonic() < deadline, f"condition not met within {timeout_s:g} s"
        time.sleep(period_s)


def test_packaged_yaml_loads_with_the_trek_scales():
    c = DaqConfig.from_yaml(YAML)
    assert c.dac.gain_v_per_v == 1000.0          # programming gain 1000 V/V
    assert c.voltage_monitor.scale == 1000.0     # monitor 1/1000 V/V
    assert c.current_monitor is not None
    assert DaqConfig.from_yaml(YAML, port=1502).port == 1502


@pytest.mark.parametrize("bad", [
    {"port": 0}, {"word_order": "middle"}, {"timeout_s": 0},
    {"dac": {"address": 0}},  # overlaps AIN0
    {"dac": {"min_v": 1.0, "max_v": 10.0}},  # 0 V not programmable
    {"tip": {"address": 0, "scale": 0.0}},
    {"bogus": 1},
])
def test_config_rejects_bad_values(bad):
    with pytest.raises((ValueError, TypeError)):
        DaqConfig.from_dict(bad)


def test_float32_roundtrip_both_word_orders():
    for wo in ("big", "little"):
        for v in (0.0, -1.5, 9.999, 1e-3):
            assert decode_float32(encode_float32(v, wo), wo) == pytest.approx(v, rel=1e-6)


def test_dac_clamps_and_zeroes_non_finite():
    d = DacChannel(gain_v_per_v=1000.0, min_v=-10.0, max_v=10.0)
    assert d.to_dac(5000.0) == 5.0
    assert d.to_dac(1e12) == 10.0 and d.to_dac(-1e12) == -10.0
    assert d.to_dac(math.nan) == 0.0 and d.to_dac(math.inf) == 0.0
    assert DacChannel(offset_v=0.01).to_dac(0.0) == pytest.approx(0.01)


def test_analog_scaling_and_validity():
    ch = AnalogChannel(0, scale=2.5e-3, offset_v=0.2, valid_min_v=-10, valid_max_v=10)
    assert ch.to_physical(4.2) == pytest.approx(0.01)
    assert ch.from_physical(0.01) == pytest.approx(4.2)
    assert ch.valid(9.9) and not ch.valid(10.8) and not ch.valid(math.nan)


@pytest.fixture
def emu_backend():
    cfg = DaqConfig.from_yaml(YAML)
    emu = DaqEmulator(cfg, FirstOrderPlant(), port=0).start()
    b = ModbusDaqBackend(DaqConfig.from_yaml(YAML, port=emu.port))
    b.connect()
    yield emu, b
    b.close()
    emu.stop()


def test_backend_round_trip_over_modbus(emu_backend):
    emu, b = emu_backend
    assert b.write_voltage(4000.0) == pytest.approx(4000.0)
    assert emu.writes()[-1].dac_v == pytest.approx(4.0)
    # the stand-in plant settles with tau = 50 ms: poll until the tip is within 10 %
    target = 2e-10 * 4000.0 ** 2

    def settled():
        r = b.read()
        return r if abs(r.tip_m - target) <= 0.1 * target else None
    s = poll(settled)
    assert s.voltage_v == pytest.approx(4000.0, rel=1e-6) and s.tip_valid
    assert s.tip_m == pytest.approx(2e-10 * 4000.0 ** 2, rel=0.1)  # the stand-in plant
    assert s.current_valid


def test_backend_clamps_again_before_the_wire(emu_backend):
    emu, b = emu_backend
    assert b.write_voltage(1e9) == pytest.approx(10_000.0)
    assert b.write_voltage(math.nan) == 0.0
    assert [w.dac_v for w in emu.writes()] == [10.0, 0.0]


def test_link_cut_raises_backend_error_and_reconnects(emu_backend):
    emu, b = emu_backend
    b.write_voltage(100.0)
    emu.cut(0.3)
    with pytest.raises(BackendError):
        b.write_voltage(100.0)
    with pytest.raises(BackendError):
        b.connect()

    def reconnected():
        try:
            b.connect()
        except BackendError:
            return False
        return True
    poll(reconnected)      # the emulator listens again after its 0.3 s cut
    assert b.write_voltage(0.0) == 0.0


def test_emulated_device_watchdog_zeroes_the_dac():
    cfg = DaqConfig.from_yaml(YAML)
    with DaqEmulator(cfg, FirstOrderPlant(), port=0, link_watchdog_s=0.05) as emu:
        b = ModbusDaqBackend(DaqConfig.from_yaml(YAML, port=emu.port))
        b.connect()
        b.write_voltage(3000.0)

        def zeroed_by_device():
            w = emu.writes()
            return w if w[-1].source == "device_watchdog" else None
        writes = poll(zeroed_by_device)
        last = writes[-1]
        assert last.source == "device_watchdog" and last.voltage_v == 0.0
        # measured from the emulator's own record of the last host write (the host's
        # clock after write_voltage returns is later than the device's receipt)
        host = [w for w in writes if w.source != "device_watchdog"][-1]
        assert host.voltage_v > 0.0
        assert 0.05 <= last.t_s - host.t_s < 0.15
        b.close()


def test_no_current_channel_means_invalid_current():
    cfg = DaqConfig.from_dict({"current_monitor": None})
    with DaqEmulator(cfg, FirstOrderPlant(), port=0) as emu:
        b = ModbusDaqBackend(DaqConfig.from_dict({"current_monitor": None, "port": emu.port}))
        b.connect()
        s = b.read()
        assert not s.current_valid and math.isnan(s.current_a)
        b.close()
