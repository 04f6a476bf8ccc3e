"""The geometric rules (funart.model.rules) find doors, drawers and handles of procedural cabinets."""

from __future__ import annotations

import numpy as np
import pytest

from funart.baselines import oracle_prediction
from funart.errors import ConfigError
from funart.eval import evaluate
from funart.eval.convert import gt_object_ovoxel, object_eval_scene
from funart.geometry import make_transform, rotation_about_axis
from funart.model.rules import GeometricConfig, predict_geometric
from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel, transfer_labels
from funart.procgen import generate_object


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


@pytest.fixture(scope="module")
def cabinet():
    obj = generate_object("base_cabinet", 0)  # two handle-less doors under a drawer with a bar handle
    ov = gt_object_ovoxel(obj, 64)
    return obj, ov, transfer_labels(ov, obj, 2 * ov.voxel_size_m)


def _masks(pred, n):
    out = {}
    for part in pred.parts:
        m = np.zeros(n, bool)
        m[part.grounding.mask] = True
        out[part.name] = m
    return out


def _check_cabinet(obj, ov, labels, pred, R_world_obj=np.eye(3)):
    masks = _masks(pred, len(ov))
    gt = {p.name: labels.part == i + 1 for i, p in enumerate(obj.parts)}
    for gname, gmask in gt.items():
        best = max(masks, key=lambda k: _iou(masks[k], gmask))
        # drawer boxes share cells with the carcass boards around them at R = 64
        assert _iou(masks[best], gmask) > (0.8 if gname.startswith("door") else 0.6), (gname, best)
        part, gpart = pred.part(best), obj.part(gname)
        assert part.kind == gpart.kind
        axis = R_world_obj @ np.array(part.joint.axis)
        np.testing.assert_allclose(axis, R_world_obj @ np.array(gpart.joint.axis), atol=1e-9)  # opening direction too
        dist = np.linalg.norm(np.cross(np.array(part.joint.origin) - gpart.joint.origin_array, gpart.joint.axis_array))
        assert gpart.kind == "prismatic" or dist < 0.05, (gname, dist)
    drawer = pred.part(max(masks, key=lambda k: _iou(masks[k], gt["drawer0"])))
    (fie,) = drawer.fies
    handle = labels.fie == labels.fie_names.index("drawer0_handle")
    fm = np.zeros(len(ov), bool)
    fm[fie.grounding.mask] = True
    assert _iou(fm, handle) > 0.5
    assert fie.scores.predictor > 0 and drawer.scores.predictor > max(p.scores.predictor for p in pred.parts if p.fies == [])


def test_finds_doors_drawer_and_handle(cabinet):
    obj, ov, labels = cabinet
    pred = predict_geometric(ov, obj.name, obj.category, obj.T_world_obj)
    assert pred.extras["prediction"]["front"] == "-y" and len(pred.parts) == 3
    _check_cabinet(obj, ov, labels, pred)
    report = evaluate([object_eval_scene(obj, ov, pred, labels=labels)])
    assert report.segmentation["mean"]["AP50"] == pytest.approx(1.0)
    assert report.articulation["AP50 +origin+axis (standard)"]["mean"] == pytest.approx(1.0)
    assert report.interactable["translation"]["AP50"] == pytest.approx(1.0)


def test_world_frame_input_finds_the_turned_front(cabinet):
    """A reconstructed-style input: the O-Voxel in the world, the cabinet turned to face +x."""
    obj, _, _ = cabinet
    T_world_obj = make_transform(rotation_about_axis((0, 0, 1), np.pi / 2), (2.0, 1.0, 0.0))
    placed = generate_object("base_cabinet", 0)
    placed.T_world_obj = T_world_obj
    ov = mesh_to_ovoxel(placed.mesh_at().apply_transform(T_world_obj), config=MeshToOVoxelConfig(resolution=64))
    labels = transfer_labels(ov, placed, 2 * ov.voxel_size_m, T_frame_obj=T_world_obj)
    T_pred = make_transform(translation=(2.0, 1.0, 0.0))  # world-aligned predicted frame
    pred = predict_geometric(ov, "obj0", "object", T_pred, T_frame_obj=T_pred)
    assert pred.extras["prediction"]["front"] == "+x"
    # joints compared in the world: rotate the predicted ones by the predicted frame, GT ones by T_world_obj
    masks = _masks(pred, len(ov))
    for i, gpart in enumerate(placed.parts):
        best = max(masks, key=lambda k: _iou(masks[k], labels.part == i + 1))
        assert _iou(masks[best], labels.part == i + 1) > (0.8 if gpart.name.startswith("door") else 0.6)
        np.testing.assert_allclose(pred.part(best).joint.axis, T_world_obj[:3, :3] @ gpart.joint.axis_array, atol=1e-9)


def test_oracle_and_degenerate_inputs(cabinet):
    obj, ov, labels = cabinet
    report = evaluate([object_eval_scene(obj, ov, oracle_prediction(obj, ov, labels), labels=labels)])
    assert report.segmentation["mean"]["AP"] == pytest.approx(1.0)
    tiny = mesh_to_ovoxel(generate_object("light_switch", 0).mesh_at(), config=MeshToOVoxelConfig(resolution=2))
    empty = predict_geometric(tiny, "sw", "light_switch")
    assert empty.parts == [] and empty.extras["prediction"]["status"] == "empty"
    with pytest.raises(ConfigError, match="faces"):
        GeometricConfig(faces=("+z",))
