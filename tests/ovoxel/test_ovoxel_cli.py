"""The O-Voxel CLI: mesh -> O-Voxel -> mesh, and a whole map -> O-Voxels."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from _ovoxel_helpers import box_mesh

from funart.capture import CaptureConfig, capture_to_disk
from funart.capture.demo import box_room_scene
from funart.cli import main
from funart.ovoxel import read_ovoxel


def test_from_mesh_and_back(tmp_path):
    box_mesh((0.4, 0.3, 0.2), (1.0, 0.0, 0.1)).export(tmp_path / "box.ply")
    assert main(["ovoxel-from-mesh", str(tmp_path / "box.ply"), "--out", str(tmp_path / "box.npz"), "--resolution", "cpu64", "--quantize"]) == 0
    ov = read_ovoxel(tmp_path / "box.npz")
    assert ov.resolution == 64 and len(ov) > 0
    assert np.all(np.round(ov.vertices * 255) == ov.vertices * 255)  # stored as toolkit uint8
    assert main(["ovoxel-to-mesh", str(tmp_path / "box.npz"), "--out", str(tmp_path / "dc.ply")]) == 0
    dc = trimesh.load(tmp_path / "dc.ply", force="mesh")
    np.testing.assert_allclose(dc.bounds, [[0.8, -0.15, 0.0], [1.2, 0.15, 0.2]], atol=0.01)
    with pytest.raises(SystemExit):  # argparse rejects a missing input file
        main(["ovoxel-from-mesh", str(tmp_path / "missing.ply"), "--out", str(tmp_path / "x.npz")])
    assert main(["ovoxel-to-mesh", str(tmp_path / "box.npz"), "--out", str(tmp_path / "dc")]) == 2


def test_from_map(tmp_path):
    capture_to_disk(box_room_scene(1), tmp_path / "seq", CaptureConfig(frames=8, width=48, height=36, seed=1))
    assert main(["map", str(tmp_path / "seq"), "--out", str(tmp_path / "map"), "--voxel-size", "0.03", "--segmenter", "masks"]) == 0
    assert main(["ovoxel-from-map", str(tmp_path / "map"), "--out", str(tmp_path / "ov"), "--resolution", "32"]) == 0
    summary = json.loads((tmp_path / "ov" / "ovoxels.json").read_text())
    assert len(summary["objects"]) >= 1
    for o in summary["objects"]:
        ov = read_ovoxel(tmp_path / "ov" / o["file"])
        assert len(ov) == o["active_voxels"] > 0 and ov.resolution == 32
