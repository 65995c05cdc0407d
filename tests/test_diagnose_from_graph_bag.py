"""Issue 9 system test: a hidden effect in the sim node -> bag -> ``hasel-diagnose``.

The sim node runs the paper's model plus one catalogue effect switched on by
parameter (``extensions: [creep]``, ``extension_params``, built by
``hasel_sim.plant_factory``): viscoelastic creep, a Maxwell arm K_c, tau_c per
link. Magnitude and excitation are the draw of the non-graph test
(tests/test_diagnosis_hidden_effects.py, seed 11): K_c = 0.0675 N*m/rad (a
third of K_b) and tau_c = 1.22 s, log-uniform in the realistic range of
tests/hidden_effects.py (0.06..0.15 N*m/rad, 0.5..3 s); random bipolar
multi-level steps, |U| 3..10 kV or 0, plateaus 1.5..5 s, 40 s. The lock-step
graph runs open loop (this test answers every command slot with that
profile), the recorder writes the bag, and the ``hasel-diagnose`` CLI
(``--json``), given only the bag, must name ``creep``, report a validation
gain of at least :data:`MIN_GAIN_PP` NRMSE points over the refitted
baseline, and find the effect's time constant tau_c (scale-free, so not
affected by the tip's K_b / b / gamma1 degeneracy) within 25 %.

MIN_GAIN_PP = 1 point, as in tests/test_diagnosis_hidden_effects.py: the
effect moves the tip by millimetres against the laser's 2.5 um noise, while
the decision rule's own bar (hasel_diagnosis.rank) is 0.3 points. Measured:
+10.9 points, tau_c 1.23 s.

Retention (the other effect the brief suggests) is not used: with the
non-graph test's draw (seed 99152950, C_r = 1.4e-10 F, R_r = 1.4e10 ohm) the
graph's bag gave "ambiguous": the retention candidate found C_r, R_r within
8 % and fitted the estimation part to 99.0 %, but its validation fit (74.3 %)
was below the wandered baseline's (80.8 %; K_b 0.01 instead of 0.202).
"""
from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from graph_helpers import (
    count_from_output,
    dump_logs,
    open_loop_player,
    open_loop_runner,
    read_bag,
    sim_time_node,
    spin_until_done,
)
from hidden_effects import draw_effect, excitation
from ros_helpers import ros_context

DURATION_S = 40.0
EFFECT = "creep"
#: The draw of tests/test_diagnosis_hidden_effects.py for this effect: magnitudes
#: log-uniform in the realistic range, then the excitation, from one generator.
SEED = 11
MIN_GAIN_PP = 1.0


def _draw(kind: str, seed: int, duration_s: float):
    """The effect's parameters and the excitation (a function of time, zero-order
    hold), drawn as tests/hidden_effects.generate draws them."""
    rng = np.random.default_rng(seed)
    effect = draw_effect(kind, rng)
    _ts, _u, times, levels = excitation(rng, duration_s)

    def profile(t: float) -> float:
        return float(levels[np.searchsorted(times, t, side="right") - 1])
    return effect, profile


def test_diagnose_names_the_hidden_effect_from_the_graph_bag(tmp_path, ros_env, ros_domain):
    effect, profile = _draw(EFFECT, SEED, DURATION_S)
    params = "{{{}: {{{}}}}}".format(EFFECT, ", ".join(f"{k}: {v!r}" for k, v in effect.items()))
    runner = open_loop_runner(tmp_path, ros_env, overrides=[
        f"sim.duration_s={DURATION_S}", f'sim.extensions=["{EFFECT}"]'])
    for n in runner.graph.nodes:
        if n.name == "sim":
            n.params["extension_params"] = f'"{params}"'   # a string, not a YAML mapping
    t0 = time.monotonic()
    try:
        with ros_context(ros_domain) as ctx, sim_time_node(ctx, "excitation") as (node, ex):
            sent = open_loop_player(node, profile)
            runner.start()
            why = spin_until_done(runner, ex, 150.0)
        assert why.startswith("ok"), why + "\n" + dump_logs(runner)
    finally:
        codes = runner.stop()
    t_graph = time.monotonic() - t0
    assert all(rc == 0 for rc in codes.values()), f"{codes}\n{dump_logs(runner)}"
    sim_log = "\n".join(runner.output("sim"))
    assert f"extensions: {EFFECT}(" in sim_log, sim_log       # the plant really had it
    bag = Path(runner.bag_path())
    data = read_bag(bag)
    n_meas = count_from_output(runner.output("sim"), r"after (\d+) measurements")
    assert len(data["/hasel/measurement"]) == n_meas == round(DURATION_S * 200) + 1
    assert len(data["/hasel/voltage_command"]) == len(sent)

    js = tmp_path / "diagnosis.json"
    t1 = time.monotonic()
    proc = subprocess.run([str(Path(sys.executable).parent / "hasel-diagnose"), str(bag),
                           "--report", str(tmp_path / "report"), "--json", str(js)],
                          capture_output=True, text=True, timeout=150)
    t_diag = time.monotonic() - t1
    print(f"graph {t_graph:.1f} s wall for {DURATION_S:g} s sim; hasel-diagnose {t_diag:.1f} s")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = json.loads(js.read_text())
    print(proc.stdout)
    assert out["cause"] == EFFECT, out["verdict"]
    assert out["gain_pct_points"] >= MIN_GAIN_PP, out["verdict"]
    assert out["fit_extended_pct"] > out["fit_baseline_pct"]
    assert out["residual_white_before"] is False
    tau = out["candidates"][EFFECT]["params"][f"{EFFECT}.tau_c"]
    assert abs(tau / effect["tau_c"] - 1.0) < 0.25, (tau, effect)
    assert (tmp_path / "report" / "report.md").is_file()
