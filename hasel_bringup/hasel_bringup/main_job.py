"""The main job (``bash scripts/main.sh``): a "real" actuator found out, end to end.

1. **A rig with something to find.** The sim plays an actuator whose base
   parameters are drawn away from nominal (seeded; b, gamma1 and gamma2 by
   log-uniform factors within x/ 1.25; why not K_b and L: :data:`DRAWN`) with one
   effect the nominal model lacks, switched on through the sim's ``extensions`` / ``extension_params``
   (:mod:`hasel_sim.plant_factory`): by default charge retention (Cisneros et al.,
   Mechatronics 2025); ``--effect NAME|none`` chooses another. The truth is printed
   only at the end, beside what was found.
2. **Open-loop identification run**: sim + recorder, lock-step; an in-process
   player answers every command slot with :func:`open_loop_profile` (levels, steps
   and a chirp, designed for identifiability: see its docstring).
3. **Closed-loop run**: sim + EKF (hasel_estimator) + controller + recorder through
   three setpoints, a torque window d_u and a voltage window d_a (sent on
   ``/hasel/sim/disturbance`` stamped with their sim times). By default d_u is one the
   actuator can hold within 10 kV (:data:`DEFAULT_D_U_NM`); the paper's -0.04 N*m is
   ``--d-u -0.04`` (it needs ~14-17 kV: the chain falls behind straight, where on
   this model nothing zips; docs/control.md, "Never losing the actuator").
4. ``hasel-identify`` on the open-loop bag, validated on the closed-loop bag (the
   recorded disturbance is in it), then ``hasel-diagnose`` on the open-loop bag
   against the identified baseline: cause, extension, validation gain.
5. ``out/main_<date>_<time>/report.md``: the closed-loop plot (setpoints and bands,
   disturbance windows, saturation, the EKF's re-acquisitions), the diagnosis's
   plots (measured vs baseline vs extended, residual diagnostics before and after)
   and the truth beside the findings; the summary is printed too.

Exit status: 0 when everything went through; 1 when the actuator ends outside the
2 % band of its last setpoint, identification does not converge or the diagnosis
does not run (each reason printed); 2 when a graph run itself fails.

Rates default to 200 Hz sensor / 100 Hz controller: with an extension the sim's
plant runs on the discrete-gradient integrator (~1-3 ms per tick; the fast path
holds the base model only) and the lock-step graph with the EKF must keep up on a
shared machine; ``--sensor-rate-hz 1000 --control-rate-hz 500`` runs the nominal rates.

    python -m hasel_bringup.main_job [--effect retention|creep|none] [--seed 1] [--d-u -0.003] ...
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from hasel_ros import names

from . import main_report
from .open_loop_player import open_loop_player
from .runner import GraphDescription, GraphError, GraphRunner

# the graph's topics in the default namespace (the main job runs there)
_MEAS, _TRUTH, _OUT_STATUS, _CMD = (names.absolute(t) for t in (
    names.MEASUREMENT, names.GROUND_TRUTH, names.OUTPUT_STATUS, names.VOLTAGE_COMMAND))


def _startup_subscribers(**counts) -> str:
    """The sim's ``startup_subscribers`` override from counts per topic."""
    topics = {"meas": _MEAS, "truth": _TRUTH, "status": _OUT_STATUS, "clock": names.CLOCK}
    return "sim.startup_subscribers=" + json.dumps([f"{topics[k]}={n}" for k, n in counts.items()])

REPO = Path(__file__).resolve().parents[2]
FAST_GRAPH = REPO / "hasel_bringup" / "config" / "sim_graph_fast.yaml"

