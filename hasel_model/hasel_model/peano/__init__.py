"""The Peano-HASEL family: a stack of N identical pouches lifting a load
(Kellaris et al. 2019 geometry, canonical port-Hamiltonian form; docs/model.md,
"Families")."""
from .equilibrium import PeanoEquilibrium, PeanoEquilibriumSolver
from .fast import PeanoFastSimulator, PeanoRun
from .geometry import PeanoGeometry
from .model import PeanoModel
from .parameters import PEANO_PARAMETERS, PeanoParameters

__all__ = ["PeanoParameters", "PEANO_PARAMETERS", "PeanoGeometry", "PeanoModel",
           "PeanoFastSimulator", "PeanoRun", "PeanoEquilibriumSolver", "PeanoEquilibrium"]
