"""FIEs with their own joint (schema version 2) and the version-1 reader that produces them."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from funart.errors import SceneFormatError
from funart.scene import (
    ArticulatedObject,
    FunctionalElement,
    Joint,
    Part,
    Scores,
    load_scene,
    save_scene,
    single_object_scene,
)
from funart.scene.io import SCHEMA_VERSION
from _helpers import box_at


def _oven() -> ArticulatedObject:
    """A base with a knob FIE (continuous joint), a door with a lever handle FIE (revolute) and a wheel."""
    knob = box_at((0.04, 0.02, 0.04), (0.2, -0.31, 0.8))
    base = trimesh.util.concatenate([box_at((0.6, 0.6, 0.9), (0, 0, 0.45)), knob])
    knob_fie = FunctionalElement("base_knob0", "knob", face_indices=np.arange(12, 24),
                                 joint=Joint("continuous", (0, -1, 0), (0.2, -0.31, 0.8)))
    door_mesh = trimesh.util.concatenate([box_at((0.5, 0.02, 0.5), (0, -0.31, 0.35)), box_at((0.2, 0.03, 0.02), (0, -0.335, 0.55))])
    lever = FunctionalElement("door0_handle0", "handle", face_indices=np.arange(12, 24),
                              joint=Joint("revolute", (0, -1, 0), (-0.1, -0.335, 0.55), 0.0, 0.5, parent="door0"))
    door = Part("door0", "door", Joint("revolute", (1, 0, 0), (0, -0.32, 0.1), 0.0, 1.5), mesh=door_mesh, fies=[lever])
    wheel = Part("wheel0", "wheel", Joint("continuous", (1, 0, 0), (0.25, 0.25, 0.03)), mesh=box_at((0.02, 0.06, 0.06), (0.25, 0.25, 0.03)))
    return ArticulatedObject("oven", "oven", base_mesh=base, parts=[door, wheel], base_fies=[knob_fie])


def test_fie_joint_round_trip_and_queries(tmp_path):
    obj = _oven()
    assert [p.name for p in obj.movable_parts] == ["door0"]  # the wheel is void
    assert obj.part("wheel0").is_void
    assert [f.name for _, f in obj.jointed_fies] == ["base_knob0", "door0_handle0"]
    save_scene(single_object_scene(obj), tmp_path / "s")
    data = json.loads((tmp_path / "s" / "scene_graph.json").read_text())
    assert data["version"] == SCHEMA_VERSION == 2
    back = load_scene(tmp_path / "s").objects[0]
    assert back.base_fies[0].joint == obj.base_fies[0].joint
    assert back.part("door0").fies[0].joint == obj.part("door0").fies[0].joint
    assert "migrated_from_v1" not in back.extras


def test_fie_joint_validation():
    with pytest.raises(SceneFormatError, match=r"fie\[k\]\.joint: a fixed joint"):
        FunctionalElement("k", "knob", joint=Joint("fixed"))
    with pytest.raises(SceneFormatError, match=r"part\[door0\]\.fie\[h\]\.joint\.parent: 'base', expected its owner 'door0'"):
        Part("door0", "door", Joint("revolute", (0, 0, 1), (0, 0, 0), 0.0, 1.0),
             fies=[FunctionalElement("h", "handle", joint=Joint("revolute", (0, 0, 1), (0, 0, 0), 0.0, 1.0))])
    with pytest.raises(SceneFormatError, match=r"base\.fie\[k\]\.joint\.parent: 'door0', expected its owner 'base'"):
        ArticulatedObject("o", "oven", base_fies=[FunctionalElement("k", "knob", joint=Joint("continuous", parent="door0"))])


def _write_v1(tmp_path, obj: ArticulatedObject):
    """Save ``obj`` and rewrite the file as version 1 (no FIE joints)."""
    save_scene(single_object_scene(obj), tmp_path / "v1")
    path = tmp_path / "v1" / "scene_graph.json"
    data = json.loads(path.read_text())
    data["version"] = 1
    for o in data["objects"]:
        for f in o["base_fies"] + [f for p in o["parts"] for f in p["fies"]]:
            assert f.pop("joint") is None
    path.write_text(json.dumps(data))
    return tmp_path / "v1"


def test_version1_knob_button_parts_become_jointed_fies(tmp_path):
    """A v1 object: a knob part on the base (with its grip FIE), a button part on the door, a
    part hinged on the knob (re-parented), and an importer 'other' part that was a wheel."""
    base = box_at((0.6, 0.6, 0.9), (0, 0, 0.45))
    knob_mesh = trimesh.util.concatenate([box_at((0.04, 0.02, 0.04), (0.2, -0.31, 0.8)), box_at((0.01, 0.02, 0.01), (0.2, -0.30, 0.8))])
    T = np.eye(4)
    T[:3, 3] = (0.2, -0.32, 0.8)
    knob = Part("knob0", "knob", Joint("continuous", (0, -1, 0), (0.2, -0.31, 0.8)), mesh=knob_mesh,
                fies=[FunctionalElement("knob0_knob", "knob", face_indices=np.arange(12), T_obj_fie=T)])
    door = Part("door0", "door", Joint("revolute", (1, 0, 0), (0, -0.32, 0.1), 0.0, 1.5), mesh=box_at((0.5, 0.02, 0.5), (0, -0.31, 0.35)))
    button = Part("button0", "button", Joint("prismatic", (0, 1, 0), (0.1, -0.33, 0.5), 0.0, 0.004, parent="door0"),
                  mesh=box_at((0.02, 0.01, 0.02), (0.1, -0.325, 0.5)), scores=Scores(predictor=0.7))
    flag = Part("flag0", "other", Joint("revolute", (0, 0, 1), (0.2, -0.33, 0.8), 0.0, 0.3, parent="knob0"), mesh=box_at((0.01, 0.01, 0.01), (0.2, -0.335, 0.8)))
    wheel = Part("wheel0", "other", Joint("continuous", (1, 0, 0), (0.25, 0.25, 0.03)), mesh=box_at((0.02, 0.06, 0.06), (0.25, 0.25, 0.03)),
                 extras={"source_label": "wheel"})
    v1 = ArticulatedObject("oven", "oven", base_mesh=base, parts=[knob, door, button, flag, wheel])
    obj = load_scene(_write_v1(tmp_path, v1)).objects[0]

    assert [p.name for p in obj.parts] == ["door0", "flag0", "wheel0"]
    assert obj.part("wheel0").label == "wheel" and obj.part("wheel0").is_void
    assert obj.part("flag0").joint.parent == "base"  # its parent became an FIE
    (kfie,) = obj.base_fies
    assert (kfie.name, kfie.label) == ("knob0_knob", "knob")
    assert kfie.joint == Joint("continuous", (0, -1, 0), (0.2, -0.31, 0.8), parent="base")
    np.testing.assert_array_equal(kfie.face_indices, np.arange(12, 12 + len(knob_mesh.faces)))  # every face that moves
    np.testing.assert_allclose(obj.base_mesh.vertices[obj.base_mesh.faces[kfie.face_indices]].reshape(-1, 3).min(0), knob_mesh.bounds[0])
    np.testing.assert_allclose(kfie.T_obj_fie, T)
    (bfie,) = obj.part("door0").fies
    assert bfie.name == "button0" and bfie.joint.parent == "door0" and bfie.joint.type == "prismatic"
    assert bfie.scores.predictor == pytest.approx(0.7)
    assert len(obj.part("door0").mesh.faces) == 24
    assert len(obj.extras["migrated_from_v1"]) == 4
    # the upgraded object saves as version 2 and reads back unchanged
    save_scene(single_object_scene(obj), tmp_path / "v2")
    again = load_scene(tmp_path / "v2").objects[0]
    assert again.base_fies[0].joint == kfie.joint and again.extras["migrated_from_v1"] == obj.extras["migrated_from_v1"]


def test_version1_mask_only_prediction(tmp_path):
    """A predicted knob part without a mesh becomes an FIE carrying the part's O-Voxel mask."""
    from funart.scene import Grounding

    g = Grounding((0, 0, 0), (0.1, 0.1, 0.1), mask=np.array([3, 4]), mask_domain="ovoxel")
    knob = Part("knob0", "knob", Joint("continuous", (0, -1, 0), (0, 0, 0)), grounding=g, scores=Scores(predictor=0.3))
    v1 = ArticulatedObject("p", "object", parts=[knob], scores=Scores())
    obj = load_scene(_write_v1(tmp_path, v1)).objects[0]
    assert obj.parts == [] and obj.base_fies[0].face_indices is None
    np.testing.assert_array_equal(obj.base_fies[0].grounding.mask, [3, 4])
