"""The Peano family: geometry against Kellaris et al. 2019's closed form, gradients
against finite differences, PH structure and energy balance, equilibria, the fast
path against a tight reference integration, parameter files and the family interface."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hasel_model import InputError, ParameterError, Plant, family_of, load_parameters, make_model
from hasel_model.extensions import ModelElement
from hasel_model.peano import PeanoEquilibriumSolver, PeanoFastSimulator, PeanoModel, PeanoParameters


@pytest.fixture(scope="module")
def params():
    return PeanoParameters.published()


@pytest.fixture(scope="module")
def model(params):
    return PeanoModel(params)


def _state(model, q, p=0.0, V=0.0):
    C = model.geometry.capacitance(q)
    return model.layout.join({"q": q, "p": p, "Q": C * V})


class Leak(ModelElement):
    """A test-local leakage conductance (the catalogue's form: R_QQ += 1/R_leak)."""

    name = "leakage"

    def add_structure(self, xs, JR, idx):
        q = idx("Q")
        JR[q, q] -= 1.0 / self.params["R_leak"]


@pytest.mark.parametrize("alpha", [0.3, 0.6, 1.0, 1.3, 1.5])
def test_zipping_force_is_kellaris_closed_form(params, alpha):
    """-dH_Q/dq at constant V equals Kellaris et al. 2019's force
    eps0 eps_r w V^2/(4t) cos(alpha)/(1 - cos(alpha)) of one pouch (the stack is in
    series, so the same force), with our independent geometry."""
    m = PeanoModel(params)
    g = m.geometry
    q = float(g.q_of_alpha(alpha))
    V = 4000.0
    geo = g.evaluate(q)
    force = 0.5 * V * V * geo.C_q
    assert geo.alpha == pytest.approx(alpha, rel=1e-12)
    assert force == pytest.approx(float(g.kellaris_force(alpha, V)), rel=1e-6)


def test_rest_geometry(model):
    g = model.geometry
    x0 = g.evaluate(0.0)
    assert x0.x == pytest.approx(0.0, abs=1e-15)
    assert g.evaluate(g.q_max).x == pytest.approx(model.params.L_e, rel=1e-12)
    # the full stroke of 14 pouches of 9.86 mm, from Kellaris' fill rule
    assert 0.02 < g.q_max < 0.03
    assert model.tip_m(model.rest_state()) == 0.0


def fd_gradient(model, x, h):
    g = np.empty(model.size)
    for i in range(model.size):
        e = np.zeros(model.size)
        e[i] = h[i]
        Hs = [model.hamiltonian(x + k * e) for k in (-2, -1, 1, 2)]
        g[i] = (Hs[0] - 8 * Hs[1] + 8 * Hs[2] - Hs[3]) / (12 * h[i])
    return g


@pytest.mark.parametrize("q_frac", [0.01, 0.2, 0.5, 0.8, 0.97])
def test_gradient_matches_finite_differences(model, q_frac):
    rng = np.random.default_rng(int(q_frac * 100))
    q = q_frac * model.geometry.q_max
    x = _state(model, q, p=rng.normal(0, 0.01), V=rng.uniform(1e3, 8e3))
    g = model.gradient(x)
    fd = fd_gradient(model, x, h=np.array([1e-7, 1e-4, 1e-9]))
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-9 * np.max(np.abs(g)))


@pytest.mark.parametrize("q", [-2e-5, 0.0245])
def test_gradient_beyond_the_zipping_limits(model, q):
    """Below rest (barrier, continued capacitance) and beyond full zip (barrier)."""
    x = _state(model, q, p=0.003, V=5e3)
    g = model.gradient(x)
    fd = fd_gradient(model, x, h=np.array([1e-9, 1e-4, 1e-9]))
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-9 * np.max(np.abs(g)))


