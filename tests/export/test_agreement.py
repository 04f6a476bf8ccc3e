"""Cross-format agreement: URDF, MJCF and USD read back to the same world-frame joints."""

from __future__ import annotations

import math
import shutil
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from pxr import Usd, UsdPhysics

from funart.errors import ExportError
from funart.export.agreement import JointRecord, check_agreement, compare, joints_from_scene
from funart.export.fixtures import tilted_flap
from funart.export.mjcf import write_mjcf
from funart.export.urdf import write_urdf
from funart.export.usd import write_usd
from funart.geometry import make_transform, rotation_about_axis
from funart.scene import SceneGraph

from .conftest import hull_collision


def _export_all(scene, collision, root):
    return {
        "urdf": write_urdf(scene, collision, root / "urdf").path,
        "mjcf": write_mjcf(scene, collision, root / "mjcf").path,
        "usd": write_usd(scene, collision, root / "usd").path,
    }


@pytest.fixture(scope="module")
def room_files(room_scene, room_collision, tmp_path_factory):
    return _export_all(room_scene, room_collision, tmp_path_factory.mktemp("agree"))


def test_room_formats_agree(room_scene, room_files):
    report = check_agreement(room_scene, room_files)
    assert report.ok, [str(d) for d in report.disagreements]
    assert report.sources == ["scene", "urdf", "mjcf", "usd"]
    for src in report.sources:
        assert set(report.records[src]) == {"cab__door", "cab__drawer", "cab__knob", "flapbox__flap"}
        assert report.records[src]["cab__knob"].type == "continuous"
        assert report.records[src]["cab__drawer"].type == "prismatic"
    usd_flap = report.records["usd"]["flapbox__flap"]
    assert usd_flap.upper == pytest.approx(1.2, abs=1e-6)  # degrees converted back
    assert report.to_dict()["ok"] is True


def test_arbitrary_tilted_axes_agree(tmp_path):
    rng = np.random.default_rng(7)
    objects = []
    for i, axis in enumerate([*rng.normal(size=(3, 3)), (-1.0, 0.0, 0.0), (0.0, 0.0, -1.0)]):
        yaw = rng.uniform(-np.pi, np.pi)
        T = make_transform(rotation_about_axis([0, 0, 1], yaw) @ rotation_about_axis([1, 0, 0], rng.uniform(-0.2, 0.2)), (i * 0.8, 1.0, 0.0))
        objects.append(tilted_flap(f"flap{i}", axis=axis, T_world_obj=T))
    scene = SceneGraph("tilted", objects)
    files = _export_all(scene, hull_collision(scene), tmp_path)
    report = check_agreement(scene, files)
    assert report.ok, [str(d) for d in report.disagreements]
    ref = joints_from_scene(scene)
    for name, rec in report.records["usd"].items():
        assert np.dot(rec.axis, ref[name].axis) > 1 - 1e-9  # same sign, not just the same line
    # per-object URDFs (object frame) placed by T_world_obj agree too
    per_object = check_agreement(scene, {"urdf": files["urdf"].parent})
    assert per_object.ok, [str(d) for d in per_object.disagreements]


def _copy(files, tmp_path, fmt):
    dst = tmp_path / fmt
    shutil.copytree(files[fmt].parent, dst)
    return dst / files[fmt].name


def test_disagreements_name_the_joint_and_both_values(room_scene, room_files, tmp_path):
    usd = _copy(room_files, tmp_path, "usd")
    stage = Usd.Stage.Open(str(usd))
    UsdPhysics.RevoluteJoint(stage.GetPrimAtPath("/World/cab/joints/cab__door")).GetUpperLimitAttr().Set(60.0)
    stage.GetRootLayer().Save()

    mjcf = _copy(room_files, tmp_path, "mjcf")
    tree = ET.parse(mjcf)
    flap = next(j for j in tree.getroot().iter("joint") if j.get("name") == "flapbox__flap")
    flap.set("axis", " ".join(str(-float(v)) for v in flap.get("axis").split()))  # sign flip
    drawer = next(j for j in tree.getroot().iter("joint") if j.get("name") == "cab__drawer")
    drawer.set("pos", "0 -0.3 0.7")  # moved ALONG a prismatic axis: irrelevant for prismatic joints
    tree.write(mjcf)

    urdf = _copy(room_files, tmp_path, "urdf")
    tree = ET.parse(urdf)
    door = next(j for j in tree.getroot().iter("joint") if j.get("name") == "cab__door")
    door.find("origin").set("xyz", "-0.29 -0.27 0.3")  # 8 mm off the hinge line
    knob = next(j for j in tree.getroot().iter("joint") if j.get("name") == "cab__knob")
    knob.set("type", "revolute")
    ET.SubElement(knob, "limit", lower="-1", upper="1", effort="1", velocity="1")
    tree.write(urdf)

    report = check_agreement(room_scene, {"urdf": urdf, "mjcf": mjcf, "usd": usd})
    assert not report.ok
    found = {(d.joint, d.field, d.source_b) for d in report.disagreements if d.source_a == "scene"}
    assert ("cab__door", "range", "usd") in found
    assert ("flapbox__flap", "axis", "mjcf") in found
    assert ("cab__door", "anchor", "urdf") in found
    assert ("cab__knob", "type", "urdf") in found
    assert not any(j == "cab__drawer" for j, _, _ in found)
    rng = next(d for d in report.disagreements if d.joint == "cab__door" and d.field == "range" and d.source_b == "usd")
    assert rng.value_a == (0.0, pytest.approx(math.pi / 2)) and rng.value_b[1] == pytest.approx(math.radians(60), abs=1e-6)
    anchor = next(d for d in report.disagreements if d.joint == "cab__door" and d.field == "anchor" and d.source_b == "urdf")
    assert "0.008" in anchor.detail
    with pytest.raises(ExportError, match="cab__door"):
        report.raise_if_disagree()


def test_missing_joint_nan_range_and_unreadable_file(room_scene, room_files, tmp_path):
    a = {"j": JointRecord("j", "revolute", (0, 0, 1), (0, 0, 0), 0.0, 1.0)}
    b = {"j": JointRecord("j", "revolute", (0, 0, 1), (0, 0, 0), 0.0, float("nan")), "k": JointRecord("k", "prismatic", (1, 0, 0), (0, 0, 0), 0, 1)}
    fields = {(d.joint, d.field) for d in compare(a, b, "a", "b")}
    assert fields == {("j", "range"), ("k", "presence")}
    broken = tmp_path / "broken.usda"
    broken.write_text("#usda 1.0\nnot usd at all {{{")
    report = check_agreement(room_scene, {"usd": broken})
    assert "usd" in report.skipped and not report.ok
    with pytest.raises(ExportError, match="unknown format"):
        check_agreement(room_scene, {"sdf": broken})
