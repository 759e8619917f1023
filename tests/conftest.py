"""Shared fixtures: the real Leap recordings and a DIRECT physics client that always disconnects."""
from __future__ import annotations

from pathlib import Path

import pytest

RECORDINGS_DIR = Path(__file__).resolve().parents[2] / "shared" / "leap-recordings"
RECORDINGS = sorted(RECORDINGS_DIR.glob("*.json*")) if RECORDINGS_DIR.is_dir() else []


def pytest_collection_modifyitems(items):
    """Tests that start a Dask cluster or a browser are slow too (so ``-m "not slow"`` skips them); a
    test that takes the ``browser`` fixture is marked ``browser``."""
    for item in items:
        if "browser" in getattr(item, "fixturenames", ()) and not item.get_closest_marker("browser"):
            item.add_marker(pytest.mark.browser)
        if item.get_closest_marker("dask") or item.get_closest_marker("browser"):
            item.add_marker(pytest.mark.slow)


def recording(name: str) -> Path:
    """Path of one shared recording; skips the test when the folder is absent."""
    path = RECORDINGS_DIR / name
    if not path.exists():
        pytest.skip(f"shared recording {name} not found in {RECORDINGS_DIR}")
    return path


@pytest.fixture
def recordings() -> list[Path]:
    if not RECORDINGS:
        pytest.skip(f"no shared recordings in {RECORDINGS_DIR}")
    return RECORDINGS


@pytest.fixture
def sim():
    from vgrasp.sim import Sim

    s = Sim()
    try:
        yield s
    finally:
        s.close()