#: Paper sec. 5 / fig. 7: d_u = -0.04 N*m (needs ~14-17 kV at 2 cm: not holdable within
#: 10 kV on this model, docs/control.md), d_a = -30 V.
PAPER_D_U_NM, PAPER_D_A_V = -0.04, -30.0
#: The job's default torque step: ~20 % of the elastic + gravity torque at 2 cm
#: (0.014 N*m); the nominal model holds it at ~9.4 kV from the 2 cm equilibrium, which
#: leaves room for a drawn actuator that needs more (docs/control.md).
DEFAULT_D_U_NM = -0.003
#: Base parameters drawn with one factor each (common to the subsystems), log-uniform
#: in [1/DRAW_SPAN, DRAW_SPAN].
#: K_b is not drawn: from one tip record only the ratios K_b : b : gamma1^2 are
#: identifiable (the fit's correlations between them were 0.9995-0.9998 with K_b free),
#: so identification fixes K_b at nominal and frees the others (FREE). L is not drawn
#: either: on a record of tens of seconds the 5 s drift and a slow effect (retention,
#: creep) trade off, and a free L wandered to 2.7e7 H in a 12 s trial run.
DRAWN = ("b", "gamma1", "gamma2")
FREE = "b,gamma1,gamma2"
DRAW_SPAN = 1.25
#: The drawn rig must reach the job's top setpoint at no more than this voltage (the
#: nominal model needs 8.86 kV for 2 cm), so that the loop has headroom for d_u; draws
#: that need more are drawn again (the rig maker's choice, said in the output).
MAX_SETPOINT_VOLTAGE_V = 9.2e3
#: Effect magnitudes drawn log-uniformly in realistic ranges (those of the hidden-effect
#: tests, tests/hidden_effects.py; docs/diagnosis.md).
EFFECT_RANGES = {"retention": {"C_r": (8e-11, 3e-10), "R_r": (1e10, 4e10)},
                 "creep": {"K_c": (0.06, 0.15), "tau_c": (0.5, 3.0)}}
VOLTAGE_LIMIT_V = 10e3


def draw_rig(seed: int, effect: str, run_dir: Path, setpoint_m: float = 0.02) -> dict:
    """The "real" actuator: drawn base parameters (written to a YAML for the sim) and
    the effect's drawn settings. Returns the truth (revealed only at the end).

    Draws whose steady state at ``setpoint_m`` needs more than
    :data:`MAX_SETPOINT_VOLTAGE_V` (base model) are drawn again, up to 50 times."""
    from hasel_model import EquilibriumSolver, HaselModel, HaselParameters, UnreachableSetpointError

    rng = np.random.default_rng(seed)
    nominal = HaselParameters.default(4)
    for attempt in range(50):
        redraws = attempt
        factors = {k: float(np.exp(rng.uniform(-np.log(DRAW_SPAN), np.log(DRAW_SPAN))))
                   for k in DRAWN}
        params = nominal.replace(**{k: np.asarray(getattr(nominal, k), float) * f
                                    for k, f in factors.items()})
        try:
            u = EquilibriumSolver(HaselModel(params)).for_tip(
                setpoint_m, voltage_limit_v=MAX_SETPOINT_VOLTAGE_V).voltage_v
        except UnreachableSetpointError:
            continue
        break
    else:
        raise GraphError(f"no drawn actuator reaches {setpoint_m * 100:g} cm within "
                         f"{MAX_SETPOINT_VOLTAGE_V:g} V in 50 draws (seed {seed})")
    path = run_dir / "truth_parameters.yaml"
    params.save_yaml(path)
    eff = {}
    if effect != "none":
        ranges = EFFECT_RANGES.get(effect)
        if ranges is None:
            raise GraphError(f"--effect {effect!r}: no drawing range known; choose one of "
                             f"{sorted(EFFECT_RANGES)} or none")
        eff = {k: float(np.exp(rng.uniform(np.log(lo), np.log(hi)))) for k, (lo, hi) in ranges.items()}
    return {"params_file": str(path), "factors": factors,
            "values": {k: float(np.mean(getattr(params, k))) for k in DRAWN},
            "nominal": {k: float(np.mean(getattr(nominal, k))) for k in (*DRAWN, "K_b")},
            "effect": effect, "effect_params": eff, "redraws": redraws,
            "setpoint_voltage_v": float(u)}


