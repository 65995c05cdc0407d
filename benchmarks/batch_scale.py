"""Scaling of hasel-batch: N short records diagnosed with 1 Dask worker, then with 2 (issue 20).

Makes N synthetic records (default 16 of 30 s at 1 kHz: the paper's actuator with its base
parameters drawn within +-15 %, steps and a chirp, 20 um sensor noise), diagnoses one of
them directly in this process (the baseline of the overhead), then the whole archive
through hasel_batch on a LocalCluster of 1 worker and of 2 workers (a new output folder
each time: nothing is skipped). Every task's fits run with 1 inner process in both runs,
so that the ratio measures record-level parallelism alone (the inner-parallelism rule
would give the single worker 2 processes; docs/batch.md).

Prints, for each worker count, the wall time of the batch (cluster start-up excluded,
printed apart), the throughput in records per minute, and the overhead per task: the
mean wall time of a task in the 1-worker batch minus the direct run of the same record,
and the batch's wall time minus the sum of its tasks' own times, per task. Ends with

    batch_speedup_2_workers: X

    .venv/bin/python benchmarks/batch_scale.py [--records 16] [--duration 30] [--mode diagnose]
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from hasel_batch.archive import load_archive
from hasel_batch.batch import run_batch
from hasel_batch.executor import open_client
from hasel_batch.tasks import Settings, run_record
from hasel_identification.io import write_csv
from hasel_identification.synthetic import excitation, synthetic_dataset
from hasel_model import HaselParameters


def make_records(folder: Path, n: int, duration_s: float, rate_hz: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    P0 = HaselParameters.default(4)
    for i in range(n):
        P = P0.replace(**{k: float(P0.values[k][0]) * float(rng.uniform(0.85, 1.15))
                          for k in ("K_b", "b", "L", "gamma1", "gamma2")})
        t, v = excitation(duration_s, dt_s=1.0 / rate_hz, seed=int(rng.integers(1 << 30)))
        ds = synthetic_dataset(P, t, v, noise_m=20e-6, seed=int(rng.integers(1 << 30)), name=f"r{i:02d}")
        act = f"unit{i % 4}"
        (folder / act).mkdir(parents=True, exist_ok=True)
        write_csv(folder / act / f"2026-03-{1 + i // 4:02d}_r{i:02d}.csv", ds)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--records", type=int, default=16, help="N records (default %(default)s)")
    ap.add_argument("--duration", type=float, default=30.0, help="record length, s (default %(default)s)")
    ap.add_argument("--rate", type=float, default=1000.0, help="sample rate, Hz (default %(default)s)")
    ap.add_argument("--mode", choices=("diagnose", "identify", "both"), default="diagnose")
    ap.add_argument("--seed", type=int, default=2026)
    a = ap.parse_args()
    settings = Settings(mode=a.mode)
    with tempfile.TemporaryDirectory(prefix="batch_scale_") as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        make_records(tmp / "archive", a.records, a.duration, a.rate, a.seed)
        entries = load_archive(tmp / "archive")
        print(f"{a.records} records of {a.duration:g} s at {a.rate:g} Hz, mode {a.mode} "
              f"(made in {time.perf_counter() - t0:.1f} s); {os.cpu_count()} cores, load average "
              f"{os.getloadavg()[0]:.1f}", flush=True)
        t0 = time.perf_counter()
        direct = run_record(entries[0].path, (), settings, inner_workers=1)
        t_direct = time.perf_counter() - t0
        assert direct["row"]["status"] == "ok", direct["row"]["error"]
        print(f"direct run of {entries[0].name} in this process: {t_direct:.2f} s", flush=True)
        res = {}
        for n in (1, 2):
            t0 = time.perf_counter()
            with open_client(n_workers=n) as client:
                t_start = time.perf_counter() - t0
                t1 = time.perf_counter()
                rows = run_batch(entries, tmp / f"out{n}", settings, client=client, progress=False,
                                 report=False, inner_workers=1)
                wall = time.perf_counter() - t1
            failed = [r for r in rows if r["status"] != "ok"]
            assert not failed, failed[0]["error"]
            tasks = [r["wall_s"] for r in rows]
            first = next(r["wall_s"] for r in rows if r["record"] == entries[0].name)
            res[n] = {"wall": wall, "rpm": 60.0 * len(rows) / wall, "tasks": tasks, "first": first,
                      "start": t_start}
            print(f"{n} worker(s): {wall:7.1f} s for {len(rows)} records = {res[n]['rpm']:6.2f} records/min "
                  f"(cluster start {t_start:.1f} s; task wall mean {statistics.mean(tasks):.2f} s, "
                  f"max {max(tasks):.2f} s)", flush=True)
        r1 = res[1]
        per_task_over = r1["wall"] / a.records - statistics.mean(r1["tasks"])
        print(f"overhead per task against the direct run: task of {entries[0].name} in the 1-worker "
              f"batch {r1['first']:.2f} s vs direct {t_direct:.2f} s ({r1['first'] - t_direct:+.2f} s); "
              f"1-worker batch wall / N - mean task wall = {per_task_over:+.3f} s per task")
        print(f"load average at the end {os.getloadavg()[0]:.1f} (a loaded machine shares its cores "
              "unevenly: only a quiet machine's ratio counts)")
        print(f"throughput records/min: 1 worker {r1['rpm']:.2f}, 2 workers {res[2]['rpm']:.2f}")
        print(f"batch_speedup_2_workers: {res[2]['rpm'] / r1['rpm']:.2f}")


if __name__ == "__main__":
    main()