def test_structure_and_power_balance(model):
    rng = np.random.default_rng(3)
    m2 = PeanoModel(model.params, [Leak(R_leak=3e8)])
    for mm in (model, m2):
        for _ in range(5):
            q = rng.uniform(-1e-5, 1.05 * mm.geometry.q_max)
            x = _state(mm, q, p=rng.normal(0, 0.01), V=rng.uniform(0, 8e3))
            mm.check_structure(x)
            J = mm.interconnection(x)
            np.testing.assert_allclose(J, -J.T, atol=0)
            u, du, da = rng.uniform(0, 8e3), rng.normal(0, 0.1), rng.normal(0, 50)
            pb = mm.power_balance(x, u, d_u=du, d_a=da)
            assert pb["dissipated"] >= 0
            assert pb["dH_dt"] == pytest.approx(pb["supplied"] - pb["dissipated"],
                                                rel=1e-10, abs=1e-15)


def _reference(model, t, U_of_t, x0=None):
    x0 = model.rest_state() if x0 is None else x0
    sol = solve_ivp(lambda tt, x: model.rhs(x, U_of_t(tt)), (t[0], t[-1]), x0, t_eval=t,
                    method="Radau", rtol=1e-9, atol=[1e-12, 1e-12, 1e-16], max_step=0.01)
    assert sol.success
    return sol.y.T


def test_energy_balance_along_a_trajectory(model):
    """H(t) - H(0) = int (y U - grad^T R grad) dt along a tight solution of a step, the
    integral carried as an extra state of the same solve."""
    U = 5000.0

    def f(tt, z):
        x = z[:-1]
        pb = model.power_balance(x, U)
        return np.concatenate([model.rhs(x, U), [pb["supplied"] - pb["dissipated"]]])

    z0 = np.concatenate([model.rest_state(), [0.0]])
    t = np.linspace(0.0, 0.25, 26)
    sol = solve_ivp(f, (0.0, 0.25), z0, t_eval=t, method="Radau", rtol=1e-10,
                    atol=[1e-12, 1e-12, 1e-16, 1e-12], max_step=0.01)
    assert sol.success
    H = np.array([model.hamiltonian(z[:-1]) for z in sol.y.T])
    scale = np.max(np.abs(H - H[0]))
    assert scale > 1e-4
    np.testing.assert_allclose(H - H[0], sol.y[-1], rtol=0, atol=1e-6 * scale)


@pytest.mark.slow
def test_fast_path_against_the_reference(model, params):
    """A 5.5 kV pulse with a 50 ms ramp, on and off: the compiled path within 2 um of
    Radau at rtol 1e-9 on the model's own right-hand side."""
    def U(tt):
        return 5500.0 * float(np.clip(tt / 0.05, 0, 1)) * (tt < 1.0)

    t = np.linspace(0.0, 1.6, 801)
    X = _reference(model, t, U)
    tk = np.arange(0.0, 1.6, 1e-3)
    fs = PeanoFastSimulator(params)
    run = fs.simulate(t, (tk, np.array([U(a + 0.5e-3) for a in tk])))
    tip_ref = X[:, 0] - model.q_rest
    assert np.max(tip_ref) > 4e-3
    # the fast path holds each 1 ms sample; the reference follows the ramp exactly
    np.testing.assert_allclose(run.tip_m, tip_ref, rtol=0, atol=2e-6)
    np.testing.assert_allclose(run.row("Q"), X[:, 2], rtol=0, atol=1e-3 * np.max(X[:, 2]))


def test_fast_path_with_leakage_matches_the_extended_model(params):
    m2 = PeanoModel(params, [Leak(R_leak=2e8)])
    t = np.linspace(0.0, 0.5, 251)
    X = _reference(m2, t, lambda tt: 6000.0)
    run = PeanoFastSimulator(params, {"leakage.R_leak": 2e8}).simulate(t, 6000.0)
    np.testing.assert_allclose(run.tip_m, X[:, 0] - m2.q_rest, rtol=0, atol=2e-6)
    # the divider shows: the steady capacitor voltage is R_leak/(r + R_leak) U
    assert run.tip_m[-1] < PeanoFastSimulator(params).simulate(t, 6000.0).tip_m[-1]


@pytest.mark.parametrize("U", [2000.0, 5500.0, 8000.0])
def test_equilibrium_is_a_fixed_point_reached_from_rest(model, params, U):
    eq = PeanoEquilibriumSolver(model).at_voltage(U)
    f = model.rhs(eq.state, U)
    scale = params.m * params.g
    assert abs(f[1]) < 1e-9 * scale and abs(f[0]) == 0.0
    assert abs(f[2]) < 1e-12 * eq.state[2] + 1e-18
    run = PeanoFastSimulator(params).simulate(np.array([0.0, 10.0, 12.0]), U)
    assert run.tip_m[-1] == pytest.approx(eq.tip_m, abs=1e-6)


