"""Shared fixtures for the VGGT plugin tests (all data lives in tests/data/vggt)."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[2] / "data" / "vggt"


@pytest.fixture(scope="session")
def data_dir() -> Path:
    return DATA
