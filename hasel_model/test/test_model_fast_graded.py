"""FastSimulator.quasistatic's graded step schedule (issue 28): the native schedule's
result within a few micrometres, in far fewer RK4 steps on a rich input, with steps
set by the input alone (smooth in the parameters)."""
import numpy as np
import pytest

from hasel_model import HaselParameters, InputError
from hasel_model.fast import FastSimulator

K = 20            # native samples per 20 ms grid interval (1 kHz)
JUMP_V = 500.0    # the diagnosis' threshold at 10 kV (hasel_diagnosis.reduced.JUMP_FRACTION)


def _rich(duration_s=12.0, seed=3):
    """Steps, a PRBS (50 ms bits) and a 0.1-10 Hz chirp, 1 kHz, k (N - 1) samples."""
    rng = np.random.default_rng(seed)
    n = int(duration_s * 1000) // K * K
    t = np.arange(n) * 1e-3
    u = np.zeros(n)
    third = n // 3
    # from 0 V: the native schedule steps a start under a voltage coarsely (the graded
    # one grades it as a jump), so it would not be the reference there
    u[: third] = np.where(t[: third] < 0.5, 0.0, np.where(t[: third] < 0.5 * t[third], 6000.0,
                                                          9000.0))
    bits = np.where(rng.random(third // 50 + 1) < 0.5, 2000.0, 8000.0)
    u[third: 2 * third] = np.repeat(bits, 50)[: third]
    tc = t[2 * third:] - t[2 * third]
    T = tc[-1]
    u[2 * third:] = 5000.0 + 4000.0 * np.sin(2 * np.pi * (0.1 * tc + 0.5 * 9.9 / T * tc ** 2))
    return u


def _native_rk4_steps(u, fine_intervals=5):
    """RK4 steps of the native schedule: k per fine interval, one per other interval."""
    steps, fine, prev = 0, 0, u[0]
    for j in range(u.size // K):
        seg = u[j * K:(j + 1) * K]
        if np.any(seg != np.concatenate([[prev], seg[:-1]])):
            fine = fine_intervals + 1
        prev = seg[-1]
        steps += K if fine > 0 else 1
        fine = max(fine - 1, 0)
    return steps


@pytest.mark.parametrize("ext", [None, {"retention.C_r": 1.5e-10, "retention.R_r": 2e10},
                                 {"friction.F_c": 2e-3, "friction.omega_s": 0.05}])
def test_graded_schedule_matches_the_native_rate_run(ext):
    u = _rich()
    fs = FastSimulator(HaselParameters.default(n=4), ext)
    ref = fs.quasistatic(0.02, u, k=K, fine_intervals=10 ** 9).tip_m   # native rate throughout
    run = fs.quasistatic(0.02, u, k=K, jump_v=JUMP_V)
    assert ref.max() > 0.01                                           # a real stroke
    # the sensor noise of the diagnosed records is 20 um; measured 2-4 um here
    assert np.max(np.abs(run.tip_m - ref)) < 8e-6
    assert np.sqrt(np.mean((run.tip_m - ref) ** 2)) < 1.5e-6


def test_graded_schedule_takes_fewer_steps_than_the_native_one():
    u = _rich()
    run = FastSimulator(HaselParameters.default(n=4)).quasistatic(0.02, u, k=K, jump_v=JUMP_V)
    native = _native_rk4_steps(u)
    assert run.stats["steps"] >= u.size // K                 # at least one per interval
    assert run.stats["steps"] < 0.4 * native                 # measured 0.28


def test_constant_input_takes_one_step_per_interval_and_equals_the_native_run():
    u = np.full(100 * K, 4000.0)
    fs = FastSimulator(HaselParameters.default(n=4))
    # from rest under 4 kV: a jump at t = 0, so the first steps are graded
    run = fs.quasistatic(0.02, u, k=K, jump_v=JUMP_V)
    assert u.size // K < run.stats["steps"] < u.size // K + 40
    u0 = np.zeros(100 * K)
    still = fs.quasistatic(0.02, u0, k=K, jump_v=JUMP_V)
    assert still.stats["steps"] == u0.size // K
    # the reference: native steps throughout, the start made a change (0 V first)
    ref = fs.quasistatic(0.02, np.concatenate([np.zeros(K), u]), k=K,
                         fine_intervals=10 ** 9).tip_m[1:]
    late = fs.quasistatic(0.02, np.concatenate([np.zeros(K), u]), k=K, jump_v=JUMP_V).tip_m[1:]
    assert np.max(np.abs(late - ref)) < 2e-6
    assert np.max(np.abs(run.tip_m - ref)) < 2e-6


def test_graded_steps_depend_on_the_input_only_and_are_smooth_in_the_parameters():
    """The same steps for every parameter set, so a finite-difference Jacobian is
    consistent between step sizes (an adaptive schedule would make it noise)."""
    u = _rich(6.0)
    P = HaselParameters.default(n=4)
    runs = {}
    for eps in (0.0, 1e-4, 1e-3):
        runs[eps] = FastSimulator(P.replace(K_b=P.K_b * (1 + eps))).quasistatic(
            0.02, u, k=K, jump_v=JUMP_V)
    assert len({r.stats["steps"] for r in runs.values()}) == 1
    d3 = (runs[1e-3].tip_m - runs[0.0].tip_m) / 1e-3
    d4 = (runs[1e-4].tip_m - runs[0.0].tip_m) / 1e-4
    assert np.linalg.norm(d3) > 0
    assert np.linalg.norm(d3 - d4) / np.linalg.norm(d4) < 0.01


def test_graded_schedule_rejects_bad_settings():
    fs = FastSimulator(HaselParameters.default(n=4))
    u = np.full(4 * K, 1000.0)
    for kw in ({"jump_v": -1.0}, {"jump_v": 500.0, "vary_samples": 0},
               {"jump_v": 500.0, "grade": 0}, {"jump_v": float("nan")}):
        with pytest.raises(InputError):
            fs.quasistatic(0.02, u, k=K, **kw)
