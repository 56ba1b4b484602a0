"""Shared fixtures of the desktop tests: the real recordings in shared/data."""

from __future__ import annotations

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
    """The simulated capture the tests share (hisc4d.sim.cache.shared_test_capture)."""
    from hisc4d.sim.cache import shared_test_capture

    return shared_test_capture()
