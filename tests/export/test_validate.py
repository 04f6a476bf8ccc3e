"""Validators: clean exports pass; each check catches a hand-made bad file."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET

import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics

from funart.export.mjcf import write_mjcf
from funart.export.urdf import write_urdf
from funart.export.usd import write_usd
from funart.export.validate import validate_mjcf, validate_urdf, validate_usd


@pytest.fixture(scope="module")
def exported(room_scene, room_collision, tmp_path_factory):
    root = tmp_path_factory.mktemp("exported")
    return {
        "urdf": write_urdf(room_scene, room_collision, root / "urdf").path,
        "mjcf": write_mjcf(room_scene, room_collision, root / "mjcf").path,
        "usd": write_usd(room_scene, room_collision, root / "usd").path,
    }


@pytest.fixture
def copy(exported, tmp_path):
    """A writable copy of one exported folder; returns its main file."""

    def make(fmt):
        dst = tmp_path / fmt
        shutil.copytree(exported[fmt].parent, dst)
        return dst / exported[fmt].name

    return make


def test_clean_exports_pass_every_check(exported):
    urdf = validate_urdf(exported["urdf"])
    assert urdf.ok, urdf.issues
    assert {"yourdfpy.validate", "yourdfpy.filenames", "mujoco.compile", "limits", "axis", "mass", "hulls"} <= set(urdf.passed)
    assert "check_urdf" in urdf.passed or "check_urdf" in urdf.skipped
    mjcf = validate_mjcf(exported["mjcf"])
    assert mjcf.ok and {"mujoco.compile", "mass", "hulls", "welded_base"} <= set(mjcf.passed), mjcf.issues
    usd = validate_usd(exported["usd"])
    assert usd.ok, usd.issues
    assert {"UsdValidation", "UsdPhysics.parse", "limits", "joint_frames", "mass", "colliders", "hulls", "stage"} <= set(usd.passed)
    assert usd.to_dict()["ok"] is True


def test_check_urdf_is_skipped_cleanly_when_absent(exported):
    report = validate_urdf(exported["urdf"], check_urdf_bin="no_such_check_urdf_binary")
    assert "check_urdf" in report.skipped and report.ok


# -- URDF ------------------------------------------------------------------------------------------
def _edit_urdf(path, fn):
    tree = ET.parse(path)
    fn(tree.getroot())
    tree.write(path)


def _joint(root, name):
    return next(j for j in root.iter("joint") if j.get("name") == name)


def _link(root, name):
    return next(l for l in root.iter("link") if l.get("name") == name)


def test_urdf_limit_order(copy):
    path = copy("urdf")
    _edit_urdf(path, lambda r: _joint(r, "cab__door").find("limit").set("lower", "2.0"))
    report = validate_urdf(path)
    assert [i.where for i in report.failed("limits")] == ["cab__door"]
    assert "lower limit 2 > upper limit" in report.failed("limits")[0].message


def test_urdf_missing_effort_is_caught_by_yourdfpy(copy):
    path = copy("urdf")
    _edit_urdf(path, lambda r: _joint(r, "cab__drawer").find("limit").attrib.pop("effort"))
    report = validate_urdf(path)
    assert report.failed("yourdfpy.validate") and report.failed("limits")


def test_urdf_zero_mass_and_bad_inertia(copy):
    path = copy("urdf")

    def edit(r):
        _link(r, "cab__door").find("inertial/mass").set("value", "0")
        I = _link(r, "cab__drawer").find("inertial/inertia")
        I.set("ixx", "0.001"), I.set("iyy", "0.001"), I.set("izz", "1.0")  # 0.001 + 0.001 < 1
    _edit_urdf(path, edit)
    report = validate_urdf(path)
    assert [i.where for i in report.failed("mass")] == ["cab__door"]
    assert [i.where for i in report.failed("inertia")] == ["cab__drawer"]
    assert report.failed("mujoco.compile")


def test_urdf_axis_not_unit(copy):
    path = copy("urdf")
    _edit_urdf(path, lambda r: _joint(r, "flapbox__flap").find("axis").set("xyz", "0 0 2"))
    assert [i.where for i in validate_urdf(path).failed("axis")] == ["flapbox__flap"]


def test_urdf_non_convex_collider_and_missing_file(copy):
    path = copy("urdf")
    folder = path.parent / "cab" / "meshes"
    shutil.copy(folder / "cab__base__visual.obj", folder / "cab__base__hull0.obj")  # a concave carcass
    (folder / "cab__door__hull0.obj").unlink()
    report = validate_urdf(path)
    wheres = [i.where for i in report.failed("hulls")]
    assert any("cab__base__hull0" in w for w in wheres) and any("cab__door__hull0" in w for w in wheres)
    assert report.failed("yourdfpy.filenames") and report.failed("mujoco.compile")


def test_urdf_broken_tree_fails_check_urdf(copy):
    if shutil.which("check_urdf") is None:
        pytest.skip("check_urdf not installed")
    path = copy("urdf")
    _edit_urdf(path, lambda r: _joint(r, "cab__door").find("parent").set("link", "no_such_link"))
    report = validate_urdf(path)
    assert report.failed("check_urdf")


# -- MJCF ------------------------------------------------------------------------------------------
def test_mjcf_free_base_and_planar_hull(copy):
    path = copy("mjcf")
    tree = ET.parse(path)
    base = next(b for b in tree.getroot().iter("body") if b.get("name") == "cab__base")
    ET.SubElement(base, "freejoint")
    tree.write(path)
    mesh = path.parent / "meshes" / "cab__door__hull0.obj"
    mesh.write_text("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0.1 0.1 0\nf 1 2 3\nf 2 4 3\nf 1 3 2\nf 2 3 4\n")
    report = validate_mjcf(path)
    assert [i.where for i in report.failed("welded_base")] == ["cab__base"]
    assert any(i.where == "cab__door__hull0" and "degenerate" in i.message for i in report.failed("hulls"))
    assert report.failed("mujoco.compile")  # Qhull fails on the planar hull


# -- USD -------------------------------------------------------------------------------------------
def _edit_usd(path, fn):
    stage = Usd.Stage.Open(str(path))
    fn(stage)
    stage.GetRootLayer().Save()


def test_usd_limit_order(copy):
    path = copy("usd")
    _edit_usd(path, lambda s: UsdPhysics.RevoluteJoint(s.GetPrimAtPath("/World/cab/joints/cab__door")).GetLowerLimitAttr().Set(120.0))
    report = validate_usd(path)
    assert report.passed.count("UsdValidation") == 1  # usd-core's validators do not catch it
    assert [i.where for i in report.failed("limits")] == ["/World/cab/joints/cab__door"]


def test_usd_joint_frames_must_coincide(copy):
    path = copy("usd")
    _edit_usd(path, lambda s: UsdPhysics.Joint(s.GetPrimAtPath("/World/flapbox/joints/flapbox__flap")).GetLocalPos1Attr().Set(Gf.Vec3f(0, 0.2, 0.31)))
    report = validate_usd(path)
    assert "UsdValidation" in report.passed
    issues = report.failed("joint_frames")
    assert [i.where for i in issues] == ["/World/flapbox/joints/flapbox__flap"] and "do not coincide" in issues[0].message


def test_usd_zero_mass_and_triangle_collider(copy):
    path = copy("usd")

    def edit(s):
        UsdPhysics.MassAPI(s.GetPrimAtPath("/World/cab/cab__drawer")).GetMassAttr().Set(0.0)
        hull = s.GetPrimAtPath("/World/cab/cab__door/collision/cab__door__hull0")
        UsdPhysics.MeshCollisionAPI(hull).GetApproximationAttr().Set(UsdPhysics.Tokens.none)
    _edit_usd(path, edit)
    report = validate_usd(path)
    assert [i.where for i in report.failed("mass")] == ["/World/cab/cab__drawer"]
    assert [i.where for i in report.failed("colliders")] == ["/World/cab/cab__door/collision/cab__door__hull0"]


def test_usd_degenerate_hull_and_stage_metadata(copy):
    path = copy("usd")

    def edit(s):
        mesh = UsdGeom.Mesh(s.GetPrimAtPath("/World/cab/cab__knob/collision/cab__knob__hull0"))
        mesh.GetPointsAttr().Set([Gf.Vec3f(0, 0, 0), Gf.Vec3f(1, 0, 0), Gf.Vec3f(0, 1, 0), Gf.Vec3f(1, 1, 0)])
        mesh.GetFaceVertexCountsAttr().Set([3, 3])
        mesh.GetFaceVertexIndicesAttr().Set([0, 1, 2, 1, 3, 2])
        UsdGeom.SetStageUpAxis(s, UsdGeom.Tokens.y)
    _edit_usd(path, edit)
    report = validate_usd(path)
    assert [i.where for i in report.failed("hulls")] == ["/World/cab/cab__knob/collision/cab__knob__hull0"]
    assert report.failed("stage")


def test_usd_dangling_body_is_caught_by_usd_validation(copy):
    path = copy("usd")
    _edit_usd(path, lambda s: UsdPhysics.Joint(s.GetPrimAtPath("/World/cab/joints/cab__drawer")).GetBody1Rel().SetTargets([Sdf.Path("/World/cab/nothing")]))
    report = validate_usd(path)
    assert any("JointInvalidPrimRel" in i.message or "non existent" in i.message for i in report.failed("UsdValidation"))
    assert report.failed("joint_frames")


# -- a body without collision geometry -------------------------------------------------------------
def test_every_format_names_a_body_without_collision_geometry(room_scene, room_collision, tmp_path):
    from funart.export.collision import CollisionResult, SceneCollision

    bare = SceneCollision(dict(room_collision.results))
    bare.results[("cab", "drawer")] = CollisionResult([], "none", ["no usable collision hull"])
    paths = {"urdf": write_urdf(room_scene, bare, tmp_path / "urdf").path, "mjcf": write_mjcf(room_scene, bare, tmp_path / "mjcf").path,
             "usd": write_usd(room_scene, bare, tmp_path / "usd").path}
    expected = {"urdf": ["cab__drawer"], "mjcf": ["cab__drawer"], "usd": ["/World/cab/cab__drawer"]}
    for fmt, validate in (("urdf", validate_urdf), ("mjcf", validate_mjcf), ("usd", validate_usd)):
        report = validate(paths[fmt])
        assert not report.ok and [i.where for i in report.failed("collision")] == expected[fmt], (fmt, report.issues)
        assert "no collision geometry" in report.failed("collision")[0].message


def test_check_hull_counts_the_pieces_of_a_collision_mesh():
    import trimesh

    from funart.export.fixtures import box
    from funart.export.validate import check_hull

    one = box((0, 0, 0), (0.1, 0.1, 0.1))
    two = trimesh.util.concatenate([one, box((0.2, 0, 0), (0.3, 0.1, 0.1))])
    assert check_hull("one", one) == []
    issues = check_hull("two", two)
    assert len(issues) == 1 and "several pieces" in issues[0].message and issues[0].where == "two"
