"""The plant: the droop-controlled microgrid FMU, the protocol the master steps
it through, and its steady-state reference."""

from .build import PlantBuildError, build_fmu
from .fmu import INPUTS, FMUFactory, FMUPlant
from .protocol import Plant, PlantError, PlantFactory
from .steady_state import SteadyState, droop_sharing, steady_state

__all__ = ["INPUTS", "FMUFactory", "FMUPlant", "Plant", "PlantBuildError", "PlantError",
           "PlantFactory", "SteadyState", "build_fmu", "droop_sharing", "steady_state"]