def sim_params(truth: dict) -> dict:
    """The sim's parameters that make it play the drawn actuator."""
    out = {"parameters_file": truth["params_file"]}
    if truth["effect"] != "none":
        out["extensions"] = [truth["effect"]]
        inner = ", ".join(f"{k}: {v!r}" for k, v in truth["effect_params"].items())
        # quoted: the node takes one YAML *string*, and ROS would parse a bare mapping
        out["extension_params"] = f'"{{{truth["effect"]}: {{{inner}}}}}"'
    return out


def setpoint_schedule(duration_s: float, h_m: float):
    """Setpoints [(t_s, tip_m)]: h at 0, 0.75 h at 45 %, h again at 75 % of the run."""
    return [(0.0, h_m), (0.45 * duration_s, 0.75 * h_m), (0.75 * duration_s, h_m)]


def disturbance_windows(duration_s: float, d_u: float, d_a: float):
    """[(t0, t1, d_u_nm, d_a_v)]: d_u on [25, 40) % of the run (at the first setpoint),
    d_a on [55, 70) % (at the second)."""
    T = duration_s
    return [(0.25 * T, 0.40 * T, d_u, 0.0), (0.55 * T, 0.70 * T, 0.0, d_a)]


def open_loop_profile(duration_s: float):
    """Voltage profile of the identification run (hasel_model.inputs signals), V.

    Designed for identifiability of the base parameters and of slow effects:

    * **levels** held for 12 % of the run each (0 -> 6 -> 9 -> 3 -> -8 -> 0 -> 7 kV):
      the steady tip at several levels fixes the static map (K_b against gamma1 and
      gamma2: the U^2 force and the cos(gamma2 theta) input gain differ in shape
      over levels); held for seconds they show slow drift, creep or retention; a
      level of the other polarity separates what goes with U^2 from what keeps
      charge (retention and the inductor drift: the tip after a reversal differs);
      a 0 V level shows what is left when the voltage is gone;
    * **steps** between the levels (sharp edges) excite the fast bending mode b/K_b;
    * a **chirp** 5 kV +- 4 kV from 0.2 to 4 Hz over the last 28 % gives the
      dynamic response (damping b, the inductor L) over the band the laser resolves.
    """
    from hasel_model import inputs

    t_steps = 0.72 * duration_s
    levels = [(0.0, 6000.0), (1 / 6, 9000.0), (2 / 6, 3000.0), (3 / 6, -8000.0), (4 / 6, 0.0),
              (5 / 6, 7000.0)]
    ts = [f * t_steps for f, _ in levels] + [t_steps]
    vs = [v for _, v in levels] + [0.0]
    steps = inputs.Samples(ts, vs, hold="zoh")
    chirp = inputs.Chirp(4000.0, 0.2, 4.0, duration_s - t_steps, offset=5000.0,
                         t_start_s=t_steps)
    return lambda t: steps.value(t) if t < t_steps else chirp.value(t)


def _say(text: str) -> None:
    print(f"==> [main] {text}", flush=True)


