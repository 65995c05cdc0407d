"""SimRig core and plant factory: the guard is in the path, names map to elements."""
import math

import pytest

from hasel_driver.safety import GuardConfig
from hasel_model import HaselModel, HaselParameters
from hasel_model.extensions import ModelElement
from hasel_sim.plant_factory import (
    UnknownExtensionError,
    available_extensions,
    build_model,
    parse_extension_params,
)
from hasel_sim.sensor_model import SensorConfig
from hasel_sim.sim_core import SimRig


@pytest.fixture(scope="module")
def model():
    return HaselModel(HaselParameters.default(n=4))


def test_guard_clamps_slews_and_watchdog_zeroes(model):
    rig = SimRig(model, 0.01, guard_config=GuardConfig(slew_limit_v_per_s=1e5,
                                                      watchdog_timeout_s=0.05),
                 sensor_config=SensorConfig.ideal())
    assert rig.command(math.nan).accepted is False
    assert rig.command(1e9).applied_target_v == 10_000.0
    r = rig.tick()
    assert r.applied_voltage_v == 0.0          # first tick starts from 0 V at t = 0
    r = rig.tick()
    assert r.applied_voltage_v == pytest.approx(1000.0)   # 1e5 V/s * 10 ms
    for _ in range(8):
        r = rig.tick()                          # no more commands: watchdog after 50 ms
    assert rig.guard.faulted and "watchdog" in rig.guard.status().fault_reason
    assert r.applied_voltage_v < 1000.0 * 5
    assert r.reading.tip_m == pytest.approx(r.tip_m)


def test_disturbance_is_validated_and_applied(model):
    rig = SimRig(model, 0.01, sensor_config=SensorConfig.ideal())
    with pytest.raises(ValueError, match="d_a_v"):
        rig.set_disturbance(0.0, math.nan)
    rig.set_disturbance(0.0, -30.0)
    rig.command(0.0)
    assert rig.tick().applied_voltage_v == -30.0


def test_extension_names_resolve_and_errors_are_specific():
    found = available_extensions()
    assert all(issubclass(c, ModelElement) for c in found.values())
    with pytest.raises(UnknownExtensionError, match="available"):
        build_model(HaselParameters.default(n=4), ["no_such_effect"])
    with pytest.raises(ValueError, match="not enabled"):
        build_model(HaselParameters.default(n=4), [], "{leakage: {R_leak: 1.0}}")
    assert parse_extension_params("") == {}
    with pytest.raises(ValueError, match="mapping"):
        parse_extension_params("[1, 2]")
    if found:
        name, cls = sorted(found.items())[0]
        m = build_model(HaselParameters.default(n=4), [name])
        assert [type(e) for e in m.extensions] == [cls]
        m2 = build_model(HaselParameters.default(n=4), [f"{cls.__module__}:{cls.__name__}"])
        assert [type(e) for e in m2.extensions] == [cls]


def test_non_converging_period_is_retried_in_substeps(model):
    from hasel_model import ConvergenceError

    rig = SimRig(model, 0.01, sensor_config=SensorConfig.ideal())
    real_advance = rig.plant.advance
    calls = []

    def flaky(u, duration_s, **kw):
        calls.append(duration_s)
        if duration_s > 0.006:
            raise ConvergenceError("forced")
        real_advance(u, duration_s, **kw)
    rig.plant.advance = flaky
    rig.command(5000.0)
    rig.tick()
    r = rig.tick()
    assert rig.substep_retries == 2 and calls[-2:] == [0.005, 0.005]
    assert r.time_s == pytest.approx(0.02) and rig.plant.time_s == pytest.approx(0.02)
