"""Actuator families: one interface over the curling chain and the Peano stack.

A parameter file chooses its family with ``family: curling | peano``; a file
without the key is curling (every parameter file written before families
existed). Downstream code works on either family through :data:`FAMILIES`:

>>> params = load_parameters("my_actuator.yaml")
>>> fam = family_of(params)
>>> model = make_model(params)                       # HaselModel or PeanoModel
>>> run = fam.fast_simulator(params).simulate(t_s, voltage)   # run.tip_m, m
>>> eq = fam.equilibria(model).at_voltage(5000.0)    # eq.tip_m, quasi-static

Every family provides: its parameter class and the table of its parameter names
(unit, lower bound, description); the model (Hamiltonian, analytic gradient, J, R,
g, extensions by the shared :class:`hasel_model.extensions.ModelElement` contract);
the compiled fast simulator (``simulate(t_s, voltage, x0=, d_u=, d_a=)`` -> a run
whose ``tip_m`` is the measured output in m; ``advance``; the kernel's element
slots); the equilibrium solver (``at_voltage``, ``for_tip``).
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .errors import ParameterError


@dataclass(frozen=True)
class Family:
    """What downstream code needs of an actuator family."""

    name: str
    parameters: type[Any]         # the parameter class (from_dict, load_yaml, to_dict)
    parameter_table: Mapping      # name -> (unit, lower bound, inclusive, description)
    model: type                   # model(params, extensions=())
    fast: type                    # fast simulator(params, elements=None)
    equilibrium: type             # equilibrium solver(model)
    output: str                   # what tip_m measures

    def parameter_names(self) -> dict:
        """``{name: unit}`` of the family's parameters."""
        return {k: v[0] for k, v in self.parameter_table.items()}

    def make_model(self, params, extensions=()):
        return self.model(params, extensions)

    def fast_simulator(self, params, elements=None):
        return self.fast(params, elements)

    def equilibria(self, model):
        return self.equilibrium(model)


def _curling() -> Family:
    from .equilibrium import EquilibriumSolver
    from .fast import FastSimulator
    from .model import HaselModel
    from .parameters import PER_SUBSYSTEM, SCALARS, HaselParameters
    return Family("curling", HaselParameters, {**PER_SUBSYSTEM, **SCALARS}, HaselModel,
                  FastSimulator, EquilibriumSolver, "tip position h (horizontal), m")


def _peano() -> Family:
    from .peano import (
        PEANO_PARAMETERS,
        PeanoEquilibriumSolver,
        PeanoFastSimulator,
        PeanoModel,
        PeanoParameters,
    )
    return Family("peano", PeanoParameters, PEANO_PARAMETERS, PeanoModel, PeanoFastSimulator,
                  PeanoEquilibriumSolver, "displacement of the load from the loaded rest, m")


_BUILDERS = {"curling": _curling, "peano": _peano}
FAMILY_NAMES = tuple(_BUILDERS)
_CACHE: dict = {}


def get_family(name: str) -> Family:
    """The family called ``name`` (``"curling"`` or ``"peano"``)."""
    if name not in _BUILDERS:
        raise ParameterError(f"unknown actuator family {name!r}; known: {list(FAMILY_NAMES)}")
    if name not in _CACHE:
        _CACHE[name] = _BUILDERS[name]()
    return _CACHE[name]


def family_of(obj) -> Family:
    """The family of a parameter set or a model."""
    params = getattr(obj, "params", obj)
    return get_family(getattr(params, "family", "curling"))


def parameters_from_dict(data: Mapping[str, Any]):
    """Parameters of the family the mapping names (default curling)."""
    if not isinstance(data, Mapping):
        raise ParameterError(f"parameters must be a mapping, got {type(data).__name__}")
    return get_family(str(data.get("family", "curling"))).parameters.from_dict(data)


def load_parameters(path):
    """Read a parameter file of either family (``family:`` key, default curling)."""
    from .parameters import read_parameter_file

    data = read_parameter_file(path)
    if isinstance(data, Mapping) and "parameters" in data and "n" not in data \
            and "family" not in data:
        data = data["parameters"]
    return get_family(str(data.get("family", "curling")) if isinstance(data, Mapping)
                      else "curling").parameters.load_yaml(path)


def make_model(params, extensions=()):
    """The model of the family of ``params``."""
    return family_of(params).make_model(params, extensions)
