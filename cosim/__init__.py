"""Co-simulation of the MPC and the plant FMU, in layers (``pyproject.toml``'s
import-linter contracts): errors, the experiment configuration, the engine, the
analyses, the studies, and the CLI on top."""
