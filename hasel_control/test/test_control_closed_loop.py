"""Closed loop on the hasel_model plant, sampled at the node's 1 kHz with ZOH.

Kept short (about 3 s of simulated time in all): the node-rate gains settle in
about 0.12 s, so a 2 cm step and a disturbance response fit in under a second.
"""
import numpy as np
import pytest

from hasel_control import Gains, IdaPbcController
from hasel_control.closed_loop import run_closed_loop, step_metrics
from hasel_control.linearise import closed_loop_eigenvalues
from hasel_model import EquilibriumSolver, HaselModel, HaselParameters, inputs

T_S = 1e-3


@pytest.fixture(scope="module")
def model():
    return HaselModel(HaselParameters.default(4))


@pytest.fixture(scope="module")
def solver(model):
    return EquilibriumSolver(model)


@pytest.mark.slow
def test_step_to_2cm_within_0p1mm_without_windup(model, solver):
    ctl = IdaPbcController(model, Gains.node_rate(), equilibria=solver, voltage_limit_v=10e3)
    res = run_closed_loop(model, ctl, 0.5, T_S)
    late = res.t_s >= 0.4
    assert np.max(np.abs(res.tip_m[late] - 0.02)) < 1e-4
    assert np.max(np.abs(res.voltage_v)) <= 10e3
    assert np.any(res.saturated[:50])                 # the step starts at the limit ...
    m = step_metrics(res.t_s, res.tip_m, 0.02)
    assert m["overshoot_pct"] < 5.0                   # ... and no wind-up overshoot follows
    assert m["settling_time_s"] < 0.3


@pytest.mark.slow
@pytest.mark.parametrize("ia", [True, False])
def test_integral_action_rejects_what_the_plain_law_cannot(model, solver, ia, request):
    """d_a = -30 V and d_u = -2 mN*m held from the 2 cm equilibrium for 0.8 s.

    Bound: with IA the error must end below 0.05 mm. IA drives the
    ga*K_int-weighted angle error to zero, not the tip error; with four
    slightly different subsystems the residual tip error is of order 0.01 mm
    (half the bound's margin below the 0.1 mm accuracy of the issue). Without
    IA the law is a static state feedback whose droop under these
    disturbances is about 0.47 mm. (d_u = -0.04 N*m of Fig. 7 needs ~17 kV on
    this model and is not holdable within 10 kV; see docs/control.md.)
    """
    ctl = IdaPbcController(model, Gains.node_rate(integral_action=ia), equilibria=solver)
    tgt = ctl.set_setpoint(0.02)
    res = run_closed_loop(model, ctl, 0.8, T_S, setpoints=(), x0=tgt.state, d_a=-30.0,
                          d_u=inputs.Constant(-0.002))
    err_end = np.max(np.abs(0.02 - res.tip_m[res.t_s >= 0.7]))
    assert np.max(np.abs(res.voltage_v)) <= 10e3
    if ia:
        assert err_end < 5e-5
    else:
        assert err_end > 2e-4
        # it is a droop, not a slow convergence: the error no longer shrinks
        assert abs(res.tip_m[-1] - res.tip_m[-100]) < 1e-6


def test_paper_gains_settling_speed_vs_K_b_tilde(model, solver):
    """Documented behaviour (docs/control.md): with the paper's K~_Q = 1000 the
    sampled law is an integrator per sample; the dominant closed-loop mode gets
    faster as K~_b grows up to ~100 at 1 kHz, then its decay rate stops growing
    (about 12.7 1/s) while it turns oscillatory."""
    rates, imags = [], []
    for kb in (3.0, 10.0, 30.0, 100.0, 300.0, 1000.0):
        ctl = IdaPbcController(model, Gains.paper(K_b_tilde=kb, integral_action=False),
                               equilibria=solver)
        ctl.set_setpoint(0.02)
        s = np.log(closed_loop_eigenvalues(ctl, T_S).astype(complex)) / T_S
        s = s[np.abs(s.real + 0.15) > 0.05]           # drop the n inductor (drift) modes
        dom = s[np.argmax(s.real)]
        rates.append(-dom.real)
        imags.append(abs(dom.imag))
    assert all(b > a for a, b in zip(rates[:4], rates[1:4], strict=False))
    assert max(rates[3:]) < 1.1 * rates[3]
    assert imags[5] > imags[4] > imags[3] > 0.0
