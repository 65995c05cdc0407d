"""Every PH element of the catalogue keeps the model port-Hamiltonian."""
import numpy as np
import pytest

from hasel_diagnosis.catalogue import CATALOGUE, PH_ELEMENTS, build_extensions, build_stages
from hasel_model import HaselModel, HaselParameters, inputs, simulate

P = HaselParameters.default(n=3)


def _state(model, rng):
    x = model.rest_state()
    s = model.split(x)
    s["theta"][...] = rng.uniform(0.02, 0.1, model.n)
    s["l_p"][...] = P.L_p * (1 + rng.uniform(0.001, 0.01, model.n))
    s["p"][...] = rng.normal(0, 1e-5, model.n)
    s["phi"][...] = rng.normal(0, 1.0, model.n)
    s["Q"][...] = rng.uniform(1e-7, 3e-7, model.n)
    for blk, _ in model.layout.blocks[5:]:
        s[blk][...] = rng.normal(0, 1e-8 if "Q_r" in blk else 1e-3, model.n)
    return x


@pytest.mark.parametrize("name", sorted(PH_ELEMENTS))
def test_structure_and_gradient(name):
    model = HaselModel(P, extensions=build_extensions([name]))
    rng = np.random.default_rng(1)
    for _ in range(3):
        x = _state(model, rng)
        model.check_structure(x)
        g = model.gradient(x)
        H0 = model.hamiltonian(x)
        for i in range(model.size):
            h = 1e-6 * max(abs(x[i]), 1e-9)
            e = np.zeros(model.size)
            e[i] = h
            fd = (model.hamiltonian(x + e) - model.hamiltonian(x - e)) / (2 * h)
            assert fd == pytest.approx(g[i], rel=2e-4, abs=1e-7 * max(1.0, abs(H0)) / h * 1e-9 + 1e-12)
        x2 = _state(model, rng)
        dg = model.discrete_gradient(x, x2)
        dH = model.hamiltonian(x2) - model.hamiltonian(x)
        assert float(dg @ (x2 - x)) == pytest.approx(dH, rel=1e-8, abs=1e-15)


@pytest.mark.parametrize("name", sorted(PH_ELEMENTS))
def test_discrete_energy_balance(name):
    model = HaselModel(P, extensions=build_extensions([name]))
    t = np.linspace(0, 0.06, 4)
    res = simulate(model, t, voltage=inputs.Step(8000.0, 0.0), dt_s=0.02)
    bal = res.energy_j - res.energy_j[0] + res.dissipated_j - res.supplied_j
    # The integrator stops its fixed-point iteration at a relative 1e-9; the base model
    # alone balances to ~3e-8 of the supplied energy at this step, so 1e-7 is its floor.
    base = simulate(HaselModel(P), t, voltage=inputs.Step(8000.0, 0.0), dt_s=0.02)
    bal0 = base.energy_j - base.energy_j[0] + base.dissipated_j - base.supplied_j
    scale = np.max(np.abs(res.supplied_j))
    assert np.max(np.abs(bal)) <= max(1e-7 * scale, 3 * np.max(np.abs(bal0)))
    assert res.tip_m[-1] > 0.003   # it actuates


def test_registry_and_errors():
    assert set(PH_ELEMENTS) == {"retention", "leakage", "creep", "friction", "tip_load"}
    assert {"amplifier_bandwidth", "slew_limit", "sensor_latency"} <= set(CATALOGUE)
    e = build_extensions(["retention"], {"retention.C_r": 1e-10})
    assert e[0].params["C_r"] == 1e-10
    with pytest.raises(ValueError, match="signal-chain"):
        build_extensions(["sensor_latency"])
    with pytest.raises(ValueError, match="unknown parameter"):
        build_extensions(["creep"], {"creep": {"K": 1.0}})
    with pytest.raises(ValueError, match="> 0"):
        build_extensions(["leakage"], {"leakage": {"R_leak": -1.0}})
    with pytest.raises(KeyError, match="catalogue"):
        build_extensions(["nonsense"])
    ins, outs = build_stages(["amplifier_bandwidth", "sensor_latency"])
    assert len(ins) == 1 and len(outs) == 1


def test_signal_stages():
    t = np.arange(0, 1, 1e-3)
    u = np.where(t >= 0.1, 5000.0, 0.0)
    lp = CATALOGUE["amplifier_bandwidth"](f_c_hz=5.0).apply(t, u)
    tau = 1 / (2 * np.pi * 5.0)
    k = int(0.1 / 1e-3) + int(tau / 1e-3)
    assert lp[k] == pytest.approx(5000 * (1 - np.exp(-1)), rel=0.02)
    sl = CATALOGUE["slew_limit"](slew_v_per_s=1e4).apply(t, u)
    assert np.max(np.abs(np.diff(sl))) <= 1e4 * 1e-3 + 1e-9 and sl[-1] == 5000.0
    de = CATALOGUE["sensor_latency"](delay_s=0.05).apply(t, u)
    assert np.all(de[:150] == 0) and de[151] == 5000.0


def test_retention_equals_the_series_branch_form():
    """The (Q, xi) implementation gives the rows (phi, Q, Q_r) of the Mechatronics-2025
    form: [[-r_L, 1, 1], [-1, -1/R, -1/R], [-1, -1/R, -1/R - 1/R_r]] on [i_L, V_C, V_r]
    plus ga/R U on the Q and Q_r rows."""
    el = build_extensions(["retention"], {"retention": {"C_r": 1.7e-10, "R_r": 2e10}})[0]
    model = HaselModel(P, extensions=[el])
    rng = np.random.default_rng(5)
    x = _state(model, rng)
    s = model.split(x)
    s["retention.xi"][...] = s["Q"] - rng.uniform(1e-8, 5e-8, model.n)
    U = 7000.0
    xd = model.split(model.rhs(x, U))
    C = model.geometry.capacitance(s["theta"], s["l_p"])
    iL, VC = s["phi"] / P.L, s["Q"] / C
    Qr = s["Q"] - s["retention.xi"]
    Vr = Qr / 1.7e-10
    ga, _ = model.geometry.input_gain(s["theta"])
    R, rL, Rr = float(P.R[0]), float(P.r_L[0]), 2e10
    phid = -rL * iL + VC + Vr
    Qd = -iL - VC / R - Vr / R + ga * U / R
    Qrd = -iL - VC / R - (1 / R + 1 / Rr) * Vr + ga * U / R
    assert np.allclose(xd["phi"], phid, rtol=1e-10)
    assert np.allclose(xd["Q"], Qd, rtol=1e-10)
    assert np.allclose(xd["Q"] - xd["retention.xi"], Qrd, rtol=1e-10)
    Rm = np.array([[rL, 0, 0], [0, 1 / R, 1 / R], [0, 1 / R, 1 / R + 1 / Rr]])
    assert np.linalg.eigvalsh(Rm).min() > 0