def _graph(args, run_dir: Path, bag_name: str, drop=(), sim_extra=(), truth=None):
    ov = [f"sim.sensor_rate_hz={args.sensor_rate_hz}",
          f"sim.lockstep_period_s={1.0 / args.control_rate_hz}",
          f"sim.duration_s={args.duration if bag_name == 'closed_loop' else args.open_loop_s}",
          f"sim.seed={args.seed}",
          f"controller.rate_hz={args.control_rate_hz}",
          *(["controller.K_b_tilde=10.0", "controller.K_Q_tilde=1000.0",
             "controller.K_int=[0.5, 11.0, 1.2, 0.5]"] if args.gains == "paper" else []),
          f"recorder.output_dir={run_dir}", f"recorder.bag_name={bag_name}", *sim_extra]
    graph = GraphDescription.load(FAST_GRAPH, [o for o in ov if o.split(".")[0] not in drop])
    graph.nodes = [n for n in graph.nodes if n.name not in drop]
    for node in graph.nodes:
        if node.name == "sim" and truth is not None:
            node.params.update(sim_params(truth))
        if node.name == "estimator" and args.estimator == "hasel":
            node.exe = "hasel_estimator"
            node.ready = "READY"
            node.ready_timeout_s = 60.0
            node.params = {"dt_s": 1.0 / args.sensor_rate_hz, "prediction": "fast"}
    return graph


def _set_tip(node, ex, client, tip_m: float, wait: bool = True):
    from hasel_interfaces.srv import SetTipPosition

    req = SetTipPosition.Request()
    req.tip_m = float(tip_m)
    fut = client.call_async(req)
    if not wait:
        fut.add_done_callback(lambda f: _say(f"setpoint {tip_m * 100:g} cm: {f.result().message}"))
        return fut
    while not fut.done():
        ex.spin_once(timeout_sec=0.05)
    resp = fut.result()
    _say(f"setpoint {tip_m * 100:g} cm: {resp.message}")
    return resp


def _ros_node(name: str):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node(name, context=ctx,
                             parameter_overrides=[Parameter("use_sim_time", value=True)])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    return ctx, node, ex


def run_open_loop(args, run_dir: Path, truth: dict) -> Path:
    """Sim + recorder driven by the in-process profile player; returns the bag path."""
    graph = _graph(args, run_dir, "open_loop", drop=("estimator", "controller"), sim_extra=[
        _startup_subscribers(meas=2, truth=1, clock=2),
        # no estimator and no controller: the player (this process) publishes the commands
        "recorder.require_publishers=" + json.dumps([_MEAS, _TRUTH, _OUT_STATUS, _CMD])],
        truth=truth)
    runner = GraphRunner(graph, log_dir=run_dir / "logs_open_loop", echo=None)
    profile = open_loop_profile(args.open_loop_s)
    period = 1.0 / args.control_rate_hz
    ctx, node, ex = _ros_node("hasel_open_loop_player")
    open_loop_player(node, profile, period)
    try:
        runner.start()
        _say(f"open loop: {args.open_loop_s:g} s of levels (+-), steps and a chirp; bag "
             f"{runner.bag_path()}")
        while runner.poll() is None:
            ex.spin_once(timeout_sec=0.05)
        why = runner.poll()
    finally:
        codes = runner.stop()
        ex.shutdown(timeout_sec=0.2)
        node.destroy_node()
        ctx.try_shutdown()
    if not why.startswith("ok"):
        raise GraphError(f"open-loop run failed: {why}; exit codes {codes}; logs in "
                         f"{runner.log_dir}")
    bad = {k: v for k, v in codes.items() if v}
    if bad:
        _say(f"WARNING: open-loop run complete, but at shutdown these exited non-zero: {bad} "
             f"(logs in {runner.log_dir})")
    return Path(runner.bag_path())


