"""Ground truth + predictions -> EvalScene, on a hand-made cabinet (door with a handle, drawer)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from funart.errors import InputError
from funart.eval import ROTATION, TRANSLATION, evaluate
from funart.eval.convert import (
    ReconObject,
    gt_object_ovoxel,
    lift_to_points,
    object_eval_scene,
    scene_eval_scene,
)
from funart.geometry import make_transform, rotation_about_axis, transform_points
from funart.ovoxel import transfer_labels
from funart.scene import ArticulatedObject, FunctionalElement, Grounding, Joint, Part, Room, SceneGraph, Scores
from _helpers import box_between

R = 32


def _cabinet(name: str = "cab") -> ArticulatedObject:
    """0.6 x 0.5 x 0.8 m body; a door (left hinge, bar handle) below a drawer (bar handle); a fixed plinth."""
    body = box_between((-0.3, -0.25, 0.0), (0.3, 0.25, 0.8))
    door = trimesh.util.concatenate([box_between((-0.29, -0.28, 0.02), (0.29, -0.25, 0.55)), box_between((0.18, -0.32, 0.2), (0.22, -0.28, 0.4))])
    drawer = trimesh.util.concatenate([box_between((-0.29, -0.28, 0.57), (0.29, -0.25, 0.78)), box_between((-0.1, -0.32, 0.66), (0.1, -0.28, 0.7))])
    plinth = box_between((-0.3, -0.3, -0.0), (0.3, -0.28, 0.02))
    parts = [
        Part("door0", "door", Joint("revolute", (0, 0, -1), (-0.29, -0.265, 0.3), 0.0, 1.6), mesh=door,
             fies=[FunctionalElement("door0_handle", "handle", face_indices=np.arange(12, 24))]),
        Part("drawer0", "drawer", Joint("prismatic", (0, -1, 0), (0.0, -0.265, 0.67), 0.0, 0.35), mesh=drawer,
             fies=[FunctionalElement("drawer0_handle", "handle", face_indices=np.arange(12, 24))]),
        Part("plinth", "other", Joint("fixed"), mesh=plinth),
    ]
    return ArticulatedObject(name, "cabinet", base_mesh=body, parts=parts)


@pytest.fixture(scope="module")
def cabinet():
    obj = _cabinet()
    ov = gt_object_ovoxel(obj, R)
    return obj, ov, transfer_labels(ov, obj, 2 * ov.voxel_size_m)


def _perfect(obj, ov, labels, T_world_obj=None, score=0.9) -> ArticulatedObject:
    """A hand-written prediction: GT cells as masks, GT joints re-expressed in its own frame."""
    T_world_pred = np.eye(4) if T_world_obj is None else T_world_obj
    T_pred_obj = np.linalg.inv(T_world_pred) @ obj.T_world_obj
    pts = ov.positions_metric()
    parts = []
    for i, p in enumerate(obj.parts):
        if p.kind == "fixed":
            continue
        rows = np.flatnonzero(labels.part == i + 1)
        j = p.joint
        o = transform_points(T_pred_obj, np.array([j.origin]))[0]
        a = T_pred_obj[:3, :3] @ np.array(j.axis)
        fie_rows = np.flatnonzero(labels.fie == labels.fie_names.index(p.fies[0].name))
        fie = FunctionalElement(f"{p.name}_h", "handle", grounding=Grounding.from_points(pts[fie_rows], fie_rows, "ovoxel"), scores=Scores(predictor=score))
        parts.append(Part(p.name, p.label, Joint(j.type, tuple(a), tuple(o), -j.upper, 0.0), fies=[fie],
                          grounding=Grounding.from_points(pts[rows], rows, "ovoxel"), scores=Scores(predictor=score)))
    return ArticulatedObject("pred", "cabinet", parts=parts, T_world_obj=T_world_pred)


def test_gt_arrays_of_the_object_setting(cabinet):
    obj, ov, labels = cabinet
    ev = object_eval_scene(obj, ov, _perfect(obj, ov, labels))
    assert ev.num_points == len(ov)
    door_id, drawer_id = ROTATION * 1000 + 1, TRANSLATION * 1000 + 2
    assert set(ev.gt_instances) == {door_id, drawer_id}  # the fixed plinth is void
    np.testing.assert_array_equal(ev.gt_labels == door_id, labels.part == 1)
    np.testing.assert_array_equal(ev.gt_labels == drawer_id, labels.part == 2)
    assert (ev.gt_labels[labels.part == 3] == 0).all() and (ev.gt_labels[labels.part == 0] == 0).all()
    handle = labels.fie == labels.fie_names.index("door0_handle")
    assert handle.any() and (ev.gt_interact[handle] == door_id).all()
    assert set(np.unique(ev.gt_interact)) == {0, door_id, drawer_id}
    assert ev.gt_instances[door_id].span == pytest.approx(1.6) and ev.gt_instances[drawer_id].span == pytest.approx(0.35)
    np.testing.assert_allclose(ev.gt_instances[drawer_id].axis, [0, -1, 0])
    assert ev.extras["gt_names"][door_id] == "cab/door0"
    np.testing.assert_array_equal(ev.pred_classes, [ROTATION, TRANSLATION])
    np.testing.assert_allclose(ev.pred_spans, [1.6, 0.35])


def test_perfect_prediction_scores_ap_one_in_any_predicted_frame(cabinet):
    obj, ov, labels = cabinet
    T = make_transform(rotation_about_axis((0, 0, 1), 0.7), (1.0, -2.0, 0.3))  # the prediction's own object frame
    for pred in (_perfect(obj, ov, labels), _perfect(obj, ov, labels, T)):
        report = evaluate([object_eval_scene(obj, ov, pred)])
        assert report.segmentation["mean"]["AP"] == pytest.approx(1.0)
        assert report.articulation["AP50 +origin+axis (standard)"]["mean"] == pytest.approx(1.0)
        assert report.articulation["AP50 +origin+axis (point)"]["mean"] == pytest.approx(1.0)
        assert report.interactable["mean"]["AP"] == pytest.approx(1.0)
        assert report.motion_range.num_correct == 2


def test_inconsistent_predictions_name_scene_part_and_field(cabinet):
    obj, ov, labels = cabinet
    pred = _perfect(obj, ov, labels)
    pred.parts[0].grounding = Grounding((0, 0, 0), (1, 1, 1), np.array([len(ov) + 5]), "ovoxel")
    with pytest.raises(InputError, match=r"scene 'cab': object pred.part\[door0\].grounding.mask: index .* out of range"):
        object_eval_scene(obj, ov, pred)
    pred.parts[0].grounding = Grounding((0, 0, 0), (1, 1, 1), np.array([0]), "faces")
    with pytest.raises(InputError, match=r"part\[door0\].grounding.mask_domain: 'faces'"):
        object_eval_scene(obj, ov, pred)
    pred.parts[0].grounding = None
    with pytest.raises(InputError, match=r"part\[door0\].grounding.mask: missing"):
        object_eval_scene(obj, ov, pred)


def test_fused_scores_and_fallback(cabinet):
    obj, ov, labels = cabinet
    pred = _perfect(obj, ov, labels, score=0.4)
    pred.parts[0].scores = Scores(predictor=0.4, simulation=0.9, fused=0.8)
    ev = object_eval_scene(obj, ov, pred, score="fused")
    np.testing.assert_allclose(ev.pred_scores, [0.8, 0.4])
    assert ev.extras["score_fallbacks"] == 1
    np.testing.assert_allclose(object_eval_scene(obj, ov, pred).pred_scores, [0.4, 0.4])


def test_reconstructed_scene_labels_from_placed_meshes():
    from funart.baselines import oracle_prediction
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel

    a, b = _cabinet("cab_a"), _cabinet("cab_b")
    a.T_world_obj = make_transform(translation=(1.0, 2.7, 0.0))
    b.T_world_obj = make_transform(rotation_about_axis((0, 0, 1), -np.pi / 2), (3.7, 1.5, 0.0))
    gt = SceneGraph("room", [a, b], room=Room(4.0, 3.0))
    # stand-in reconstructions: O-Voxels of the placed meshes (world frame); b is never "seen"
    world = a.mesh_at().copy().apply_transform(a.T_world_obj)
    ov = mesh_to_ovoxel(world, config=MeshToOVoxelConfig(resolution=R))
    labels = transfer_labels(ov, a, 0.03, T_frame_obj=a.T_world_obj)
    T_pred = make_transform(translation=(1.0, 2.7, 0.0) + np.array([0.01, 0.0, 0.0]))
    pred = oracle_prediction(a, ov, labels, name="obj0", T_frame_obj=a.T_world_obj, T_world_pred=T_pred)
    ev = scene_eval_scene(gt, [ReconObject(ov, pred, gt_name="cab_a")])
    assert ev.num_points == len(ov) and len(ev.gt_instances) == 2  # b's parts have no points: not counted
    assert sorted(ev.extras["unobserved_gt"]) == ["cab_b/door0", "cab_b/drawer0"]
    assert ev.extras["association"][0]["gt_object"] == "cab_a" and ev.extras["association"][0]["agrees"]
    assert ev.extras["missed_objects"] == ["cab_b"]
    report = evaluate([ev])
    assert report.segmentation["mean"]["AP"] == pytest.approx(1.0)
    assert report.articulation["AP50 +origin+axis (point)"]["mean"] == pytest.approx(1.0)
    counted = scene_eval_scene(gt, [ReconObject(ov, pred)], count_unobserved=True)
    assert len(counted.gt_instances) == 4
    assert evaluate([counted]).segmentation["mean"]["AP50"] == pytest.approx(0.5)  # recall 1/2 per class


def test_lift_to_points():
    cells = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    masks = np.array([[True, False], [False, True]])
    pts = np.array([[0.01, 0, 0], [0.98, 0, 0], [5.0, 0, 0]])
    np.testing.assert_array_equal(lift_to_points(cells, masks, pts, 0.05), [[True, False, False], [False, True, False]])


# ------------------------------------------------------------------------------------------------
# conventions: jointed FIEs are interactables, void parts and base FIEs are void; the anatomy
# ------------------------------------------------------------------------------------------------
def _oven(name: str = "oven") -> ArticulatedObject:
    """A body with a knob FIE (continuous joint) on its base, a drop-down door whose lever handle
    has its own revolute joint, and a wheel (void)."""
    body = trimesh.util.concatenate([box_between((-0.3, -0.25, 0.05), (0.3, 0.25, 0.9)), box_between((0.2, -0.29, 0.8), (0.26, -0.25, 0.86))])
    knob = FunctionalElement("base_knob0", "knob", face_indices=np.arange(12, 24), joint=Joint("continuous", (0, -1, 0), (0.23, -0.27, 0.83)))
    door = trimesh.util.concatenate([box_between((-0.29, -0.28, 0.07), (0.29, -0.25, 0.7)), box_between((-0.2, -0.33, 0.6), (0.2, -0.28, 0.64))])
    lever = FunctionalElement("door0_handle0", "handle", face_indices=np.arange(12, 24),
                              joint=Joint("revolute", (0, -1, 0), (-0.2, -0.3, 0.62), 0.0, 0.6, parent="door0"))
    parts = [Part("door0", "door", Joint("revolute", (1, 0, 0), (0.0, -0.265, 0.07), 0.0, 1.5), mesh=door, fies=[lever]),
             Part("wheel0", "wheel", Joint("continuous", (1, 0, 0), (0.2, 0.2, 0.025)), mesh=box_between((0.19, 0.175, 0.0), (0.21, 0.225, 0.05)))]
    return ArticulatedObject(name, "oven", base_mesh=body, parts=parts, base_fies=[knob])


def test_conventions_jointed_fies_and_void_parts():
    obj = _oven()
    ov = gt_object_ovoxel(obj, R)
    labels = transfer_labels(ov, obj, 2 * ov.voxel_size_m)
    ev = object_eval_scene(obj, ov, ArticulatedObject("pred", "oven", scores=Scores()))
    (gid,) = ev.gt_instances  # the door only: the wheel is void, the knob an FIE
    assert ev.gt_instances[gid].cls == ROTATION
    lever_rows = labels.fie == labels.fie_names.index("door0_handle0")
    knob_rows = labels.fie == labels.fie_names.index("base_knob0")
    wheel_rows = labels.part == 2
    assert lever_rows.any() and knob_rows.any() and wheel_rows.any()
    assert (ev.gt_interact[lever_rows] == gid).all()  # the jointed lever is the door's interactable
    assert (ev.gt_interact[knob_rows] == 0).all() and (ev.gt_labels[knob_rows | wheel_rows] == 0).all()
    anatomy = ev.extras["anatomy"]
    assert [f.name for f in anatomy.gt_fies] == ["oven/base_knob0", "oven/door0_handle0"]
    assert not anatomy.static[knob_rows].any() and not anatomy.static[wheel_rows].any()
    assert anatomy.static[labels.part == 0].sum() > 0.5 * (labels.part == 0).sum()


def test_anatomy_counts_found_merged_spurious_hinges_and_fies(cabinet):
    from funart.eval.anatomy import anatomy_table

    obj, ov, labels = cabinet
    pts = ov.positions_metric()
    good = _perfect(obj, ov, labels)
    door, drawer = good.parts
    rows = lambda m: Grounding.from_points(pts[m], m, "ovoxel")  # noqa: E731
    both = np.flatnonzero((labels.part == 1) | (labels.part == 2))
    static = np.flatnonzero(labels.part == 0)[:20]
    j = door.joint
    flap_axis = Joint("revolute", (1.0, 0.0, 0.0), j.origin, -1.0, 0.0)  # horizontal where the door's hinge is vertical
    extra = [
        Part("merged", "door", j, grounding=rows(both), scores=Scores(predictor=0.5)),
        Part("static", "door", j, grounding=rows(static), scores=Scores(predictor=0.5)),
    ]
    pred = ArticulatedObject("pred", "cabinet", parts=[Part("door0", "door", flap_axis, fies=door.fies, grounding=door.grounding, scores=door.scores),
                                                        drawer, *extra])
    ev = object_eval_scene(obj, ov, pred, category="cabinet")
    table = anatomy_table([ev])
    c = table.rows["cabinet"]
    assert (c.objects, c.gt_parts, c.found, c.predictions, c.merged, c.spurious_static) == (1, 2, 2, 4, 1, 1)
    assert (c.hinge_checked, c.wrong_hinge) == (1, 1)
    assert (c.gt_fies, c.fies_found) == (2, 2)
    assert "| cabinet | 1 | 2 | 2 | 4 | 1 | 1 | 1 / 1 | 2 | 2 |" in table.markdown("test")
    assert table.to_dict()["all"]["found"] == 2
    # the right hinge and no FIE predictions
    pred2 = ArticulatedObject("pred", "cabinet", parts=[Part(p.name, p.label, p.joint, grounding=p.grounding, scores=p.scores) for p in good.parts])
    c2 = anatomy_table([object_eval_scene(obj, ov, pred2, category="cabinet")]).rows["cabinet"]
    assert (c2.found, c2.wrong_hinge, c2.hinge_checked, c2.fies_found, c2.merged, c2.spurious_static) == (2, 0, 1, 0, 0, 0)
