"""Cost of one controller evaluation (beta + integral action + saturation), n = 4 and 64.

Baseline measured in the same run: one evaluation of the model's right-hand
side ``HaselModel.rhs`` at the same state (what any plant simulation pays per
function call). Ends with ``eval_us_n4: X``.

Usage: .venv/bin/python benchmarks/control_step.py
"""
from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from hasel_control import Gains, IdaPbcController
from hasel_model import EquilibriumSolver, HaselModel, HaselParameters


def best_us(fn, reps=2000, rounds=5):
    """Best mean CPU time per call over a few rounds, us.

    CPU time of this thread (``time.thread_time``), so that time spent
    descheduled on a shared machine is not counted; wall time is printed too.
    """
    best = np.inf
    for _ in range(rounds):
        t0 = time.thread_time()
        for _ in range(reps):
            fn()
        best = min(best, (time.thread_time() - t0) / reps)
    return best * 1e6


def wall_us(fn, reps=2000):
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t0) / reps * 1e6


def synthetic_target(model, voltage_v):
    """A charged, bent state (cost of compute does not depend on it being steady)."""
    x = model.rest_state()
    s = model.split(x)
    s["theta"][...] = 0.02
    C = model.geometry.capacitance(s["theta"], s["l_p"])
    vc = 2.0 / 3.0 * voltage_v
    s["Q"][...] = C * vc
    s["phi"][...] = model.params.L * vc / model.params.r_L
    return SimpleNamespace(state=x, voltage_v=voltage_v)


def measure(n: int, voltage_v: float):
    model = HaselModel(HaselParameters.default(n))
    # n = 4: the real 2 cm equilibrium; n = 64: a synthetic target (the
    # equilibrium solver's continuation does not converge for n = 64)
    eq = (EquilibriumSolver(model).at_voltage(voltage_v) if n <= 8
          else synthetic_target(model, voltage_v))
    ctl = IdaPbcController(model, Gains.node_rate(K_int=1.0))
    ctl.set_equilibrium(eq)
    rng = np.random.default_rng(0)
    x = np.array(eq.state) * (1 + 0.01 * rng.standard_normal(model.size))
    x[model.layout.slices["p"]] = 1e-6 * rng.standard_normal(n)
    eval_us = best_us(lambda: ctl.compute(x, 1e-3))
    rhs_us = best_us(lambda: model.rhs(x, voltage_v))
    return eval_us, rhs_us, wall_us(lambda: ctl.compute(x, 1e-3))


def main():
    rows = {}
    for n, u in ((4, 8862.0), (64, 6000.0)):
        rows[n] = measure(n, u)
        e, r, w = rows[n]
        print(f"n={n:3d}: compute {e:7.1f} us CPU ({w:7.1f} us wall)   model.rhs baseline {r:7.1f} us CPU"
              f"   ratio {e / r:5.2f}   share of a 1 kHz period {e / 1e3 * 100:5.2f} %")
    print(f"eval_us_n64: {rows[64][0]:.1f}")
    print(f"eval_us_n4: {rows[4][0]:.1f}")


if __name__ == "__main__":
    main()
