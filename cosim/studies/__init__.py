"""Experiments built from runs: one closed-loop run with its analyses, the
reference study, campaigns over many windows, and the ramp and sensitivity
sweeps of the plant."""
