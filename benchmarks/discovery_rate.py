"""Discovery rate of hasel-diagnose over hidden-effect draws (issues 9 and 15).

For every effect kind of the test-only truth generator (tests/hidden_effects.py),
for effects the catalogue lacks (hidden_effects.OUT_OF_CATALOGUE) and for null
records (no effect), draws magnitudes, seeds and the truth's base parameters at
random, runs the whole diagnosis on the data alone, and counts:

- in-catalogue kinds: named (the right name), missed (no name; "ambiguous
  between A and B" with the truth among them is listed as such and counted as
  missed), wrong (another catalogue name);
- out-of-catalogue kinds: correct only when no catalogue name is given
  ("unexplained" or no cause), wrong otherwise;
- nulls: a false discovery when any name is given. The nulls' base spread also
  covers parameters outside the identification's free set (R, r_L, the links'
  mass), and every other null goes through the main job's chain instead
  (hasel-identify's fit, then the diagnosis from that baseline).

A draw whose truth fell into the base model's straight-configuration trap
(docs/model.md) is marked "trapped" and counted by its outcome.

Also times a full diagnosis of a 60 s record at 1 kHz with an effect (target
<= 60 s on 2 cores) against the baseline fit alone, measured in the same run.
Timings on a loaded machine are indicative only.

    .venv/bin/python benchmarks/discovery_rate.py [--draws-per-kind 3] [--nulls 6]
        [--duration 45] [--base-spread 0.2] [--kinds ...] [--out-of-catalogue ...]
        [--workers N | --scheduler tcp://HOST:PORT]     # the draws on Dask (docs/batch.md)

Ends with ``recovery_rate: X`` and ``false_discovery_rate: Y``.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from hidden_effects import BASE_FREE, EFFECTS, OUT_OF_CATALOGUE, OUTSIDE_FREE, draw_base, generate

from hasel_diagnosis.data import Record
from hasel_diagnosis.diagnose import run


def _identify_then_diagnose(rec):
    """The main job's chain: hasel-identify's fit of the record, then the diagnosis from
    that baseline (refitted, as hasel-diagnose --baseline does)."""
    import subprocess

    from hasel_model import HaselParameters

    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as tmp:
        csv, yml = Path(tmp) / "rec.csv", Path(tmp) / "fit.yaml"
        rec.save_csv(csv)
        proc = subprocess.run([str(root / ".venv/bin/hasel-identify"), str(csv), "--out", str(yml),
                               "--quiet"], capture_output=True, text=True)
        if proc.returncode != 0:
            return None, f"hasel-identify failed: {proc.stderr.strip()[-200:]}"
        return run(rec, HaselParameters.load_yaml(yml), workers=2)["summary"], "identify+diagnose"


def _draw(kind, i, seed, P, base_note, duration_s, effect=None, inner_workers=2):
    """One draw: the hidden-effect record and its diagnosis (a task of the executor).
    Every other null goes through the main job's chain (identify, then diagnose)."""
    d = generate(kind, effect=effect, seed=seed, duration_s=duration_s, P=P)
    rec = Record(d["t_s"], d["voltage_v"], d["tip_m"], f"{kind}-{i}")
    t0 = time.perf_counter()
    path = "diagnose" if effect is None else f"pair, {i} end"
    if kind is None and i % 2 == 1:
        s, path = _identify_then_diagnose(rec)
    else:
        s = run(rec, workers=inner_workers)["summary"]
    d = {"effect": d["effect"], "trapped_fraction": d["trapped_fraction"]}
    return kind, i, seed, base_note, path, d, s, time.perf_counter() - t0


