"""The options every hasel command line shares, from one place: the family, how recordings
are read, and how they are split.

``hasel-identify`` and ``hasel-diagnose`` both call::

    add_common_arguments(parser)     # --family, and the data group: --columns --scale --rate
                                     #   --split --resample --window ... (hasel_identification.io)
    args = parser.parse_args()
    est, val = load_split(args.data, args.validate, args)   # [Dataset], [Dataset]

The reading itself is :func:`hasel_identification.io.load_records` (one reader, one
set of checks and errors). ``--split FRACTION`` is the one split rule: the first
FRACTION of each estimation recording estimates, the rest validates (with the
earlier part as warm-up, :meth:`Dataset.split`).
"""
from __future__ import annotations

import argparse

from hasel_model.families import FAMILY_NAMES

from . import io
from .errors import DataError


def add_family_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--family", choices=FAMILY_NAMES, default=None,
                        help="actuator family (default: the --init/--baseline file's family, "
                             "else curling)")


def add_common_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """``--family`` and the shared data options (``--columns --scale --rate --split ...``)."""
    add_family_argument(parser)
    io.add_input_arguments(parser)
    group = next(g for g in parser._action_groups if g.title == "data")
    group.add_argument("--split", type=float, default=None, metavar="FRACTION",
                       help="split each estimation recording: the first FRACTION (0-1) of its "
                            "duration estimates, the rest validates (earlier part as warm-up)")
    return parser


def check_split(args) -> float | None:
    f = getattr(args, "split", None)
    if f is not None and not 0.0 < float(f) < 1.0:
        raise DataError(f"--split {f}: give a fraction strictly between 0 and 1 (e.g. 0.667)")
    return f


def family_choice(args, file_family: str | None) -> str:
    """The family: ``--family`` if given (it must match the file's), else the file's, else curling."""
    given = getattr(args, "family", None)
    if given and file_family and given != file_family:
        from .model_file import ModelFileError

        raise ModelFileError(f"--family {given}, but the model file is family {file_family!r}")
    return given or file_family or "curling"


def load_split(data, validate, args, split: bool = True) -> tuple:
    """(estimation datasets, validation datasets) read with the shared options; ``--split``
    applied to each estimation recording when ``split``."""
    fraction = check_split(args)
    paths = [data] if isinstance(data, str) else list(data)
    est = io.load_records(paths, args, "estimation")
    val = io.load_records(list(validate or []), args, "validation")
    if split and fraction is not None:
        parts = [d.split(fraction) for d in est]
        est = [e for e, _v in parts]
        val = val + [v for _e, v in parts]
    return est, val


__all__ = ["add_common_arguments", "add_family_argument", "family_choice", "load_split",
           "check_split"]
