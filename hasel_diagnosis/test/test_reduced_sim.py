"""The reduced simulator agrees with hasel_model's exact PH simulation."""
import numpy as np
import pytest

from hasel_diagnosis.catalogue import build_extensions
from hasel_diagnosis.reduced import ReducedSimulator
from hasel_model import HaselModel, HaselParameters, inputs, simulate

P = HaselParameters.default(n=4)
CASES = [(None, {}), ("retention", {"C_r": 1.5e-10, "R_r": 1e10}), ("leakage", {"R_leak": 20.0}),
         ("creep", {"K_c": 0.1, "tau_c": 0.3}), ("friction", {"F_c": 1e-3, "omega_s": 0.02}),
         ("tip_load", {"m_L": 0.01})]


@pytest.mark.parametrize("name,par", CASES)
def test_against_hasel_model(name, par):
    dt = 0.02
    t = np.arange(0, 1.2 + 1e-9, dt)
    exts = build_extensions([name], {name: par}) if name else []
    res = simulate(HaselModel(P, extensions=exts), t, voltage=inputs.Step(8000.0, 0.0),
                   dt_s=dt, energy=False)
    sim = ReducedSimulator(P, {f"{name}.{k}": v for k, v in par.items()} if name else None)
    tip = sim.run(dt, np.full((t.size - 1) * 20, 8000.0), k=20)
    late = t >= 0.3      # after the step's rise (the exact integrator at 20 ms is coarse there)
    err = np.max(np.abs(tip[late] - res.tip_m[late]))
    # 3 % of the stroke: the exact integrator at 20 ms steps differs by up to ~2.3 %
    assert err < 0.03 * np.max(res.tip_m)
    # the element changes the response (so the comparison is not trivially base vs base)
    if name:
        base = ReducedSimulator(P).run(dt, np.full((t.size - 1) * 20, 8000.0), k=20)
        assert np.max(np.abs(base - tip)) > 3 * err or np.max(np.abs(base - tip)) > 2e-4


def test_bad_input():
    sim = ReducedSimulator(P)
    with pytest.raises(ValueError, match="multiple"):
        sim.run(0.01, np.ones(7), k=2)


@pytest.mark.slow        # 3-6 s per element, 20 s in all: the full suite runs them
@pytest.mark.parametrize("name,par", CASES[1:])
def test_fast_path_elements_against_the_discrete_gradient(name, par):
    """The kernel's element slots are the catalogue's PH elements: hasel_model's adaptive
    fast path (inertia kept) against the structure-preserving DG on the catalogue model."""
    t = np.round(np.arange(0, 0.3 + 1e-9, 1e-3), 9)
    model = HaselModel(P, extensions=build_extensions([name], {name: par}))
    ref = simulate(model, t, voltage=inputs.Step(8000.0, 0.0), dt_s=2.5e-4, energy=False)
    res = simulate(model, t, voltage=inputs.Step(8000.0, 0.0), method="fast")
    late = t >= 0.02     # the DG's own error is largest in the first milliseconds
    assert np.max(np.abs(res.tip_m[late] - ref.tip_m[late])) < 5e-6
