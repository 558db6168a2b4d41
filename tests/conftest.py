"""Shared fixtures. The plant FMU is built from source once per test session."""

from __future__ import annotations

import pytest

from plant.build import build_fmu


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory):
    """A fresh build of the FMU from fmu/ (not the developer's cache)."""
    return build_fmu(tmp_path_factory.mktemp("fmu"), force=True)
