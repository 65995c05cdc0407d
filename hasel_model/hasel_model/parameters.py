"""Model parameters of the curling HASEL, in SI units, validated, with YAML I/O.

Every per-subsystem parameter is an array of length ``n`` (scalars given by the
user are broadcast), so identical and differing subsystems are both allowed.
The table of the paper (Cisneros et al., IFAC 2024, Table 1) is reproduced in
:data:`PAPER_TABLE`; how its odd units are read is documented in
``docs/model.md``.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ParameterError

#: (symbol, SI unit, lower bound, lower bound inclusive, description)
#: Upper bounds are +inf for all parameters.
PER_SUBSYSTEM = {
    "L_p": ("m", 0.0, False, "rest length of the top film"),
    "L_v": ("m", 0.0, False, "length of the bottom film"),
    "L_e": ("m", 0.0, False, "length of the electrodes (chamber)"),
    "X_h": ("m", 0.0, False, "chamber height"),
    "w": ("m", 0.0, False, "actuator width"),
    "t": ("m", 0.0, False, "film thickness"),
    "eps_r": ("1", 1.0, True, "relative permittivity of the liquid/film"),
    "R": ("ohm", 0.0, False, "resistance R_i of the electrical circuit"),
    "r_L": ("ohm", 0.0, False, "resistance r_L in series with the drift inductor"),
    "L": ("H", 0.0, False, "drift inductance (the table's 'F' read as henry)"),
    "K": ("N/m", 0.0, False, "linear spring constant of the top film"),
    "K_b": ("N*m/rad", 0.0, False, "torsional spring constant of the bottom film"),
    "b": ("N*m*s/rad", 0.0, False, "rotational damping (the table's 'kgs')"),
    "gamma1": ("1", 0.0, False, "input gain amplitude, ga = gamma1*cos(gamma2*theta)"),
    "gamma2": ("1/rad", 0.0, False, "input gain angular rate"),
    "m": ("kg", 0.0, False, "mass of one link (subsystem)"),
}
SCALARS = {
    "eps0": ("F/m", 0.0, False, "vacuum permittivity"),
    "g": ("m/s^2", 0.0, True, "gravity; 0 switches gravity off"),
}

#: Table 1 of the paper, SI. ``m`` there is the actuator's mass (0.047 kg),
#: shared equally by the n links.
PAPER_TABLE = {
    "L_p": 0.015, "L_v": 0.015, "L_e": 0.015, "X_h": 0.002,
    "m_total": 0.047, "eps_r": 2.2, "eps0": 8.854e-12, "w": 0.05, "t": 18e-6,
    "R": 10.0, "r_L": 20.0, "L": 150.0, "K": 400.0, "K_b": 0.202,
    "b": 0.0199, "gamma1": 104.33, "gamma2": 7.67, "g": 9.81,
}

#: Selectable readings of the table's input scaling (see docs/model.md).
#: ``gamma1_scale`` multiplies the table's gamma1.
READINGS: dict[str, dict[str, Any]] = {
    "table_literal": {"gamma1_scale": 1.0,
                      "doc": "gamma1 = 104.33 with U in volts: 2 cm needs ~90 V"},
    "gamma1_percent": {"gamma1_scale": 0.01,
                       "doc": "gamma1 read as a percentage (1.0433) with U in volts: "
                              "2 cm needs ~9 kV, within the 10 kV amplifier range"},
}
DEFAULT_READING = "gamma1_percent"


def _as_array(name: str, value: Any, n: int) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"parameter {name!r} must be a number or a list of {n} numbers, "
                             f"got {value!r}") from exc
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ParameterError(f"parameter {name!r} must be a scalar or have length n={n}, "
                             f"got shape {arr.shape}")
    return arr


def _check_range(name: str, arr: np.ndarray, lower: float, inclusive: bool, unit: str) -> None:
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"parameter {name!r} must be finite, got {arr.tolist()}")
    bad = arr < lower if inclusive else arr <= lower
    if np.any(bad):
        op = ">=" if inclusive else ">"
        raise ParameterError(f"parameter {name!r} = {arr.tolist()} {unit} is out of range: "
                             f"allowed {name} {op} {lower:g} {unit}")



def read_parameter_file(path):
    """The YAML content of a parameter file; ParameterError when it is missing or not YAML
    (one reader for every family's ``load_yaml`` and :func:`hasel_model.families.load_parameters`)."""
    import yaml

    p = Path(path)
    if not p.is_file():
        raise ParameterError(f"parameter file {str(p)!r} does not exist")
    try:
        return yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ParameterError(f"parameter file {str(p)!r} is not valid YAML: {exc}") from exc

@dataclasses.dataclass(frozen=True, eq=False)
class HaselParameters:
    """Validated parameters of an n-subsystem curling HASEL (SI units).

    Construct with :meth:`from_table`, :meth:`default`, :meth:`from_dict` or
    :meth:`load_yaml`; derive variants with :meth:`replace`.
    """

    n: int
    values: Mapping[str, np.ndarray]
    eps0: float
    g: float
    reading: str = "custom"

    #: the actuator family these parameters describe (hasel_model.families)
    family = "curling"

    def __post_init__(self):
        if not isinstance(self.n, (int, np.integer)) or isinstance(self.n, bool) or self.n < 1:
            raise ParameterError(f"n (number of subsystems) must be an integer >= 1, got {self.n!r}")
        vals = {}
        for name, (unit, lo, inc, _doc) in PER_SUBSYSTEM.items():
            if name not in self.values:
                raise ParameterError(f"missing parameter {name!r} ({PER_SUBSYSTEM[name][3]}, {unit})")
            arr = _as_array(name, self.values[name], int(self.n))
            _check_range(name, arr, lo, inc, unit)
            arr.setflags(write=False)
            vals[name] = arr
        unknown = set(self.values) - set(PER_SUBSYSTEM)
        if unknown:
            raise ParameterError(f"unknown parameter(s) {sorted(unknown)}; allowed: "
                                 f"{sorted(PER_SUBSYSTEM) + sorted(SCALARS)}")
        for name in SCALARS:
            v = getattr(self, name)
            unit, lo, inc, _ = SCALARS[name]
            try:
                fv = float(v)
            except (TypeError, ValueError) as exc:
                raise ParameterError(f"parameter {name!r} must be a number, got {v!r}") from exc
            _check_range(name, np.array([fv]), lo, inc, unit)
            object.__setattr__(self, name, fv)
        if np.any(vals["L_p"] < vals["L_v"]):
            raise ParameterError("geometry: the top film must not be shorter than the bottom film "
                                 f"(L_p >= L_v), got L_p={vals['L_p'].tolist()}, L_v={vals['L_v'].tolist()}")
        object.__setattr__(self, "n", int(self.n))
        object.__setattr__(self, "values", vals)

    # ------------------------------------------------------------------ access
    def __getattr__(self, name: str):
        # only called when normal lookup fails: expose per-subsystem arrays
        values = object.__getattribute__(self, "values")
        if name in values:
            return values[name]
        raise AttributeError(name)

    @property
    def link_length(self) -> np.ndarray:
        """Length of each link, L_v + L_e (m); the lever arm of eq. (h)."""
        return self.values["L_v"] + self.values["L_e"]

    @property
    def inertia(self) -> np.ndarray:
        """Diagonal of M: each link a uniform rod about its base, m*l^2/3 (kg*m^2)."""
        return self.values["m"] * self.link_length ** 2 / 3.0

    @property
    def gravity_weights(self) -> np.ndarray:
        """c_k = g l_k (m_k / 2 + sum_{i>k} m_i) of H_g = sum_k c_k (1 - cos phi_k), J:
        link k's centre of mass and every link beyond it rise with phi_k (docs/model.md)."""
        m = self.values["m"]
        beyond = np.concatenate([np.cumsum(m[::-1])[::-1][1:], [0.0]])
        return self.g * self.link_length * (0.5 * m + beyond)

    # ---------------------------------------------------------- constructors
    @classmethod
    def from_table(cls, n: int = 4, reading: str = DEFAULT_READING, **overrides) -> HaselParameters:
        """The paper's Table 1 for ``n`` identical subsystems under a named reading.

        Parameters
        ----------
        n : int
            Number of subsystems (the paper uses 4).
        reading : str
            One of :data:`READINGS`.
        **overrides
            Any parameter, replacing the table's value (scalar or length-n).
        """
        if reading not in READINGS:
            raise ParameterError(f"unknown reading {reading!r}; allowed: {sorted(READINGS)}")
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
            raise ParameterError(f"n (number of subsystems) must be an integer >= 1, got {n!r}")
        t = dict(PAPER_TABLE)
        vals: dict[str, Any] = {k: t[k] for k in PER_SUBSYSTEM if k in t}
        vals["m"] = t["m_total"] / n
        vals["gamma1"] = t["gamma1"] * READINGS[reading]["gamma1_scale"]
        scal = {"eps0": t["eps0"], "g": t["g"]}
        for k, v in overrides.items():
            if k in SCALARS:
                scal[k] = v
            else:
                vals[k] = v
        return cls(n=n, values=vals, reading=reading, **scal)

    @classmethod
    def default(cls, n: int = 4) -> HaselParameters:
        """The project's chosen reading of the paper's table (see docs/model.md)."""
        return cls.from_table(n=n, reading=DEFAULT_READING)

    def replace(self, **changes) -> HaselParameters:
        """A copy with some parameters changed (validated again)."""
        vals = dict(self.values)
        scal = {"eps0": self.eps0, "g": self.g}
        n = changes.pop("n", self.n)
        for k, v in changes.items():
            if k in SCALARS:
                scal[k] = v
            elif k in PER_SUBSYSTEM:
                vals[k] = v
            else:
                raise ParameterError(f"unknown parameter {k!r}; allowed: "
                                     f"{sorted(PER_SUBSYSTEM) + sorted(SCALARS)}")
        if n != self.n:
            vals = {k: (v if np.ndim(v) == 0 else np.full(n, np.asarray(v).ravel()[0]))
                    for k, v in vals.items()}
        return HaselParameters(n=n, values=vals, reading="custom", **scal)

    # ------------------------------------------------------------- dict/YAML
    def to_dict(self) -> dict:
        """Plain-data form: scalars where all subsystems agree, lists otherwise."""
        out: dict[str, Any] = {"n": self.n, "reading": self.reading}
        for k, arr in self.values.items():
            out[k] = float(arr[0]) if np.all(arr == arr[0]) else [float(v) for v in arr]
        out["eps0"] = self.eps0
        out["g"] = self.g
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> HaselParameters:
        """Inverse of :meth:`to_dict`. Unknown keys raise :class:`ParameterError`."""
        if not isinstance(data, Mapping):
            raise ParameterError(f"parameters must be a mapping, got {type(data).__name__}")
        d = dict(data)
        d.pop("units", None)
        family = d.pop("family", "curling")
        if family != "curling":
            raise ParameterError(f"HaselParameters hold the curling family; this file is "
                                 f"family: {family!r} (read it with hasel_model.load_parameters)")
        n = d.pop("n", None)
        if n is None:
            raise ParameterError("parameter file lacks 'n' (number of subsystems)")
        reading = d.pop("reading", "custom")
        scal = {k: d.pop(k) for k in list(d) if k in SCALARS}
        missing = set(SCALARS) - set(scal)
        if missing:
            raise ParameterError(f"missing parameter(s) {sorted(missing)}")
        return cls(n=n, values=d, reading=str(reading), **scal)

    def save_yaml(self, path) -> None:
        """Write the parameters to a YAML file (SI units, listed under ``units``)."""
        import yaml

        d = {"family": "curling", **self.to_dict()}
        d["units"] = {k: v[0] for k, v in PER_SUBSYSTEM.items()}
        d["units"].update({k: v[0] for k, v in SCALARS.items()})
        Path(path).write_text(yaml.safe_dump(d, sort_keys=False))

    @classmethod
    def load_yaml(cls, path) -> HaselParameters:
        """Read parameters written by :meth:`save_yaml` (or by hasel-identify)."""
        data = read_parameter_file(path)
        if isinstance(data, Mapping) and "parameters" in data and "n" not in data:
            data = data["parameters"]
        return cls.from_dict(data)

    def __repr__(self) -> str:
        return f"HaselParameters(n={self.n}, reading={self.reading!r})"

    def allclose(self, other: HaselParameters, rtol: float = 1e-12) -> bool:
        """True when both parameter sets agree to ``rtol``."""
        return (self.n == other.n and math.isclose(self.eps0, other.eps0, rel_tol=rtol)
                and math.isclose(self.g, other.g, rel_tol=rtol)
                and all(np.allclose(self.values[k], other.values[k], rtol=rtol, atol=0)
                        for k in PER_SUBSYSTEM))
