"""The co-simulation engine: the closed loop of the MPC and the plant FMU, its run
folders and their policy (new, resume, restart, reuse), the run tables and their
schema. It returns results; the analyses above it read them."""
