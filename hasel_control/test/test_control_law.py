"""The law itself: the paper's beta, the pseudo-inverse, saturation, anti-windup,
bumpless setpoint changes, and the linearised closed loop (no long simulation)."""
import numpy as np
import pytest

from hasel_control import Gains, IdaPbcController
from hasel_control.linearise import closed_loop_eigenvalues
from hasel_model import EquilibriumSolver, HaselModel, HaselParameters


@pytest.fixture(scope="module")
def model():
    return HaselModel(HaselParameters.default(4))


@pytest.fixture(scope="module")
def solver(model):
    return EquilibriumSolver(model)


def _perturbed(model, x, seed):
    rng = np.random.default_rng(seed)
    s = model.layout.slices
    y = np.array(x, float)
    y[s["theta"]] *= 1 + 0.3 * rng.standard_normal(model.n)
    y[s["p"]] = 1e-5 * rng.standard_normal(model.n)
    y[s["phi"]] *= 1 + 0.2 * rng.standard_normal(model.n)
    y[s["Q"]] *= 1 + 0.2 * rng.standard_normal(model.n)
    return y


def _desired_rate(ctl, x, xc):
    """The paper's closed-loop charge row, written out independently."""
    g = ctl.gains.resolve(ctl.n)
    m = ctl.model
    s, t = m.split(x), m.split(np.array(ctl.target.state))
    q = (-g["K_b_tilde"] * (s["theta"] - t["theta"]) - s["p"] / m.M
         - g["r55"] * g["K_Q_tilde"] * (s["Q"] - t["Q"]))
    if ctl.gains.integral_action:
        q = q - g["r55"] * g["K_int"] * (s["Q"] - xc)
    return q


def test_single_subsystem_matches_the_desired_charge_rate_exactly():
    m1 = HaselModel(HaselParameters.default(1).replace(g=0.0))  # see docs/control.md (n = 1)
    ctl = IdaPbcController(m1, Gains.paper(K_int=2.0))
    ctl.set_setpoint(0.002)
    for seed in range(3):
        x = _perturbed(m1, ctl.target.state, seed)
        xc = x[m1.layout.slices["Q"]] * 0.7
        u = ctl.unsaturated_voltage(x, xc)
        qdot = m1.rhs(x, u)[m1.layout.slices["Q"]]
        np.testing.assert_allclose(qdot, _desired_rate(ctl, x, xc), rtol=1e-7, atol=1e-12)


def test_four_subsystems_give_the_least_squares_voltage(model, solver):
    ctl = IdaPbcController(model, Gains.paper(), equilibria=solver)
    ctl.set_setpoint(0.02)
    x = _perturbed(model, ctl.target.state, 7)
    xc = x[model.layout.slices["Q"]] * 1.1
    u = ctl.unsaturated_voltage(x, xc)
    a = model.input_map(x)[model.layout.slices["Q"]]
    resid = model.rhs(x, u)[model.layout.slices["Q"]] - _desired_rate(ctl, x, xc)
    # the residual is orthogonal to R_bar ga, and any other voltage does worse
    assert abs(a @ resid) <= 1e-9 * np.linalg.norm(a) * np.linalg.norm(resid)
    for du in (-1.0, 1.0):
        worse = model.rhs(x, u + du)[model.layout.slices["Q"]] - _desired_rate(ctl, x, xc)
        assert np.linalg.norm(worse) > np.linalg.norm(resid)


def test_target_is_a_fixed_point(model, solver):
    ctl = IdaPbcController(model, Gains.node_rate(), equilibria=solver)
    tgt = ctl.set_setpoint(0.02)
    out = ctl.compute(np.array(tgt.state), 1e-3)
    assert out.voltage_v == pytest.approx(tgt.voltage_v, rel=1e-9)
    assert abs(out.error_m) < 1e-12 and not out.saturated


