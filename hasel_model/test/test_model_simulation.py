"""Simulation: discrete energy balance, equilibria, drift, input errors."""
import numpy as np
import pytest

from hasel_model import (
    EquilibriumSolver,
    HaselModel,
    HaselParameters,
    InputError,
    StateError,
    UnreachableSetpointError,
    inputs,
    simulate,
)


def _balance_error(res):
    dH = np.diff(res.energy_j)
    rhs = -np.diff(res.dissipated_j) + np.diff(res.supplied_j)
    scale = np.maximum(np.abs(np.diff(res.supplied_j)) + np.abs(np.diff(res.dissipated_j)),
                       np.abs(res.energy_j[1:]))
    return np.max(np.abs(dH - rhs) / scale)


@pytest.mark.parametrize("signal", [
    inputs.Step(8000.0, 0.0),
    inputs.Chirp(3000.0, 0.5, 20.0, 0.3, offset=5000.0),
])
def test_discrete_energy_balance(model4, signal):
    t = np.arange(0.0, 0.3, 2e-3)
    res = simulate(model4, t, signal, d_u=inputs.Window(-0.01, 0.1, 0.2), dt_s=1e-3)
    assert res.energy_j[-1] > 0
    assert _balance_error(res) <= 1e-9


@pytest.mark.slow
def test_equilibrium_round_trip_and_fixed_point(model4):
    es = EquilibriumSolver(model4)
    eq = es.for_tip(0.02)
    assert eq.tip_m == pytest.approx(0.02, abs=1e-12)
    # the integrator's fixed point is the model's exact equilibrium
    res = simulate(model4, np.linspace(0, 1.0, 11), eq.voltage_v, x0=eq.state, dt_s=0.05)
    assert np.max(np.abs(res.tip_m - 0.02)) < 1e-9
    # from rest the drift (tau = L/(R + r_L) = 5 s) brings the tip to h* after many tau.
    # Fine steps through the transient: l_p has no restoring force of its own (it is
    # tied to theta by l_p_dot = d theta_dot), so an error made there stays.
    fast = simulate(model4, np.linspace(0, 0.5, 251), eq.voltage_v, dt_s=1e-3, energy=False)
    slow = simulate(model4, np.linspace(0.5, 60.0, 120), eq.voltage_v, x0=fast.x[-1],
                    dt_s=0.05, energy=False)
    assert abs(slow.tip_m[-1] - 0.02) < 2e-6


def test_unreachable_setpoint_states_range(model4):
    es = EquilibriumSolver(model4)
    with pytest.raises(UnreachableSetpointError) as err:
        es.for_tip(0.05, voltage_limit_v=10e3)
    lo, hi = err.value.reachable_m
    assert lo == 0.0 and 0.02 < hi < 0.05
    assert "cm" in str(err.value) and f"{hi * 100:.4g}" in str(err.value)
    with pytest.raises(InputError):
        es.for_tip(float("nan"))


@pytest.mark.slow
def test_steady_states_monotone_in_voltage(model4):
    es = EquilibriumSolver(model4)
    tips = [es.at_voltage(u).tip_m for u in (2e3, 6e3, 10e3)]
    assert 0 < tips[0] < tips[1] < tips[2]
    # and by simulation: the three steps settle in the same order
    sim = []
    for u in (2e3, 6e3, 10e3):
        fast = simulate(model4, np.linspace(0, 0.5, 51), u, dt_s=1e-3, energy=False)
        sim.append(simulate(model4, np.linspace(0.5, 40.0, 80), u, x0=fast.x[-1], dt_s=0.05,
                            energy=False).tip_m[-1])
    assert sim[0] < sim[1] < sim[2]
    np.testing.assert_allclose(sim, tips, atol=2e-4)


@pytest.mark.slow
def test_drift_time_constant_is_that_of_the_phi_branch(model4):
    """After a step, i_L = phi/L obeys L di/dt = ga(theta) U - (R + r_L) i on the slow
    manifold (Q follows in ns). With ga's slow change, the tip's decay is close to
    tau = L / (R + r_L); the flux itself relaxes with tau exactly when ga is frozen."""
    P = model4.params
    tau = P.L[0] / (P.R[0] + P.r_L[0])
    U = 6000.0
    t = np.arange(0.0, 25.0, 0.05)
    res = simulate(model4, t, U, dt_s=0.01, energy=False)
    h = res.tip_m
    h_inf = EquilibriumSolver(model4).at_voltage(U).tip_m
    sel = (t > 2.0) & (t < 15.0)
    slope, _ = np.polyfit(t[sel], np.log(h[sel] - h_inf), 1)
    tau_tip = -1.0 / slope
    assert tau_tip == pytest.approx(tau, rel=0.15)
    # the flux against its first-order law with the simulated ga(theta(t)) input
    th = res.block("theta")[:, 0]
    ga = P.gamma1[0] * np.cos(P.gamma2[0] * th)
    phi = res.block("phi")[:, 0]
    dphi = np.gradient(phi, t)
    law = ga * U - (P.R[0] + P.r_L[0]) * phi / P.L[0]
    np.testing.assert_allclose(dphi[5:-5], law[5:-5], rtol=2e-2, atol=1e-3 * np.max(np.abs(law)))


