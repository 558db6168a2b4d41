"""Co-simulation: the master algorithm coupling the MPC and the plant FMU."""
