"""The fast path (hasel_model.fast): accuracy against the full model, equilibria, errors."""
import numpy as np
import pytest

from hasel_model import EquilibriumSolver, HaselModel, HaselParameters, InputError, Plant, inputs, simulate
from hasel_model.fast import FastSimulator
from hasel_model.integrators.reference import solve_reference


def _ref_tip(model, t, signal, rtol=1e-9, **kw):
    _, X = solve_reference(model, t, signal, rtol=rtol, atol_scale=rtol, **kw)
    return model.geometry.tip_batch(X[:, model.layout.slices["theta"]]), X


def test_ten_second_step_within_one_micrometre_of_radau(model4):
    """The issue's accuracy test: 10 s step to U* (steady h = 2 cm), tip at 1 kHz."""
    U = EquilibriumSolver(model4).for_tip(0.02).voltage_v
    t = np.round(np.arange(0.0, 10.0 + 5e-4, 1e-3), 9)
    tip_ref, _ = _ref_tip(model4, t, inputs.Step(U))
    res = simulate(model4, t, U, method="fast")
    assert np.max(np.abs(res.tip_m - tip_ref)) <= 1e-6
    assert res.tip_m.max() > 0.025          # the overshoot before the drift is followed


@pytest.mark.parametrize("n", [1, 16])
def test_other_sizes_against_radau(n):
    model = HaselModel(HaselParameters.default(n=n))
    t = np.round(np.arange(0.0, 0.2 + 5e-4, 1e-3), 9)
    # rtol 1e-8 (1e-9 crawls for n = 1; for n = 4 the two agree to < 0.1 nm)
    tip_ref, _ = _ref_tip(model, t, inputs.Step(6000.0), rtol=1e-8)
    res = simulate(model, t, 6000.0, method="fast")
    assert np.max(np.abs(res.tip_m - tip_ref)) <= 1e-6 * max(1.0, n / 4)


@pytest.mark.slow
def test_zero_order_hold_input_with_jumps_against_the_discrete_gradient(model4):
    """A chirp held at 100 Hz plus a torque window: the kernel stops at every jump.

    scipy's Radau cannot restart at the full model's voltage jumps (the R*C transient
    asks for steps below the float spacing), so the reference here is the
    structure-preserving integrator at 0.25 ms steps, which takes each step's exact
    input mean and agrees with Radau to ~2 um after a jump's first milliseconds
    (docs/model.md)."""
    t_u = np.arange(0.0, 1.0, 0.01)
    v = 5000.0 + 3000.0 * np.sin(2 * np.pi * (0.5 + 2.0 * t_u) * t_u)
    u = inputs.Samples(t_u, v, hold="zoh")
    du = inputs.Window(-0.005, 0.3, 0.6)
    t = np.round(np.arange(0.0, 1.0 + 5e-4, 1e-3), 9)
    ref = simulate(model4, t, u, d_u=du, dt_s=2.5e-4, energy=False)
    res = simulate(model4, t, u, d_u=du, method="fast")
    assert np.max(np.abs(res.tip_m - ref.tip_m)) <= 5e-6
    # the rebuilt full state: l_p on the invariant curve, Q = C V_C
    sl = model4.layout.slices
    np.testing.assert_allclose(res.x[:, sl["l_p"]], ref.x[:, sl["l_p"]], rtol=0, atol=1e-8)
    # 0.15 % in the first 2 ms, where the DG itself errs most (docs/model.md)
    np.testing.assert_allclose(res.x[:, sl["Q"]], ref.x[:, sl["Q"]], rtol=2e-3)


@pytest.mark.parametrize("rtol, atol_m", [(1e-6, 0.2e-6), (3e-6, 0.4e-6), (1e-5, 1e-6)])
def test_one_kilohertz_held_chirp_against_a_tight_solution(model4, rtol, atol_m):
    """A 1 kHz record's staircase: every held change is a breakpoint (jump_v = 0).

    Stepping across the small changes instead (jump_v = 200 V, the old default) is
    ~10x less accurate here at rtol 1e-5 (docs/model.md); the bound would fail."""
    t = np.round(np.arange(0.0, 3.0 + 5e-4, 1e-3), 9)
    v = 5000.0 + 4500.0 * np.sin(2 * np.pi * (0.5 + 1.0 * t) * t)
    ref = FastSimulator(model4.params, rtol=1e-9).simulate(t, (t, v))
    run = FastSimulator(model4.params, rtol=rtol).simulate(t, (t, v))
    assert np.max(np.abs(run.tip_m - ref.tip_m)) <= atol_m
    # replaying its own steps (what identification's fit does) gives the run again, up
    # to the Newton iterations (the adaptive run refreshes its Jacobian at rejections)
    again = FastSimulator(model4.params, rtol=rtol).simulate(t, (t, v), steps=run.step_times_s)
    assert np.max(np.abs(again.tip_m - run.tip_m)) <= 0.5 * atol_m


