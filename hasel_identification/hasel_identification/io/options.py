"""The data options every command line shares, and the one loader behind them.

``hasel-identify`` and ``hasel-diagnose`` read recordings the same way::

    from hasel_identification.io import add_input_arguments, load_records
    add_input_arguments(parser)              # --columns --scale --rate --resample --window ...
    args = parser.parse_args()
    datasets = load_records(args.data, args)  # [Dataset], checked, masked, known inputs handled

Every error is a :class:`hasel_identification.errors.DataError` (one hierarchy for
both tools) whose message says what was wrong and what is allowed. The same unit
limits apply everywhere (:meth:`Dataset.check_units`).
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..dataset import SETTLE_S, Dataset
from ..errors import DataError
from .columns import parse_mapping
from .load import load, paired_spec

KNOWN_INPUT_POLICIES = ("replay", "exclude")


def add_input_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the shared data options to ``parser`` (an argument group "data")."""
    g = parser.add_argument_group("data", "how recordings are read (the same for every hasel tool)")
    g.add_argument("--columns", default="", metavar="CH=NAME,...",
                   help="CSV/.mat channel names, e.g. t_s=time,voltage_v=U,tip_m=x "
                        "(channels: t_s, voltage_v, tip_m, current_a)")
    g.add_argument("--scale", default="", metavar="CH=FACTOR,...",
                   help="factors to SI units, e.g. tip_m=1e-3 for mm, voltage_v=1e3 for kV")
    g.add_argument("--rate", type=float, default=None, metavar="HZ",
                   help="sample rate of text files without a time column, e.g. paired single-column "
                        "files given as tip_m=position.txt,voltage_v=voltage.txt")
    g.add_argument("--resample", type=float, default=None, metavar="S",
                   help="resample to this step in s (gap-aware: samples in gaps or next to invalid "
                        "ones are masked, never interpolated). Default: keep the recorded times")
    g.add_argument("--window", default=None, metavar="T0:T1",
                   help="use only [T0, T1] s of each recording (earlier samples as warm-up)")
    g.add_argument("--voltage-source", choices=["measurement", "command"], default="measurement",
                   help="bags: the measured amplifier voltage (default) or the commanded one")
    g.add_argument("--known-inputs", choices=KNOWN_INPUT_POLICIES, default="replay",
                   help="recorded disturbances (/hasel/sim/disturbance): replay them in the simulation "
                        "(default) or exclude their windows from scoring")
    g.add_argument("--settle", type=float, default=SETTLE_S, metavar="S",
                   help="after a gap or an excluded window, this long is not scored (default %(default)s)")
    g.add_argument("--mask-nan", action="store_true",
                   help="text files: NaN/empty tip fields are masked as invalid samples "
                        "(default: an error that says where)")
    g.add_argument("--no-unit-check", action="store_true", help="skip the plausibility check of units")
    return parser


def _number(text: str, what: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{what}: {text!r} is not a number") from exc


def scale_option(text: str) -> dict:
    """``"tip_m=1e-3,voltage_v=1e3"`` -> ``{'tip_m': 0.001, 'voltage_v': 1000.0}``."""
    return {k: _number(v, f"--scale {k}") for k, v in parse_mapping(text, "--scale").items()}


def is_bag(path) -> bool:
    p = Path(str(path))
    return p.is_dir() or p.suffix.lower() in (".mcap", ".db3")


def load_records(paths, args, role: str = "estimation") -> list:
    """Load, check and clean every recording in ``paths`` with the options of :func:`add_input_arguments`.

    Returns a list of :class:`Dataset` with distinct names: invalid samples masked,
    gaps found, known inputs replayed or excluded (``--known-inputs``), resampled
    only when ``--resample`` is given, windowed, unit-checked. What was assumed
    and done is in each dataset's ``meta['assumed']`` and :meth:`Dataset.hygiene`.
    """
    columns = parse_mapping(getattr(args, "columns", ""), "--columns")
    scale = scale_option(getattr(args, "scale", ""))
    rate = getattr(args, "rate", None)
    settle = float(getattr(args, "settle", SETTLE_S))
    policy = getattr(args, "known_inputs", "replay")
    if policy not in KNOWN_INPUT_POLICIES:
        raise DataError(f"--known-inputs must be one of {KNOWN_INPUT_POLICIES}, got {policy!r}")
    out = []
    names = set()
    for path in paths:
        opts: dict[str, Any] = ({"voltage_source": getattr(args, "voltage_source", "measurement")}
                                if is_bag(path) else {})
        if not is_bag(path):
            opts["rate_hz"] = rate
            opts["nan_tip"] = "mask" if getattr(args, "mask_nan", False) else "error"
        ds = load(path, columns=columns or None, scale=scale or None, role=role, **opts)
        ds = ds.replace(gap_settle_s=settle)
        if ds.known_inputs and policy == "exclude":
            ds = ds.exclude_known_inputs(settle)
        if getattr(args, "resample", None) is not None:
            ds = ds.resample(args.resample)
        window = getattr(args, "window", None)
        if window:
            if ":" not in window:
                raise DataError(f"--window {window!r}: give T0:T1 in s")
            a, b = window.split(":", 1)
            ds = ds.window(None if a == "" else _number(a, "--window start"),
                           None if b == "" else _number(b, "--window end"))
        if not getattr(args, "no_unit_check", False):
            ds.check_units()
        name = ds.name
        k = 2
        while name in names:
            name = f"{ds.name}#{k}"
            k += 1
        names.add(name)
        out.append(ds.replace(name=name))
    return out


def assumed_lines(ds: Dataset) -> list:
    """Lines saying what was assumed (or cut) in reading ``ds``, each ``"<name>: <note>"``."""
    return [f"{ds.name}: {a}" for a in ds.meta.get("assumed", [])]


def describe(ds: Dataset) -> list:
    """Lines saying what was assumed in reading ``ds`` and what its hygiene did."""
    return [*assumed_lines(ds), f"{ds.name}: {ds.hygiene_text()}"]


__all__ = ["add_input_arguments", "load_records", "describe", "assumed_lines", "scale_option", "is_bag",
           "paired_spec", "KNOWN_INPUT_POLICIES"]
