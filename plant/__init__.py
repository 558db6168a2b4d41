"""The plant: the droop-controlled microgrid FMU and its steady-state reference."""

from .build import PlantBuildError, build_fmu
from .fmu import INPUTS, Plant, PlantError
from .steady_state import SteadyState, droop_sharing, steady_state

__all__ = ["INPUTS", "Plant", "PlantBuildError", "PlantError", "SteadyState", "build_fmu",
           "droop_sharing", "steady_state"]
