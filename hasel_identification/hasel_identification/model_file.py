"""The model file: one writer and one reader for every tool (``hasel-identify --out``/``--init``,
``hasel-diagnose --out``/``--baseline``).

A model file is YAML in SI units::

    family: curling                 # or peano; a file without the key is curling
    n: 4                            # the family's base parameters, as its parameter class
    K_b: 0.202                      #   writes them (HaselParameters / PeanoParameters)
    ...
    units: {K_b: N*m/rad, ..., retention.C_r: F, retention.R_r: ohm}
    elements:                       # only when the model has elements
      retention: {C_r: 2.8e-10, R_r: 1.0e10}

Provenance (which tool wrote the file, the diagnosis's verdict) is written as
``#`` comment lines at the top, so that every reader of parameter files reads the
file unchanged.

A file without ``elements`` is exactly a parameter file of its family, so every
reader of parameter files (``HaselParameters.load_yaml``,
``hasel_model.load_parameters``) reads what ``hasel-identify --out`` writes.

Validation on read (:class:`ModelFileError`, a :class:`~.errors.IdentificationError`,
whose message names what is wrong): the family must be known and the one the
reader expects; the base parameters are the family's (its parameter class
validates them); every element must be a candidate of the family, with every
parameter present, finite, in its declared unit and within its declared range.
The elements and their ranges are the diagnosis's catalogue (curling:
``hasel_diagnosis.catalogue``, the fit bounds of each ``ParamSpec``; Peano:
``hasel_diagnosis.peano_fit.PEANO_CANDIDATES``) until the element registry moves
to hasel_model (issue 24, item 1): :func:`element_table` is the one place that
changes then.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hasel_model import HaselModelError
from hasel_model.families import FAMILY_NAMES, get_family

from .errors import IdentificationError

#: keys of a model file that are not base parameters of the family.
ELEMENTS_KEY = "elements"
META_KEYS = ("written_by", "verdict")


class ModelFileError(IdentificationError):
    """A model file that cannot be used: the message names the file and what is wrong."""


@dataclass(frozen=True)
class ModelFile:
    """A model: its family, base parameters (the family's parameter class) and elements."""

    family: str
    params: Any
    elements: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    meta: Mapping[str, str] = field(default_factory=dict)

    @property
    def element_names(self) -> tuple:
        return tuple(self.elements)

    def flat_elements(self) -> dict:
        """``{"retention.C_r": 2.8e-10, ...}`` (the fits' names)."""
        return {f"{e}.{k}": float(v) for e, ps in self.elements.items() for k, v in ps.items()}


def element_table(family: str) -> dict:
    """``{element: {param: (unit, lower, upper)}}`` of the candidates the family's tools know."""
    try:
        if family == "peano":
            from hasel_diagnosis.peano_fit import PEANO_CANDIDATES

            return {name: {s.name: (s.unit, float(s.bounds[0]), float(s.bounds[1])) for s in specs}
                    for name, (_kind, specs) in PEANO_CANDIDATES.items()}
        from hasel_diagnosis.catalogue import CATALOGUE
    except ImportError as exc:       # pragma: no cover - hasel_diagnosis is installed with the tools
        raise ModelFileError(f"model elements need hasel_diagnosis's catalogue ({exc})") from exc
    return {name: {p.name: (p.unit, float(p.fit_bounds[0]), float(p.fit_bounds[1]))
                   for p in cls.PARAMS} for name, cls in CATALOGUE.items()}


def check_elements(family: str, elements: Mapping, units: Mapping | None = None,
                   where: str = "model") -> dict:
    """The elements validated (floats): known to the family, every parameter given, finite,
    in its unit and range. ModelFileError naming the element and parameter otherwise."""
    if not isinstance(elements, Mapping):
        raise ModelFileError(f"{where}: 'elements' must map element names to their parameters, "
                             f"got {type(elements).__name__}")
    table = element_table(family)
    units = dict(units or {})
    out: dict[str, dict[str, float]] = {}
    for name, params in elements.items():
        if name not in table:
            raise ModelFileError(f"{where}: element {name!r} is not an element of the {family} "
                                 f"family; its elements: {', '.join(sorted(table))}")
        if not isinstance(params, Mapping):
            raise ModelFileError(f"{where}: element {name!r} must map its parameters to values")
        decl = table[name]
        stray = sorted(set(params) - set(decl))
        if stray:
            raise ModelFileError(f"{where}: element {name!r} has no parameter(s) {stray}; its "
                                 f"parameters: {sorted(decl)}")
        missing = sorted(set(decl) - set(params))
        if missing:
            raise ModelFileError(f"{where}: element {name!r} lacks parameter(s) {missing} "
                                 f"(it needs {sorted(decl)})")
        vals = {}
        for p, (unit, lo, hi) in decl.items():
            key = f"{name}.{p}"
            try:
                v = float(params[p])
            except (TypeError, ValueError):
                raise ModelFileError(f"{where}: {key} = {params[p]!r} is not a number") from None
            if not math.isfinite(v):
                raise ModelFileError(f"{where}: {key} = {v} must be finite")
            if key in units and str(units[key]) != unit:
                raise ModelFileError(f"{where}: {key} is given in {units[key]!r}; the file's unit "
                                     f"must be {unit!r} (SI)")
            if not lo <= v <= hi:
                raise ModelFileError(f"{where}: {key} = {v:.6g} {unit} is out of range "
                                     f"[{lo:.3g}, {hi:.3g}] {unit}")
            vals[p] = v
        out[str(name)] = vals
    return out


def model_to_dict(model: ModelFile) -> dict:
    """The YAML content of ``model`` (base parameters as the family writes them)."""
    fam = get_family(model.family)
    d: dict[str, Any] = {"family": model.family, **model.params.to_dict()}
    d["family"] = model.family
    units = fam.parameter_names()
    if model.family == "curling":   # the scalars' units too (HaselParameters.save_yaml's table)
        from hasel_model.parameters import PER_SUBSYSTEM, SCALARS

        units = {k: v[0] for k, v in {**PER_SUBSYSTEM, **SCALARS}.items()}
    elements = check_elements(model.family, model.elements, where="model to write")
    if elements:
        table = element_table(model.family)
        units.update({f"{e}.{p}": table[e][p][0] for e, ps in elements.items() for p in ps})
    d["units"] = units
    if elements:
        d[ELEMENTS_KEY] = elements
    return d


def write_model_file(path, model: ModelFile) -> Path:
    """Write ``model`` to ``path`` (folders made); returns the path."""
    import yaml

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    head = "".join(f"# {k}: {' '.join(str(model.meta[k]).split())}\n" for k in META_KEYS
                   if model.meta.get(k))
    p.write_text(head + yaml.safe_dump(model_to_dict(model), sort_keys=False, allow_unicode=True))
    return p


def is_model_mapping(data) -> bool:
    """True when a YAML mapping is a model/parameter file (not a mapping of initial guesses)."""
    return isinstance(data, Mapping) and any(k in data for k in ("family", "n", "parameters",
                                                                 ELEMENTS_KEY))


def model_from_dict(data: Mapping, family: str | None = None, require_elements=(),
                    where: str = "model") -> ModelFile:
    """Validate a model mapping (see the module docstring). ``family``: the family the reader
    expects (None: any); ``require_elements``: elements that must be present."""
    if not isinstance(data, Mapping):
        raise ModelFileError(f"{where}: a model file holds a mapping, got {type(data).__name__}")
    d = dict(data)
    if "parameters" in d and "n" not in d and "family" not in d:    # older nested form
        d = {**dict(d["parameters"]), **{k: v for k, v in d.items() if k != "parameters"}}
    fam = str(d.get("family", "curling"))
    if fam not in FAMILY_NAMES:
        raise ModelFileError(f"{where}: family {fam!r} is unknown; known families: "
                             f"{', '.join(FAMILY_NAMES)}")
    if family is not None and fam != family:
        raise ModelFileError(f"{where}: the file is family {fam!r}, this reader wants {family!r} "
                             f"(give --family {fam}, or a file of the {family} family)")
    units = d.get("units") or {}
    elements = check_elements(fam, d.pop(ELEMENTS_KEY, None) or {}, units, where)
    meta = {k: str(d.pop(k)) for k in META_KEYS if k in d}     # older files: keys, not comments
    d["units"] = {k: v for k, v in dict(units).items() if "." not in str(k)}
    missing = [e for e in require_elements if e not in elements]
    if missing:
        raise ModelFileError(f"{where}: element(s) {missing} are missing (the file has "
                             f"{sorted(elements) or 'none'})")
    try:
        params = get_family(fam).parameters.from_dict(d)
    except (HaselModelError, TypeError, ValueError) as exc:
        raise ModelFileError(f"{where}: base parameters of the {fam} family: {exc}") from exc
    return ModelFile(fam, params, elements, meta)


def read_model_file(path, family: str | None = None, require_elements=()) -> ModelFile:
    """Read and validate a model file (ModelFileError naming the file and the problem)."""
    import yaml

    p = Path(path)
    if not p.is_file():
        raise ModelFileError(f"model file {str(p)!r} does not exist")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ModelFileError(f"model file {str(p)!r} is not valid YAML: {exc}") from exc
    return model_from_dict(data, family, require_elements, where=f"model file {str(p)!r}")


__all__ = ["ModelFile", "ModelFileError", "read_model_file", "write_model_file", "model_from_dict",
           "model_to_dict", "check_elements", "element_table", "is_model_mapping"]