def test_saturation_and_conditional_integration(model, solver):
    ctl = IdaPbcController(model, Gains.node_rate(), equilibria=solver, voltage_limit_v=9e3)
    ctl.set_setpoint(0.02)
    x = model.rest_state()                # far below the target: U wants > 9 kV
    first = ctl.compute(x, 1e-3)
    assert first.saturated and first.voltage_v == 9e3 and first.voltage_unsaturated_v > 9e3
    xc = ctl.integral_state
    for _ in range(50):
        out = ctl.compute(x, 1e-3)
        assert out.voltage_v == 9e3 and out.integral_frozen
    np.testing.assert_array_equal(ctl.integral_state, xc)   # no wind-up
    # beyond the target the integral moves the voltage down, away from the limit: it runs
    over = np.array(ctl.target.state)
    over[model.layout.slices["theta"]] *= 1.5
    out = ctl.compute(over, 1e-3)
    assert not out.integral_frozen
    assert not np.allclose(ctl.integral_state, xc)
    # the lower limit too
    ctl2 = IdaPbcController(model, Gains.node_rate(), equilibria=solver, voltage_limit_v=9e3,
                            min_voltage_v=0.0)
    ctl2.set_setpoint(0.005)
    out = ctl2.compute(np.array(ctl.target.state), 1e-3)
    assert out.voltage_v == 0.0 and out.saturated and out.integral_frozen


def test_setpoint_change_is_bumpless_with_integral_action(model, solver):
    for ia, bump_expected in ((True, False), (False, True)):
        ctl = IdaPbcController(model, Gains.node_rate(integral_action=ia), equilibria=solver)
        tgt = ctl.set_setpoint(0.02)
        x = np.array(tgt.state)
        before = ctl.compute(x, 1e-3).voltage_unsaturated_v
        ctl.set_setpoint(0.015)
        after = ctl.unsaturated_voltage(x)
        if bump_expected:
            assert abs(after - before) > 100.0      # the proportional kick of K~_b
        else:
            assert after == pytest.approx(before, abs=1e-6 * abs(before))


def test_reset_restarts_the_integral_at_the_current_charge(model, solver):
    ctl = IdaPbcController(model, Gains.node_rate(), equilibria=solver)
    tgt = ctl.set_setpoint(0.02)
    x = _perturbed(model, tgt.state, 3)
    for _ in range(5):
        ctl.compute(x, 1e-3)
    ctl.reset()
    assert np.all(np.isnan(ctl.integral_state))
    ctl.compute(x, 1e-3)
    q = x[model.layout.slices["Q"]]
    assert np.max(np.abs(ctl.integral_state - q)) < 1e-3 * np.max(np.abs(q)) + 1e-3 * 1e-3 * 1e4


def test_linearised_loop_dimensions_and_rate_behaviour(model, solver):
    n = model.n
    paper = IdaPbcController(model, Gains.paper(integral_action=False), equilibria=solver)
    paper.set_setpoint(0.02)
    node = IdaPbcController(model, Gains.node_rate(), equilibria=solver)
    node.set_setpoint(0.02)
    assert len(closed_loop_eigenvalues(paper)) == 4 * n
    assert len(closed_loop_eigenvalues(node)) == 4 * n + 1
    for ctl in (paper, node):
        assert np.max(closed_loop_eigenvalues(ctl).real) < 0
        for T in (1e-3, 2e-3):
            assert np.max(np.abs(closed_loop_eigenvalues(ctl, T))) < 1.0

    def slowest_rate(ctl, T):
        s = np.log(closed_loop_eigenvalues(ctl, T).astype(complex)) / T
        drift = np.abs(s.real + 0.15) < 0.05          # the n inductor modes
        return -np.max(s[~drift].real)
    # paper gains: the sampled law is an integrator per sample -> speed halves at 500 Hz
    r1, r2 = slowest_rate(paper, 1e-3), slowest_rate(paper, 2e-3)
    assert r1 / r2 == pytest.approx(2.0, rel=0.15)
    # node-rate gains: the same closed loop at both rates
    assert slowest_rate(node, 1e-3) == pytest.approx(slowest_rate(node, 2e-3), rel=0.05)


def test_integral_is_held_while_the_chain_is_bent_backwards(model, solver):
    """theta_i < 0 everywhere: nothing zips, no voltage has grip, so the integral must not
    wind up there (it would be released as an overshoot once the chain is back); just
    past straight (one joint forward) it integrates again."""
    ctl = IdaPbcController(model, Gains.node_rate(), equilibria=solver)
    ctl.set_setpoint(0.02)
    x = model.rest_state()
    x[model.layout.slices["theta"]] = -0.02
    first = ctl.compute(x, 1e-2)
    xc = ctl.integral_state
    for _ in range(20):
        out = ctl.compute(x, 1e-2)
        assert out.behind_straight and out.integral_frozen
    np.testing.assert_array_equal(ctl.integral_state, xc)
    assert first.voltage_v == ctl.voltage_limit_v          # it still asks for all it has
    fwd = x.copy()
    fwd[model.layout.slices["theta"].start] = 0.01
    out = ctl.compute(fwd, 1e-2)
    assert not out.behind_straight
