"""Wall time of ``hasel-diagnose`` on rich 1 kHz records, as a user runs it (issue 28).

A lab's record is rich: steps, a staircase, a PRBS, a chirp and one bipolar part. This
benchmark makes such records (default 60 s at 1 kHz) from the test-only truth plant of
tests/hidden_effects.py (written independently of the catalogue; 20 um noise, 5 um
quantisation, base parameters drawn within +-10 % of the nominal table), with one hidden
effect (retention), with two (retention and a sensor offset: a two-step chain) and with
none (a null), writes each as a CSV file and times the CLI on it:

    .venv/bin/python benchmarks/diagnose_speed.py [--duration 60] [--rate 1000]
        [--workers 2] [--seed 28] [--records one,two,null] [--keep DIR]
    .venv/bin/python benchmarks/diagnose_speed.py --profile [--duration 20]   # where the time goes

Printed per record: the wall time of the CLI, the CPU time of the CLI and its worker
processes (getrusage of the children), the diagnosis' own ``timing_s`` (the baseline fit,
the sum of the candidate fits, each measured inside the run), the verdict, and the ratio
of the whole diagnosis to the baseline fit measured in the same run. The last lines are
``diagnose_one_effect_s: X``, ``diagnose_two_effects_s: Y`` and ``diagnose_null_s: Z``
(issue 28's targets on 2 cores: 30, 60 and 10 s). Timings on a loaded machine are
indicative only; the load average is printed.

``--profile`` runs the diagnosis of the one-effect record in this process (one worker, so
that every simulation is counted here) with counters: simulations and their cost per
candidate and phase (baseline, candidate fits, baseline refits, polish), the
zero-order-hold segments of the fit grid per second of record, and optionally
(``--cprofile N``) cProfile's top N functions. docs/diagnosis.md "Where a rich record's
time goes" gives the numbers.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from hidden_effects import TruthPlant, draw_base  # noqa: E402

#: the effects of the records (magnitudes inside hidden_effects.EFFECTS' ranges).
RETENTION = {"C_r": 1.5e-10, "R_r": 2e10}
OFFSET_M = 3e-4
RECORDS = {"one": (("retention", RETENTION),),
           "two": (("retention", RETENTION), ("sensor_offset", {"offset_m": OFFSET_M})),
           "null": ()}
NAMES = {"one": "diagnose_one_effect_s", "two": "diagnose_two_effects_s", "null": "diagnose_null_s"}


def rich_input(rng, duration_s: float, dt_s: float = 1e-3, v_max: float = 10e3):
    """Commanded voltage at the sample times, and the pieces the truth integrates.

    Fifths of the record: steps; a staircase of six stairs to v_max; a PRBS between 0.2 and
    0.8 v_max (50 ms bits); a linear chirp 0.1-10 Hz around 0.5 v_max (+-0.4 v_max); a
    bipolar part (+-0.7 and +-0.4 v_max, then 0). Returns (t_s, u_v, pieces) where each
    piece is (t0, t1, u(t)): constant levels, and the chirp as a continuous function.
    """
    D = float(duration_s)
    f = [0.0, 0.2 * D, 0.4 * D, 0.6 * D, 0.8 * D, D]
    plateaus: list[tuple[float, float]] = [(0.0, 0.0), (0.02 * D, 0.6 * v_max), (0.08 * D, 0.0),
                                           (0.12 * D, 0.9 * v_max), (0.17 * D, 0.3 * v_max)]
    for k in range(6):
        plateaus.append((f[1] + k * (f[2] - f[1]) / 6, (k / 5.0) * v_max))
    bit = 0.05
    for k in range(int(round((f[3] - f[2]) / bit))):
        plateaus.append((f[2] + k * bit, (0.8 if rng.random() < 0.5 else 0.2) * v_max))
    chirp = (f[3], f[4])
    bip = [(f[4], 0.7), (f[4] + 0.04 * D, -0.7), (f[4] + 0.08 * D, 0.4), (f[4] + 0.12 * D, -0.4),
           (f[4] + 0.16 * D, 0.0)]
    after = [(t, lv * v_max) for t, lv in bip]
    f0, f1, T = 0.1, 10.0, chirp[1] - chirp[0]

    def u_chirp(t):
        tau = t - chirp[0]
        return 0.5 * v_max + 0.4 * v_max * np.sin(2 * np.pi * (f0 * tau + 0.5 * (f1 - f0) / T * tau ** 2))

    n = int(round(D / dt_s)) + 1
    ts = np.arange(n) * dt_s
    u = np.empty(n)
    pieces = []
    for seq, end in ((plateaus, chirp[0]), (after, ts[-1] + dt_s)):
        starts = [p[0] for p in seq] + [end]
        for (t0, lv), t1 in zip(seq, starts[1:], strict=True):
            pieces.append((t0, t1, lambda t, L=lv: L))
            u[(ts >= t0) & (ts < t1)] = lv
    sel = (ts >= chirp[0]) & (ts < chirp[1])
    u[sel] = u_chirp(ts[sel])
    pieces.append((chirp[0], chirp[1], u_chirp))
    pieces.sort(key=lambda p: p[0])
    return ts, u, pieces


def make_record(effects, seed: int, duration_s: float, rate_hz: float, spread: float = 0.1,
                noise_m: float = 2e-5, quant_m: float = 5e-6) -> dict:
    """A rich record with ``effects`` ((kind, params), ...): at most one plant effect (of
    hidden_effects.TruthPlant) and a sensor offset added to the reading."""
    rng = np.random.default_rng(seed)
    P, _ = draw_base(np.random.default_rng(seed + 1), spread)
    dt = 1.0 / rate_hz
    ts, u, pieces = rich_input(rng, duration_s, dt)
    plant_kind = next((k for k, _ in effects if k != "sensor_offset"), None)
    plant = TruthPlant(P, plant_kind, dict(effects[0][1]) if plant_kind else {})
    atol = np.concatenate([np.full(plant.n, 1e-9), np.full(plant.n, 1e-12), np.full(plant.n, 1e-13),
                           np.full(plant.n, 1e-9),
                           np.full(plant.n, 1e-14 if plant_kind == "retention" else 1e-6)])
    tip = np.zeros(ts.size)
    x = plant.rest()
    for a, b, fu in pieces:
        sel = (ts >= a) & (ts < b)
        sol = solve_ivp(plant.rhs, (a, b), x, method="BDF", args=(fu,), rtol=1e-7, atol=atol,
                        t_eval=np.append(ts[sel], b))
        if sol.status != 0:
            raise RuntimeError(f"truth integration failed: {sol.message}")
        if sel.any():
            tip[sel] = plant.tip(sol.y[:P.n, :-1].T)
        x = sol.y[:, -1]
    meas = tip + rng.normal(0.0, noise_m, ts.size)
    for k, e in effects:
        if k == "sensor_offset":
            meas = meas + e["offset_m"]
    meas = np.round(meas / quant_m) * quant_m
    return {"t_s": ts, "voltage_v": u, "tip_m": meas, "effects": effects}


def save_csv(rec: dict, path: Path) -> None:
    np.savetxt(path, np.column_stack([rec["t_s"], rec["voltage_v"], rec["tip_m"]]), delimiter=",",
               header="t_s,voltage_v,tip_m", comments="", fmt="%.10g")


def time_cli(csv: Path, js: Path, workers: int) -> tuple[float, float, dict]:
    """(wall s, CPU s of the CLI and its workers, JSON summary) of one hasel-diagnose run."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([str(ROOT / ".venv/bin/hasel-diagnose"), str(csv), "--json", str(js),
                           "--workers", str(workers)], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"hasel-diagnose failed ({proc.returncode}):\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, json.loads(js.read_text())


