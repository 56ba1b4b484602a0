"""Fixtures for tests that span the device (C++) and the desktop (Python)."""

from __future__ import annotations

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
    """The simulated capture the tests share (hisc4d.sim.cache.shared_test_capture)."""
    from hisc4d.sim.cache import shared_test_capture

    return shared_test_capture()
