"""Fixtures of the O-Voxel tests."""

from __future__ import annotations

import numpy as np
import pytest
from _ovoxel_helpers import make_two_part_object

from funart.scene import ArticulatedObject


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


@pytest.fixture
def two_part_object() -> ArticulatedObject:
    return make_two_part_object()
