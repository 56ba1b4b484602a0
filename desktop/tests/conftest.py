"""Shared fixtures of the desktop tests: the real recordings in shared/data."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from hisc4d.paths import COMMON_DIR, shared_data_dir


@pytest.fixture(scope="session")
def shared_data() -> Path:
    d = shared_data_dir()
    if not d.is_dir():
        pytest.fail(f"{d}: the shared real recordings are missing (set HISC_SHARED_DATA)")
    return d


@pytest.fixture(scope="session")
def ouster_dir(shared_data) -> Path:
    return shared_data / "ouster"


@pytest.fixture(scope="session")
def common_dir() -> Path:
    return COMMON_DIR


@pytest.fixture(scope="session")
def sim_gym20() -> Path:
    """The 20 s simulated gym capture (seed 0) the tests share: $HISC4D_SIM_CAPTURE when set, else made once into
    the simulation cache and remade only when the simulator's code changes (hisc4d.sim.cache)."""
    given = os.environ.get("HISC4D_SIM_CAPTURE")
    if given:
        return Path(given)
    from hisc4d.sim.cache import simulated_capture

    return simulated_capture("gym", 20.0, 0)
