"""Wall time to identify K_b, b, L, gamma1, gamma2 from 60 s of 1 kHz synthetic data.

    .venv/bin/python benchmarks/identify_speed.py [--duration 60] [--dt 0.01] [--workers 2]

The data are simulated from parameters perturbed from the defaults (truth at
the fit's step, so the benchmark measures speed, not discretisation), with
20 µm tip noise; the fit starts from the defaults. Printed: the wall time of
one serial simulation of the record (the in-run baseline), the fit's wall
time, simulations and time per simulation inside the fit, the ratio of the
fit to one simulation, the recovered parameters, what the record determines
(identifiability), ``residual_evaluations: N`` and last ``identify_s: X``
(target <= 10 s on 2 cores; timings on a loaded machine are indicative only).
"""
from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from hasel_identification import FitSpec, identify, simulate_tip
from hasel_identification.synthetic import benchmark_record
from hasel_model import HaselModel


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=60.0, help="record length, s (default 60)")
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate, Hz (default 1000)")
    ap.add_argument("--dt", type=float, default=0.01, help="simulation step of the fit, s (default 0.01)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--n", type=int, default=4, help="subsystems (default 4)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    truth, P, data = benchmark_record(args.duration, args.rate, args.n, args.seed, args.dt)
    t_data = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate_tip(HaselModel(P), data, args.dt)
    t_sim = time.perf_counter() - t0
    steps = int(np.ceil(args.duration / args.dt))
    print(f"record: {args.duration:g} s at {args.rate:g} Hz ({data.n_samples} samples), n = {args.n}, "
          f"fit step {args.dt * 1e3:g} ms ({steps} steps per simulation)")
    print(f"baseline: one serial simulation of the record {t_sim:.3f} s "
          f"({1e3 * t_sim / steps:.3f} ms per step); making the data took {t_data:.2f} s")

    def progress(info):
        print(f"  {info['stage']:8s} eval {info['evaluations']:3d} sims {info['simulations']:4d} "
              f"cost {info['cost']:.4e}", file=sys.stderr, flush=True)

    res = identify([data], FitSpec(base=P), dt_s=args.dt, workers=args.workers, progress=progress)
    print(f"fit: {res.wall_s:.2f} s wall, {res.nfev} residual evaluations, {res.n_simulations} simulations, "
          f"{res.sim_seconds_per_run:.3f} s per simulation inside the fit ({res.parallel})")
    print(f"ratio fit / one simulation: {res.wall_s / t_sim:.1f}")
    print(f"fit estimation: {list(res.fit_estimation_pct.values())[0]:.3f} %; residual std "
          f"{res.residual_std_m * 1e6:.2f} µm; condition number {res.condition_number:.3g}")
    worst = 0.0
    for n in res.free:
        tv = float(truth.values[n][0])
        z = (res.values[n] - tv) / res.std_errors[n]
        worst = max(worst, abs(z))
        print(f"  {n:7s} {res.values[n]:.6g} ± {res.std_errors[n]:.2g} (true {tv:.6g}, error {z:+.2f} σ)")
    print(f"worst error: {worst:.2f} σ; converged: {res.success}")
    for line in res.identifiability_text():
        print(f"  identifiability: {line}")
    print(f"residual_evaluations: {res.nfev}")
    print(f"identify_s: {res.wall_s:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