def run_closed_loop(args, run_dir: Path, truth: dict) -> Path:
    """The fig. 7 scenario through sim + estimator + controller; returns the bag path."""
    from rosgraph_msgs.msg import Clock

    from hasel_interfaces.msg import Disturbance
    from hasel_interfaces.srv import SetTipPosition
    from hasel_ros import qos

    sim_extra = []
    if args.estimator == "hasel":
        sim_extra = [_startup_subscribers(meas=2, truth=1, status=1, clock=4)]
    else:
        sim_extra = [_startup_subscribers(meas=1, truth=2, status=1, clock=4)]
    graph = _graph(args, run_dir, "closed_loop", sim_extra=sim_extra, truth=truth)
    runner = GraphRunner(graph, log_dir=run_dir / "logs_closed_loop", echo=None)
    ctx, node, ex = _ros_node("hasel_fig7_scenario")
    # (subscribed so that the sim's startup gate counts this node among /clock's users)
    node.create_subscription(Clock, names.CLOCK, lambda _c: None, qos.CLOCK.sub)
    pub = node.create_publisher(Disturbance, names.DISTURBANCE, qos.DISTURBANCE.pub)
    try:
        runner.start(only=["recorder", "estimator", "controller"])
        client = node.create_client(SetTipPosition, names.SET_TIP_POSITION)
        deadline = time.monotonic() + 60
        while not client.wait_for_service(timeout_sec=0.1):
            if time.monotonic() > deadline:
                raise GraphError("the controller's setpoint service did not appear")
        schedule = setpoint_schedule(args.duration, args.setpoint_m)
        # every later setpoint once before sim time starts, so that the controller has
        # solved (and cached) its equilibrium: solved mid-run, the 0.1-1 s of wall time
        # let the lock-step sim run on without commands (a 1.5 cm switch took effect
        # 0.6 s of sim time late); then the first one, which stays active
        for h in [h for _t, h in schedule[1:] if h != schedule[0][1]] + [schedule[0][1]]:
            resp = _set_tip(node, ex, client, h)
            if not resp.success:
                raise GraphError(resp.message)
        runner.start()
        windows = disturbance_windows(args.duration, args.d_u, args.d_a)
        _say(f"closed loop: {args.duration:g} s, setpoints "
             + ", ".join(f"{h * 100:g} cm at {t:g} s" for t, h in schedule) + "; "
             + ", ".join(f"{'d_u' if du else 'd_a'} = {du if du else da:g} {'N*m' if du else 'V'} "
                         f"on [{t0:g}, {t1:g}) s" for t0, t1, du, da in windows)
             + f"; bag {runner.bag_path()}")
        # The sim applies a disturbance when sim time reaches its stamp: send the
        # whole schedule once the sim (and the recorder) have matched us.
        deadline = time.monotonic() + 60
        while pub.get_subscription_count() < 2 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        events = sorted([(t0, du, da) for t0, _t1, du, da in windows]
                        + [(t1, 0.0, 0.0) for _t0, t1, _du, _da in windows])
        for t, du, da in events:
            if t >= args.duration:
                continue
            m = Disturbance()
            ns = int(round(t * 1e9))
            m.header.stamp.sec, m.header.stamp.nanosec = ns // 10**9, ns % 10**9
            m.d_u_nm, m.d_a_v = du, da
            pub.publish(m)
        pending = list(schedule[1:])
        while runner.poll() is None:
            ex.spin_once(timeout_sec=0.02)
            # later setpoints: sent when sim time reaches them (the sim waits for the
            # controller in lock-step, so the delay is a few control periods)
            if pending and node.get_clock().now().nanoseconds * 1e-9 >= pending[0][0]:
                _set_tip(node, ex, client, pending.pop(0)[1], wait=False)
        why = runner.poll()
    finally:
        codes = runner.stop()
        ex.shutdown(timeout_sec=0.2)
        node.destroy_node()
        ctx.try_shutdown()
    if not why.startswith("ok"):
        raise GraphError(f"closed-loop run failed: {why}; exit codes {codes}; logs in "
                         f"{runner.log_dir}")
    bad = {k: v for k, v in codes.items() if v}
    if bad:
        _say(f"WARNING: closed-loop run complete, but at shutdown these exited non-zero: {bad} "
             f"(logs in {runner.log_dir})")
    return Path(runner.bag_path())


