"""What the tests know of the project's layout, read from pyproject.toml: the
packages are the import-linter contracts' root packages, so a new package is
named in one place."""

from __future__ import annotations

import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PACKAGES: tuple[str, ...] = tuple(tomllib.loads((REPO / "pyproject.toml").read_text())[
    "tool"]["importlinter"]["root_packages"])
