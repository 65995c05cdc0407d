"""Open-loop simulation speed: hasel_model's integrators against scipy Radau.

A 10 s step to the voltage whose steady state is h = 2 cm (n = 4), output at 1 kHz.
"Ours" is the fast path (``simulate(method="fast")``: hasel_model.fast, compiled
adaptive TR-BDF2). Prints, in the same run: our wall time and real-time factor,
our tip error against a tight Radau reference (rtol 1e-9; 1e-8 agrees with it to
< 0.1 nm), the wall time of Radau at the loosest tolerance whose error is no
larger than ours, and the ratio; then the same for n = 16 and n = 64 (same
voltage) so the growth of cost with n shows; and, for n = 4, the
structure-preserving discrete gradient (``method="dg"``) on the first second.
Ends with ``realtime_factor_n4: X``.

    .venv/bin/python benchmarks/sim_speed.py [--duration 10] [--quick]
"""
import argparse
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

from hasel_model import EquilibriumSolver, HaselModel, HaselParameters, inputs, simulate
from hasel_model.fast import FastSimulator
from hasel_model.integrators.reference import solve_reference


def ours(model, t, U):
    """The fast integrator itself (FastSimulator.simulate: states and tip at every t).
    ``simulate(method="fast")`` adds the rebuilt full state, current and charge at
    every sample, printed separately for n = 4."""
    fs = FastSimulator(model.params)
    fs.simulate(t[:3], U)                             # compile / load the kernel cache
    best = np.inf
    for _ in range(REPEATS):                          # best of a few: the machine is shared
        t0 = time.perf_counter()
        run = fs.simulate(t, U)
        best = min(best, time.perf_counter() - t0)
    return best, run.tip_m, run.stats["steps"] + run.stats["rejected"]


REPEATS = 5


def dg(model, t, U):
    t0 = time.perf_counter()
    res = simulate(model, t, U, dt_s=t[1] - t[0], energy=False)
    return time.perf_counter() - t0, res.tip_m


def radau(model, t, U, rtol):
    t0 = time.perf_counter()
    _, X = solve_reference(model, t, inputs.Step(U), rtol=rtol, atol_scale=rtol)
    return time.perf_counter() - t0, model.geometry.tip_batch(X[:, model.layout.slices["theta"]])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--quick", action="store_true", help="n = 4 and 16 only")
    a = ap.parse_args()
    T = a.duration
    m4 = HaselModel(HaselParameters.default(n=4))
    U = EquilibriumSolver(m4).for_tip(0.02).voltage_v
    print(f"step to U* = {U:.1f} V (steady h = 2 cm for n = 4), {T:g} s, output 1 kHz")
    t = np.round(np.arange(0.0, T + 5e-4, 1e-3), 9)
    t_ref = t[::10]
    rows = []
    for n in ((4, 16) if a.quick else (4, 16, 64)):
        model = m4 if n == 4 else HaselModel(HaselParameters.default(n=n))
        w_ours, tip, attempts = ours(model, t, U)
        rtf = T / w_ours
        line = {"n": n, "ours_s": w_ours, "rtf": rtf, "attempts": attempts,
                "us_per_step_subsystem": 1e6 * w_ours / attempts / n}
        if n == 4:
            w_tight, tip_ref = radau(model, t_ref, U, 1e-9)
            err = float(np.max(np.abs(tip[::10] - tip_ref)))
            line["err_um"] = err * 1e6
            # loosest Radau tolerance with an error no larger than ours
            for rtol in (1e-5, 1e-6, 1e-7, 1e-8):
                w_r, tip_r = radau(model, t, U, rtol)
                e_r = float(np.max(np.abs(tip_r[::10] - tip_ref)))
                if e_r <= err:
                    break
            line.update(radau_s=w_r, radau_rtol=rtol, radau_err_um=e_r * 1e6)
            radau_rtol = rtol
        else:
            w_r, _ = radau(model, t, U, radau_rtol)
            line.update(radau_s=w_r, radau_rtol=radau_rtol)
        rows.append(line)
        msg = (f"n={n:3d}  ours {w_ours:8.2f} s  (real-time factor {rtf:7.2f}x)   "
               f"Radau(rtol={line['radau_rtol']:.0e}) {line['radau_s']:8.2f} s   "
               f"Radau/ours = {line['radau_s'] / w_ours:6.2f}   "
               f"{attempts} steps tried, {line['us_per_step_subsystem']:.2f} us per step per subsystem")
        if "err_um" in line:
            msg += (f"   tip error vs Radau(1e-9): ours {line['err_um']:.3f} um, "
                    f"Radau {line['radau_err_um']:.3f} um")
        print(msg, flush=True)
    t0 = time.perf_counter()
    simulate(m4, t, U, method="fast")
    w_full = time.perf_counter() - t0
    print(f"simulate(method='fast') with the full state, current and charge at every sample "
          f"(n=4): {w_full:.3f} s (real-time factor {T / w_full:.0f}x)")
    t1 = t[t <= 1.0 + 1e-9]
    w_dg, tip_dg = dg(m4, t1, U)
    e_dg = float(np.max(np.abs(tip_dg[::10] - tip_ref[:tip_dg[::10].size])))
    print(f"structure-preserving DG (n=4, first 1 s at 1 ms steps): {w_dg:.2f} s "
          f"(real-time factor {1.0 / w_dg:.3f}x), tip error vs Radau(1e-9) {e_dg * 1e6:.3f} um; "
          f"fast path / DG speed ratio {w_dg / (rows[0]['ours_s'] * t1[-1] / T):.0f}")
    base = rows[0]["ours_s"]
    for r in rows[1:]:
        per = r["us_per_step_subsystem"] / rows[0]["us_per_step_subsystem"]
        print(f"cost growth n=4 -> n={r['n']}: x{r['ours_s'] / base:.2f} for x{r['n'] / 4:.0f} states "
              f"(steps x{r['attempts'] / rows[0]['attempts']:.2f}: the longer chain's own dynamics; "
              f"cost per step and subsystem x{per:.2f})")
    print("target: >= 1000x real time for n = 4 (reference: a public Python PH HASEL "
          "simulator, 2.7x real time)")
    print(f"(fast path: best of {REPEATS} runs each)")
    print(f"realtime_factor_n4: {rows[0]['rtf']:.3f}")


if __name__ == "__main__":
    main()
