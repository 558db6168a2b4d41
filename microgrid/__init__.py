"""The microgrid's one description, below the controller and the plant.

:class:`Topology` lists the grid-forming units (:class:`FuelCell`,
:class:`Battery`, :class:`Diesel`), each one record of its MPC and plant data and
of its roles (:mod:`microgrid.roles`); :func:`paper` is the
paper's microgrid. The controller plans with it and the plant FMU is generated
from it (Gomez Anccas, Hans, Schulz, arXiv 2506.15192).
"""

from .checks import ParameterError, check_interval, check_number
from .roles import ROLES, Role
from .topology import PAPER_KEYS, Topology, paper
from .units import KINDS, Battery, Diesel, FuelCell, GridForming, Unit

__all__ = ["KINDS", "PAPER_KEYS", "ROLES", "Battery", "Diesel", "FuelCell", "GridForming",
           "ParameterError", "Role", "Topology", "Unit", "check_interval", "check_number",
           "paper"]