def run_timing(args) -> int:
    print(f"load average at start: {os.getloadavg()[0]:.2f} (cores: {os.cpu_count()})")
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.keep) if args.keep else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for key in args.records:
            t0 = time.perf_counter()
            rec = make_record(RECORDS[key], args.seed, args.duration, args.rate)
            csv = folder / f"rich_{key}.csv"
            save_csv(rec, csv)
            t_gen = time.perf_counter() - t0
            wall, cpu, s = time_cli(csv, folder / f"rich_{key}.json", args.workers)
            tm = s["timing_s"]
            base = float(tm["baseline"])
            print(f"\n[{key}] {args.duration:g} s at {args.rate:g} Hz, hidden: "
                  f"{[k for k, _ in RECORDS[key]] or 'nothing'} (record made in {t_gen:.1f} s)")
            print(f"  verdict: cause={s['cause']} status={s['status']} "
                  f"gain={s['gain_pct_points']:.2f} pp ranking={s['ranking'][:3]}")
            print(f"  hasel-diagnose wall {wall:.1f} s, CPU (CLI + workers) {cpu:.1f} s, "
                  f"workers {tm['workers']}")
            print(f"  timing_s: baseline {base:.1f} s, candidates_sum {tm['candidates_sum']:.1f} s "
                  f"(over {len(s['candidates'])} candidates), total in run {tm['total']:.1f} s")
            print(f"  ratio diagnosis / baseline fit (same run): {wall / max(base, 1e-9):.2f}")
            out[key] = wall
            print(f"  load average now: {os.getloadavg()[0]:.2f}")
    print()
    for key in args.records:
        print(f"{NAMES[key]}: {out[key]:.1f}")
    return 0