def test_for_tip_inverts_at_voltage(model):
    sol = PeanoEquilibriumSolver(model)
    e = sol.for_tip(0.004)
    assert e.tip_m == pytest.approx(0.004, abs=1e-10)
    assert 0 < e.voltage_v < 10_000
    from hasel_model import UnreachableSetpointError
    with pytest.raises(UnreachableSetpointError, match="not reachable"):
        sol.for_tip(0.05)


def test_parameter_file_round_trip_and_families(tmp_path, params):
    path = tmp_path / "peano.yaml"
    params.save_yaml(path)
    back = load_parameters(path)
    assert isinstance(back, PeanoParameters) and back.allclose(params)
    assert family_of(back).name == "peano"
    assert isinstance(make_model(back), PeanoModel)
    fam = family_of(back)
    assert fam.parameter_names()["b"] == "N*m*s" and fam.parameter_names()["r"] == "ohm"
    # a curling file without the key is curling; with it, too
    from hasel_model import HaselModel, HaselParameters
    cp = HaselParameters.default(2)
    cpath = tmp_path / "curl.yaml"
    cp.save_yaml(cpath)
    assert "family: curling" in cpath.read_text()
    assert isinstance(make_model(load_parameters(cpath)), HaselModel)
    stripped = tmp_path / "old.yaml"
    stripped.write_text("\n".join(ln for ln in cpath.read_text().splitlines()
                                  if not ln.startswith("family")))
    assert load_parameters(stripped).allclose(cp)
    with pytest.raises(ParameterError, match="load_parameters"):
        HaselParameters.load_yaml(path)
    with pytest.raises(ParameterError, match="unknown actuator family"):
        (tmp_path / "bad.yaml").write_text("family: bellows\n")
        load_parameters(tmp_path / "bad.yaml")


def test_bad_parameters_raise(params):
    with pytest.raises(ParameterError, match="L_e < L_p"):
        params.replace(L_e=0.02)
    with pytest.raises(ParameterError, match="'r'"):
        params.replace(r=-1.0)
    with pytest.raises(ParameterError, match="n_pouches must be an integer"):
        params.replace(n_pouches=2.5)


def test_plant_runs_the_peano_family(model, params):
    plant = Plant(model, method="fast")
    for _ in range(100):
        plant.advance(5500.0, 0.01)
    run = PeanoFastSimulator(params).simulate(np.array([0.0, 1.0]), 5500.0)
    assert plant.tip_m == pytest.approx(run.tip_m[-1], abs=1e-7)
    x = plant.state
    assert x.shape == (3,) and plant.current_a == pytest.approx(model.output(x), rel=1e-6)
    with pytest.raises(InputError, match="method='fast'"):
        Plant(model, method="dg")


def test_mechanical_slots_act_in_the_stacks_coordinate(params):
    """tip_load.m_L adds to the moving mass and the weight: the stack settles where the
    model with m + m_L does; a Maxwell creep element relaxes (z -> 0) and leaves it."""
    mL = 0.05
    heavy = PeanoEquilibriumSolver(PeanoModel(params.replace(m=params.m + mL))).at_voltage(6000.0)
    t = np.array([0.0, 10.0])
    run = PeanoFastSimulator(params, {"tip_load.m_L": mL}).simulate(t, 6000.0)
    assert run.tip_m[-1] == pytest.approx(heavy.tip_m, abs=1e-6)
    base = PeanoEquilibriumSolver(PeanoModel(params)).at_voltage(6000.0)
    assert base.tip_m - heavy.tip_m > 5e-5
    crept = PeanoFastSimulator(params, {"creep.K_c": 200.0, "creep.tau_c": 0.5}).simulate(
        np.array([0.0, 0.05, 20.0]), 6000.0)
    assert crept.tip_m[-1] == pytest.approx(base.tip_m, abs=1e-6)
    assert abs(crept.row("creep_z")[1]) > 1e-5 and abs(crept.row("creep_z")[-1]) < 1e-8
