"""OpenUSD export: stage metadata, bodies, colliders, joints (axis X + localRot), degrees, FIEs."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdPhysics

from funart.export.usd import UsdOptions, export_usd, write_usd, x_onto
from funart.export.validate import joint_world_frames, quat_from_gf
from funart.geometry import matrix_from_quat


@pytest.fixture(scope="module")
def stage_path(room_scene, room_collision, tmp_path_factory):
    return write_usd(room_scene, room_collision, tmp_path_factory.mktemp("usd") / "usd", UsdOptions(per_object=True))


def test_stage_metadata_and_layout(stage_path, room_collision):
    stage = Usd.Stage.Open(str(stage_path.path))
    assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert UsdPhysics.GetStageKilogramsPerUnit(stage) == 1.0
    assert stage.GetDefaultPrim().GetPath() == "/World"
    base = stage.GetPrimAtPath("/World/cab/cab__base")
    assert base.HasAPI(UsdPhysics.RigidBodyAPI) and base.HasAPI(UsdPhysics.MassAPI) and base.HasAPI(UsdPhysics.ArticulationRootAPI)
    door = stage.GetPrimAtPath("/World/cab/cab__door")
    assert door.HasAPI(UsdPhysics.RigidBodyAPI) and not door.HasAPI(UsdPhysics.ArticulationRootAPI)
    assert UsdPhysics.MassAPI(door).GetMassAttr().Get() > 0
    hulls = [c for c in stage.GetPrimAtPath("/World/cab/cab__door/collision").GetChildren()]
    assert len(hulls) == len(room_collision.hulls("cab", "door")) > 0
    for h in hulls:
        assert h.IsA(UsdGeom.Mesh) and h.HasAPI(UsdPhysics.CollisionAPI)
        assert UsdPhysics.MeshCollisionAPI(h).GetApproximationAttr().Get() == "convexHull"
        assert UsdGeom.Mesh(h).GetExtentAttr().HasAuthoredValue()
    assert stage.GetPrimAtPath("/World/cab/cab__door/visual").IsA(UsdGeom.Mesh)
    fie = stage.GetPrimAtPath("/World/cab/cab__door/cab__door_handle")
    assert fie.IsA(UsdGeom.Xform)
    room = stage.GetPrimAtPath("/World/room/room__floor")
    assert room.HasAPI(UsdPhysics.CollisionAPI) and not room.HasAPI(UsdPhysics.RigidBodyAPI)
    assert stage.GetPrimAtPath("/World/cab/joints").IsA(UsdGeom.Scope)
    assert sorted(stage_path.files) == ["cab.usda", "flapbox.usda", "scene.usda"]


def test_joints_axis_limits_and_frames(stage_path, room_scene):
    stage = Usd.Stage.Open(str(stage_path.path))
    root = UsdPhysics.FixedJoint(stage.GetPrimAtPath("/World/cab/joints/cab__root"))
    assert not root.GetBody0Rel().GetTargets() and [str(t) for t in root.GetBody1Rel().GetTargets()] == ["/World/cab/cab__base"]
    door = stage.GetPrimAtPath("/World/cab/joints/cab__door")
    assert door.IsA(UsdPhysics.RevoluteJoint)
    rj = UsdPhysics.RevoluteJoint(door)
    assert rj.GetAxisAttr().Get() == "X"
    assert rj.GetUpperLimitAttr().Get() == pytest.approx(90.0)  # degrees
    drawer = UsdPhysics.PrismaticJoint(stage.GetPrimAtPath("/World/cab/joints/cab__drawer"))
    assert drawer.GetUpperLimitAttr().Get() == pytest.approx(0.4)  # metres
    knob = UsdPhysics.RevoluteJoint(stage.GetPrimAtPath("/World/cab/joints/cab__knob"))
    assert not knob.GetLowerLimitAttr().HasAuthoredValue()  # continuous = no limits
    assert [str(t) for t in rj.GetBody0Rel().GetTargets()] == ["/World/cab/cab__base"]
    assert [str(t) for t in rj.GetBody1Rel().GetTargets()] == ["/World/cab/cab__door"]
    flap_obj = room_scene.object("flapbox")
    flap = stage.GetPrimAtPath("/World/flapbox/joints/flapbox__flap")
    R = matrix_from_quat(quat_from_gf(UsdPhysics.Joint(flap).GetLocalRot0Attr().Get()))
    np.testing.assert_allclose(R @ [1, 0, 0], flap_obj.part("flap").joint.axis_array, atol=1e-6)
    for prim in stage.Traverse():
        if prim.IsA(UsdPhysics.Joint):
            f0, f1 = joint_world_frames(stage, prim)
            np.testing.assert_allclose(f0, f1, atol=1e-6)
    f0, _ = joint_world_frames(stage, flap)
    np.testing.assert_allclose(f0[:3, 0], flap_obj.T_world_obj[:3, :3] @ flap_obj.part("flap").joint.axis_array, atol=1e-6)


def test_x_onto_any_axis():
    rng = np.random.default_rng(1)
    for axis in [*rng.normal(size=(10, 3)), (1, 0, 0), (-1, 0, 0), (0, 0, -1)]:
        a = np.asarray(axis, float) / np.linalg.norm(axis)
        R = x_onto(a)
        np.testing.assert_allclose(R @ [1, 0, 0], a, atol=1e-12)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert math.isclose(np.linalg.det(R), 1.0, abs_tol=1e-12)


def test_per_object_stage_is_at_the_origin(stage_path):
    stage = Usd.Stage.Open(str(stage_path.path.parent / "cab.usda"))
    xf = UsdGeom.Xformable(stage.GetPrimAtPath("/World/cab"))
    np.testing.assert_allclose(np.array(xf.ComputeLocalToWorldTransform(Usd.TimeCode.Default())), np.eye(4))
    assert not stage.GetPrimAtPath("/World/room").IsValid()


def test_export_usd_returns_the_stage(room_scene, room_collision, tmp_path):
    path = export_usd(room_scene, room_collision, tmp_path / "usd")
    assert path.name == "scene.usda" and Usd.Stage.Open(str(path)) is not None
