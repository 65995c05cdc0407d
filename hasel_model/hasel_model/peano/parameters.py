"""Parameters of a Peano-HASEL stack (SI units), validated, with YAML I/O.

A stack of ``n_pouches`` identical pouches, mechanically in series and
electrically in parallel, lifts a hanging load (Kellaris et al. 2019 geometry;
docs/model.md, "Families"). Every parameter is a scalar (one stack).
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import ParameterError
from ..parameters import read_parameter_file

#: name: (SI unit, lower bound, lower bound inclusive, description). Upper bounds are +inf.
PEANO_PARAMETERS = {
    "n_pouches": ("1", 1.0, True, "number of identical pouches in the stack"),
    "L_p": ("m", 0.0, False, "length of one pouch (film, along the load)"),
    "L_e": ("m", 0.0, False, "length of the electrodes of one pouch"),
    "w": ("m", 0.0, False, "pouch width"),
    "t": ("m", 0.0, False, "film thickness"),
    "eps_r": ("1", 1.0, True, "relative permittivity of film and liquid"),
    "eps0": ("F/m", 0.0, False, "vacuum permittivity"),
    "C_0": ("F", 0.0, False, "parasitic capacitance of the stack (unzipped electrodes, leads)"),
    "m": ("kg", 0.0, False, "moving mass (load + actuator)"),
    "g": ("m/s^2", 0.0, True, "gravity; 0 switches the load's weight off"),
    "k": ("N/m", 0.0, True, "linear stiffness of the films (spring on the contraction)"),
    "b": ("N*m*s", 0.0, True, "damping of the shape change: dissipated power b * alpha_dot^2"),
    "r": ("ohm", 0.0, False, "series resistance of the electrical circuit"),
    "k_lim": ("N/m", 0.0, False, "stiffness of the zipping limits (energy barriers)"),
}

#: the parameters of Yeh et al. 2022 / Kellaris et al. 2019 as reported by
#: MadhavL/PH-HASEL-Python (ETH Zurich SRL; 14 pouches of 9.86 mm = 138.0 mm with
#: 4.94 mm = 69.2 mm of electrode; k, b, r identified by them on one 5.5 kV pulse).
PUBLISHED_SOURCE = ("Kellaris et al., Extreme Mech. Lett. 2019 (geometry); Yeh et al. 2022 (PH model); "
                    "values of MadhavL/PH-HASEL-Python (ETH Zurich Soft Robotics Lab)")


@dataclasses.dataclass(frozen=True)
class PeanoParameters:
    """Validated parameters of one Peano-HASEL stack (attributes in SI units)."""

    values: Mapping[str, float]
    source: str = "custom"

    family = "peano"

    def __post_init__(self):
        if not isinstance(self.values, Mapping):
            raise ParameterError(f"parameters must be a mapping, got {type(self.values).__name__}")
        unknown = set(self.values) - set(PEANO_PARAMETERS)
        if unknown:
            raise ParameterError(f"unknown Peano parameter(s) {sorted(unknown)}; allowed: "
                                 f"{sorted(PEANO_PARAMETERS)}")
        vals = {}
        for name, (unit, lo, inc, doc) in PEANO_PARAMETERS.items():
            if name not in self.values:
                raise ParameterError(f"missing Peano parameter {name!r} ({doc}, {unit})")
            v = self.values[name]
            try:
                fv = float(v)
            except (TypeError, ValueError) as exc:
                raise ParameterError(f"parameter {name!r} must be a number in {unit}, got {v!r}") from exc
            if not math.isfinite(fv) or fv < lo or (fv == lo and not inc):
                rel = ">=" if inc else ">"
                raise ParameterError(f"parameter {name!r} = {fv!r} {unit} is out of range: "
                                     f"must be finite and {rel} {lo:g}")
            vals[name] = fv
        if vals["n_pouches"] != int(vals["n_pouches"]):
            raise ParameterError(f"n_pouches must be an integer, got {vals['n_pouches']!r}")
        if not vals["L_e"] < vals["L_p"]:
            raise ParameterError(f"geometry: the electrode must be shorter than the pouch "
                                 f"(L_e < L_p), got L_e={vals['L_e']}, L_p={vals['L_p']}")
        object.__setattr__(self, "values", vals)

    def __getattr__(self, name: str):
        values = object.__getattribute__(self, "values")
        if name in values:
            return values[name]
        raise AttributeError(name)

    @property
    def n(self) -> int:
        """Subsystems of the state: one stack (the pouches are identical)."""
        return 1

    @property
    def N(self) -> int:
        return int(self.values["n_pouches"])

    # ------------------------------------------------------------ constructors
    @classmethod
    def published(cls) -> PeanoParameters:
        """The published parameter set (data/peano_published.yaml)."""
        return cls.load_yaml(Path(__file__).resolve().parent.parent / "data" / "peano_published.yaml")

    def replace(self, **changes) -> PeanoParameters:
        vals = dict(self.values)
        for k, v in changes.items():
            if k not in PEANO_PARAMETERS:
                raise ParameterError(f"unknown Peano parameter {k!r}; allowed: {sorted(PEANO_PARAMETERS)}")
            vals[k] = v
        return PeanoParameters(values=vals, source="custom")

    def to_dict(self) -> dict:
        out: dict[str, Any] = {"family": "peano", "source": self.source}
        out.update({k: (int(v) if k == "n_pouches" else v) for k, v in self.values.items()})
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> PeanoParameters:
        if not isinstance(data, Mapping):
            raise ParameterError(f"parameters must be a mapping, got {type(data).__name__}")
        d = dict(data)
        fam = d.pop("family", "peano")
        if fam != "peano":
            raise ParameterError(f"a Peano parameter file must say family: peano, got {fam!r}")
        d.pop("units", None)
        source = str(d.pop("source", "custom"))
        return cls(values=d, source=source)

    def save_yaml(self, path) -> None:
        import yaml
        d = self.to_dict()
        d["units"] = {k: v[0] for k, v in PEANO_PARAMETERS.items()}
        Path(path).write_text(yaml.safe_dump(d, sort_keys=False))

    @classmethod
    def load_yaml(cls, path) -> PeanoParameters:
        data = read_parameter_file(path)
        return cls.from_dict(data)

    def allclose(self, other: PeanoParameters, rtol: float = 1e-12) -> bool:
        return all(math.isclose(self.values[k], other.values[k], rel_tol=rtol, abs_tol=0.0)
                   for k in PEANO_PARAMETERS)

    def __repr__(self) -> str:
        return f"PeanoParameters({self.source!r}, {self.values})"
