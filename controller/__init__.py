"""Operation control: Problem 1 (robust minmax MPC with fixed or adaptive droop gains)."""

from .mpc import Decision, MinmaxMPC
from .parameters import MicrogridParameters, ParameterError, SolverSettings
from .problem import Problem1
from .topology import Battery, FuelCell, Topology

__all__ = ["Battery", "Decision", "FuelCell", "MicrogridParameters", "MinmaxMPC",
           "ParameterError", "Problem1", "SolverSettings", "Topology"]
