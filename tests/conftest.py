"""Shared fixtures. The plant FMU is built from source once per test session."""

from __future__ import annotations

import pytest

from plant.build import build_fmu


@pytest.fixture(scope="session")
def fmu_path(tmp_path_factory):
    """A fresh build of the FMU from fmu/ (not the developer's cache)."""
    return build_fmu(tmp_path_factory.mktemp("fmu"), force=True)


@pytest.fixture()
def base_inputs():
    """A plain operating point of the plant: FC and battery sharing 2 pu of load
    with 0.8 pu of PV (a fresh dict per test, so a test may change it)."""
    return dict(u_F=1.0, u_B=0.2, u_PV=1.0, chi_F=0.5, chi_B=0.5, w_PV=0.8, w_L=2.0,
                delta_F=True)


@pytest.fixture(scope="session")
def detailed_fmu(tmp_path_factory):
    """A fresh build of the detailed plant, DroopMicrogridEMT, from fmu/."""
    return build_fmu(tmp_path_factory.mktemp("fmu_emt"), force=True, model="DroopMicrogridEMT")
