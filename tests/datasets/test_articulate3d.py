"""The Articulate3D reader on small files written in the benchmark's layout."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from funart.datasets.articulate3d import read_articulate3d_scene
from funart.errors import InputError
from funart.eval import evaluate


def _grid(lo, hi, step=0.01):
    axes = [np.arange(a, b + 1e-9, step) for a, b in zip(lo, hi)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def _write_scan(folder, with_handle=True, artic_type="rotation"):
    from pxr import Sdf, Usd, UsdGeom

    folder.mkdir(parents=True, exist_ok=True)
    cabinet = _grid((0, 0, 0), (0.6, 0.5, 0.02))  # a slab standing for the carcass
    door = _grid((0, -0.02, 0.1), (0.4, -0.02, 0.5))
    handle = _grid((0.32, -0.06, 0.25), (0.36, -0.06, 0.35))
    curtain_handle = _grid((1.0, 1.0, 1.0), (1.04, 1.0, 1.1))
    scan = np.concatenate([cabinet, door, handle, curtain_handle, _grid((-1, -1, -0.5), (1.5, 1.5, -0.5), 0.05)])
    trimesh.PointCloud(scan).export(folder / "mesh_aligned_0.05.ply")

    stage = Usd.Stage.CreateNew(str(folder / "scan7.usda"))
    UsdGeom.Xform.Define(stage, "/Scene")

    def mesh(path, pts, movable=False, interactable=False):
        m = UsdGeom.Mesh.Define(stage, path)
        m.CreatePointsAttr([tuple(p) for p in pts])
        prim = m.GetPrim()
        prim.CreateAttribute("movable", Sdf.ValueTypeNames.Bool).Set(movable)
        prim.CreateAttribute("interactable", Sdf.ValueTypeNames.Bool).Set(interactable)

    mesh("/Scene/cabinet_1", cabinet)
    mesh("/Scene/cabinet_1/door_2", door, movable=True)
    mesh("/Scene/cabinet_1/door_2/handle_3", handle, interactable=with_handle)
    mesh("/Scene/curtain_4", curtain_handle, movable=True)
    mesh("/Scene/curtain_4/pull_5", curtain_handle, interactable=True)
    stage.GetRootLayer().Save()
    artic = {
        "data": {
            "articulations": [
                {"pid": 2, "type": artic_type, "axis": [0, 0, 2], "origin": [0.0, -0.02, 0.3]},
                {"pid": 4, "type": "translation", "axis": [1, 0, 0], "origin": [1, 1, 1]},
            ]
        }
    }
    (folder / "scan7_artic.json").write_text(json.dumps(artic))
    (folder / "scan7_parts.json").write_text(json.dumps({"data": {"parts": [{"pid": 2, "label": "door"}]}}))
    return scan


def test_reads_parts_interactables_and_void(tmp_path):
    _write_scan(tmp_path / "scan7")
    scene = read_articulate3d_scene(tmp_path / "scan7")
    assert [p.pid for p in scene.parts] == [2]  # the curtain is excluded
    door = scene.parts[0]
    assert door.cls == 1 and door.label == "door"
    np.testing.assert_allclose(door.axis, [0, 0, 1])
    labels = scene.gt_labels()
    assert set(np.unique(labels)) == {0, 1003}
    door_pts = scene.points[labels == 1003]
    assert door_pts[:, 1].max() < 0.0  # door and handle points only, no carcass
    inter = scene.points[scene.gt_interact() == 1003]
    assert len(inter) > 0 and np.all(inter[:, 1] < -0.04)  # the handle


def test_movable_without_interactable_is_dropped(tmp_path):
    _write_scan(tmp_path / "scan7", with_handle=False)
    assert read_articulate3d_scene(tmp_path / "scan7").parts == []


def test_perfect_prediction_scores_one(tmp_path):
    _write_scan(tmp_path / "scan7")
    scene = read_articulate3d_scene(tmp_path / "scan7")
    labels, inter = scene.gt_labels(), scene.gt_interact()
    ev = scene.eval_scene(
        pred_masks=(labels == 1003)[None],
        pred_scores=np.array([0.8]),
        pred_classes=np.array([1]),
        pred_origins=np.array([[0.0, -0.02, 0.9]]),
        pred_axes=np.array([[0.0, 0.0, -1.0]]),
        pred_interact_masks=(inter == 1003)[None],
    )
    report = evaluate([ev])
    assert report.segmentation["rotation"]["AP"] == pytest.approx(1.0)
    assert report.articulation["AP50 +origin+axis (standard)"]["rotation"] == pytest.approx(1.0)
    assert report.interactable["rotation"]["AP50"] == pytest.approx(1.0)


def test_bad_files_name_the_file(tmp_path):
    _write_scan(tmp_path / "scan7", artic_type="screw")
    with pytest.raises(InputError, match=r"scan7_artic.json.*type.*'screw'"):
        read_articulate3d_scene(tmp_path / "scan7")
    (tmp_path / "scan7" / "scan7_artic.json").write_text("{not json")
    with pytest.raises(InputError, match="scan7_artic.json: not valid JSON"):
        read_articulate3d_scene(tmp_path / "scan7")
    (tmp_path / "scan7" / "mesh_aligned_0.05.ply").unlink()
    with pytest.raises(InputError, match="scan mesh not found"):
        read_articulate3d_scene(tmp_path / "scan7")
