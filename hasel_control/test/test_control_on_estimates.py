"""Torque steps of fig. 7 on *estimates*: controller + EKF + plant in one process, at
the main job's rates (200 Hz laser and voltage monitor, 100 Hz controller), on the
sim's fast plant, from the 2 cm equilibrium.

* d_u = -8 mN*m needs about 10.3 kV at 2 cm: beyond the limit, so the command sits at
  10 kV and the tip droops about 1 mm, but the chain stays forward of straight. After
  the window the tip must be back in the 2 % band (no wind-up), with the estimate's
  error bounded throughout.
* The paper's d_u = -0.04 N*m needs about 14-17 kV (docs/control.md): the chain falls
  behind straight, where on this model nothing zips and it cannot come back
  (docs/control.md, "Never losing the actuator"). What the estimator must still do
  is not lock out: re-acquire within reacquire_after_rejections samples. Before it did,
  it rejected 10 samples in a row while the tip fell (the main job's run: 9 true
  samples rejected, the estimate stuck at 19.98 mm, the command at 6.9 kV).
"""
import numpy as np
import pytest

from hasel_control import Gains, IdaPbcController
from hasel_control.closed_loop import run_closed_loop
from hasel_estimation.config import EstimatorConfig
from hasel_estimation.ekf import HaselEKF
from hasel_model import EquilibriumSolver, HaselModel, HaselParameters, inputs

SENSOR_S, CONTROL_S = 5e-3, 1e-2
T_ON, T_OFF = 0.5, 1.3
H = 0.02
MODEL = HaselModel(HaselParameters.default(4))


@pytest.fixture(scope="module")
def solver():
    return EquilibriumSolver(MODEL)


def _run(solver, d_u, t_end):
    ctl = IdaPbcController(MODEL, Gains.node_rate(), equilibria=solver)
    tgt = ctl.set_setpoint(H)
    cfg = EstimatorConfig(dt_s=SENSOR_S)
    ekf = HaselEKF(MODEL, cfg, x0=tgt.state)
    return run_closed_loop(MODEL, ctl, t_end, CONTROL_S, plant_step_s=SENSOR_S, setpoints=(),
                           x0=tgt.state, d_u=inputs.Window(d_u, T_ON, T_OFF), estimator=ekf,
                           tip_noise_std_m=cfg.tip_std_m, voltage_noise_std_v=cfg.voltage_std_v,
                           seed=7, plant_method="fast")


def test_saturating_torque_step_on_estimates_returns_to_the_band(solver):
    res = _run(solver, -0.008, 2.0)
    t, tip, est = res.t_s, res.tip_m, res.tip_estimate_m
    win = res.window(T_ON, T_OFF)
    assert res.saturated[win].mean() > 0.5                 # beyond the limit ...
    assert 1e-4 * 5 < H - tip[win].min() < 3e-3            # ... it droops, stays forward
    assert np.abs(res.voltage_v).max() <= 10e3
    err = np.abs(est[1:] - tip[1:])
    assert err.max() < 2e-3                                 # bounded throughout
    edges = (np.abs(t[1:] - T_ON) < 0.03) | (np.abs(t[1:] - T_OFF) < 0.03)
    assert err[~edges].max() < 1e-4                         # and 10 laser sigmas elsewhere
    after = t >= T_OFF + 0.3
    assert np.abs(tip[after] - H).max() < 0.02 * H          # back in the band, no wind-up


def test_paper_torque_step_the_estimator_does_not_lock_out(solver):
    res = _run(solver, -0.04, 0.7)
    t, tip, est = res.t_s, res.tip_m, res.tip_estimate_m
    k_on = int(np.searchsorted(t, T_ON + 1e-9))
    # re-acquired within 2 control periods (4 laser samples) of the step
    assert any("reacquired" in s for s in res.estimator_status[k_on:k_on + 3])
    # from then on the estimate follows the falling tip (the old filter stayed at 20 mm)
    err = np.abs(est[k_on + 2:] - tip[k_on + 2:])
    assert err.max() < 1e-3
    assert tip[-1] < H - 5e-3                               # it did fall: not holdable
    assert res.saturated[k_on + 2:].all()                   # with everything the amplifier has
