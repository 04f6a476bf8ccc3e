"""The data model: construction-time validation, kinematics, graph view and JSON round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from funart.errors import SceneFormatError
from funart.scene import (
    ArticulatedObject,
    FunctionalElement,
    Grounding,
    Joint,
    Part,
    Room,
    SceneGraph,
    Scores,
    load_scene,
    save_scene,
)
from _helpers import box_at


def make_cabinet(name="cab0", predicted=False) -> ArticulatedObject:
    door_mesh = trimesh.util.concatenate([box_at((0.4, 0.02, 0.6), (0, -0.26, 0.35)), box_at((0.02, 0.03, 0.12), (0.15, -0.285, 0.35))])
    handle_faces = np.arange(12, 24)
    scores = Scores(predictor=0.9, class_probs={"rotational": 0.9, "none": 0.1}) if predicted else None
    door = Part(
        "door0",
        "door",
        Joint("revolute", (0, 0, 1), (-0.2, -0.26, 0.0), -1.6, 0.0),
        mesh=door_mesh,
        fies=[FunctionalElement("door0_handle", "handle", face_indices=handle_faces, T_obj_fie=np.eye(4), scores=scores)],
        grounding=Grounding((-0.2, -0.27, 0.05), (0.2, -0.25, 0.65), mask=np.array([1, 2, 5]), mask_domain="ovoxel"),
        scores=scores,
    )
    knob = Part("knob0", "knob", Joint("continuous", (0, -1, 0), (0.1, -0.3, 0.5), parent="door0"), mesh=box_at((0.03, 0.03, 0.03), (0.1, -0.3, 0.5)))
    return ArticulatedObject(name, "cabinet", base_mesh=box_at((0.5, 0.5, 0.7), (0, 0, 0.35)), parts=[door, knob], T_world_obj=np.eye(4))


def test_round_trip_preserves_everything(tmp_path):
    scene = SceneGraph("kitchen", [make_cabinet(predicted=True)], room=Room(4.0, 3.0), source={"seed": 3})
    save_scene(scene, tmp_path / "s")
    back = load_scene(tmp_path / "s")
    obj, obj2 = scene.objects[0], back.objects[0]
    assert back.room == scene.room and back.source == {"seed": 3}
    for p, p2 in zip(obj.parts, obj2.parts):
        assert p.joint == p2.joint and p.label == p2.label
        np.testing.assert_allclose(p.mesh.vertices, p2.mesh.vertices)
        np.testing.assert_array_equal(p.mesh.faces, p2.mesh.faces)
    fie2 = obj2.parts[0].fies[0]
    np.testing.assert_array_equal(fie2.face_indices, np.arange(12, 24))
    np.testing.assert_array_equal(obj2.parts[0].grounding.mask, [1, 2, 5])
    assert obj2.parts[0].scores == obj.parts[0].scores
    assert back.is_prediction and not SceneGraph("gt", [make_cabinet()]).is_prediction
    assert [e.kind for e in back.edges()].count("articulates") == 1


def test_save_is_deterministic(tmp_path):
    scene = SceneGraph("kitchen", [make_cabinet()])
    save_scene(scene, tmp_path / "a")
    save_scene(scene, tmp_path / "b")
    for f in ["scene_graph.json", "arrays.npz", "meshes/cab0__door0.ply"]:
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()


def test_forward_kinematics_chains_parents():
    obj = make_cabinet()
    q = {"door0": -np.pi / 2}
    T_door = obj.T_obj_part("door0", q)
    T_knob = obj.T_obj_part("knob0", q)
    np.testing.assert_allclose(T_knob, T_door)  # knob at rest rides on the door
    # hinge point stays fixed, the far edge swings to the front
    hinge = np.array([-0.2, -0.26, 0.3, 1.0])
    np.testing.assert_allclose(T_door @ hinge, hinge, atol=1e-12)
    far = T_door @ np.array([0.2, -0.26, 0.3, 1.0])
    np.testing.assert_allclose(far[:3], [-0.2, -0.66, 0.3], atol=1e-12)
    with pytest.raises(KeyError, match="Available parts"):
        obj.T_obj_part("nope")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"type": "revolute", "axis": (0, 0, 2), "lower": -1, "upper": 0}, "unit vector"),
        ({"type": "revolute", "axis": (0, 0, 0), "lower": -1, "upper": 0}, "unit vector"),
        ({"type": "revolute", "lower": 1.0, "upper": 0.5}, "lower limit"),
        ({"type": "revolute", "lower": 0.2, "upper": 0.5}, "rest state"),
        ({"type": "hinge", "lower": 0, "upper": 1}, "unknown joint type"),
        ({"type": "prismatic", "lower": float("nan"), "upper": 0.4}, "finite"),
        ({"type": "prismatic", "origin": (0, float("nan"), 0), "lower": 0, "upper": 0.4}, "finite"),
        ({"type": "continuous", "lower": -3.14, "upper": 3.14}, "no limits"),
        ({"type": "prismatic"}, "needs lower and upper"),
    ],
)
def test_invalid_joints_are_rejected(kwargs, match):
    with pytest.raises(SceneFormatError, match=match):
        Joint(**kwargs)


def test_invalid_objects_are_rejected():
    mesh = box_at((0.1, 0.1, 0.1))
    with pytest.raises(SceneFormatError, match="no part named 'lid9'"):
        ArticulatedObject("o", "box", parts=[Part("p", "lid", Joint("revolute", lower=0, upper=1, parent="lid9"), mesh=mesh)])
    with pytest.raises(SceneFormatError, match="duplicate"):
        ArticulatedObject("o", "box", parts=[Part("p", "lid", Joint("fixed"), mesh=mesh)] * 2)
    with pytest.raises(SceneFormatError, match="cycle"):
        ArticulatedObject(
            "o",
            "box",
            parts=[Part("a", "lid", Joint("fixed", parent="b")), Part("b", "lid", Joint("fixed", parent="a"))],
        )
    with pytest.raises(SceneFormatError, match="unknown FIE label"):
        FunctionalElement("f", "lever")
    with pytest.raises(SceneFormatError, match="out of range"):
        Part("p", "door", Joint("fixed"), mesh=mesh, fies=[FunctionalElement("f", "handle", face_indices=np.array([99]))])
    with pytest.raises(SceneFormatError, match="not a valid name"):
        Part("my door", "door", Joint("fixed"))
    with pytest.raises(SceneFormatError, match="score in"):
        Scores(predictor=1.5)
    with pytest.raises(SceneFormatError, match="rigid"):
        ArticulatedObject("o", "box", T_world_obj=np.diag([2.0, 1, 1, 1]))


def _corrupt(tmp_path, mutate):
    save_scene(SceneGraph("kitchen", [make_cabinet()]), tmp_path / "s")
    path = tmp_path / "s" / "scene_graph.json"
    data = json.loads(path.read_text())
    mutate(data)
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: d["objects"][0]["parts"][0]["joint"].update(axis=[0, 0, 3]), r"objects\[0\]\.parts\[0\]\.joint.*unit vector"),
        (lambda d: d["objects"][0]["parts"][0]["joint"].update(lower=0.5, upper=-0.5), r"parts\[0\]\.joint.*lower limit"),
        (lambda d: d["objects"][0]["parts"][0]["joint"].update(type="screw"), "unknown joint type"),
        (lambda d: d["objects"][0]["parts"][0].update(kind="prismatic"), "contradicts joint type"),
        (lambda d: d["objects"][0]["parts"][1]["joint"].update(parent="ghost"), "no part named 'ghost'"),
        (lambda d: d["objects"][0]["parts"][0].update(mesh="meshes/missing.ply"), "does not exist"),
        (lambda d: d["objects"][0]["parts"][0].pop("joint"), r"parts\[0\]\.joint: missing required field"),
        (lambda d: d.update(version=99), r"reads versions 1, 2, got 99"),
        (lambda d: d.update(schema="other"), "expected 'funart.scene_graph'"),
    ],
)
def test_load_errors_name_file_and_field(tmp_path, mutate, match):
    path = _corrupt(tmp_path, mutate)
    with pytest.raises(SceneFormatError, match=match) as info:
        load_scene(path)
    assert str(path) in str(info.value)


def test_nan_in_json_is_rejected(tmp_path):
    path = _corrupt(tmp_path, lambda d: None)
    path.write_text(path.read_text().replace('"upper": 0.0', '"upper": NaN', 1))
    with pytest.raises(SceneFormatError, match="NaN"):
        load_scene(path)


def test_failed_save_leaves_previous_folder_intact(tmp_path):
    good = SceneGraph("kitchen", [make_cabinet()])
    save_scene(good, tmp_path / "s")
    bad = SceneGraph("kitchen", [make_cabinet()], extras={"x": float("inf")})
    with pytest.raises(SceneFormatError, match="non-finite"):
        save_scene(bad, tmp_path / "s")
    assert load_scene(tmp_path / "s").objects[0].name == "cab0"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]
