"""URDF export: files, links and joints, MuJoCo compile block, inertials, names."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest
import yourdfpy

from funart.errors import ExportError, SceneFormatError
from funart.export.fixtures import box, demo_cabinet, tilted_flap
from funart.export.urdf import export_urdf, write_urdf
from funart.scene import ArticulatedObject, Joint, Part, SceneGraph

from .conftest import hull_collision


def test_scene_and_object_urdfs(room_scene, room_collision, tmp_path):
    result = write_urdf(room_scene, room_collision, tmp_path / "urdf")
    assert result.path == tmp_path / "urdf" / "scene.urdf"
    for obj in room_scene.objects:
        assert (tmp_path / "urdf" / obj.name / f"{obj.name}.urdf").is_file()
    root = ET.parse(tmp_path / "urdf" / "cab" / "cab.urdf").getroot()
    compiler = root.find("mujoco/compiler")
    assert compiler.get("fusestatic") == "false" and compiler.get("angle") == "radian" and compiler.get("discardvisual") == "true"
    joints = {j.get("name"): j for j in root.iter("joint")}
    assert joints["cab__knob"].get("type") == "continuous" and joints["cab__knob"].find("limit") is None
    door = joints["cab__door"]
    assert door.get("type") == "revolute"
    lim = door.find("limit")
    assert float(lim.get("upper")) == pytest.approx(np.pi / 2) and float(lim.get("effort")) > 0 and float(lim.get("velocity")) > 0
    links = {l.get("name"): l for l in root.iter("link")}
    n_hulls = len(room_collision.hulls("cab", "door"))
    assert len(links["cab__door"].findall("collision")) == n_hulls
    for col in root.iter("collision"):
        fname = col.find("geometry/mesh").get("filename")
        assert not fname.startswith("/") and "package://" not in fname and (tmp_path / "urdf" / "cab" / fname).is_file()
    for link in links.values():
        assert float(link.find("inertial/mass").get("value")) > 0
    # the scene URDF: a world link, objects placed, the room fixed to the world
    scene_root = ET.parse(result.path).getroot()
    names = {l.get("name") for l in scene_root.iter("link")}
    assert {"world", "room", "cab__base", "flapbox__flap"} <= names
    urdf = yourdfpy.URDF.load(str(result.path), build_scene_graph=False, load_meshes=False)
    assert urdf.validate() and urdf.validate_filenames()


def test_mujoco_keeps_the_base_and_places_links(room_scene, room_collision, tmp_path):
    path = export_urdf(room_scene, room_collision, tmp_path / "urdf")
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    base = model.body("cab__base").id  # fusestatic="false": the base link survives
    np.testing.assert_allclose(data.xpos[base], room_scene.object("cab").T_world_obj[:3, 3], atol=1e-9)
    flap = room_scene.object("flapbox")
    np.testing.assert_allclose(data.xmat[model.body("flapbox__flap").id].reshape(3, 3), flap.T_world_obj[:3, :3], atol=1e-9)
    assert model.body_jntnum[base] == 0
    # collision geoms only (discardvisual), one per hull, room boxes included
    n_hulls = sum(len(r.hulls) for _, r in room_collision.items())
    assert model.ngeom == n_hulls + len(room_scene.room.static_meshes())


def test_nested_parts_chain_link_offsets(tmp_path):
    # a lid on a box with a knob on the lid: the knob joint is expressed relative to the lid link
    base = box((-0.1, -0.1, 0), (0.1, 0.1, 0.2))
    lid = Part("lid", "lid", Joint("revolute", axis=(1, 0, 0), origin=(0, 0.1, 0.2), lower=0, upper=1.5), mesh=box((-0.1, -0.1, 0.2), (0.1, 0.1, 0.22)))
    knob = Part("dial", "knob", Joint("continuous", axis=(0, 0, 1), origin=(0.05, 0, 0.22), parent="lid"),
                mesh=box((0.04, -0.01, 0.22), (0.06, 0.01, 0.24)))
    obj = ArticulatedObject("bx", "box", base_mesh=base, parts=[knob, lid])  # child listed first on purpose
    scene = SceneGraph("s", [obj])
    path = export_urdf(scene, hull_collision(scene), tmp_path / "u")
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.xanchor[model.joint("bx__dial").id], [0.05, 0, 0.22], atol=1e-12)
    # open the lid by 90 deg: the dial's anchor rotates with it about the lid hinge
    data.qpos[model.jnt_qposadr[model.joint("bx__lid").id]] = np.pi / 2
    mujoco.mj_kinematics(model, data)
    expected = obj.T_obj_part("dial", {"lid": np.pi / 2}) @ np.array([0.05, 0, 0.22, 1.0])
    np.testing.assert_allclose(data.xanchor[model.joint("bx__dial").id], expected[:3], atol=1e-9)


def test_bad_inputs_are_caught_by_the_model_or_the_exporter(tmp_path):
    with pytest.raises(SceneFormatError, match="unit vector"):
        Joint("revolute", axis=(0, 0, 0), lower=0, upper=1)
    with pytest.raises(SceneFormatError, match="finite"):
        Joint("revolute", axis=(0, 0, 1), lower=float("nan"), upper=1)
    with pytest.raises(SceneFormatError, match="duplicate"):
        ArticulatedObject("a", "box", parts=[Part("p", "door", Joint("fixed")), Part("p", "door", Joint("fixed"))])
    # names that only clash once flattened to "{obj}__{part}"
    a = ArticulatedObject("a__b", "box", base_mesh=box((0, 0, 0), (0.1, 0.1, 0.1)), parts=[Part("c", "door", Joint("fixed"))])
    b = ArticulatedObject("a", "box", base_mesh=box((1, 0, 0), (1.1, 0.1, 0.1)), parts=[Part("b__c", "door", Joint("fixed"))])
    scene = SceneGraph("clash", [a, b])
    with pytest.raises(ExportError, match="duplicate exported names"):
        write_urdf(scene, hull_collision(scene), tmp_path / "u")
    assert not (tmp_path / "u").exists()


def test_tilted_flap_exports_and_compiles(tmp_path):
    obj = tilted_flap(axis=(-1.0, 0.0, 0.0))  # opposite of +X: the degenerate shortest-arc case
    scene = SceneGraph("flap", [obj])
    model = mujoco.MjModel.from_xml_path(str(export_urdf(scene, hull_collision(scene), tmp_path / "u")))
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.xaxis[model.joint("flap_box__flap").id], [-1, 0, 0], atol=1e-12)
    demo = demo_cabinet()
    assert demo.part("door").joint.axis == (0.0, 0.0, -1.0)
