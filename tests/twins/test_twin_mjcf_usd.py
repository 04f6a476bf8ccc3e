"""MJCF and USD twins written by hand: frames, units, limits and the named warnings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from funart.errors import TwinFormatError
from funart.twins import load_twin
from funart.twins.check import check_twin
from twin_helpers import drawer_front, write_obj

MJCF = """<mujoco model="kitchen unit">
  <compiler angle="radian" meshdir="meshes"/>
  <asset><mesh name="front" file="{front}"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="carcass" pos="0.5 0 0">
      <geom type="box" pos="0 0 0.0075" size="0.2 0.15 0.0075"/>
      <geom type="box" pos="0 0 0.2925" size="0.2 0.15 0.0075"/>
      <geom type="box" pos="-0.1925 0 0.15" size="0.0075 0.15 0.135"/>
      <geom type="box" pos="0.1925 0 0.15" size="0.0075 0.15 0.135"/>
      <geom type="box" pos="0 0.1425 0.15" size="0.185 0.0075 0.135"/>
      <body name="drawer">
        <joint name="slide" type="slide" axis="0 -1 0" range="0.02 0.2" ref="0.02"/>
        <geom name="front_geom" type="mesh" mesh="front" pos="0 0.02 0"/>
        <geom name="front_visual" type="box" size="0.01 0.01 0.01" contype="0" conaffinity="0"/>
      </body>
      <body name="lid" pos="0 0 0.31">
        <joint name="lid_hinge" type="hinge" axis="1 0 0" pos="0 0.15 0"/>
        <geom type="box" pos="0 0 0.005" size="0.2 0.15 0.005"/>
      </body>
    </body>
    <body name="ball" pos="-0.5 0 0.05"><freejoint/><geom type="sphere" size="0.05"/></body>
  </worldbody>
