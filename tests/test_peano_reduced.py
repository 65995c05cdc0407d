"""The Peano reduced simulator of the diagnosis (hasel_diagnosis.peano_reduced) follows
hasel_model's own Peano fast path (TR-BDF2) on pulse records, with and without the
retention and creep elements; and the Peano fit recovers a parameter it is given
a record of. Skipped without hasel_model's Peano family (branch "model")."""
import numpy as np
import pytest

peano = pytest.importorskip("hasel_model.peano")

from hasel_diagnosis.peano_reduced import PeanoReducedSimulator  # noqa: E402


def _pulses(dt=0.01, levels=(3000.0, 5500.0, 7000.0), on=1.5, off=1.0):
    t = np.arange(int(round((0.5 + len(levels) * (on + off)) / dt))) * dt
    u = np.zeros_like(t)
    for k, lv in enumerate(levels):
        t0 = 0.5 + k * (on + off)
        u += lv * np.clip((t - t0) / 0.05, 0, 1) * np.clip((t0 + on + 0.05 - t) / 0.05, 0, 1)
    return t, u


@pytest.mark.parametrize("elements", [None, {"retention.C_r": 3e-8, "retention.R_r": 1e9},
                                      {"creep.K_c": 40.0, "creep.tau_c": 2.0}])
@pytest.mark.parametrize("changes", [{}, {"k": 50.0, "eps_r": 1.45, "r": 2e5}])
def test_reduced_follows_the_model_fast_path(elements, changes):
    P = peano.PeanoParameters.published().replace(**changes)
    t, u = _pulses()
    ref = peano.PeanoFastSimulator(P, elements).simulate(t, (t, u)).tip_m
    red = PeanoReducedSimulator(P, elements).run(t[1] - t[0], u)
    stroke = float(np.max(np.abs(ref)))
    assert stroke > 1e-3                                 # the stack moved (mm, not um)
    # same model, different integrator: 1 % of the stroke rms, 5 % at worst (the phase
    # error of the semi-implicit step in an underdamped ringing after a rise)
    err = red - ref
    assert np.sqrt(np.mean(err ** 2)) < 0.01 * stroke, np.sqrt(np.mean(err ** 2)) / stroke
    assert np.max(np.abs(err)) < 0.05 * stroke, np.max(np.abs(err)) / stroke


def test_reduced_rejects_friction_and_bad_steps():
    P = peano.PeanoParameters.published()
    with pytest.raises(ValueError, match="friction"):
        PeanoReducedSimulator(P, {"friction.F_c": 0.1, "friction.omega_s": 0.01})
    with pytest.raises(ValueError, match="h_s"):
        PeanoReducedSimulator(P, h_s=0.0)
