"""Discovery rate of hasel-diagnose over hidden-effect draws (issue 9).

For every effect kind of the test-only truth generator (tests/hidden_effects.py)
and for null records (no effect), draws magnitudes and seeds at random, runs
the whole diagnosis on the data alone, and counts: named correctly, named
wrongly, missed (no cause named) and false discoveries (a cause named on a
null). A draw whose truth fell into the base model's straight-configuration
trap (a joint held bent backwards under voltage, docs/model.md; seen with
tip loads) is marked "trapped" and still counted by its outcome; the rate
without those draws is printed too. Also times a full diagnosis of 60 s at 1 kHz (target <= 60 s) against
the baseline fit alone measured in the same run.

    .venv/bin/python benchmarks/discovery_rate.py [--draws 2] [--nulls 4] [--duration 45]
                                                  [--base-spread 0.15]
                                                  [--workers N | --scheduler tcp://HOST:PORT]

``--base-spread s`` also draws the truth's base parameters (K_b, b, L, gamma1,
gamma2) per record, each a factor uniform in [1 - s, 1 + s] of the defaults, so
that the truth's actuator is not the diagnosis's nominal start (default 0: the
defaults, as the hidden-effect tests use).

Ends with ``recovery_rate: X`` and ``false_discovery_rate: Y``.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from hidden_effects import EFFECTS, generate

from hasel_diagnosis.data import Record
from hasel_model import HaselParameters

BASE_FREE = ("K_b", "b", "L", "gamma1", "gamma2")
P0 = HaselParameters.default(n=4)
from hasel_diagnosis.diagnose import run  # noqa: E402


def _draw(kind, i, seed, P, base_note, duration_s, inner_workers=2):
    """One draw: the hidden-effect record and its diagnosis (a task of the executor)."""
    d = generate(kind, seed=seed, duration_s=duration_s, P=P)
    rec = Record(d["t_s"], d["voltage_v"], d["tip_m"], f"{kind}-{i}")
    t0 = time.perf_counter()
    s = run(rec, workers=inner_workers)["summary"]
    d = {"effect": d["effect"], "trapped_fraction": d["trapped_fraction"]}
    return kind, i, seed, P, base_note, duration_s, d, s, time.perf_counter() - t0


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
    ap.add_argument("--draws", type=int, default=2, help="draws per effect kind")
    ap.add_argument("--nulls", type=int, default=4, help="null records")
    ap.add_argument("--duration", type=float, default=45.0)
    ap.add_argument("--seed", type=int, default=2024)
    ap.add_argument("--kinds", nargs="*", default=list(EFFECTS))
    ap.add_argument("--base-spread", type=float, default=0.0,
                    help="relative spread of the truth's base parameters (default 0)")
    ap.add_argument("--workers", type=int, default=None,
                    help="run the draws through hasel_batch's Dask executor on a LocalCluster of N "
                         "workers (default: one after the other in this process)")
    ap.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                    help="run the draws on an existing Dask cluster (docs/batch.md)")
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    # -- performance: 60 s at 1 kHz
    d = generate(None, seed=int(rng.integers(1 << 30)), duration_s=60.0)
    rec = Record(d["t_s"], d["voltage_v"], d["tip_m"], "perf")
    t0 = time.perf_counter()
    out = run(rec, workers=2)
    t_full = time.perf_counter() - t0
    tm = out["summary"]["timing_s"]
    print(f"full diagnosis of 60 s at 1 kHz: {t_full:.1f} s (target <= 60 s); baseline fit "
          f"{tm['baseline']:.1f} s; candidate fits {tm['candidates_sum']:.1f} s of CPU on 2 "
          f"workers; ratio full/baseline {t_full / tm['baseline']:.2f}")
    counts = {"correct": 0, "wrong": 0, "missed": 0, "false": 0, "nulls": 0, "effects": 0,
              "trapped": 0, "trapped_correct": 0}
    per_kind = {}
    cases = [(k, i) for k in a.kinds for i in range(a.draws)] + [(None, i) for i in range(a.nulls)]
    draws = []
    for kind, i in cases:     # every draw's randomness first, in the order of the serial loop
        seed = int(rng.integers(1 << 30))
        P, base_note = None, ""
        if a.base_spread > 0:
            f = {k: float(rng.uniform(1 - a.base_spread, 1 + a.base_spread)) for k in BASE_FREE}
            P = P0.replace(**{k: float(P0.values[k][0]) * v for k, v in f.items()})
            base_note = " base x" + "/".join(f"{v:.2f}" for v in f.values())
        draws.append((kind, i, seed, P, base_note, a.duration))
    for kind, _i, seed, _P, base_note, _dur, d, s, dt in _run_draws(draws, a):
        cause = s["cause"]
        if kind is None:
            counts["nulls"] += 1
            outcome = "false" if cause else "ok"
            counts["false"] += cause is not None
        else:
            counts["effects"] += 1
            outcome = "correct" if cause == kind else ("missed" if cause is None else "wrong")
            counts[outcome] += 1
            per_kind.setdefault(kind, []).append(outcome)
            if d["trapped_fraction"] > 0:
                counts["trapped"] += 1
                counts["trapped_correct"] += outcome == "correct"
        eff = ", ".join(f"{k}={v:.3g}" for k, v in d["effect"].items())
        if d["trapped_fraction"] > 0:
            eff += f"; truth trapped {100 * d['trapped_fraction']:.0f} % of the time"
        print(f"{str(kind):20s} seed {seed:10d} [{eff}]{base_note} -> {str(cause):20s} {outcome:8s} "
              f"gain {s['gain_pct_points']:6.2f} pp  white {s['residual_white_before']!s:5s}"
              f"->{s['residual_white_after']!s:5s} ({dt:.0f} s)", flush=True)
    if a.base_spread > 0:
        print(f"truth base parameters drawn within +-{100 * a.base_spread:.0f} % of the defaults")
    print("per kind:", {k: f"{v.count('correct')}/{len(v)}" for k, v in per_kind.items()})
    print(f"named correctly {counts['correct']}, named wrongly {counts['wrong']}, missed "
          f"{counts['missed']} (of {counts['effects']} effects); false discoveries "
          f"{counts['false']} (of {counts['nulls']} nulls)")
    n_free = counts["effects"] - counts["trapped"]
    print(f"draws whose truth fell into the base model's trap: {counts['trapped']} (named "
          f"correctly {counts['trapped_correct']}); recovery without them: "
          f"{(counts['correct'] - counts['trapped_correct']) / max(n_free, 1):.3f} of {n_free}")
    print(f"recovery_rate: {counts['correct'] / max(counts['effects'], 1):.3f}")
    print(f"false_discovery_rate: {counts['false'] / max(counts['nulls'], 1):.3f}")


if __name__ == "__main__":
    main()
