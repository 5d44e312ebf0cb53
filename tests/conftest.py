"""Shared test fixtures: where the read-only CMU walking data lives."""

from __future__ import annotations

from pathlib import Path

import pytest

# Read-only input beside the project (never copied into it); see ../shared/data/cmu/README.md.
CMU_DIR = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "cmu"


def require_cmu() -> Path:
    """The CMU data folder, or skip the calling test with the reason."""
    if not (CMU_DIR / "trials.csv").is_file():
        pytest.skip(f"CMU mocap data not found at {CMU_DIR.resolve()} (read-only input, not shipped with pftrack)")
    return CMU_DIR


@pytest.fixture(scope="session")
def cmu_dir() -> Path:
    """Path of the CMU ASF/AMC data; skips when absent."""
    return require_cmu()
