"""The microgrid's one description, below the controller and the plant.

:class:`Topology` lists the grid-forming units (:class:`FuelCell`,
:class:`Battery`), each one record of its MPC and plant data; :func:`paper` is the
paper's microgrid. The controller plans with it and the plant FMU is generated
from it (Gomez Anccas, Hans, Schulz, arXiv 2506.15192).
"""

from .checks import ParameterError, check_interval, check_number
from .topology import PAPER_KEYS, Topology, paper
from .units import KINDS, Battery, FuelCell, GridForming, Unit

__all__ = ["KINDS", "PAPER_KEYS", "Battery", "FuelCell", "GridForming", "ParameterError",
           "Topology", "Unit", "check_interval", "check_number", "paper"]
