"""``hasel-identify``: identify the HASEL model from bags or data files.

    hasel-identify DATA... [--validate DATA...] [--free K_b,b,L,gamma1,gamma2]
                   [--init YAML] [--set name=value,...] [--bounds name=lo:hi,...]
                   --out params.yaml [--report DIR] [--json PATH]

DATA is a rosbag2 folder, ``.mcap``, ``.db3``, ``.csv``/``.txt`` or ``.mat``, or
paired single-column files ``tip_m=x.txt,voltage_v=u.txt`` with ``--rate HZ``. Exit
codes: 0 done, 2 bad input (the message says what and how to fix it), 1 the
fit itself failed.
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
from .errors import FitError, IdentificationError, ModelMismatchError
from .fit import identify
from .simulation import DEFAULT_DT_S
from .spec import DEFAULT_FREE, FitSpec


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="hasel-identify",
        description="Grey-box Levenberg-Marquardt identification of the curling HASEL model "
                    "from rosbag2 bags (MCAP), CSV or MATLAB .mat recordings.")
    ap.add_argument("data", nargs="+", help="estimation recordings (bag folder, .mcap, .db3, .csv, .mat)")
    ap.add_argument("--validate", nargs="+", default=[], metavar="DATA",
                    help="validation recordings (scored, not fitted)")
    ap.add_argument("--split", type=float, default=None, metavar="FRACTION",
                    help="also split each estimation recording: the first FRACTION estimates, "
                         "the rest validates (with the earlier part as warm-up)")
    ap.add_argument("--free", default=",".join(DEFAULT_FREE),
                    help="comma-separated free parameters (default: %(default)s); base names, "
                         "name[i] for one subsystem")
    ap.add_argument("--init", metavar="YAML",
                    help="initial/base parameters: a HaselParameters YAML (as written by --out), "
                         "or a mapping name: value of initial guesses")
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
                    help="identified parameters (HaselParameters YAML)")
    ap.add_argument("--report", metavar="DIR", help="write report.md and compare plots here")
    ap.add_argument("--json", metavar="PATH", help="write a JSON summary here")
    ap.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    io.add_input_arguments(ap)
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


def _base_and_initial(init_path):
    if not init_path:
        return HaselParameters.default(4), {}
    import yaml

    p = Path(init_path)
    if not p.is_file():
        raise IdentificationError(f"--init file {str(p)!r} does not exist")
    data = yaml.safe_load(p.read_text())
    if isinstance(data, dict) and ("n" in data or "parameters" in data):
        return HaselParameters.load_yaml(p), {}
    if isinstance(data, dict):
        return HaselParameters.default(4), {str(k): _number(str(v), f"--init {k}") for k, v in data.items()}
    raise IdentificationError(f"--init file {str(p)!r} must hold a mapping (HaselParameters YAML or "
                              "name: value)")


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


def run(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        base, initial = _base_and_initial(args.init)
        initial.update({k: _number(v, f"--set {k}") for k, v in _pairs(args.set, "set").items()})
        spec = FitSpec(base=base, free=args.free, initial=initial, bounds=_bounds(args.bounds),
                       log_scale=not args.no_log)
        est = io.load_records(args.data, args, "estimation")
        val = io.load_records(args.validate, args, "validation")
        if args.split is not None:
            parts = [d.split(args.split) for d in est]
            est = [e for e, _v in parts]
            val = val + [v for _e, v in parts]
        if not args.quiet:
            for d in est + val:
                for line in io.describe(d):
                    print(f"[hasel-identify] {line}", file=sys.stderr)
            print(f"[hasel-identify] {len(est)} estimation and {len(val)} validation dataset(s); "
                  f"free: {', '.join(spec.free)}; dt = {args.dt * 1e3:g} ms", file=sys.stderr)
        result = identify(est, spec, validation=val, dt_s=args.dt, workers=args.workers,
                          max_nfev=args.max_nfev, progress=_Progress(args.quiet))
    except ModelMismatchError as exc:
        print(f"hasel-identify: refused: {exc}", file=sys.stderr)
        return 1
    except FitError as exc:
        print(f"hasel-identify: the fit failed: {exc}", file=sys.stderr)
        return 1
    except (IdentificationError, HaselModelError) as exc:
        print(f"hasel-identify: {exc}", file=sys.stderr)
        return 2
    if result.params is None:
        print("hasel-identify: no HaselParameters to write", file=sys.stderr)
        return 1
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    result.params.save_yaml(args.out)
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
