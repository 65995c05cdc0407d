"""``hasel-diagnose DATA [--family curling|peano] [--baseline MODEL.yaml] [--validate DATA ...]
[--split F] [--out MODEL.yaml] [--report DIR] [--json PATH]``.

The data options (``--columns --scale --rate --split --window ...``) and ``--family``
are those of every hasel tool (:mod:`hasel_identification.cli_inputs`, the reader
``hasel_identification.io.load_records``); ``.npz`` records are read by
:func:`hasel_diagnosis.data.load_record`. ``--baseline`` (alias ``--init``) and
``--out`` are model files (:mod:`hasel_identification.model_file`): ``--out`` writes
the extended model, the base parameters and the named cause's element with its
values, in the format ``hasel-identify --init`` reads. ``--family peano`` runs the
Peano diagnosis (:func:`hasel_diagnosis.peano_fit.diagnose_peano` through
:mod:`hasel_diagnosis.peano_cli`). Exit codes: 0 done, 2 bad input.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from hasel_identification.cli_inputs import add_common_arguments, check_split, family_choice
from hasel_identification.errors import IdentificationError
from hasel_identification.model_file import ModelFile, read_model_file, write_model_file
from hasel_model.errors import HaselModelError

from .catalogue import CATALOGUE
from .data import DataError, load_record
from .fit import BASE_FREE

#: the validation part of DATA when neither --validate nor --split is given: its last third.
DEFAULT_SPLIT = 2.0 / 3.0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="hasel-diagnose", description=(
        "Find what the identified model misses: residual diagnostics, every catalogue "
        "candidate fitted with the baseline's free parameters, a named cause only when "
        "clearly supported; 'unexplained' or 'ambiguous between A and B' otherwise."))
    ap.add_argument("data", help="a recording: bag, CSV/text, .mat, paired single-column files "
                    "tip_m=F,voltage_v=F (with --rate), or .npz")
    ap.add_argument("--baseline", "--init", dest="baseline", metavar="MODEL.yaml",
                    help="baseline model file (hasel-identify --out), the start of the baseline "
                    "fit: it is refitted on DATA's estimation part like the default (add "
                    "--no-refit to keep it as given); default: the family's table (curling: the "
                    "paper's; peano: the published set), refitted")
    ap.add_argument("--no-refit", action="store_true",
                    help="use --baseline as given (no baseline fit, no base refits; curling)")
    ap.add_argument("--validate", nargs="*", default=[], help="separate validation record(s); "
                    "default: the last third of DATA (or --split)")
    ap.add_argument("--out", metavar="MODEL.yaml", help="write the extended model (base "
                    "parameters and the named cause's element) as a model file")
    ap.add_argument("--report", help="report folder (report.md + PNG; curling); optional")
    ap.add_argument("--json", help="JSON summary path; optional")
    ap.add_argument("--candidates", nargs="*", default=None,
                    help=f"subset of the family's candidates (curling default all: "
                         f"{', '.join(CATALOGUE)})")
    ap.add_argument("--workers", type=int, default=2, help="parallel candidate fits (default 2)")
    ap.add_argument("--dt-fit", type=float, default=0.02, help="fit grid step, s (default 0.02; "
                    "curling)")
    ap.add_argument("--free", default=None, metavar="NAME,...",
                    help="base parameters fitted with the baseline and every candidate: curling a "
                         f"subset of {','.join(BASE_FREE)} (default all), peano of k,eps_r,b,r,m "
                         "(default k,eps_r,b,r); the others stay as in --baseline. Give "
                         "hasel-identify's --free to diagnose against what the identification "
                         "could pin down")
    add_common_arguments(ap)
    return ap


def _baseline(a, ap) -> ModelFile | None:
    if not a.baseline:
        return None
    model = read_model_file(a.baseline)
    family_choice(a, model.family)
    if model.elements:
        raise DataError(f"--baseline {a.baseline}: it holds element(s) {list(model.elements)}; "
                        "hasel-diagnose diagnoses a base model (give the base parameters, e.g. "
                        "hasel-identify --out)")
    return model


def _elements(cause, params: dict) -> dict:
    if not cause:
        return {}
    pre = f"{cause}."
    return {cause: {k[len(pre):]: float(v) for k, v in params.items() if k.startswith(pre)}}


def _print_notes(datasets) -> None:
    """What the reader assumed or cut in each record (a cut bag or CSV: what was lost,
    docs/identification.md "Cut and damaged records"), on stderr."""
    from hasel_identification.io.options import assumed_lines

    for ds in datasets:
        for line in assumed_lines(ds) if ds is not None else ():
            print(f"hasel-diagnose: {line}", file=sys.stderr)


def _curling(a, ap, model):
    from .diagnose import run
    from .report import write_json, write_report

    free = tuple(n.strip() for n in (a.free if a.free is not None else ",".join(BASE_FREE))
                 .split(",") if n.strip())
    unknown = sorted(set(free) - set(BASE_FREE))
    if not free or unknown:
        ap.error(f"--free: {', '.join(unknown) or 'nothing given'}: allowed are "
                 f"{', '.join(BASE_FREE)}")
    if a.no_refit and not a.baseline:
        ap.error("--no-refit needs --baseline")
    fraction = check_split(a)
    rec = load_record(a.data, a)
    val = [load_record(v, a) for v in a.validate]
    _print_notes(r.dataset for r in [rec, *val])
    out = run(rec, model.params if model else None, validation=val, candidates=a.candidates,
              workers=a.workers, dt_fit_s=a.dt_fit, refit_baseline=not a.no_refit, free=free,
              progress=lambda m: print(m, file=sys.stderr),
              validation_fraction=1.0 - (fraction if fraction is not None else DEFAULT_SPLIT))
    s = out["summary"]
    chosen = out["results"][s["cause"]] if s["cause"] else out["baseline"]
    where = []
    if a.report:
        where.append(f"report: {write_report(out, a.report, a.json)}")
    elif a.json:
        write_json(out, a.json)
    if a.json:
        where.append(f"json: {a.json}")
    extended = ModelFile("curling", chosen.base, _elements(s["cause"], chosen.params),
                         {"written_by": "hasel-diagnose", "verdict": s["verdict"]})
    return s, extended, where


def _peano(a, model):
    from hasel_model.peano import PeanoParameters

    from . import peano_cli
    from .peano_fit import PEANO_CANDIDATES, diagnose_peano

    if a.report or a.no_refit:
        raise DataError("--report and --no-refit apply to the curling family; for peano use "
                        "--json and --out")
    from hasel_identification.cli_inputs import load_split

    free = peano_cli.check_free(n.strip() for n in (a.free or ",".join(peano_cli.BASE_FREE))
                                .split(",") if n.strip())
    if a.candidates is not None:
        bad = [c for c in a.candidates if c not in PEANO_CANDIDATES]
        if bad:
            raise DataError(f"--candidates {bad}: the Peano candidates are "
                            f"{', '.join(PEANO_CANDIDATES)}")
    est, val = load_split(a.data, a.validate, a, split=False)
    _print_notes([*est, *val])
    fraction = check_split(a)
    if fraction is None and not val:
        fraction = DEFAULT_SPLIT
    data = peano_cli.peano_data(est, val, fraction)
    base = model.params if model else PeanoParameters.published()
    out = diagnose_peano(data, base, candidates=a.candidates, free=free,
                         progress=lambda m: print(m, file=sys.stderr))
    chosen = out["extended"]
    s = {"family": "peano", "cause": out["cause"], "status": out["status"],
         "verdict_kind": out["verdict_kind"], "verdict": out["verdict"],
         "partial": out["partial"], "ranking": out["ranking"], "plausible": out["plausible"],
         "fit_baseline_pct": out["fit_baseline_pct"], "fit_extended_pct": out["fit_extended_pct"],
         "gain_pct_points": out["gain_pct_points"],
         "structure_removed": out["structure_removed"],
         "residual_white_before": out["residual_white_before"],
         "residual_white_after": out["residual_white_after"],
         "noise_rms_m": out["noise_rms_m"], "noise_floor_fit_pct": out["noise_floor_fit_pct"],
         "baseline": out["baseline"].to_json(),
         "candidates": {k: {**r.to_json(), **{n: float(v) for n, v in out["scores"][k].items()}}
                        for k, r in out["results"].items()},
         "n_estimation": int(data.est.sum()), "n_validation": int(data.val.sum())}
    where = []
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(json.dumps(s, indent=2, default=float))
        where.append(f"json: {a.json}")
    extended = ModelFile("peano", chosen.base, peano_cli.element_values(chosen),
                         {"written_by": "hasel-diagnose", "verdict": out["verdict"]})
    return s, extended, where


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if a.free is not None and (a.family or "curling") == "curling" and not a.baseline:
        free = tuple(n.strip() for n in a.free.split(",") if n.strip())
        unknown = sorted(set(free) - set(BASE_FREE))
        if not free or unknown:       # checked before any data is read
            ap.error(f"--free: {', '.join(unknown) or 'nothing given'}: allowed are "
                     f"{', '.join(BASE_FREE)}")
    t0 = time.perf_counter()
    try:
        model = _baseline(a, ap)
        family = family_choice(a, model.family if model else None)
        if family == "peano":
            s, extended, where = _peano(a, model)
        else:
            s, extended, where = _curling(a, ap, model)
        if a.out:
            where.append(f"model: {write_model_file(a.out, extended)}")
    except (DataError, IdentificationError, KeyError, ValueError, HaselModelError) as exc:
        print(f"hasel-diagnose: error: {exc}", file=sys.stderr)
        return 2
    print(s["verdict"])
    print(f"cause: {s['cause']}  status: {s['status']}  fit_baseline_pct: {s['fit_baseline_pct']:.2f}  "
          f"fit_extended_pct: {s['fit_extended_pct']:.2f}  gain_pct_points: {s['gain_pct_points']:.2f}")
    print(f"{'  '.join(where) or 'no --out, --report or --json: nothing written'}  "
          f"({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
