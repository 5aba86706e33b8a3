"""Shared fixtures: the real data folder in ../shared/data (present in CI); hypothesis derandomized in CI.

In CI (CI=true) property tests draw the same examples every run, so a run cannot fail on luck; on a developer's
machine they draw new ones each run, which is where new failures are found (and then pinned with @example)."""

import os
from pathlib import Path

import pytest
from hypothesis import settings

settings.register_profile("ci", derandomize=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """../shared/data; tests that need it skip with a reason only where it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data folder not found at {SHARED_DATA}")
    return SHARED_DATA
