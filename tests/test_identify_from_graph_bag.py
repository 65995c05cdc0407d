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
JSON: s^2 (J^T J)^-1 at the solution, white-residual assumption):
|estimate - truth| <= 3 sigma + a model-mismatch allowance m * truth.
3 sigma is a 0.3 % two-sided miss for an unbiased Gaussian estimate. The
allowance is there because the fit's residual is not the sensor's white noise:
the data come from the sim's plant (5 ms fitted discrete-gradient steps,
``refit_rtol`` 0.01; slew-limited voltage sampled once per 5 ms; laser read
one sample late, 16-bit ADCs), the fit simulates another discretisation, and
the fit's residual std (~25 um measured) is ten times the laser's noise
(2.5 um), so sigma alone is optimistic.

* L and gamma2 are well determined: m = 2 %. Measured misses 0.1-0.6 % and
  0.2 %.
* K_b, b and gamma1 lie on a ridge: the tip barely separates them (scaling
  K_b, b by a and gamma1 by sqrt(a) changes only the small l_p-spring and
  gravity terms; docs/identification.md), and the fit must report them as
  ``correlated_pairs``. A systematic mismatch moves the estimate along the
  ridge by far more than its width, so m = 30 %. Measured: with the current
  simulator on a 3 s record 22-56 % off at 2.6-2.9 sigma (sigma 8-22 %);
  with hasel_model.simulate(method="fast") patched in (experiment, 12 s)
  5-19 % off with sigma < 1 % (from the guesses and from the truth).
* The identified model must reproduce the bag: estimation fit >= 99 % and
  residual std <= 50 um (measured 99.7 % and 25 um).
"""
from __future__ import annotations

import itertools
import json
import math
import subprocess
import sys
import time
from pathlib import Path

from graph_helpers import (
    count_from_output,
    dump_logs,
    open_loop_player,
    open_loop_runner,
    read_bag,
    sim_time_node,
    spin_until_done,
)
from ros_helpers import ros_context

#: Sim time of the experiment, s (the profile scales with it).
DURATION_S = 12.0
#: Initial guesses: the truth times these factors.
PERTURB = {"K_b": 1.25, "b": 0.8, "L": 1.3, "gamma1": 0.9, "gamma2": 1.1}
#: Model-mismatch allowance on top of 3 sigma, relative to the truth (see the docstring).
MISMATCH = {"L": 0.02, "gamma2": 0.02, "K_b": 0.30, "b": 0.30, "gamma1": 0.30}
#: The ridge the tip cannot resolve (the fit must say so).
RIDGE = ("K_b", "b", "gamma1")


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
        capture_output=True, text=True, timeout=900)
    t_fit = time.monotonic() - t1
    print(f"graph {t_graph:.1f} s wall for {DURATION_S:g} s sim; hasel-identify {t_fit:.1f} s")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = json.loads(js.read_text())
    print(proc.stdout)
    assert out["success"], out["message"]
    assert all(math.isclose(out["initial"][k], initial[k], rel_tol=1e-6) for k in initial)
    assert min(out["fit_estimation_pct"].values()) >= 99.0
    assert out["residual_std_m"] <= 50e-6, out["residual_std_m"]
    reported = {frozenset(p[:2]) for p in out["correlated_pairs"]}
    assert {frozenset(p) for p in itertools.combinations(RIDGE, 2)} <= reported, reported

    misses = {}
    for k, th in truth.items():
        est, se = out["parameters"][k], out["std_errors"][k]
        assert se is not None and se > 0.0, (k, se)
        misses[k] = (round((est - th) / th, 4), round(3.0 * se / th + MISMATCH[k], 4))
    print("relative miss, tolerance:", misses)
    bad = {k: m for k, m in misses.items() if abs(m[0]) > m[1]}
    assert not bad, f"off by more than 3 sigma + allowance: {bad}; fit: {out}"
