"""One small virtual capture shared by the layout tests, stored in FunArt's layout and mapped once."""

from __future__ import annotations

import pytest

from layout_helpers import reconstruct

from funart.capture import CaptureConfig, capture_to_disk
from funart.capture.demo import box_room_scene
from funart.datasets.rgbd import read_sequence


@pytest.fixture(scope="session")
def native(tmp_path_factory):
    """(folder, the native sequence read back, its reconstruction)."""
    root = tmp_path_factory.mktemp("layouts")
    capture_to_disk(box_room_scene(3), root / "native", CaptureConfig(frames=14, width=80, height=60, seed=0))
    seq = read_sequence(root / "native")
    return root, seq, reconstruct(seq)
