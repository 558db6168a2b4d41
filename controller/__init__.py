"""Operation control: Problem 1 (robust minmax MPC with fixed or adaptive droop gains)."""

from .decision import Decision
from .mpc import MinmaxMPC
from .parameters import MicrogridParameters, ParameterError, SolverSettings
from .problem import Problem1

__all__ = ["Decision", "MicrogridParameters", "MinmaxMPC", "ParameterError", "Problem1",
           "SolverSettings"]