def _run_draws(draws, a):
    """The draws' results: in this process, one after the other (default, 2 inner workers), or
    through hasel_batch's Dask executor (--workers N: a LocalCluster, --scheduler: a cluster whose
    workers also have tests/ on their PYTHONPATH), as they finish."""
    if a.workers is None and a.scheduler is None:
        for dr in draws:
            yield _draw(*dr)
        return
    from hasel_batch.executor import iter_tasks

    for o in iter_tasks(_draw, draws, scheduler=a.scheduler, n_workers=a.workers, progress=False,
                        star=True, pass_inner_workers=True):
        if not o.ok:
            raise RuntimeError(f"draw {draws[o.index][:3]} failed: {o.error}\n{o.traceback}")
        yield o.value


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--draws-per-kind", "--draws", type=int, default=3, dest="draws",
                    help="draws per effect kind (default 3)")
    ap.add_argument("--nulls", type=int, default=6, help="null records (default 6)")
    ap.add_argument("--duration", type=float, default=45.0)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--kinds", nargs="*", default=list(EFFECTS))
    ap.add_argument("--out-of-catalogue", nargs="*", default=list(OUT_OF_CATALOGUE),
                    help="effects the catalogue lacks (one draw each per --draws-per-kind)")
    ap.add_argument("--base-spread", type=float, default=0.2,
                    help="relative spread of the truth's base parameters (default 0.2)")
    ap.add_argument("--no-timing", action="store_true", help="skip the 60 s timing run")
    ap.add_argument("--pairs", action="store_true",
                    help="also close pairs (leakage/retention, sensor_latency/amplifier_bandwidth) "
                         "at the weak and the strong end of their ranges, one draw each")
    ap.add_argument("--workers", type=int, default=None,
                    help="run the draws through hasel_batch's Dask executor on a LocalCluster of N "
                         "workers (default: one after the other in this process)")
    ap.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                    help="run the draws on an existing Dask cluster (docs/batch.md)")
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    if not a.no_timing:
        P, _ = draw_base(rng, a.base_spread)
        d = generate("retention", seed=int(rng.integers(1 << 30)), duration_s=60.0, P=P)
        rec = Record(d["t_s"], d["voltage_v"], d["tip_m"], "perf")
        t0 = time.perf_counter()
        out = run(rec, workers=2)
        t_full = time.perf_counter() - t0
        tm = out["summary"]["timing_s"]
        print(f"full diagnosis of 60 s at 1 kHz (retention record): {t_full:.1f} s (target <= 60 s; "
              f"indicative on a loaded machine); baseline fit {tm['baseline']:.1f} s; candidate fits "
              f"{tm['candidates_sum']:.1f} s of CPU on 2 workers; ratio full/baseline "
              f"{t_full / tm['baseline']:.2f}; outcome {out['summary']['cause']}", flush=True)
    counts = {"correct": 0, "wrong": 0, "missed": 0, "false": 0, "nulls": 0, "effects": 0,
              "ooc": 0, "ooc_correct": 0, "trapped": 0}
    per_kind = {}
    cases = ([(k, i) for k in a.kinds for i in range(a.draws)]
             + [(k, i) for k in a.out_of_catalogue for i in range(a.draws)]
             + [(None, i) for i in range(a.nulls)])
    if a.pairs:   # weak end = the range's end where the effect is smallest
        weak = {"leakage": {"R_leak": 30.0}, "retention": {"C_r": 8e-11, "R_r": 1e10},
                "sensor_latency": {"delay_s": 0.02}, "amplifier_bandwidth": {"f_c_hz": 5.0}}
        strong = {"leakage": {"R_leak": 12.0}, "retention": {"C_r": 3e-10, "R_r": 4e10},
                  "sensor_latency": {"delay_s": 0.06}, "amplifier_bandwidth": {"f_c_hz": 1.0}}
        cases += [(k, ("weak", weak[k])) for k in weak] + [(k, ("strong", strong[k])) for k in strong]
    draws = []
    for kind, i in cases:     # every draw's randomness first, in the order of the serial loop
        effect = None
        if isinstance(i, tuple):
            i, effect = i
        seed = int(rng.integers(1 << 30))
        names = BASE_FREE + (OUTSIDE_FREE if kind is None else ())
        P, f = draw_base(rng, a.base_spread, names)
        base_note = " base x" + "/".join(f"{k}{v:.2f}" for k, v in f.items())
        draws.append((kind, i, seed, P, base_note, a.duration, effect))
    for kind, _i, seed, base_note, path, d, s, dt in _run_draws(draws, a):
        if s is None:
            print(f"null seed {seed}: {path}")
            continue
        cause = s["cause"]
        if kind is None:
            counts["nulls"] += 1
            outcome = "false" if cause else "ok"
            counts["false"] += cause is not None
        elif kind in OUT_OF_CATALOGUE:
            counts["ooc"] += 1
            outcome = "correct" if cause is None else "wrong"
            counts["ooc_correct"] += cause is None
            per_kind.setdefault(kind, []).append(outcome)
        else:
            counts["effects"] += 1
            outcome = "correct" if cause == kind else ("missed" if cause is None else "wrong")
            counts[outcome] += 1
            per_kind.setdefault(kind, []).append(outcome)
        trapped = d["trapped_fraction"] > 0
        counts["trapped"] += trapped
        eff = ", ".join(f"{k}={v:.3g}" for k, v in d["effect"].items())
        if trapped:
            eff += f"; truth trapped {100 * d['trapped_fraction']:.0f} % of the time"
        amb = (f" ambiguous {'/'.join(s['ambiguous_with'])}" if s.get("ambiguous_with") else "")
        print(f"{str(kind):20s} seed {seed:10d} [{eff}]{base_note} ({path}) -> {str(cause):20s} "
              f"{outcome:8s} {s['status']}{amb} gain {s['gain_pct_points']:6.2f} pp (best "
              f"{s['best_candidate']} {s['best_candidate_gain_pct_points']:+.2f}) white "
              f"{s['residual_white_before']!s:5s}->{s['residual_white_after']!s:5s} ({dt:.0f} s)",
              flush=True)
    print(f"truth base parameters drawn within +-{100 * a.base_spread:.0f} % of the defaults "
          f"({', '.join(BASE_FREE)}; nulls also {', '.join(OUTSIDE_FREE)})")
    print("per kind (named/missed/wrong; out of catalogue: no name/named):")
    for k, v in per_kind.items():
        if k in OUT_OF_CATALOGUE:
            print(f"  {k:20s} no name {v.count('correct')}  named {v.count('wrong')}  (of {len(v)})")
        else:
            print(f"  {k:20s} named {v.count('correct')}  missed {v.count('missed')}  wrong "
                  f"{v.count('wrong')}  (of {len(v)})")
    print(f"in catalogue: named {counts['correct']}, missed {counts['missed']}, wrong "
          f"{counts['wrong']} (of {counts['effects']}); out of catalogue: no name "
          f"{counts['ooc_correct']} of {counts['ooc']}; nulls: false discoveries {counts['false']} "
          f"of {counts['nulls']}; truth trapped in {counts['trapped']} draws")
    n_rec = counts["effects"] + counts["ooc"]
    print(f"recovery_rate: {(counts['correct'] + counts['ooc_correct']) / max(n_rec, 1):.3f}")
    print(f"false_discovery_rate: {counts['false'] / max(counts['nulls'], 1):.3f}")


if __name__ == "__main__":
    main()
