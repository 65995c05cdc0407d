"""The backend registry: the driver's ``backend`` setting picks mock or real hardware."""
import math
import subprocess
import sys

import pytest

from hasel_driver.backend import Backend, BackendError
from hasel_driver.backends import BACKENDS, BackendConfigError, make_backend, register_backend
from hasel_driver.mock_backend import MockBackend
from hasel_driver.modbus_daq import ModbusDaqBackend


def test_registry_holds_mock_and_modbus():
    assert {"mock", "modbus"} <= set(BACKENDS)
    assert isinstance(make_backend("mock"), MockBackend)
    b = make_backend("modbus", {"daq_host": "192.0.2.10", "daq_port": 1502, "daq_timeout_s": 0.0,
                                "daq_config_file": ""})
    assert isinstance(b, ModbusDaqBackend)
    assert "192.0.2.10" in b.describe() and "1502" in b.describe()


def test_unknown_backend_names_the_choices():
    with pytest.raises(BackendConfigError, match="unknown backend 'labjack'.*mock.*modbus"):
        make_backend("labjack")
    with pytest.raises(BackendConfigError, match="cannot load"):
        make_backend("no_such_module_xyz:make")


def test_module_factory_and_registration():
    b = make_backend("hasel_driver.mock_backend:make_mock_backend", {"amplifier_range_v": 5e3})
    assert isinstance(b, MockBackend) and b.range_v == 5e3
    register_backend("test_mock", lambda settings: MockBackend(range_v=settings["r"]))
    try:
        assert make_backend("test_mock", {"r": 500.0}).range_v == 500.0
    finally:
        BACKENDS.pop("test_mock")
    register_backend("not_a_backend", lambda settings: object())
    try:
        with pytest.raises(BackendConfigError, match="not a hasel_driver.backend.Backend"):
            make_backend("not_a_backend")
    finally:
        BACKENDS.pop("not_a_backend")
    with pytest.raises(BackendConfigError):
        register_backend("a:b", MockBackend)


def test_mock_backend_follows_the_backend_contract():
    t = [0.0]
    b = MockBackend(range_v=10_000.0, clock=lambda: t[0])
    assert isinstance(b, Backend)
    with pytest.raises(BackendError):
        b.write_voltage(1.0)
    b.connect()
    assert b.write_voltage(2e4) == 10_000.0           # clamps again
    assert b.write_voltage(math.nan) == 0.0           # non-finite: 0 V
    b.write_voltage(4000.0)
    t[0] = 1.0
    s = b.read()
    assert s.voltage_v == 4000.0 and s.tip_valid and s.tip_m == pytest.approx(2e-10 * 4000.0 ** 2)
    b.close()
    b.close()                                          # idempotent
    with pytest.raises(BackendError):
        b.read()


def test_mock_backend_does_not_import_pymodbus():
    code = ("import sys; from hasel_driver.backends import make_backend; b = make_backend('mock');"
            "b.connect(); b.write_voltage(1.0); b.read(); print('pymodbus' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