def _run_cli(name: str, argv: list, log: Path, timeout_s: float) -> tuple:
    exe = shutil.which(name) or (str(Path(sys.executable).parent / name)
                                 if (Path(sys.executable).parent / name).exists() else None)
    if exe is None:
        return f"{name}: MISSING (not installed; its package does not provide the CLI yet)", 127
    _say(f"{name} {' '.join(argv)}")
    try:
        with open(log, "w") as f:
            rc = subprocess.run([exe, *argv], stdout=f, stderr=subprocess.STDOUT,
                                timeout=timeout_s).returncode
    except subprocess.TimeoutExpired:
        return f"{name}: TIMED OUT after {timeout_s:g} s (log {log})", 124
    tail = log.read_text().strip().splitlines()[-6:]
    for line in tail:
        print(f"    [{name}] {line}")
    return f"{name}: exit code {rc} (log {log})", rc


def _read_json(path: Path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def _wandered(ident: dict | None, truth: dict) -> str:
    """Identified parameters more than a factor 10 from nominal (the draw is within
    DRAW_SPAN of it), as text; "" when none."""
    if not ident:
        return ""
    bad = []
    for k, v in (ident.get("parameters") or {}).items():
        nom = truth["nominal"].get(k)
        if nom and np.isfinite(v) and not (0.1 < float(np.mean(v)) / nom < 10.0):
            bad.append(f"{k} = {float(np.mean(v)):.4g} (nominal {nom:.4g})")
    return ", ".join(bad)


def _truth_table(truth: dict, ident: dict | None, diag: dict | None) -> list:
    """Markdown rows: drawn truth beside what identification and diagnosis found."""
    rows = ["| | nominal (start) | truth (drawn) | identified (base model) | diagnosis (extended "
            "model) |", "|---|---|---|---|---|"]
    vals = (ident or {}).get("parameters", {})
    eff = truth["effect"]
    found = (diag or {}).get("cause")
    ext = ((diag or {}).get("candidates") or {}).get(found or "", {}).get("params") or {}
    for k in DRAWN:
        got = vals.get(k)
        got_s = f"{float(np.mean(got)):.4g}" if got is not None else "(not fitted)"
        ext_s = f"{float(ext[k]):.4g}" if k in ext else "-"
        rows.append(f"| {k} | {truth['nominal'][k]:.4g} | {truth['values'][k]:.4g} "
                    f"(x{truth['factors'][k]:.3f}) | {got_s} | {ext_s} |")
    rows += ["", "| effect | truth | diagnosis |", "|---|---|---|",
             f"| name | {eff} | {found or 'none named'} ({(diag or {}).get('verdict', 'no verdict')}) |"]
    cand = ((diag or {}).get("candidates") or {}).get(found or "", {})
    for k, v in truth["effect_params"].items():
        fit = [pv for pk, pv in (cand.get("params") or {}).items() if pk.endswith(k)]
        rows.append(f"| {k} | {v:.4g} | {np.mean(fit):.4g} |" if fit else f"| {k} | {v:.4g} | - |")
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="hasel_bringup.main_job", description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="out", help="output folder (default out/)")
    ap.add_argument("--duration", type=float, default=12.0, help="closed-loop sim time, s")
    ap.add_argument("--open-loop-s", type=float, default=24.0, help="open-loop sim time, s")
    ap.add_argument("--setpoint-m", type=float, default=0.02)
    ap.add_argument("--sensor-rate-hz", type=float, default=200.0)
    ap.add_argument("--control-rate-hz", type=float, default=100.0)
    ap.add_argument("--gains", choices=("node_rate", "paper"), default="node_rate",
                    help="controller gains: Gains.node_rate() (the node's defaults) or the "
                    "paper's fig. 7 gains (which do not converge within 3 s at this rate)")
    ap.add_argument("--estimator", choices=("hasel", "truth"), default="hasel",
                    help="hasel_estimator (EKF) or the truth stand-in")
    ap.add_argument("--effect", default="retention",
                    help=f"the rig's hidden effect: one of {sorted(EFFECT_RANGES)} or none "
                    "(default retention, Cisneros et al., Mechatronics 2025)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the drawn actuator and the noise")
    ap.add_argument("--d-u", type=float, default=DEFAULT_D_U_NM,
                    help=f"torque step, N*m (default {DEFAULT_D_U_NM:g}, holdable within 10 kV; "
                    f"the paper's {PAPER_D_U_NM:g} is not: see docs/control.md)")
    ap.add_argument("--d-a", type=float, default=PAPER_D_A_V, help="voltage step, V (paper -30)")
    ap.add_argument("--identify-timeout-s", type=float, default=1200.0)
    ap.add_argument("--max-nfev", type=int, default=None, help="limit of hasel-identify's fit")
    ap.add_argument("--candidates", nargs="*", default=None,
                    help="hasel-diagnose's candidates (default: its whole catalogue)")
    args = ap.parse_args(argv)
    if args.duration <= 0 or args.open_loop_s <= 0:
        ap.error("--duration and --open-loop-s must be positive (both runs are needed)")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    run_dir = Path(args.out).resolve() / time.strftime("main_%Y%m%d_%H%M%S")
    run_dir.mkdir(parents=True)
    _say(f"output in {run_dir}")
    if args.d_u == PAPER_D_U_NM:
        _say("d_u = the paper's -0.04 N*m: it needs ~14-17 kV at 2 cm, beyond the 10 kV limit; "
             "on this model the chain then falls behind straight, where nothing zips, and "
             "cannot come back (docs/control.md, 'Never losing the actuator')")
    else:
        _say(f"d_u = {args.d_u:g} N*m, chosen holdable within 10 kV (the paper's -0.04 N*m is "
             "not: --d-u -0.04 runs it; docs/control.md)")
    t0 = time.monotonic()
    failures = []
    try:
        truth = draw_rig(args.seed, args.effect, run_dir, args.setpoint_m)
        _say("the sim plays a drawn actuator (base parameters and "
             + ("no hidden effect" if args.effect == "none" else "one hidden effect")
             + f"; revealed at the end; {truth['redraws']} draws rejected that could not reach "
             f"{args.setpoint_m * 100:g} cm within {MAX_SETPOINT_VOLTAGE_V:g} V)")
        ol_bag = run_open_loop(args, run_dir, truth)
        cl_bag = run_closed_loop(args, run_dir, truth)
    except GraphError as exc:
        print(f"main_job: FAILED: {exc}", file=sys.stderr)
        return 2
    t_graph = time.monotonic() - t0
    schedule = setpoint_schedule(args.duration, args.setpoint_m)
    windows = disturbance_windows(args.duration, args.d_u, args.d_a)
    data = main_report.read_closed_loop(cl_bag)
    fig = main_report.closed_loop_figures(data, schedule, windows, VOLTAGE_LIMIT_V)
    main_report.plot_closed_loop(data, fig, run_dir / "closed_loop.png")
    (run_dir / "closed_loop_figures.json").write_text(json.dumps(fig, indent=1, default=float))
    summary = [f"open-loop bag: {ol_bag}", f"closed-loop bag: {cl_bag}"]
    summary += main_report.summary_lines(fig)
    if not fig["final_in_band"]:
        failures.append("the actuator ends outside the 2 % band of its last setpoint "
                        f"(tip {fig['final_tip_m'] * 100:.3f} cm)")
    # identification: baseline from the open-loop bag, validated on the closed-loop bag
    ident_json = run_dir / "identification.json"
    id_args = [str(ol_bag), "--validate", str(cl_bag), "--free", FREE,
               "--out", str(run_dir / "identified.yaml"),
               "--report", str(run_dir / "identification"), "--json", str(ident_json)]
    if args.max_nfev:
        id_args += ["--max-nfev", str(args.max_nfev)]
    line, rc = _run_cli("hasel-identify", id_args, run_dir / "identify.log", args.identify_timeout_s)
    summary.append(line)
    ident = _read_json(ident_json)
    wandered = _wandered(ident, truth)
    if ident is None or rc != 0 or not ident.get("success"):
        failures.append("identification did not converge"
                        + (f" ({ident.get('message')})" if ident else f" ({line})"))
    elif wandered:
        failures.append("identification wandered to absurd parameters: " + wandered)
    if ident is not None:
        fv = ident.get("fit_validation_pct") or {}
        summary.append("identification: validation fit on the closed-loop bag "
                       + (", ".join(f"{v:.1f} %" for v in fv.values()) or "(none)")
                       + "; estimation fit " + ", ".join(f"{v:.1f} %" for v in
                                                        (ident.get("fit_estimation_pct") or {}).values()))
    # diagnosis of the open-loop record against the identified baseline
    diag_json = run_dir / "diagnosis.json"
    dg_args = [str(ol_bag), "--report", str(run_dir / "diagnosis"), "--json", str(diag_json)]
    if (run_dir / "identified.yaml").exists():
        # the same free set as the identification: K_b and L stay as identified (fixed), so the
        # diagnosis's base refits cannot wander along the K_b-b-gamma1 valley (docs/control.md)
        dg_args += ["--baseline", str(run_dir / "identified.yaml"), "--free", FREE]
    if args.candidates is not None:
        dg_args += ["--candidates", *args.candidates]
    line, rc = _run_cli("hasel-diagnose", dg_args, run_dir / "diagnose.log", args.identify_timeout_s)
    summary.append(line)
    diag = _read_json(diag_json)
    if diag is None or rc != 0:
        failures.append(f"the diagnosis did not run through ({line})")
    else:
        summary.append(f"diagnosis: {diag.get('verdict')}; cause {diag.get('cause') or 'none'}; "
                       f"validation fit baseline {diag.get('fit_baseline_pct', math.nan):.1f} % -> "
                       f"extended {diag.get('fit_extended_pct', math.nan):.1f} % "
                       f"(gain {diag.get('gain_pct_points', math.nan):+.1f} points)")
    truth_rows = _truth_table(truth, ident, diag)
    eff = truth["effect"]
    found = (diag or {}).get("cause")
    summary.append(f"truth: hidden effect {eff} {truth['effect_params'] or ''}; diagnosis named "
                   f"{found or 'no cause'} -> " + ("RIGHT" if (found or "none") == eff else "WRONG"))
    summary.append("truth: base parameters drawn as nominal x " + ", ".join(
        f"{k} {f:.3f}" for k, f in truth["factors"].items()))
    sections = [("Closed loop", "![closed loop](closed_loop.png)\n\nFigures: "
                 "`closed_loop_figures.json` (the same arrays as the plot)."),
                ("Measured, baseline, extended (hasel-diagnose)",
                 "![compare](diagnosis/compare.png)" if (run_dir / "diagnosis" / "compare.png").exists()
                 else "(no diagnosis plot)"),
                ("Residual diagnostics before and after",
                 "![before](diagnosis/residual_before.png)\n\n![after](diagnosis/residual_after.png)"
                 if (run_dir / "diagnosis" / "residual_before.png").exists() else "(none written)"),
                ("Truth beside the findings", "\n".join(truth_rows)),
                ("Identification", "See `identification/report.md` and `identification.json`.")]
    if failures:
        sections.insert(0, ("FAILED", "\n".join(f"- {f}" for f in failures)))
    report = main_report.write_report(run_dir, summary, sections)
    print("\n==> [main] summary")
    for line in summary:
        print(f"    {line}")
    print("    " + "\n    ".join(truth_rows))
    print(f"    report: {report}")
    print(f"    graph runs took {t_graph:.0f} s wall, everything {time.monotonic() - t0:.0f} s; "
          f"in {run_dir}", flush=True)
    if failures:
        for f in failures:
            print(f"main_job: FAILED: {f}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
