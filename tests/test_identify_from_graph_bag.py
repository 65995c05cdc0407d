"""Issue 8 system test: sim node -> recorder -> MCAP bag -> ``hasel-identify``.

The lock-step graph (fast graph, test rates: 200 Hz sensor, 100 Hz command
slots) runs the sim open loop: this test answers every command slot with the
main job's identification profile (``hasel_bringup.main_job.open_loop_profile``:
steps 0 -> 6 -> 9 -> 3 -> -8 -> 0 kV, then a chirp 5 +- 4 kV from 0.2 to
4 Hz), exactly as the main job does. The recorder writes the bag; then the
``hasel-identify`` CLI (``--json``) fits K_b, b, L, gamma1, gamma2 from
initial guesses perturbed by 10 to 30 % and must recover the sim's parameters
(``HaselParameters.default(4)``).

Tolerances, from the fit's own standard errors sigma (``std_errors`` in the
JSON, from the Jacobian at the solution):

* every parameter within 3 sigma of the truth (a 0.3 % two-sided miss for an
  unbiased Gaussian estimate), plus 2 % of the truth for the model mismatch
  the standard errors do not see: the data come from the sim's plant (5 ms
  fitted discrete-gradient steps with ``refit_rtol`` 0.01, laser read one
  5 ms sample late, 16-bit ADCs), the fit simulates with
  ``hasel_model.simulate`` at 10 ms;
* the tip alone separates K_b, b and gamma1 poorly (docs/identification.md:
  correlation ~0.9999), so the well-determined combinations are checked
  tighter: the static gain gamma1^2 / K_b and the time constant b / K_b
  within 3 sigma (propagated with the fit's correlation matrix) + 2 %;
* the fit must improve on the start: each combination closer to the truth
  than the initial guess was, and the estimation fit above 95 %.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from graph_helpers import (count_from_output, dump_logs, open_loop_player, open_loop_runner,
                           read_bag, sim_time_node, spin_until_done)
from ros_helpers import ros_context

#: Sim time of the experiment, s (the profile scales with it).
DURATION_S = 12.0
#: Initial guesses: the truth times these factors.
PERTURB = {"K_b": 1.25, "b": 0.8, "L": 1.3, "gamma1": 0.9, "gamma2": 1.1}
#: Model-mismatch allowance on top of 3 sigma (relative to the truth).
MISMATCH = 0.02


def _run_graph(tmp_path, ros_env, ros_domain, duration_s, sim_overrides=()):
    """Run the open-loop experiment; returns (bag path, runner, commands sent)."""
    from hasel_bringup.main_job import open_loop_profile

    profile = open_loop_profile(duration_s)
    runner = open_loop_runner(tmp_path, ros_env, overrides=[f"sim.duration_s={duration_s}",
                                                            *sim_overrides])
    try:
        with ros_context(ros_domain) as ctx, sim_time_node(ctx, "excitation") as (node, ex):
            sent = open_loop_player(node, profile)
            runner.start()
            why = spin_until_done(runner, ex, 600.0)
        assert why.startswith("ok"), why + "\n" + dump_logs(runner)
    finally:
        codes = runner.stop()
    assert all(rc == 0 for rc in codes.values()), f"{codes}\n{dump_logs(runner)}"
    return Path(runner.bag_path()), runner, sent


def _combo(values, name):
    if name == "gain":
        return values["gamma1"] ** 2 / values["K_b"]
    return values["b"] / values["K_b"]


def _combo_sigma(out, name):
    """Standard error of log(combination), from the fit's covariance (delta method)."""
    names = out["correlation"]["names"]
    corr = np.array(out["correlation"]["matrix"], dtype=float)
    rel = np.array([out["std_errors"][n] / out["parameters"][n] for n in names])
    cov_log = corr * np.outer(rel, rel)           # cov of log(theta), to first order
    g = np.zeros(len(names))
    if name == "gain":
        g[names.index("gamma1")], g[names.index("K_b")] = 2.0, -1.0
    else:
        g[names.index("b")], g[names.index("K_b")] = 1.0, -1.0
    return float(np.sqrt(g @ cov_log @ g))


def test_identify_recovers_the_sims_parameters_from_its_bag(tmp_path, ros_env, ros_domain):
    from hasel_model import HaselParameters

    t0 = time.monotonic()
    bag, runner, sent = _run_graph(tmp_path, ros_env, ros_domain, DURATION_S)
    t_graph = time.monotonic() - t0

    # the bag holds the whole experiment
    data = read_bag(bag)
    n_meas = count_from_output(runner.output("sim"), r"after (\d+) measurements")
    assert n_meas == round(DURATION_S * 200) + 1
    assert len(data["/hasel/measurement"]) == n_meas
    assert len(data["/hasel/voltage_command"]) == len(sent)
    volts = [m.voltage_v for _, m in data["/hasel/measurement"]]
    assert min(volts) < -7000.0 and max(volts) > 8500.0      # both polarities, near the range

    P = HaselParameters.default(4)
    truth = {k: float(P.values[k][0]) for k in PERTURB}
    initial = {k: truth[k] * f for k, f in PERTURB.items()}
    js = tmp_path / "identify.json"
    t1 = time.monotonic()
    proc = subprocess.run(
        [str(Path(sys.executable).parent / "hasel-identify"), str(bag),
         "--set", ",".join(f"{k}={v:.8g}" for k, v in initial.items()),
         "--out", str(tmp_path / "identified.yaml"), "--json", str(js), "--quiet"],
        capture_output=True, text=True, timeout=1800)
    t_fit = time.monotonic() - t1
    print(f"graph {t_graph:.1f} s wall for {DURATION_S:g} s sim; hasel-identify {t_fit:.1f} s")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = json.loads(js.read_text())
    print(proc.stdout)
    assert out["success"], out["message"]
    assert all(math.isclose(out["initial"][k], initial[k], rel_tol=1e-6) for k in initial)
    assert min(out["fit_estimation_pct"].values()) > 95.0

    misses = {}
    for k, th in truth.items():
        est, se = out["parameters"][k], out["std_errors"][k]
        assert se is not None and se > 0.0, (k, se)
        misses[k] = (est - th, 3.0 * se + MISMATCH * th)
    bad = {k: m for k, m in misses.items() if abs(m[0]) > m[1]}
    assert not bad, f"off by more than 3 sigma + {MISMATCH:.0%}: {bad}; fit: {out}"

    for name in ("gain", "time_constant"):
        c_true, c_est = _combo(truth, name), _combo(out["parameters"], name)
        c_init = _combo(initial, name)
        tol = 3.0 * _combo_sigma(out, name) + MISMATCH
        assert abs(math.log(c_est / c_true)) <= tol, (name, c_est, c_true, tol)
        assert abs(math.log(c_est / c_true)) < abs(math.log(c_init / c_true)), name
