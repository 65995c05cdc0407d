"""Reproduce section 5 of Cisneros et al. (IFAC 2024) on hasel_model's plant.

Writes benchmarks/out/paper_scenarios.{md,json} and PNG figures, and ends with

    settling_monotone_in_Kb: true|false
    ia_rejects_both: true|false

measured with the paper's gains at the node's 1 kHz rate.

Scenarios (default reading ``gamma1_percent``, n = 4):
1. Fig. 6: h* = 2 cm, K~_Q = 1000, K~_b swept; 2 % settling time and overshoot.
2. Fig. 7: K~_b = 10, r55 = 0.1, K_int = [0.5, 11, 1.2, 0.5]; d_u = -0.04 N*m on
   3-5 s, d_a = -30 V on 7-9 s; with and without integral action.
3. Sampled control: both at 500 Hz and 1 kHz (ZOH), beside the law evaluated at
   every 0.1 ms integration step ("continuous", Fig. 6 only unless --full).
   Eigenvalues of the linearised closed loop for the paper's and the node-rate gains.
4. A setpoint sequence up to the largest reachable tip, and +-10 % parameter errors.

Usage: .venv/bin/python benchmarks/paper_scenarios.py [--quick] [--full] [--jobs N]
                                                      [--workers N | --scheduler tcp://HOST:PORT]

The runs go to a local process pool of --jobs processes (default); with --workers N they go
through hasel_batch's Dask executor on a LocalCluster of N workers, with --scheduler to an
existing Dask cluster (docs/batch.md), so a wider sweep is one command on a cluster.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

from hasel_control import Gains, IdaPbcController
from hasel_control.closed_loop import run_closed_loop, step_metrics
from hasel_control.linearise import closed_loop_eigenvalues
from hasel_model import EquilibriumSolver, HaselModel, HaselParameters, inputs

OUT = Path(__file__).resolve().parent / "out"
H_STAR = 0.02
DU = (-0.04, 3.0, 5.0)
DA = (-30.0, 7.0, 9.0)
ERR_BOUND_M = 1e-4   # "rejected": |tip error| at the end of a window below 0.1 mm


def _gains(spec):
    kind, over = spec
    return (Gains.paper(**over) if kind == "paper" else Gains.node_rate(**over))


def run_job(job):
    """One closed-loop run; returns metrics and a decimated trace."""
    t0 = time.perf_counter()
    reading = job.get("reading", "gamma1_percent")
    P = HaselParameters.from_table(4, reading)
    ctl_model = HaselModel(P)
    plant_P = P.replace(**job["plant_changes"]) if job.get("plant_changes") else P
    plant = HaselModel(plant_P)
    ctl = IdaPbcController(ctl_model, _gains(job["gains"]))
    kw = {}
    if job.get("disturb"):
        scale = 0.01 if reading == "table_literal" else 1.0
        kw["d_u"] = inputs.Window(*DU)
        kw["d_a"] = inputs.Window(DA[0] * scale if job.get("scale_da") else DA[0], DA[1], DA[2])
    try:
        # plant steps of at most 1 ms (the ZOH period is unchanged): at 2 ms the
        # implicit step can fail to converge while the command jumps between limits
        res = run_closed_loop(plant, ctl, job["duration_s"], job["period_s"],
                              plant_step_s=min(job["period_s"], 1e-3),
                              setpoints=job.get("setpoints", ((0.0, H_STAR),)), **kw)
    except Exception as exc:  # recorded in the table, not fatal for the other runs
        nan = math.nan
        return {"name": job["name"], "failed": f"{type(exc).__name__}: {exc}",
                "wall_s": time.perf_counter() - t0, "max_abs_u_v": nan, "max_abs_u_unsat_v": nan,
                "saturated_fraction": nan, "final_error_m": nan, "settling_time_s": nan,
                "overshoot_pct": nan, "peak_m": nan, "segments": [],
                **{k: nan for k in ("err_before_m", "err_du_max_m", "err_du_end_m", "err_after_du_m",
                                    "err_da_max_m", "err_da_end_m", "err_after_da_m")}}
    step = max(1, int(round(0.005 / job["period_s"])))
    out = {"name": job["name"], "wall_s": time.perf_counter() - t0,
           "t": res.t_s[::step].tolist(), "tip": res.tip_m[::step].tolist(),
           "sp": res.setpoint_m[::step].tolist(), "u": res.voltage_v[::step].tolist(),
           "max_abs_u_v": float(np.max(np.abs(res.voltage_v))),
           "max_abs_u_unsat_v": float(np.max(np.abs(res.voltage_unsaturated_v))),
           "saturated_fraction": float(np.mean(res.saturated)),
           "final_error_m": float(res.setpoint_m[-1] - res.tip_m[-1])}
    if job.get("metrics") == "step":
        out.update(step_metrics(res.t_s, res.tip_m, H_STAR))
    if job.get("disturb"):
        e = res.setpoint_m - res.tip_m
        def err(t0_, t1_):
            sel = res.window(t0_, t1_)
            return float(np.max(np.abs(e[sel]))) if np.any(sel) else math.nan
        out["err_before_m"] = err(2.5, 3.0)
        out["err_du_max_m"] = err(DU[1], DU[2])
        out["err_du_end_m"] = err(DU[2] - 0.5, DU[2])
        out["err_after_du_m"] = err(DA[1] - 0.5, DA[1])
        out["err_da_max_m"] = err(DA[1], DA[2])
        out["err_da_end_m"] = err(DA[2] - 0.5, DA[2])
        out["err_after_da_m"] = err(job["duration_s"] - 0.5, job["duration_s"] + 1)
    if job.get("metrics") == "sequence":
        segs = []
        sps = list(job["setpoints"]) + [(job["duration_s"], None)]
        for (ta, h), (tb, _) in zip(sps[:-1], sps[1:], strict=False):
            sel = res.window(tb - 0.2, tb)
            segs.append({"t_s": ta, "setpoint_m": h,
                         "end_error_m": float(np.max(np.abs(h - res.tip_m[sel])))})
        out["segments"] = segs
    return out


def d_u_holding_voltage(model, d_u):
    """Voltage that would hold theta* of 2 cm against a torque d_u on every momentum."""
    eq = EquilibriumSolver(model).for_tip(H_STAR)
    x = np.array(eq.state)
    s = model.split(x)
    geo = model.geometry.evaluate(s["theta"], s["l_p"])
    gp = model._grad_parts(s, geo)
    vc = s["Q"] / geo.C
    elec = -0.5 * vc ** 2 * (geo.C_theta + geo.d * geo.C_lp)      # electrical part of the force
    mech = gp["theta"] + geo.d * gp["l_p"] - elec
    # force balance mech - 1/2 V_C^2 (C_theta + d C_lp) = d_u  ->  V_C^2 per subsystem
    need = (mech - d_u) / (0.5 * (geo.C_theta + geo.d * geo.C_lp))
    p = model.params
    ga, _ = model.geometry.input_gain(s["theta"])
    U = np.sqrt(np.maximum(need, 0.0)) * (p.R + p.r_L) / (p.r_L * ga)
    return float(eq.voltage_v), U.tolist()


def eig_table(period_list):
    P = HaselParameters.default(4)
    m = HaselModel(P)
    rows = []
    for label, g in (("paper K~b=10 (IA)", Gains.paper()), ("paper K~b=10 (no IA)", Gains.paper(integral_action=False)),
                     ("paper K~b=1000 (no IA)", Gains.paper(K_b_tilde=1000.0, integral_action=False)),
                     ("node-rate (IA)", Gains.node_rate()),
                     ("node-rate (no IA)", Gains.node_rate(integral_action=False))):
        ctl = IdaPbcController(m, g)
        ctl.set_setpoint(H_STAR)
        ec = closed_loop_eigenvalues(ctl)
        row = {"gains": label, "continuous_max_real": float(ec.real.max()),
               "continuous_fastest_abs": float(np.abs(ec).max()),
               "continuous_most_oscillatory_hz": float(np.abs(ec.imag).max() / (2 * np.pi))}
        for T in period_list:
            ez = closed_loop_eigenvalues(ctl, T)
            s = np.log(ez.astype(complex)) / T
            # slowest mode other than the n inductor (drift) modes near -r_L/L
            drift = np.abs(s.real + P.r_L[0] / P.L[0]) < 0.05
            keep = s[~drift]
            dom = keep[np.argmax(keep.real)]
            row[f"rho_{T:g}"] = float(np.abs(ez).max())
            row[f"dominant_s_{T:g}"] = [float(dom.real), float(abs(dom.imag))]
        rows.append(row)
    return rows


def _run_jobs(jobs, args):
    """Each job's result as it finishes: a local Pool (default) or hasel_batch's Dask executor."""
    if args.workers is None and args.scheduler is None:
        with Pool(args.jobs) as pool:
            yield from pool.imap_unordered(run_job, jobs)
        return
    from hasel_batch.executor import iter_tasks

    for o in iter_tasks(run_job, jobs, scheduler=args.scheduler, n_workers=args.workers, progress=False,
                        labels=[j["name"].replace(" ", "_") for j in jobs]):
        yield o.value if o.ok else {"name": jobs[o.index]["name"], "failed": o.error}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="short horizons (smoke run)")
    ap.add_argument("--full", action="store_true", help="also Fig. 7 with the law at 0.1 ms")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--workers", type=int, default=None,
                    help="run through hasel_batch's Dask executor on a LocalCluster of N workers")
    ap.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                    help="run through hasel_batch's Dask executor on an existing cluster")
    ap.add_argument("--resume", action="store_true",
                    help="reuse runs stored in out/paper_scenarios_runs.json by an earlier run")
    args = ap.parse_args()
    OUT.mkdir(exist_ok=True)
    q = 0.25 if args.quick else 1.0
    kbs = [10.0, 30.0, 100.0, 300.0]
    rates = {"1kHz": 1e-3, "500Hz": 2e-3}
    jobs = []
    for kb in kbs:
        for rn, T in rates.items():
            jobs.append({"name": f"fig6 Kb={kb:g} {rn}", "gains": ("paper", {"K_b_tilde": kb}),
                         "period_s": T, "duration_s": 6.0 * q, "metrics": "step"})
        jobs.append({"name": f"fig6 Kb={kb:g} cont", "gains": ("paper", {"K_b_tilde": kb}),
                     "period_s": 1e-4, "duration_s": 0.6 * q, "metrics": "step"})
    fig7_rates = dict(rates, **({"cont": 1e-4} if args.full else {}))
    for gname, gspec in (("paper", "paper"), ("node", "node")):
        for ia in (True, False):
            for rn, T in fig7_rates.items():
                if gname == "node" and rn == "cont":
                    continue
                jobs.append({"name": f"fig7 {gname} IA={ia} {rn}",
                             "gains": (gspec, {"integral_action": ia}),
                             "period_s": T, "duration_s": 11.0 * (0.75 if args.quick else 1.0),
                             "disturb": True})
    # literal reading (U* ~ 89 V): the paper's gains, 1 kHz (--full only)
    for ia in ((True, False) if args.full else ()):
        jobs.append({"name": f"fig7 paper literal IA={ia} 1kHz", "reading": "table_literal",
                     "gains": ("paper", {"integral_action": ia}), "period_s": 1e-3,
                     "duration_s": 12.0 * (0.75 if args.quick else 1.0), "disturb": True})
    # setpoint sequence incl. the largest reachable tip (node-rate gains, 1 kHz)
    m = HaselModel(HaselParameters.default(4))
    hmax = EquilibriumSolver(m).reachable_range(10e3)[1]
    seq = ((0.0, 0.01), (1.5, 0.02), (3.0, hmax), (4.5, 0.015), (6.0, 0.005))
    jobs.append({"name": "sequence node 1kHz", "gains": ("node", {}), "period_s": 1e-3,
                 "duration_s": 7.5 * (0.5 if args.quick else 1.0), "setpoints": seq,
                 "metrics": "sequence"})
    # +-10 % plant parameters (controller keeps the nominal model), node-rate gains with IA
    robust = [("K_b+10%", {"K_b": 0.202 * 1.1}), ("gamma1-10%", {"gamma1": 1.0433 * 0.9})]
    if args.full:
        robust += [("K_b-10%", {"K_b": 0.202 * 0.9}), ("gamma1+10%", {"gamma1": 1.0433 * 1.1}),
                   ("L,b+10%", {"L": 165.0, "b": 0.0199 * 1.1}), ("L,b-10%", {"L": 135.0, "b": 0.0199 * 0.9})]
    for lab, ch in robust:
        jobs.append({"name": f"robust {lab} node 1kHz", "gains": ("node", {}), "period_s": 1e-3,
                     "duration_s": 11.0 * (0.75 if args.quick else 1.0), "disturb": True,
                     "plant_changes": ch})
    t0 = time.perf_counter()
    jobs.sort(key=lambda j: -j["duration_s"] / j["period_s"])
    runs_file = OUT / "paper_scenarios_runs.json"
    results = {}
    if args.resume and runs_file.exists():
        results = {k: v for k, v in json.loads(runs_file.read_text()).items() if "failed" not in v}
        jobs = [j for j in jobs if j["name"] not in results]
        print(f"resuming: {len(results)} runs reused, {len(jobs)} to run", flush=True)
    failed = []
    for r in _run_jobs(jobs, args):
        results[r["name"]] = r
        if "failed" in r:
            failed.append(r)
            print(f"  FAILED {r['name']:<36s} {r['failed']}", flush=True)
        else:
            print(f"  done {r['name']:<38s} wall {r['wall_s']:6.1f} s", flush=True)
        runs_file.write_text(json.dumps(results))
    if failed:
        sys.exit(f"{len(failed)} run(s) failed (kept out of {runs_file.name}'s reuse; --resume "
                 f"runs them again): {', '.join(r['name'] for r in failed)}")
    eig = eig_table([1e-3, 2e-3])
    u_star, u_hold = d_u_holding_voltage(m, DU[0])
    report = build_report(results, kbs, eig, u_star, u_hold, hmax, args)
    (OUT / "paper_scenarios.json").write_text(json.dumps(
        {k: {kk: vv for kk, vv in v.items() if kk not in ("t", "tip", "sp", "u")}
         for k, v in results.items()} | {"eigenvalues": eig, "d_u_holding_voltage_v": u_hold,
                                          "u_star_v": u_star, "summary": report["summary"]},
        indent=1))
    (OUT / "paper_scenarios.md").write_text(report["md"])
    plots(results, kbs)
    print(report["md"])
    print(f"total wall {time.perf_counter() - t0:.0f} s")
    print(f"settling_monotone_in_Kb: {str(report['summary']['settling_monotone_in_Kb']).lower()}")
    print(f"ia_rejects_both: {str(report['summary']['ia_rejects_both']).lower()}")


def _mm(v):
    return "n/a" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v * 1e3:.3f}"


def _s(v):
    return "not settled" if isinstance(v, float) and math.isnan(v) else f"{v:.3f}"


def build_report(R, kbs, eig, u_star, u_hold, hmax, args):
    md = ["# Paper scenarios (section 5) on hasel_model", "",
          f"Default reading (gamma1_percent), n = 4, h* = 2 cm, U* = {u_star:.0f} V. "
          f"Generated by `benchmarks/paper_scenarios.py{' --quick' if args.quick else ''}`.", ""]
    md += ["## Fig. 6: K~_Q = 1000, K~_b swept (paper's gains, no disturbance)", "",
           "| K~_b | rate | 2 % settling (s) | overshoot (%) | final error (mm) | max abs U (V) | saturated |",
           "|---|---|---|---|---|---|---|"]
    mono = {}
    for rn in ("1kHz", "500Hz", "cont"):
        ts = []
        for kb in kbs:
            r = R[f"fig6 Kb={kb:g} {rn}"]
            ts.append(r["settling_time_s"])
            md.append(f"| {kb:g} | {rn if rn != 'cont' else '10 kHz (law at every 0.1 ms step)'} | "
                      f"{_s(r['settling_time_s'])} | {r['overshoot_pct']:.1f} | {_mm(r['final_error_m'])} | "
                      f"{r['max_abs_u_v']:.0f} | {100 * r['saturated_fraction']:.1f} % |")
        fin = [t if not math.isnan(t) else math.inf for t in ts]
        mono[rn] = all(b < a or (math.isinf(a) and math.isinf(b)) for a, b in zip(fin[:-1], fin[1:], strict=False))
    md += ["", "Settling time decreasing with K~_b over the sweep: " +
           ", ".join(f"{k}: {'yes' if v else 'no'}" for k, v in mono.items()), ""]
    md += ["## Fig. 7: d_u = -0.04 N*m (3-5 s), d_a = -30 V (7-9 s)", "",
           f"'end' = largest |error| over the last 0.5 s of the window; 'rejected' means below {ERR_BOUND_M * 1e3:.1f} mm.", "",
           "| gains | IA | rate | before (mm) | d_u max / end (mm) | after d_u (mm) | d_a max / end (mm) | after d_a (mm) | max abs U (V) | saturated |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    fig7 = [k for k in R if k.startswith("fig7")]
    for k in sorted(fig7):
        r = R[k]
        parts = k.split()
        md.append(f"| {' '.join(parts[1:-2])} | {parts[-2].split('=')[1]} | {parts[-1]} | {_mm(r['err_before_m'])} | "
                  f"{_mm(r['err_du_max_m'])} / {_mm(r['err_du_end_m'])} | {_mm(r['err_after_du_m'])} | "
                  f"{_mm(r['err_da_max_m'])} / {_mm(r['err_da_end_m'])} | {_mm(r['err_after_da_m'])} | "
                  f"{r['max_abs_u_v']:.0f} | {100 * r['saturated_fraction']:.1f} % |")
    md += ["", f"Holding theta* against d_u = {DU[0]} N*m would need U = "
           + ", ".join(f"{u / 1e3:.1f}" for u in u_hold) + " kV per subsystem (steady state), "
           f"against U* = {u_star / 1e3:.2f} kV and the 10 kV limit.", ""]

    def rejects(r):
        return r["err_du_end_m"] < ERR_BOUND_M and r["err_da_end_m"] < ERR_BOUND_M
    pia, pno = R["fig7 paper IA=True 1kHz"], R["fig7 paper IA=False 1kHz"]
    ia_both = rejects(pia) and not rejects(pno)
    u_ok = pia["max_abs_u_v"] <= 10e3 and pia["max_abs_u_unsat_v"] <= 10e3
    nia = R["fig7 node IA=True 1kHz"]
    md += ["## Eigenvalues of the linearised closed loop at 2 cm", "",
           "Continuous: the law evaluated continuously. Sampled: ZOH, one-period map; "
           "'dominant' = slowest mode apart from the n inductor (drift) modes at about -r_L/L = -0.13 1/s, "
           "as s = ln(z)/T (real, |imag|) in 1/s.", "",
           "| gains | cont. max Re (1/s) | cont. fastest abs (1/s) | cont. max osc. (Hz) | rho 1 kHz | dominant 1 kHz | rho 500 Hz | dominant 500 Hz |",
           "|---|---|---|---|---|---|---|---|"]
    for e in eig:
        md.append(f"| {e['gains']} | {e['continuous_max_real']:.3g} | {e['continuous_fastest_abs']:.3g} | "
                  f"{e['continuous_most_oscillatory_hz']:.3g} | {e['rho_0.001']:.6f} | "
                  f"{e['dominant_s_0.001'][0]:.3g} +- {e['dominant_s_0.001'][1]:.3g}j | {e['rho_0.002']:.6f} | "
                  f"{e['dominant_s_0.002'][0]:.3g} +- {e['dominant_s_0.002'][1]:.3g}j |")
    seqr = R["sequence node 1kHz"]
    md += ["", "## Setpoint sequence (node-rate gains, IA, 1 kHz)", "",
           f"Largest reachable tip within 10 kV: {hmax * 100:.3f} cm.", "",
           "| from t (s) | setpoint (cm) | max abs error over the last 0.2 s (mm) |", "|---|---|---|"]
    for s in seqr["segments"]:
        md.append(f"| {s['t_s']:.1f} | {s['setpoint_m'] * 100:.3f} | {_mm(s['end_error_m'])} |")
    md += ["", f"max abs U {seqr['max_abs_u_v']:.0f} V, saturated {100 * seqr['saturated_fraction']:.1f} % of samples.", "",
           "## Plant parameters off by 10 % (node-rate gains, IA, 1 kHz, Fig. 7 disturbances)", "",
           "| plant change | before (mm) | d_u end (mm) | after d_u (mm) | d_a end (mm) | after d_a (mm) | max abs U (V) |",
           "|---|---|---|---|---|---|---|"]
    for k in sorted(x for x in R if x.startswith("robust")):
        r = R[k]
        md.append(f"| {k.split()[1]} | {_mm(r['err_before_m'])} | {_mm(r['err_du_end_m'])} | {_mm(r['err_after_du_m'])} | "
                  f"{_mm(r['err_da_end_m'])} | {_mm(r['err_after_da_m'])} | {r['max_abs_u_v']:.0f} |")
    claims = [
        ("Fig. 6: response faster as K~_b grows (1 kHz)", mono["1kHz"]),
        ("Fig. 6: response faster as K~_b grows (500 Hz)", mono["500Hz"]),
        ("Fig. 6: response faster as K~_b grows (law every 0.1 ms)", mono["cont"]),
        ("Fig. 7: IA rejects d_u and d_a, plain IDA-PBC does not (paper gains, 1 kHz)", ia_both),
        ("Fig. 7: IA rejects d_u (paper gains, 1 kHz)", pia["err_du_end_m"] < ERR_BOUND_M),
        ("Fig. 7: IA rejects d_a (paper gains, 1 kHz)", pia["err_da_end_m"] < ERR_BOUND_M),
        ("Fig. 7: |U| stays below 10 kV (paper gains + IA, 1 kHz, before saturation)", u_ok),
        ("Node-rate gains + IA reject d_a (1 kHz)", nia["err_da_end_m"] < ERR_BOUND_M),
        ("Node-rate gains + IA reject d_u (1 kHz)", nia["err_du_end_m"] < ERR_BOUND_M),
        ("Node-rate gains reach 2 cm within 0.1 mm before the disturbances (IA, 1 kHz)", nia["err_before_m"] < ERR_BOUND_M),
    ]
    failed = [f"{k}: {v['failed']}" for k, v in R.items() if "failed" in v]
    if failed:
        md += ["", "## Runs that failed", ""] + [f"* {f}" for f in failed]
    md += ["", "## Claims", "", "| claim | holds |", "|---|---|"]
    md += [f"| {c} | {'yes' if v else 'no'} |" for c, v in claims]
    md += ["", "See docs/control.md for why each claim does or does not hold.", ""]
    summary = {"settling_monotone_in_Kb": mono["1kHz"], "ia_rejects_both": ia_both,
               "claims": {c: bool(v) for c, v in claims}}
    return {"md": "\n".join(md), "summary": summary}


def plots(R, kbs):
    R = {k: v for k, v in R.items() if "t" in v}      # runs reused without traces are skipped
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(1, 3, figsize=(12, 3.4), sharey=True)
    for ax, rn in zip(axs, ("1kHz", "500Hz", "cont"), strict=False):
        for kb in kbs:
            r = R.get(f"fig6 Kb={kb:g} {rn}")
            if r is None:
                continue
            ax.plot(r["t"], np.array(r["tip"]) * 100, label=f"K~b={kb:g}")
        ax.axhline(2.0, color="k", lw=0.5)
        ax.set_title({"cont": "law every 0.1 ms"}.get(rn, rn))
        ax.set_xlabel("t (s)")
    axs[0].set_ylabel("tip (cm)")
    axs[0].legend(fontsize=7)
    fig.suptitle("Fig. 6 (paper gains, K~_Q = 1000)")
    fig.tight_layout()
    fig.savefig(OUT / "fig6_kb_sweep.png", dpi=70)
    plt.close(fig)
    fig, axs = plt.subplots(2, 2, figsize=(12, 6), sharex=True)
    for col, g in enumerate(("paper", "node")):
        for ia in (True, False):
            r = R.get(f"fig7 {g} IA={ia} 1kHz") or R.get(f"fig7 {g} IA={ia} 500Hz")
            if r is None:
                continue
            axs[0, col].plot(r["t"], np.array(r["tip"]) * 100, label=f"IA={ia}")
            axs[1, col].plot(r["t"], np.array(r["u"]) / 1e3, label=f"IA={ia}")
        axs[0, col].set_title(f"Fig. 7, {g} gains")
        axs[0, col].axhline(2.0, color="k", lw=0.5)
        for a in axs[:, col]:
            for t0_, t1_ in ((DU[1], DU[2]), (DA[1], DA[2])):
                a.axvspan(t0_, t1_, color="0.9")
        axs[1, col].set_xlabel("t (s)")
    axs[0, 0].set_ylabel("tip (cm)")
    axs[1, 0].set_ylabel("U (kV)")
    axs[0, 0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "fig7_disturbances.png", dpi=70)
    plt.close(fig)
    fig, axs = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    r = R.get("sequence node 1kHz", {"t": [], "tip": [], "sp": [], "u": []})
    axs[0].plot(r["t"], np.array(r["tip"]) * 100, label="tip")
    axs[0].plot(r["t"], np.array(r["sp"]) * 100, "k--", lw=0.8, label="setpoint")
    axs[1].plot(r["t"], np.array(r["u"]) / 1e3)
    axs[0].set_ylabel("tip (cm)")
    axs[1].set_ylabel("U (kV)")
    axs[1].set_xlabel("t (s)")
    axs[0].legend(fontsize=7)
    axs[0].set_title("Setpoint sequence, node-rate gains, 1 kHz")
    fig.tight_layout()
    fig.savefig(OUT / "setpoint_sequence.png", dpi=70)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
