"""Shared fixtures: the real trajectories in ../shared and hypothesis settings."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

settings.register_profile("egocp", deadline=None, max_examples=200,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("egocp")

REAL_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "real"


@pytest.fixture
def real_data() -> Path:
    """Folder of the real TUM/KITTI files; skips where the shared folder is absent."""
    if not (REAL_DATA / "tum_fr1_xyz_groundtruth.txt").is_file():
        pytest.skip(f"real trajectories not found at {REAL_DATA} (only in the project workspace)")
    return REAL_DATA


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
