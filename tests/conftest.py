"""Fixtures for tests that span the device (C++) and the desktop (Python)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from hisc4d.paths import COMMON_DIR, REPO_ROOT, shared_data_dir

BIN = REPO_ROOT / "build" / "bin"


@pytest.fixture(scope="session")
def bin_dir() -> Path:
    if not BIN.is_dir():
        pytest.fail("build/bin is missing: run scripts/setup")
    return BIN


@pytest.fixture(scope="session")
def common_dir() -> Path:
    return COMMON_DIR


@pytest.fixture(scope="session")
def shared_data() -> Path:
    d = shared_data_dir()
    if not d.is_dir():
        pytest.fail(f"{d}: the shared real recordings are missing (set HISC_SHARED_DATA)")
    return d


@pytest.fixture(scope="session")
def sim_gym20() -> Path:
    """The 20 s simulated gym capture (seed 0) the tests share: $HISC4D_SIM_CAPTURE when set, else made once into
    the simulation cache and remade only when the simulator's code changes (hisc4d.sim.cache)."""
    given = os.environ.get("HISC4D_SIM_CAPTURE")
    if given:
        return Path(given)
    from hisc4d.sim.cache import simulated_capture

    return simulated_capture("gym", 20.0, 0)
