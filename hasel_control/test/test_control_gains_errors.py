"""Gains validation and the controller's errors (no simulation; fast)."""

import numpy as np
import pytest

from hasel_control import (
    GainError,
    Gains,
    IdaPbcController,
    InvalidSetpointError,
    InvalidStateError,
    NoSetpointError,
    SamplePeriodError,
    UnreachableSetpointError,
)
from hasel_model import EquilibriumSolver, HaselModel, HaselParameters


@pytest.fixture(scope="module")
def model():
    return HaselModel(HaselParameters.default(4))


@pytest.fixture(scope="module")
def solver(model):
    return EquilibriumSolver(model)


@pytest.fixture(scope="module")
def ctl_ready(model, solver):
    ctl = IdaPbcController(model, Gains.node_rate(), equilibria=solver)
    ctl.set_setpoint(0.02)
    return ctl


@pytest.mark.parametrize("name,value,words", [
    ("K_b_tilde", float("nan"), "finite"),
    ("K_Q_tilde", float("inf"), "finite"),
    ("r55", 0.0, "> 0"),
    ("K_b_tilde", -1.0, "> 0"),
    ("K_int", [1.0, -0.1, 1.0, 1.0], ">= 0"),
    ("K_tilde", "big", "number"),
    ("K_phi_tilde", True, "number"),
    ("K_Q_tilde", [[1.0, 2.0]], "1-D"),
])
def test_bad_gain_is_refused_with_its_name(name, value, words):
    with pytest.raises(GainError) as exc:
        Gains.paper(**{name: value})
    assert name in str(exc.value) and words in str(exc.value)


def test_integral_action_needs_a_positive_gain():
    with pytest.raises(GainError, match="K_int"):
        Gains.paper(K_int=0.0)
    assert not Gains.paper(K_int=0.0, integral_action=False).integral_action


def test_gain_length_checked_against_n(model, solver):
    with pytest.raises(GainError, match="n=4"):
        IdaPbcController(model, Gains.paper(K_int=[1.0, 2.0, 3.0]), equilibria=solver)


def test_gains_round_trip_and_unknown_keys():
    g = Gains.paper(K_b_tilde=[1.0, 2.0, 3.0, 4.0])
    d = g.to_dict()
    assert all(isinstance(v, (float, list, bool)) for v in d.values())
    assert Gains.from_dict(d) == g
    with pytest.raises(GainError, match="unknown gain"):
        Gains.from_dict(dict(d, K_p=1.0))
    with pytest.raises(GainError, match="unknown gain"):
        g.replace(Kb=3.0)


def test_nan_state_raises_and_leaves_controller_unchanged(ctl_ready):
    x = np.array(ctl_ready.target.state)
    ctl_ready.compute(x, 1e-3)
    xc = ctl_ready.integral_state
    bad = x.copy()
    bad[ctl_ready.model.layout.slices["p"]][1] = np.nan
    bad[ctl_ready.model.layout.slices["Q"]][0] = np.inf
    with pytest.raises(InvalidStateError) as exc:
        ctl_ready.compute(bad, 1e-3)
    assert exc.value.blocks == ["p", "Q"] and "0 V" in str(exc.value)
    np.testing.assert_array_equal(ctl_ready.integral_state, xc)
    with pytest.raises(InvalidStateError, match="shape"):
        ctl_ready.compute(x[:-1], 1e-3)


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan"), "1ms", None])
def test_bad_sample_period(ctl_ready, dt):
    with pytest.raises(SamplePeriodError, match="dt_s"):
        ctl_ready.compute(np.array(ctl_ready.target.state), dt)


@pytest.mark.parametrize("tip", [float("nan"), float("inf"), "2cm", None])
def test_bad_setpoint(ctl_ready, tip):
    before = ctl_ready.target
    with pytest.raises(InvalidSetpointError, match="setpoint"):
        ctl_ready.set_setpoint(tip)
    assert ctl_ready.target is before


def test_unreachable_setpoint_states_the_range_and_keeps_the_old_one(ctl_ready):
    before = ctl_ready.target
    lo, hi = ctl_ready.reachable_range_m()
    with pytest.raises(UnreachableSetpointError) as exc:
        ctl_ready.set_setpoint(hi + 0.005)
    assert exc.value.reachable_m == pytest.approx((lo, hi))
    assert f"{hi * 100:.4g}" in str(exc.value) and "10000 V" in str(exc.value)
    assert ctl_ready.target is before
    with pytest.raises(UnreachableSetpointError):
        ctl_ready.set_setpoint(-0.001)


def test_compute_before_setpoint(model, solver):
    ctl = IdaPbcController(model, Gains.paper(), equilibria=solver)
    with pytest.raises(NoSetpointError, match="set_setpoint"):
        ctl.compute(model.rest_state(), 1e-3)


def test_bad_voltage_limits(model, solver):
    for kw in ({"voltage_limit_v": 0.0}, {"voltage_limit_v": float("nan")},
               {"voltage_limit_v": 5e3, "min_voltage_v": 6e3}):
        with pytest.raises(GainError):
            IdaPbcController(model, Gains.paper(), **kw)
