"""The channel mapping shared by the CSV and .mat loaders.

A mapping says which column (CSV header name) or variable (.mat name, with
``a.b`` for a field of a struct) holds each channel, and by what factor its
values are multiplied to reach SI units:

=========== ===================== ==================================
channel     default name          unit after scaling
=========== ===================== ==================================
t_s         ``t_s``               s
voltage_v   ``voltage_v``         V (amplifier output)
tip_m       ``tip_m``             m (tip displacement)
current_a   ``current_a``         A (optional: missing is fine)
=========== ===================== ==================================

Example: a dSPACE export with columns ``time``, ``U_kV``, ``x_mm`` reads with
``columns={'t_s': 'time', 'voltage_v': 'U_kV', 'tip_m': 'x_mm'}`` and
``scale={'voltage_v': 1e3, 'tip_m': 1e-3}``.
"""
from __future__ import annotations

from collections.abc import Mapping

from ..errors import DataError

CHANNELS = ("t_s", "voltage_v", "tip_m", "current_a")
REQUIRED = ("t_s", "voltage_v", "tip_m")


def resolve(columns: Mapping[str, str] | None, scale: Mapping[str, float] | None):
    """Full ``(names, factors)`` dicts from partial user mappings (checked)."""
    names = {c: c for c in CHANNELS}
    for k, v in (columns or {}).items():
        if k not in CHANNELS:
            raise DataError(f"unknown channel {k!r} in the column mapping; allowed: {list(CHANNELS)}")
        names[k] = str(v)
    factors = {c: 1.0 for c in CHANNELS}
    for k, given in (scale or {}).items():
        if k not in CHANNELS:
            raise DataError(f"unknown channel {k!r} in the scale mapping; allowed: {list(CHANNELS)}")
        try:
            f = float(given)
        except (TypeError, ValueError) as exc:
            raise DataError(f"scale of {k!r} must be a number, got {given!r}") from exc
        if f == 0.0 or f != f:
            raise DataError(f"scale of {k!r} must be a non-zero number, got {given!r}")
        factors[k] = f
    return names, factors


def parse_mapping(text: str | None, what: str = "mapping") -> dict:
    """Parse ``"t_s=time,tip_m=x_mm"`` (CLI form) into a dict."""
    out: dict[str, str] = {}
    if not text:
        return out
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if "=" not in part:
            raise DataError(f"{what} entry {part!r} must look like channel=name, e.g. tip_m=x_mm")
        k, v = part.split("=", 1)
        out[k.strip()] = v.strip()
    return out
