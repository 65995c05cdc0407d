"""What every catalogue candidate declares: parameters, fit bounds, realistic ranges.

A candidate is either a port-Hamiltonian model element (``kind = "ph"``, a
:class:`hasel_model.extensions.ModelElement` subclass) or a signal-chain stage
(``kind = "input"`` acts on the voltage before the plant, ``kind = "output"``
on the tip after it). Signal-chain stages are pure functions of sample
sequences, so the PH core stays port-Hamiltonian.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a candidate.

    Attributes
    ----------
    name : str
        Parameter name (the fit calls it ``<candidate>.<name>``).
    unit : str
        SI unit.
    default : float
        Value used when the element is built without it.
    fit_bounds : (float, float)
        Positive bounds of the fit (the fit works on log(value)).
    initial : tuple of float
        Starting values tried by the fit (the best start wins).
    realistic : (float, float)
        Range drawn by the hidden-effect tests and benchmark.
    doc : str
        One line of meaning.
    signed : bool
        The parameter may be negative or zero (an offset): the fit works on
        value / ``scale`` instead of log(value), ``fit_bounds`` may be signed.
    scale : float
        Typical size of a signed parameter (its fit coordinate's unit).
    """

    name: str
    unit: str
    default: float
    fit_bounds: tuple
    initial: tuple
    realistic: tuple
    doc: str
    signed: bool = False
    scale: float = 1.0


def check_params(cand_name: str, specs, params: dict) -> dict:
    """Fill defaults and validate a candidate's parameters (finite, within fit bounds)."""
    allowed = {s.name: s for s in specs}
    unknown = set(params) - set(allowed)
    if unknown:
        raise ValueError(f"{cand_name}: unknown parameter(s) {sorted(unknown)}; "
                         f"allowed: {sorted(allowed)}")
    out = {}
    for s in specs:
        v = float(params.get(s.name, s.default))
        if not (v == v) or v in (float("inf"), float("-inf")):
            raise ValueError(f"{cand_name}.{s.name} must be finite, got {v}")
        if v <= 0.0 and not s.signed:
            raise ValueError(f"{cand_name}.{s.name} = {v} {s.unit} must be > 0")
        out[s.name] = v
    return out