</mujoco>
"""


def _mjcf(tmp_path, front="front.obj"):
    write_obj(tmp_path / "meshes" / "front.obj", drawer_front())
    path = tmp_path / "unit.xml"
    path.write_text(MJCF.format(front=front))
    return path


def test_mjcf_twin(tmp_path):
    twin = load_twin(_mjcf(tmp_path))
    # the world holds the carcass and the ball by no joint / a free joint: each is an object, the floor a third
    objects = {o.name: o for o in twin.scene.objects}
    assert sorted(objects) == ["ball", "carcass", "world"] and twin.scene.name == "unit"
    obj = objects["carcass"]
    assert [p.name for p in obj.parts] == ["drawer", "lid"] and obj.T_world_obj[:3, 3] == pytest.approx((0.5, 0.0, 0.0))
    assert len(twin.collision.hulls("world", "base")) == 1 and len(twin.collision.hulls("carcass", "base")) == 5
    drawer = obj.part("drawer").joint
    assert drawer.type == "prismatic" and drawer.limits == pytest.approx((0.0, 0.18))  # range - ref
    assert drawer.axis == pytest.approx((0.0, -1.0, 0.0)) and drawer.parent == "base"
    # the mesh geom keeps its file; the box with contype = conaffinity = 0 is visual only
    [front] = [g for g in twin.geometry.values() if g.link == "drawer"]
    assert front.kind == "mesh" and front.file == "front.obj" and front.name == "front_geom"
    assert front.mesh.bounds[0][0] == pytest.approx(-0.2 + 0.018, abs=1e-6)  # object frame: the carcass body's
    lid = obj.part("lid").joint
    assert lid.type == "continuous" and lid.origin == pytest.approx((0.0, 0.15, 0.31))
    warn = {w.code: w for w in twin.warnings}
    assert "unlimited hinge" in warn["joint_without_limits"].message and warn["joint_without_limits"].where == "joint 'lid_hinge'"
    assert warn["floating_base"].where == "body 'ball'"
    tr = check_twin(twin)
    assert tr.ok and tr.report.joint("carcass", "drawer").free_fraction == 1.0
    lid_sweep = tr.report.joint("carcass", "lid")
    assert lid_sweep.lower == pytest.approx(-math.pi) and lid_sweep.free_fraction < 1.0  # closing it drives it into the carcass


def test_mjcf_missing_mesh(tmp_path):
    path = _mjcf(tmp_path, front="gone.obj")
    with pytest.raises(TwinFormatError) as exc:
        load_twin(path)
    msg = str(exc.value)
    assert "\n" not in msg and "body 'drawer' geom 'front_geom' mesh gone.obj not found" in msg and str(tmp_path / "meshes" / "gone.obj") in msg


def test_mjcf_missing_include_is_one_line(tmp_path, capsys):
    from funart.cli import main

    path = _mjcf(tmp_path)
    path.write_text(path.read_text().replace('<body name="ball"', '<include file="props.xml"/><body name="ball"'))
    assert main(["check", str(path), "--out", str(tmp_path / "out")]) == 2
    [err] = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert err.endswith("cannot parse the MJCF: XML Error: Error opening file 'props.xml'; Element 'include', line 22")
    assert not (tmp_path / "out").exists()


def test_mjcf_radians_in_a_degree_file_are_named(tmp_path):
    path = _mjcf(tmp_path)
    text = path.read_text().replace(' angle="radian"', "").replace('axis="1 0 0" pos="0 0.15 0"/>', 'axis="1 0 0" pos="0 0.15 0" range="-1.57 0"/>')
    path.write_text(text)
    twin = load_twin(path)
    [w] = [w for w in twin.warnings if w.code == "limit_unit"]
    assert w.where == "joint 'lid_hinge'" and 'range="-1.57 0" is in degrees' in w.message and 'add <compiler angle="radian"/>' in w.message
    assert twin.scene.objects[0].part("lid").joint.limits == pytest.approx((-math.radians(1.57), 0.0))  # read as MuJoCo reads it
    path.write_text(text.replace('range="-1.57 0"', 'range="-90 0"'))
    assert not [w for w in load_twin(path).warnings if w.code == "limit_unit"]


def _usd(tmp_path, limits=True):
    """A stage in centimetres, Y up: a carcass block and a lid hinged about its back edge."""
    from pxr import Gf, Usd, UsdGeom, UsdPhysics

    stage = Usd.Stage.CreateNew(str(tmp_path / "box.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    UsdGeom.Xform.Define(stage, "/Box")
    stage.SetDefaultPrim(stage.GetPrimAtPath("/Box"))
    body = UsdGeom.Xform.Define(stage, "/Box/body")
    UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
    cube = UsdGeom.Cube.Define(stage, "/Box/body/block")
    cube.CreateSizeAttr(1.0)
    cube.AddTranslateOp().Set(Gf.Vec3d(0, 10, 0))
    cube.AddScaleOp().Set(Gf.Vec3f(40, 20, 30))  # 40 x 20 x 30 cm, Y up: 20 cm tall
    UsdPhysics.CollisionAPI.Apply(cube.GetPrim())
    lid = UsdGeom.Xform.Define(stage, "/Box/lid")
    UsdPhysics.RigidBodyAPI.Apply(lid.GetPrim())
    plate = UsdGeom.Cube.Define(stage, "/Box/lid/plate")
    plate.CreateSizeAttr(1.0)
    plate.AddTranslateOp().Set(Gf.Vec3d(0, 20.6, 0))
    plate.AddScaleOp().Set(Gf.Vec3f(40, 1, 30))
    UsdPhysics.CollisionAPI.Apply(plate.GetPrim())
    root = UsdPhysics.FixedJoint.Define(stage, "/Box/root")
    root.CreateBody1Rel().SetTargets(["/Box/body"])
    hinge = UsdPhysics.RevoluteJoint.Define(stage, "/Box/hinge")
    hinge.CreateBody0Rel().SetTargets(["/Box/body"])
    hinge.CreateBody1Rel().SetTargets(["/Box/lid"])
    hinge.CreateLocalPos0Attr(Gf.Vec3f(0, 20.1, -15))  # the back edge (USD -Z is +Y once Z is up)
    hinge.CreateLocalPos1Attr(Gf.Vec3f(0, 20.1, -15))
    hinge.CreateAxisAttr("X")
    if limits:
        hinge.CreateLowerLimitAttr(-90.0)
        hinge.CreateUpperLimitAttr(0.0)
    stage.GetRootLayer().Save()
    return tmp_path / "box.usda"


def test_usd_twin_units_and_axes(tmp_path):
    twin = load_twin(_usd(tmp_path))
    [obj] = twin.scene.objects
    # named after the default prim; the empty world and the base's fixed joint to it are dropped
    assert obj.name == "Box" and [p.name for p in obj.parts] == ["lid"] and obj.source["root_link"] == "body"
    lid = obj.part("lid").joint
    assert lid.type == "revolute" and lid.limits == pytest.approx((-math.pi / 2, 0.0))  # degrees -> radians
    assert lid.axis == pytest.approx((1.0, 0.0, 0.0)) and lid.origin == pytest.approx((0.0, 0.15, 0.201))  # cm -> m, Y up -> Z up
    block = twin.collision.hulls("Box", "base")[0]
    assert block.extents == pytest.approx((0.4, 0.3, 0.2)) and block.bounds[0][2] == pytest.approx(0.0)
    assert twin.warnings == []
    tr = check_twin(twin)
    js = tr.report.joint("Box", "lid")
    # about +X from rest, negative q lifts the lid's front (-Y) edge: free; the range is [-pi/2, 0]
    assert js.free_range[0] == pytest.approx(-math.pi / 2) and tr.ok


def test_usd_instanceable_collider_is_read(tmp_path):
    """Isaac Sim assets keep colliders in instanceable references: read through the instance proxies."""
    from pxr import Gf, Usd, UsdGeom, UsdPhysics

    path = _usd(tmp_path)
    parts = Usd.Stage.CreateNew(str(tmp_path / "parts.usda"))
    UsdGeom.SetStageUpAxis(parts, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(parts, 0.01)
    parts.SetDefaultPrim(UsdGeom.Xform.Define(parts, "/lid_collision").GetPrim())
    plate = UsdGeom.Cube.Define(parts, "/lid_collision/plate")
    plate.CreateSizeAttr(1.0)
    plate.AddTranslateOp().Set(Gf.Vec3d(0, 20.6, 0))
    plate.AddScaleOp().Set(Gf.Vec3f(40, 1, 30))
    UsdPhysics.CollisionAPI.Apply(plate.GetPrim())
    parts.GetRootLayer().Save()
    stage = Usd.Stage.Open(str(path))
    stage.RemovePrim("/Box/lid/plate")
    holder = stage.DefinePrim("/Box/lid/collisions", "Xform")
    holder.GetReferences().AddReference("./parts.usda")
    holder.SetInstanceable(True)
    stage.GetRootLayer().Save()
    twin = load_twin(path)
    [lid] = twin.collision.hulls("Box", "lid")
    assert lid.extents == pytest.approx((0.4, 0.3, 0.01)) and lid.bounds[0][2] == pytest.approx(0.201)
    assert not [w for w in twin.warnings if w.code == "no_collision"] and check_twin(twin).ok
    parts = Usd.Stage.Open(str(tmp_path / "parts.usda"))
    UsdGeom.SetStageMetersPerUnit(parts, 1.0)  # the asset in metres, the stage in centimetres: composed unconverted
    parts.GetRootLayer().Save()
    [w] = [w for w in load_twin(path).warnings if w.code == "mesh_unit"]
    assert w.where == "layer parts.usda" and "metersPerUnit 1.0 while stage box.usda says 0.01" in w.message


def test_usd_joint_with_body0_only_holds_it_on_the_world(tmp_path):
    """UsdPhysics: a joint naming body0 alone joins that body to the world (body1 moves relative to body0)."""
    from pxr import Usd, UsdPhysics

    path = _usd(tmp_path)
    stage = Usd.Stage.Open(str(path))
    hinge = UsdPhysics.RevoluteJoint(stage.GetPrimAtPath("/Box/hinge"))
    hinge.GetBody0Rel().SetTargets(["/Box/lid"])
    hinge.GetBody1Rel().ClearTargets(True)
    hinge.GetLowerLimitAttr().Set(0.0)  # the world turns by [0, 90] deg relative to the lid: the lid by [-90, 0]
    hinge.GetUpperLimitAttr().Set(90.0)
    stage.GetRootLayer().Save()
    twin = load_twin(path)
    [lid] = [p for o in twin.scene.objects for p in o.parts if p.name == "lid"]
    assert lid.joint.type == "revolute" and lid.joint.axis == pytest.approx((-1.0, 0.0, 0.0)) and lid.joint.limits == pytest.approx((0.0, math.pi / 2))
    assert not [w for w in twin.warnings if w.code == "floating_base"] and check_twin(twin).ok


def test_usd_joint_on_a_static_prim_and_bad_targets(tmp_path):
    """A hinge whose body0 is a static collider (no RigidBodyAPI) holds the lid on the world."""
    from pxr import Usd, UsdPhysics

    path = _usd(tmp_path)
    stage = Usd.Stage.Open(str(path))
    stage.GetPrimAtPath("/Box/body").RemoveAPI(UsdPhysics.RigidBodyAPI)
    stage.RemovePrim("/Box/root")
    stage.GetRootLayer().Save()
    twin = load_twin(path)
    [lid] = [p for o in twin.scene.objects for p in o.parts if p.name == "lid"]
    assert lid.joint.type == "revolute" and lid.joint.limits == pytest.approx((-math.pi / 2, 0.0)) and check_twin(twin).ok
    for target, expected in (("/Box/nowhere", "body target /Box/nowhere does not exist"),
                             ("/Box/lid/plate", "body target /Box/lid/plate lies inside rigid body 'lid'")):
        UsdPhysics.RevoluteJoint(stage.GetPrimAtPath("/Box/hinge")).GetBody1Rel().SetTargets([target])
        stage.GetRootLayer().Save()
        with pytest.raises(TwinFormatError, match=expected):
            load_twin(path)


def test_usd_without_limits_or_units(tmp_path):
    path = _usd(tmp_path, limits=False)
    text = path.read_text()
    assert "metersPerUnit = 0.01\n" in text
    path.write_text(text.replace("metersPerUnit = 0.01\n", ""))
    twin = load_twin(path)
    codes = {w.code: w.message for w in twin.warnings}
    assert "metersPerUnit is not authored" in codes["mesh_unit"] and "full turn" in codes["joint_without_limits"]
    assert twin.scene.objects[0].part("lid").joint.type == "continuous"
    assert np.allclose(twin.collision.hulls("Box", "base")[0].extents, (0.4, 0.3, 0.2))  # USD's fallback is centimetres too


def test_usd_convex_decomposition_collider(tmp_path, coacd_cache):
    """A mesh collider that asks for approximation convexDecomposition is decomposed (FunArt's
    CoACD), so its cavity is not a defect; the reproduction is a named warning."""
    import trimesh
    from pxr import Usd, UsdGeom, UsdPhysics, Vt

    from twin_helpers import box_mesh, carcass_boxes

    carcass = trimesh.boolean.union([box_mesh(lo, hi) for lo, hi in carcass_boxes()], engine="manifold")
    stage = Usd.Stage.CreateNew(str(tmp_path / "shelf.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    body = UsdGeom.Xform.Define(stage, "/shelf")
    UsdPhysics.RigidBodyAPI.Apply(body.GetPrim())
    mesh = UsdGeom.Mesh.Define(stage, "/shelf/carcass")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(carcass.vertices.astype("float32")))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(carcass.faces), 3, dtype="int32")))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(carcass.faces.astype("int32").ravel()))
    UsdPhysics.CollisionAPI.Apply(mesh.GetPrim())
    UsdPhysics.MeshCollisionAPI.Apply(mesh.GetPrim()).CreateApproximationAttr(UsdPhysics.Tokens.convexDecomposition)
    UsdPhysics.FixedJoint.Define(stage, "/root").CreateBody1Rel().SetTargets(["/shelf"])
    stage.GetRootLayer().Save()
    twin = load_twin(tmp_path / "shelf.usda", cache_dir=coacd_cache)
    [w] = [w for w in twin.warnings if w.code == "collision_approximation"]
    assert "'convexDecomposition' decomposed by FunArt" in w.message and w.where == "link 'shelf' collider '/shelf/carcass'"
    pieces = twin.collision.hulls("shelf", "base")
    assert len(pieces) >= 5 and all(g.approximation == "convexDecomposition" for g in twin.geometry.values())
    tr = check_twin(twin)
    assert tr.ok and not any(c.nonconvex for c in tr.convexity.values())
