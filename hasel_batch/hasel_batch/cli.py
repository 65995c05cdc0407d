"""``hasel-batch``: identify and/or diagnose every record of an archive on Dask.

    hasel-batch ARCHIVE --out DIR [--mode identify|diagnose|both] [--workers N]
                [--scheduler tcp://HOST:PORT] [--free K_b,b,...] [--init YAML]
                [--dt S] [--dt-fit S] [--candidates NAME ...] [--max-nfev N] [--force]

ARCHIVE is a folder of bags/CSV/.mat or a manifest YAML (docs/batch.md). Exit
codes: 0 every record done (or skipped as unchanged), 1 some records failed
(the table and report say which and why), 2 bad arguments or archive. A record cut
off at its end (a killed recorder's bag) is done on what was complete; its ``cut``
column and a "cut:" line say what was cut.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .archive import ArchiveError
from .executor import ExecutorError
from .tasks import MODES, Settings


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="hasel-batch", description=(
        "Identify and/or diagnose every record of an archive (a folder of bags/CSV/.mat or a "
        "manifest YAML) on Dask: a LocalCluster on this machine by default, an existing cluster "
        "with --scheduler. Results: DIR/results.csv, DIR/report.md and plots."))
    ap.add_argument("archive", help="folder of records, or a manifest .yaml")
    ap.add_argument("--out", required=True, metavar="DIR", help="results folder (also the skip cache)")
    ap.add_argument("--mode", choices=MODES, default="both",
                    help="identify, diagnose, or both (identify, then diagnose against the "
                         "identified parameters; default)")
    ap.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                    help="address of a running Dask scheduler (default: a LocalCluster here)")
    ap.add_argument("--workers", type=int, default=None,
                    help="LocalCluster worker processes (default: the cores of this machine)")
    ap.add_argument("--inner-workers", type=int, default=None,
                    help="worker processes of each record's fits (default: cores per Dask worker / "
                         "its threads, at most 2; docs/batch.md)")
    ap.add_argument("--free", default="K_b,b,L,gamma1,gamma2", help="identification's free parameters")
    ap.add_argument("--init", metavar="YAML", help="base/initial HaselParameters YAML (default: the paper's)")
    ap.add_argument("--dt", type=float, default=0.01, help="identification simulation step, s")
    ap.add_argument("--dt-fit", type=float, default=0.02, help="diagnosis fit grid step, s")
    ap.add_argument("--candidates", nargs="*", default=None, help="diagnosis catalogue subset")
    ap.add_argument("--max-nfev", type=int, default=None, help="limit on identification evaluations")
    ap.add_argument("--no-unit-check", action="store_true", help="skip the units' plausibility check")
    ap.add_argument("--force", action="store_true", help="run every record again (no skips)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap


def run(argv=None) -> int:
    a = build_parser().parse_args(argv)
    from .batch import run_batch

    try:
        if a.scheduler is not None and a.workers is not None:
            raise ExecutorError("--workers sizes the LocalCluster; with --scheduler the cluster has "
                                "the workers it has (start more with `dask worker`)")
        baseline = ""
        if a.init:
            p = Path(a.init)
            if not p.is_file():
                raise ArchiveError(f"--init file {a.init!r} does not exist")
            baseline = p.read_text()
        settings = Settings(mode=a.mode, free=tuple(x.strip() for x in a.free.split(",") if x.strip()),
                            dt_s=a.dt, dt_fit_s=a.dt_fit,
                            candidates=None if a.candidates is None else tuple(a.candidates),
                            max_nfev=a.max_nfev, baseline_yaml=baseline, unit_check=not a.no_unit_check)
        table = run_batch(a.archive, a.out, settings, scheduler=a.scheduler, n_workers=a.workers,
                          progress=not a.quiet, force=a.force, inner_workers=a.inner_workers)
    except (ArchiveError, ExecutorError, ValueError) as exc:
        print(f"hasel-batch: {exc}", file=sys.stderr)
        return 2
    n_fail = sum(1 for r in table if r["status"] == "failed")
    for r in table:
        if r["status"] == "failed":
            print(f"failed: {r['record']} ({r['error_kind']}): {r['error']}", file=sys.stderr)
        elif r.get("cut"):
            print(f"cut: {r['record']}: done on what was complete: {r['cut']}", file=sys.stderr)
    print(f"{len(table)} records: {sum(r['status'] == 'ok' for r in table)} ok, {n_fail} failed, "
          f"{sum(r['status'] == 'duplicate' for r in table)} duplicate, "
          f"{sum(bool(r.get('reused')) for r in table)} skipped as unchanged")
    print(f"table: {Path(a.out) / 'results.csv'}  report: {Path(a.out) / 'report.md'}")
    return 1 if n_fail else 0


def main() -> None:
    sys.exit(run())


if __name__ == "__main__":
    main()