def run_profile(args) -> int:
    """The one-effect record diagnosed in-process with one worker, with counters."""
    import cProfile
    import pstats
    from collections import defaultdict

    from hasel_diagnosis import diagnose, fit
    from hasel_diagnosis.data import Record
    from hasel_model.fast import FastSimulator

    print(f"load average at start: {os.getloadavg()[0]:.2f} (cores: {os.cpu_count()})")
    rec = make_record(RECORDS[args.profile_record], args.seed, args.duration, args.rate)
    record = Record(rec["t_s"], rec["voltage_v"], rec["tip_m"])
    phase = ["baseline"]
    sims = defaultdict(lambda: [0, 0.0])      # (phase, candidate) -> [count, seconds]
    kern = defaultdict(lambda: [0, 0.0])      # kernel entry -> [count, seconds]
    orig_sim = fit.CandidateModel.simulate

    def simulate(self, values):
        t0 = time.process_time()          # CPU seconds: robust to other load on the machine
        try:
            return orig_sim(self, values)
        finally:
            c = sims[(phase[0], self.candidate or "(baseline)")]
            c[0] += 1
            c[1] += time.process_time() - t0

    def wrap_kernel(name):
        orig = getattr(FastSimulator, name)

        def f(self, *a, **kw):
            t0 = time.process_time()
            try:
                return orig(self, *a, **kw)
            finally:
                kern[name][0] += 1
                kern[name][1] += time.process_time() - t0
        return f

    def tagged(fn, name):
        def f(job):
            phase[0] = name
            return fn(job)
        return f

    fit.CandidateModel.simulate = simulate
    for name in ("quasistatic", "simulate"):
        setattr(FastSimulator, name, wrap_kernel(name))
    diagnose._fit_one = tagged(diagnose._fit_one, "candidate fit")
    diagnose._refit = tagged(diagnose._refit, "baseline refit")
    diagnose._polish = tagged(diagnose._polish, "polish")
    prof = cProfile.Profile() if args.cprofile else None
    t0 = time.perf_counter()
    c0 = time.process_time()
    if prof:
        prof.enable()
    res = diagnose.run(record, workers=1)
    if prof:
        prof.disable()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    s = res["summary"]
    data = res["data"]
    u = data.u_native
    switches = int(np.count_nonzero(np.diff(u)))
    print(f"\n{args.duration:g} s at {args.rate:g} Hz, one worker in-process: wall {wall:.1f} s, "
          f"CPU {cpu:.1f} s; cause={s['cause']} status={s['status']}")
    print(f"fit grid {data.dt_fit_s * 1e3:g} ms ({data.t_fit.size} points), {u.size} native "
          f"zero-order-hold samples: {switches} input switches = {switches / args.duration:.0f} "
          f"segments per s of record")
    print("\nphase / model: simulations, CPU seconds, CPU ms per simulation")
    per_phase = defaultdict(lambda: [0, 0.0])
    for (ph, cand), (n, sec) in sorted(sims.items(), key=lambda kv: -kv[1][1]):
        per_phase[ph][0] += n
        per_phase[ph][1] += sec
        print(f"  {ph:15s} {cand:22s} {n:5d} {sec:8.2f} {1e3 * sec / max(n, 1):8.1f}")
    print("per phase:")
    for ph, (n, sec) in per_phase.items():
        print(f"  {ph:15s} {n:5d} simulations {sec:8.2f} CPU s")
    tot_n = sum(n for n, _ in sims.values())
    tot_s = sum(sec for _, sec in sims.values())
    print(f"all: {tot_n} simulations, {tot_s:.1f} CPU s ({100 * tot_s / cpu:.0f} % of the CPU time)")
    for name, (n, sec) in kern.items():
        print(f"kernel FastSimulator.{name}: {n} calls, {sec:.2f} CPU s, {1e3 * sec / max(n, 1):.1f} ms each")
    print("candidate fit wall times (fit_time_s per candidate):")
    for nme, c in sorted(s["candidates"].items(), key=lambda kv: -kv[1]["fit_time_s"]):
        print(f"  {nme:22s} {c['fit_time_s']:7.2f} s")
    print(f"timing_s: {s['timing_s']}")
    if prof:
        print()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(args.cprofile)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=60.0, help="record length, s (default 60)")
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate, Hz (default 1000)")
    ap.add_argument("--workers", type=int, default=2, help="hasel-diagnose --workers (default 2)")
    ap.add_argument("--seed", type=int, default=28)
    ap.add_argument("--records", default="one,two,null", help="which records: one,two,null")
    ap.add_argument("--keep", help="folder to keep the CSV and JSON files in")
    ap.add_argument("--profile", action="store_true", help="counters on one record, in-process")
    ap.add_argument("--profile-record", default="one", choices=sorted(RECORDS))
    ap.add_argument("--cprofile", type=int, default=0, metavar="N", help="with --profile: top N")
    args = ap.parse_args(argv)
    args.records = [r for r in args.records.split(",") if r]
    bad = [r for r in args.records if r not in RECORDS]
    if bad:
        ap.error(f"unknown records {bad}; choose from {sorted(RECORDS)}")
    return run_profile(args) if args.profile else run_timing(args)


if __name__ == "__main__":
    sys.exit(main())