def test_equilibrium_is_reached_from_rest(model4):
    eq = EquilibriumSolver(model4).for_tip(0.02)
    t = np.linspace(0.0, 80.0, 801)
    res = simulate(model4, t, eq.voltage_v, method="fast")
    # drift tau = L / (R + r_L) = 5 s: after 16 tau the remaining offset is ~1e-7 of it
    assert res.tip_m[-1] == pytest.approx(0.02, abs=2e-8)
    # and the fast path holds the exact equilibrium as a fixed point
    hold = simulate(model4, t[:11], eq.voltage_v, x0=eq.state, method="fast")
    assert np.max(np.abs(hold.tip_m - 0.02)) < 1e-9


def test_plant_fast_matches_simulate(model4):
    U = 7000.0
    t = np.round(np.arange(0.0, 0.2 + 5e-4, 1e-3), 9)
    res = simulate(model4, t, U, method="fast")
    plant = Plant(model4, method="fast")
    tips = [plant.tip_m]
    for _ in range(t.size - 1):
        plant.advance(U, 1e-3)
        tips.append(plant.tip_m)
    np.testing.assert_allclose(tips, res.tip_m, rtol=0, atol=5e-7)
    x = plant.state
    plant.state = x                       # full state round trip
    assert plant.tip_m == pytest.approx(tips[-1], abs=1e-15)
    assert plant.current_a == pytest.approx(model4.output(x), rel=1e-6)


def test_plant_fast_full_state_against_the_full_model(model4):
    """The fast plant's l_p and Q (not states of its reduced model) match a tight
    solution of the full PH model, and Q = C(theta, l_p) V_C with the geometry's C."""
    U, T = 7000.0, 0.2
    _, X = _ref_tip(model4, np.array([0.0, T]), inputs.Constant(U))
    plant = Plant(model4, method="fast")
    for _ in range(200):
        plant.advance(U, T / 200)
    x, ref = model4.layout.split(plant.state), model4.layout.split(X[-1])
    np.testing.assert_allclose(x["theta"], ref["theta"], rtol=0, atol=1e-6)
    np.testing.assert_allclose(x["l_p"], ref["l_p"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(x["Q"], ref["Q"], rtol=1e-5, atol=0)
    C = model4.geometry.capacitance(x["theta"], x["l_p"])
    V_C = plant.solver.simulator.derivative(plant.solver.reduced_state, U)[1][1]
    np.testing.assert_allclose(x["Q"], C * V_C, rtol=1e-12, atol=0)


def test_bad_inputs_raise_clear_errors(model4):
    fs = FastSimulator(model4.params)
    t = np.linspace(0, 0.1, 11)
    with pytest.raises(InputError, match="finite"):
        fs.simulate(t, float("nan"))
    with pytest.raises(InputError, match="shape"):
        fs.simulate(t, 100.0, x0=np.zeros((4, 4)))
    with pytest.raises(InputError, match="increasing"):
        fs.simulate(t[::-1], 100.0)
    with pytest.raises(InputError, match="method"):
        simulate(model4, t, 100.0, method="rk4")
    with pytest.raises(KeyError, match="no element parameter"):
        FastSimulator(model4.params, {"hysteresis.k": 1.0})
    with pytest.raises(InputError, match="rtol"):
        FastSimulator(model4.params, rtol=float("nan"))


@pytest.mark.parametrize("method", ["fast", "dg"])
def test_plant_snapshot_restore_replays_the_same_period(model4, method):
    """What the sim's retry of a failed period relies on: restore() puts the plant back
    exactly, and the cached full state and current follow every change of the state."""
    plant = Plant(model4, method=method)
    plant.advance(6000.0, 0.02)
    snap = plant.snapshot()
    x_snap, i_snap = plant.state.copy(), plant.current_a
    plant.advance(7000.0, 0.01)
    x_a, i_a = plant.state.copy(), plant.current_a
    assert np.max(np.abs(x_a - x_snap)) > 0 and i_a != i_snap
    plant.restore(snap)
    np.testing.assert_array_equal(plant.state, x_snap)
    assert plant.current_a == i_snap and plant.time_s == pytest.approx(0.02)
    if method == "fast":
        # the same period again, up to the tolerance (the step-size memory differs; the
        # DG's refitted blocks differ more, by up to its 1 ms-step error)
        plant.advance(7000.0, 0.01)
        th = model4.layout.slices["theta"]
        np.testing.assert_allclose(plant.state[th], x_a[th], rtol=0, atol=1e-7)
        assert abs(plant.current_a - i_a) <= 1e-6 * abs(i_a)
    other = Plant(model4, method="dg" if method == "fast" else "fast")
    with pytest.raises(InputError, match="snapshot"):
        other.restore(snap)


def test_a_run_that_cannot_progress_stops_with_a_clear_error(model4, monkeypatch):
    """The step budget: a run that would crawl (Newton failing at every step size, seen
    after a replay broke off in a diagnosis fit) raises instead of hanging. Here the
    budget is shrunk so that an ordinary run exhausts it."""
    from hasel_model import ConvergenceError
    monkeypatch.setattr(FastSimulator, "attempt_budget", staticmethod(lambda n_out, n_knots: (20, 5)))
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ConvergenceError, match="no progress within 20 step attempts"):
        FastSimulator(model4.params).simulate(t, 8000.0)
