"""Jointed FIEs (a knob on the base, a lever handle on a door) exported as child links with their
own joint in URDF, MJCF and USD, valid and agreeing across formats."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import trimesh

from funart.export.bundle import export_scene
from funart.export.fie_links import fie_links, rigid_visual
from funart.export.mjcf import build_mjspec
from funart.geometry import make_transform
from funart.scene import ArticulatedObject, FunctionalElement, Joint, Part, Room, SceneGraph

from .conftest import hull_collision
from _helpers import box_between


def _oven(T_world_obj=None) -> ArticulatedObject:
    body = trimesh.util.concatenate([box_between((-0.3, -0.25, 0.0), (0.3, 0.25, 0.9)), box_between((0.2, -0.29, 0.8), (0.26, -0.255, 0.86))])
    knob = FunctionalElement("knob0", "knob", face_indices=np.arange(12, 24), T_obj_fie=make_transform(translation=(0.23, -0.29, 0.83)),
                             joint=Joint("continuous", (0, -1, 0), (0.23, -0.27, 0.83)))
    door = trimesh.util.concatenate([box_between((-0.29, -0.28, 0.02), (0.29, -0.255, 0.7)), box_between((-0.2, -0.33, 0.6), (0.2, -0.285, 0.64))])
    lever = FunctionalElement("lever0", "handle", face_indices=np.arange(12, 24),
                              joint=Joint("revolute", (0, -1, 0), (-0.2, -0.3, 0.62), 0.0, 0.6, parent="door0"))
    door_part = Part("door0", "door", Joint("revolute", (1, 0, 0), (0.0, -0.27, 0.02), 0.0, 1.5), mesh=door, fies=[lever])
    return ArticulatedObject("oven", "oven", base_mesh=body, parts=[door_part], base_fies=[knob],
                             T_world_obj=np.eye(4) if T_world_obj is None else T_world_obj)


def test_fie_links_split_the_owner():
    obj = _oven()
    collision = hull_collision(SceneGraph("s", [obj]))
    links = {fl.name: fl for fl in fie_links(obj, collision)}
    assert set(links) == {"knob0", "lever0"} and links["knob0"].owner == "base" and links["lever0"].owner == "door0"
    assert len(links["knob0"].mesh.faces) == 12 and len(links["knob0"].hulls) == 1
    assert len(rigid_visual(obj, "base", collision).faces) == 12  # the body without its knob
    np.testing.assert_allclose(links["lever0"].mesh.bounds, [[-0.2, -0.33, 0.6], [0.2, -0.285, 0.64]])


def test_jointed_fies_export_as_links_in_every_format(tmp_path):
    obj = _oven(make_transform(translation=(1.0, 1.0, 0.0)))
    scene = SceneGraph("fies", [obj], room=Room(2.5, 2.5))
    collision = hull_collision(scene)
    report = export_scene(scene, collision, tmp_path / "out")
    issues = {f: [(i.check, i.where, i.message) for i in v.issues if i.severity == "error"] for f, v in report.validation.items()}
    assert report.ok, (issues, [str(d) for d in report.agreement.disagreements])
    for source in ("urdf", "mjcf", "usd"):
        assert set(report.agreement.records[source]) == {"oven__door0", "oven__knob0", "oven__lever0"}, source
    robot = ET.parse(tmp_path / "out" / "urdf" / "oven" / "oven.urdf").getroot()
    joints = {j.get("name"): (j.get("type"), j.find("parent").get("link"), j.find("child").get("link")) for j in robot.iter("joint")}
    assert joints["oven__knob0"] == ("continuous", "oven__base", "oven__knob0")
    assert joints["oven__lever0"] == ("revolute", "oven__door0", "oven__lever0")


def test_the_knob_turns_and_the_lever_rides_on_the_door():
    """In MuJoCo the knob's geom turns about its own axis on the base, and the lever moves with
    the door and about its own joint."""
    import mujoco

    obj = _oven()
    model = build_mjspec(SceneGraph("s", [obj]), hull_collision(SceneGraph("s", [obj])), include_room=False).compile()
    data = mujoco.MjData(model)
    lever = model.body("oven__lever0").id
    lever_geom = model.geom("oven__lever0__hull0").id
    knob_site = model.site("oven__knob0").id
    assert model.body("oven__knob0").parentid[0] == model.body("oven__base").id
    assert model.body_parentid[lever] == model.body("oven__door0").id
    mujoco.mj_kinematics(model, data)
    lever_rest = data.geom_xpos[lever_geom].copy()
    data.qpos[model.joint("oven__knob0").qposadr[0]] = math.pi / 2
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.site_xpos[knob_site], (0.23, -0.29, 0.83), atol=1e-9)  # on the axis: stays
    R = data.site_xmat[knob_site].reshape(3, 3)
    np.testing.assert_allclose(R[:, 0], (0.0, 0.0, 1.0), atol=1e-9)  # x turned +90 deg about -Y (right hand)
    data.qpos[:] = 0.0
    data.qpos[model.joint("oven__door0").qposadr[0]] = 1.0
    mujoco.mj_kinematics(model, data)
    assert data.geom_xpos[lever_geom][2] < lever_rest[2] - 0.2  # the drop-down door carries the lever down
    before = data.geom_xpos[lever_geom].copy()
    data.qpos[model.joint("oven__lever0").qposadr[0]] = 0.5
    mujoco.mj_kinematics(model, data)
    assert np.linalg.norm(data.geom_xpos[lever_geom] - before) > 0.05  # and the lever turns on its own joint


@pytest.mark.parametrize("category", ["light_switch", "dishwasher"])
def test_procedural_switches_and_buttons_export_with_their_joints(category, tmp_path):
    procgen = pytest.importorskip("funart.procgen")
    obj = procgen.generate_object(category, 1)
    scene = SceneGraph(category, [obj])
    report = export_scene(scene, hull_collision(scene), tmp_path / "out", formats=("urdf", "mjcf"))
    assert report.ok, [str(d) for d in report.agreement.disagreements]
    expected = {f"{obj.name}__{f.name}" for _, f in obj.jointed_fies}
    assert expected and expected <= set(report.agreement.records["mjcf"])
