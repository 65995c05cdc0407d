"""``hasel-identify``: identify the HASEL model from bags or data files.

    hasel-identify DATA... [--family curling|peano] [--validate DATA...] [--split F]
                   [--free K_b,b,L,gamma1,gamma2] [--init MODEL.yaml] [--set name=value,...]
                   [--bounds name=lo:hi,...] --out MODEL.yaml [--report DIR] [--json PATH]

DATA is a rosbag2 folder, ``.mcap``, ``.db3``, ``.csv``/``.txt`` or ``.mat``, or
paired single-column files ``tip_m=x.txt,voltage_v=u.txt`` with ``--rate HZ``. The
data options (``--columns --scale --rate --split ...``) and ``--family`` are the ones
every hasel tool shares (:mod:`hasel_identification.cli_inputs`); ``--init`` and
``--out`` are model files (:mod:`hasel_identification.model_file`). ``--family
peano`` fits the Peano stack with the diagnosis's Peano fit
(:mod:`hasel_diagnosis.peano_cli`). Exit codes: 0 done, 2 bad input (the message
says what and how to fix it), 1 the fit itself failed.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from hasel_model import HaselModelError, HaselParameters

from . import io
from .cli_inputs import add_common_arguments, check_split, family_choice, load_split
from .errors import FitError, IdentificationError, ModelMismatchError
from .fit import identify
from .model_file import ModelFile, is_model_mapping, model_from_dict, write_model_file
from .simulation import DEFAULT_DT_S
from .spec import DEFAULT_FREE, ExtensionSpec, FitSpec


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="hasel-identify",
        description="Grey-box identification of a HASEL model (curling: Levenberg-Marquardt; "
                    "peano: the diagnosis's Peano fit) from rosbag2 bags (MCAP), CSV, MATLAB .mat "
                    "or paired single-column recordings.")
    ap.add_argument("data", nargs="+", help="estimation recordings (bag folder, .mcap, .db3, .csv, .mat)")
    ap.add_argument("--validate", nargs="+", default=[], metavar="DATA",
                    help="validation recordings (scored, not fitted)")
    ap.add_argument("--free", default=None,
                    help="comma-separated free parameters (default curling: "
                         f"{','.join(DEFAULT_FREE)}; peano: k,eps_r,b,r); base names, name[i] for "
                         "one subsystem, element.param for an element of --init")
    ap.add_argument("--init", metavar="YAML",
                    help="initial/base model: a model file (as written by --out or hasel-diagnose "
                         "--out, e.g. hasel_model/data/peano_published.yaml), or a mapping "
                         "name: value of initial guesses")
    ap.add_argument("--set", default="", metavar="NAME=VALUE,...",
                    help="initial guesses or fixed values, e.g. K_b=0.25,gamma1=1.1")
    ap.add_argument("--bounds", default="", metavar="NAME=LO:HI,...",
                    help="bounds of free parameters (empty side = open), e.g. gamma2=0:20,b=1e-3:")
    ap.add_argument("--no-log", action="store_true", help="fit the parameters themselves, not log(theta)")
    ap.add_argument("--dt", type=float, default=DEFAULT_DT_S, metavar="S",
                    help="simulation step in s (default %(default)s)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes (default %(default)s)")
    ap.add_argument("--max-nfev", type=int, default=None, help="limit on residual evaluations")
    ap.add_argument("--out", required=True, metavar="YAML",
                    help="identified model (model file: family, parameters, elements, units)")
    ap.add_argument("--report", metavar="DIR", help="write report.md and compare plots here")
    ap.add_argument("--json", metavar="PATH", help="write a JSON summary here")
    ap.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    add_common_arguments(ap)
    return ap


def _pairs(text: str, what: str) -> dict:
    out = {}
    for part in (p.strip() for p in text.split(",")):
        if not part:
            continue
        if "=" not in part:
            raise IdentificationError(f"--{what} entry {part!r} must look like name=value")
        k, v = part.split("=", 1)
        out[k.strip()] = v.strip()
    return out


def _number(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError as exc:
        raise IdentificationError(f"{what}: {text!r} is not a number") from exc


def _bounds(text: str) -> dict:
    out = {}
    for k, v in _pairs(text, "bounds").items():
        if ":" not in v:
            raise IdentificationError(f"--bounds {k}={v}: give lower:upper (either side may be empty)")
        lo, hi = v.split(":", 1)
        out[k] = (None if lo.strip() == "" else _number(lo, f"lower bound of {k}"),
                  None if hi.strip() == "" else _number(hi, f"upper bound of {k}"))
    return out


def _init_model(init_path, family_arg):
    """(ModelFile of the start, {name: initial guess}) from --init and --family."""
    if not init_path:
        fam = family_arg or "curling"
        return _default_model(fam), {}
    import yaml

    p = Path(init_path)
    if not p.is_file():
        raise IdentificationError(f"--init file {str(p)!r} does not exist")
    data = yaml.safe_load(p.read_text())
    if is_model_mapping(data):
        fam = family_choice(argparse.Namespace(family=family_arg),
                            str(data.get("family", "curling")))
        return model_from_dict(data, fam, where=f"--init file {str(p)!r}"), {}
    if isinstance(data, dict):
        fam = family_arg or "curling"
        return _default_model(fam), {str(k): _number(str(v), f"--init {k}") for k, v in data.items()}
    raise IdentificationError(f"--init file {str(p)!r} must hold a mapping (a model file or "
                              "name: value)")


def _default_model(family: str) -> ModelFile:
    if family == "peano":
        from hasel_model.peano import PeanoParameters

        return ModelFile("peano", PeanoParameters.published())
    return ModelFile("curling", HaselParameters.default(4))


class _Progress:
    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.t0 = time.perf_counter()
        self.best = math.inf

    def __call__(self, info: dict) -> None:
        if self.quiet:
            return
        self.best = min(self.best, info["cost"])
        vals = " ".join(f"{k}={v:.5g}" for k, v in info["values"].items())
        print(f"[hasel-identify {time.perf_counter() - self.t0:7.1f} s] {info['stage']:8s} "
              f"eval {info['evaluations']:3d} sims {info['simulations']:4d} "
              f"cost {info['cost']:.4e} (best {self.best:.4e}) {vals}", file=sys.stderr, flush=True)


def _curling_extensions(model: ModelFile) -> list:
    if not model.elements:
        return []
    from hasel_diagnosis.catalogue import CATALOGUE

    stages = [e for e in model.elements if CATALOGUE[e].kind != "ph"]
    if stages:
        raise IdentificationError(f"--init holds signal-chain stage(s) {stages}: hasel-identify "
                                  "simulates the PH elements of the curling family only; give a "
                                  "file without them, or diagnose with hasel-diagnose")
    return [ExtensionSpec(CATALOGUE[e], dict(v)) for e, v in model.elements.items()]


def _fit_curling(args, model, initial, progress):
    initial.update({k: _number(v, f"--set {k}") for k, v in _pairs(args.set, "set").items()})
    free = args.free if args.free is not None else ",".join(DEFAULT_FREE)
    spec = FitSpec(base=model.params, free=free, initial=initial, bounds=_bounds(args.bounds),
                   log_scale=not args.no_log, extensions=_curling_extensions(model))
    est, val = load_split(args.data, args.validate, args)
    _describe(args, est, val, spec.free, f"dt = {args.dt * 1e3:g} ms")
    result = identify(est, spec, validation=val, dt_s=args.dt, workers=args.workers,
                      max_nfev=args.max_nfev, progress=progress)
    if result.params is None:
        raise FitError("no parameters to write")
    elements = {e: {k: float(result.all_values.get(f"{e}.{k}", v)) for k, v in ps.items()}
                for e, ps in model.elements.items()}
    return result, ModelFile("curling", result.params, elements,
                             {"written_by": "hasel-identify"})


def _describe(args, est, val, free, how: str):
    if args.quiet:
        return
    for d in est + val:
        for line in io.describe(d):
            print(f"[hasel-identify] {line}", file=sys.stderr)
    print(f"[hasel-identify] {len(est)} estimation and {len(val)} validation dataset(s); "
          f"free: {', '.join(free)}; {how}", file=sys.stderr)


def _fit_peano(args, model, initial):
    from hasel_diagnosis import peano_cli

    if args.set or args.bounds or args.no_log or args.max_nfev is not None:
        raise IdentificationError("--set, --bounds, --no-log and --max-nfev apply to the curling "
                                  "family; for peano give the start in --init")
    base = model.params.replace(**initial) if initial else model.params
    free = peano_cli.check_free(n.strip() for n in (args.free or ",".join(peano_cli.BASE_FREE))
                                .split(",") if n.strip())
    est, val = load_split(args.data, args.validate, args, split=False)
    data = peano_cli.peano_data(est, val, check_split(args))
    _describe(args, est, val, free, f"family peano, validation: {peano_cli.describe_split(data)}")
    t0 = time.perf_counter()
    say = None if args.quiet else (lambda m: print(f"[hasel-identify] {m}", file=sys.stderr))
    res = peano_cli.identify(data, base, free, model.elements, progress=say)
    return res, ModelFile("peano", res.base, peano_cli.element_values(res) or model.elements,
                          {"written_by": "hasel-identify"}), time.perf_counter() - t0, data


def _print_peano(args, res, wall_s, data) -> None:
    from hasel_model.peano import PEANO_PARAMETERS

    print(f"identified ({wall_s:.1f} s, {res.nfev} evaluations), family peano, "
          f"{int(data.est.sum())} estimation / {int(data.val.sum())} validation samples:")
    for n, v in res.params.items():
        unit = PEANO_PARAMETERS[n][0] if n in PEANO_PARAMETERS else ""
        print(f"  {n:8s} = {v:.6g} {unit}")
    print(f"  fit estimation: {res.fit_estimation_pct:.2f} %")
    print(f"  fit validation: {res.fit_validation_pct:.2f} %")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({"family": "peano", **res.to_json(),
                                               "wall_s": wall_s}, indent=2))


def run(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        model, initial = _init_model(args.init, args.family)
        if model.family == "peano":
            if args.report:
                raise IdentificationError("--report is written for the curling family; for peano "
                                          "use --json (hasel-diagnose --family peano reports)")
            pres, out_model, wall_s, pdata = _fit_peano(args, model, initial)
        else:
            result, out_model = _fit_curling(args, model, initial, _Progress(args.quiet))
    except ModelMismatchError as exc:
        print(f"hasel-identify: refused: {exc}", file=sys.stderr)
        return 1
    except FitError as exc:
        print(f"hasel-identify: the fit failed: {exc}", file=sys.stderr)
        return 1
    except (IdentificationError, HaselModelError) as exc:
        print(f"hasel-identify: {exc}", file=sys.stderr)
        return 2
    write_model_file(args.out, out_model)
    if out_model.family == "peano":
        _print_peano(args, pres, wall_s, pdata)
        print(f"model written to {args.out}")
        return 0 if pres.success else 1
    summary = result.to_dict()
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(summary, indent=2))
    if args.report:
        from .report import write_report

        write_report(result, args.report)
    print(f"identified ({result.wall_s:.1f} s, {result.n_simulations} simulations):")
    for n in result.free:
        print(f"  {n:8s} = {result.values[n]:.6g} ± {result.std_errors[n]:.3g}")
    for k, v in result.fit_estimation_pct.items():
        print(f"  fit estimation {k}: {v:.2f} %")
    for k, v in result.fit_validation_pct.items():
        print(f"  fit validation {k}: {v:.2f} %")
    print(f"  condition number {result.condition_number:.3g}; correlated: "
          f"{result.correlated_pairs or 'none'}")
    for line in result.identifiability_text():
        print(f"  {line}")
    print(f"parameters written to {args.out}")
    return 0 if result.success else 1


def main() -> None:
    sys.exit(run())


if __name__ == "__main__":
    main()