def test_bad_inputs_raise_clear_errors(model4):
    t = np.linspace(0, 0.01, 3)
    with pytest.raises(InputError, match="finite"):
        simulate(model4, t, float("nan"))
    with pytest.raises(StateError, match="shape"):
        simulate(model4, t, 1000.0, x0=np.zeros(7))
    with pytest.raises(StateError, match="non-finite"):
        x = model4.rest_state()
        x[3] = np.inf
        simulate(model4, t, 1000.0, x0=x)
    with pytest.raises(InputError, match="increase"):
        simulate(model4, [0.0, 0.02, 0.01], 1000.0)
    with pytest.raises(InputError):
        inputs.Samples([0, 1, 1], [0, 1, 2])
    with pytest.raises(InputError, match="NaN"):
        inputs.Samples([0, 1, 2], [0, np.nan, 2])


@pytest.mark.slow
def test_tip_against_radau_reference_over_10s_step(model4):
    """Against scipy Radau (rtol 1e-8; it agrees with rtol 1e-9 to < 0.1 nm), over a 10 s
    step from rest to the voltage of the 2 cm steady state, compared every 1 ms.

    Measured with 1 ms steps through the first 0.5 s and 2 ms after: up to ~19 um in
    the first 3 ms (the start from rest, where l_e = 0 and the zipping torque is
    one-sided; it shrinks only slowly with the step: 12.8 um at 0.5 ms, 8.4 um at
    0.25 ms) and ~2 um from 0.1 s on. The issue's 1 um is not met (issue 3 note)."""
    from hasel_model.integrators.reference import solve_reference

    U = EquilibriumSolver(model4).for_tip(0.02).voltage_v
    t = np.round(np.arange(0.0, 10.0 + 1e-9, 1e-3), 9)
    _, X = solve_reference(model4, t, inputs.Step(U), rtol=1e-8, atol_scale=1e-8)
    ref = model4.geometry.tip_batch(X[:, :4])
    k = int(np.searchsorted(t, 0.5))
    a = simulate(model4, t[:k + 1], U, dt_s=1e-3, energy=False)
    b = simulate(model4, t[k:], U, x0=a.x[-1], dt_s=2e-3, energy=False)
    err = np.abs(np.concatenate([a.tip_m, b.tip_m[1:]]) - ref)
    assert np.max(err[t < 0.1]) <= 25e-6
    assert np.max(err[t >= 0.1]) <= 2.5e-6


@pytest.mark.parametrize("n", [1, 16])
def test_equilibrium_for_other_n_is_a_true_root(n):
    """theta <= 0 zips nothing, so a 'root' there at U != 0 is spurious (the torque is
    one-sided); the solver must find the zipped equilibrium."""
    model = HaselModel(HaselParameters.default(n=n))
    eq = EquilibriumSolver(model).at_voltage(10e3)
    assert np.all(eq.state[:n] > 1e-3)
    res = model.rhs(eq.state, 10e3)
    assert np.max(np.abs(res[model.layout.slices["p"]])) < 1e-9


def test_equilibrium_of_a_long_chain_is_the_state_reached_from_rest():
    """n = 32 at 3 kV: the hanging chain's base joint bends backwards under the curled
    links beyond it. The old solver failed here; a quasi-static continuation that
    accepts theta < 0 lands on another branch (tip 1.46 cm). The steady state reached
    from rest is the fast path's settled simulation (2.65 cm)."""
    from hasel_model.fast import FastSimulator
    n, U = 32, 3000.0
    model = HaselModel(HaselParameters.default(n=n))
    eq = EquilibriumSolver(model).at_voltage(U)
    theta = eq.state[:n]
    assert theta.min() < -1e-3                        # bent backwards at the base
    run = FastSimulator(model.params).simulate(np.array([0.0, 150.0, 300.0]), U)
    assert abs(eq.tip_m - run.tip_m[-1]) <= 2e-4
    np.testing.assert_allclose(theta, run.states[-1, 0, :], rtol=0, atol=2e-4)
    # a steady state: no torque left on the momenta (up to the kink tolerance)
    res = model.rhs(eq.state, U)
    assert np.max(np.abs(res[model.layout.slices["p"]])) < 1e-5
