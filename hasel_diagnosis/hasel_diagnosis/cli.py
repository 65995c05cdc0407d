"""``hasel-diagnose DATA [--baseline params.yaml] [--validate FILE ...] [--report DIR] [--json PATH]``.

Input options (``--columns``, ``--scale``) are hasel-identify's: CSV, text, .mat
files and bags are read by ``hasel_identification.io.load`` (the same reader, ``#``
comments, delimiters, limits and unit check, "probably kV", as hasel-identify);
``.npz`` by :func:`hasel_diagnosis.data.load_record`. When hasel_identification's
shared ``add_input_arguments(parser)`` / ``load_records(args)`` land, ``_load`` and
``_input_arguments`` are where they plug in.
"""
from __future__ import annotations

import argparse
import sys
import time

from hasel_model import HaselParameters
from hasel_model.errors import HaselModelError

from .catalogue import CATALOGUE
from .data import DataError, Record, load_record
from .fit import BASE_FREE


def _input_arguments(ap):
    ap.add_argument("--columns", default="", metavar="CH=NAME,...",
                    help="which columns/topics hold t, voltage and tip (as hasel-identify)")
    ap.add_argument("--scale", default="", metavar="CH=FACTOR,...",
                    help="factors to SI units, e.g. tip_m=1e-3 for mm (as hasel-identify)")


def _load(path, a) -> Record:
    if str(path).lower().endswith(".npz"):
        if a.columns or a.scale:
            raise DataError(f"{path}: --columns/--scale apply to CSV, .mat and bags, not .npz")
        return load_record(path)
    from hasel_identification import io
    from hasel_identification.errors import IdentificationError

    try:
        columns = io.parse_mapping(a.columns, "--columns")
        scale = {k: float(v) for k, v in io.parse_mapping(a.scale, "--scale").items()}
        ds = io.load(path, columns=columns or None, scale=scale or None)
        if not ds.is_uniform:
            ds = ds.resample()
        ds.check_units()
        for note in ds.meta.get("assumed", []):      # a cut bag/CSV: what was cut (docs/identification.md)
            print(f"hasel-diagnose: {ds.name}: {note}", file=sys.stderr)
    except (IdentificationError, ValueError) as exc:
        raise DataError(f"{path}: {exc}") from exc
    return Record(ds.t_s, ds.voltage_v, ds.tip_m, name=ds.name or str(path))


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="hasel-diagnose", description=(
        "Find what the identified model misses: residual diagnostics, every catalogue "
        "candidate fitted with the baseline's free parameters, a named cause only when "
        "clearly supported; 'unexplained' or 'ambiguous between A and B' otherwise."))
    ap.add_argument("data", help="CSV (t_s,voltage_v,tip_m), .npz or MCAP bag")
    ap.add_argument("--baseline", help="baseline parameters YAML (hasel-identify output), the "
                    "start of the baseline fit: it is refitted on DATA's estimation part like "
                    "the default (add --no-refit to keep it as given); default: the paper's "
                    "table, refitted")
    ap.add_argument("--no-refit", action="store_true",
                    help="use --baseline as given (no baseline fit, no base refits)")
    ap.add_argument("--validate", nargs="*", default=[], help="separate validation record(s); "
                    "default: the last third of DATA")
    ap.add_argument("--report", help="report folder (report.md + PNG); optional")
    ap.add_argument("--json", help="JSON summary path; optional")
    ap.add_argument("--candidates", nargs="*", default=None,
                    help=f"subset of the catalogue (default all: {', '.join(CATALOGUE)})")
    ap.add_argument("--workers", type=int, default=2, help="parallel candidate fits (default 2)")
    ap.add_argument("--dt-fit", type=float, default=0.02, help="fit grid step, s (default 0.02)")
    ap.add_argument("--free", default=",".join(BASE_FREE), metavar="NAME,...",
                    help="base parameters fitted with the baseline and every candidate, a subset "
                         f"of {','.join(BASE_FREE)} (default all); the others stay as in "
                         "--baseline. Give hasel-identify's --free to diagnose against what "
                         "the identification could pin down")
    _input_arguments(ap)
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.no_refit and not a.baseline:
        ap.error("--no-refit needs --baseline")
    free = tuple(n.strip() for n in a.free.split(",") if n.strip())
    unknown = sorted(set(free) - set(BASE_FREE))
    if not free or unknown:
        ap.error(f"--free: {', '.join(unknown) or 'nothing given'}: allowed are "
                 f"{', '.join(BASE_FREE)}")
    from .diagnose import run
    from .report import write_json, write_report
    try:
        rec = _load(a.data, a)
        val = [_load(v, a) for v in a.validate]
        P = HaselParameters.load_yaml(a.baseline) if a.baseline else None
        t0 = time.perf_counter()
        out = run(rec, P, validation=val, candidates=a.candidates, workers=a.workers,
                  dt_fit_s=a.dt_fit, refit_baseline=not a.no_refit, free=free,
                  progress=lambda m: print(m, file=sys.stderr))
    except (DataError, KeyError, ValueError, HaselModelError) as exc:
        print(f"hasel-diagnose: error: {exc}", file=sys.stderr)
        return 2
    s = out["summary"]
    where = []
    if a.report:
        where.append(f"report: {write_report(out, a.report, a.json)}")
    elif a.json:
        write_json(out, a.json)
    if a.json:
        where.append(f"json: {a.json}")
    print(s["verdict"])
    print(f"cause: {s['cause']}  status: {s['status']}  fit_baseline_pct: {s['fit_baseline_pct']:.2f}  "
          f"fit_extended_pct: {s['fit_extended_pct']:.2f}  gain_pct_points: {s['gain_pct_points']:.2f}")
    print(f"{'  '.join(where) or 'no --report or --json: nothing written'}  "
          f"({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
