"""URDF twins: mesh references (package://, file://, relative), missing meshes, limits, units,
FIE links, unsafe XML: each a one-line error or a named warning."""

from __future__ import annotations

import math

import numpy as np
import pytest
import trimesh

from funart.cli import main
from funart.errors import TwinFormatError
from funart.twins import load_twin
from funart.twins.check import check_twin
from funart.twins.paths import PackageResolver, parse_package_dirs
from twin_helpers import box_cabinet_urdf, drawer_front, write_obj


def codes(twin) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for w in twin.warnings:
        out.setdefault(w.code, []).append(f"{w.where}: {w.message}")
    return out


def test_box_cabinet_reads_and_checks_clean(tmp_path):
    twin = load_twin(box_cabinet_urdf(tmp_path))
    [obj] = twin.scene.objects
    assert obj.name == "boxcab" and [p.name for p in obj.parts] == ["drawer"]
    drawer = obj.part("drawer")
    assert drawer.label == "drawer" and drawer.joint.type == "prismatic" and drawer.joint.limits == (0.0, 0.2)
    assert drawer.joint.axis == pytest.approx((0.0, -1.0, 0.0))
    # the fixed "drawer_handle" link is a FIE of the drawer: its faces on the drawer's mesh, its box on its body
    [fie] = drawer.fies
    assert fie.name == "drawer_handle" and fie.label == "handle"
    assert np.all(drawer.mesh.triangles_center[fie.face_indices][:, 1] < -0.15)
    assert len(twin.collision.hulls("boxcab", "drawer")) == 3 and len(twin.collision.hulls("boxcab", "base")) == 5
    assert twin.warnings == [] and twin.joints == {"boxcab/drawer": "drawer_slide"}
    tr = check_twin(twin)
    assert tr.ok and tr.report.joint("boxcab", "drawer").free_fraction == 1.0


def test_missing_mesh_is_one_line_naming_link_and_path(tmp_path, capsys):
    urdf = box_cabinet_urdf(tmp_path, front_uri="meshes/nope.obj")
    with pytest.raises(TwinFormatError) as exc:
        load_twin(urdf)
    msg = str(exc.value)
    assert "\n" not in msg and "link 'drawer'" in msg and "'meshes/nope.obj' not found" in msg and str(tmp_path / "meshes" / "nope.obj") in msg
    assert main(["check", str(urdf), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("funart check: error: boxcab.urdf: link 'drawer' visual mesh") and not (tmp_path / "out").exists()


def test_package_paths(tmp_path, monkeypatch):
    pkg = tmp_path / "ws" / "src" / "cab_description"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "package.xml").write_text('<?xml version="1.0"?>\n<package format="3"><name>cab_description</name><version>0.1.0</version></package>\n')
    urdf = box_cabinet_urdf(pkg / "urdf", front_uri="package://cab_description/meshes/front.obj", write_front=False)
    from twin_helpers import write_obj

    write_obj(pkg / "meshes" / "front.obj", drawer_front())
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    # 1. a package.xml above the URDF
    twin = load_twin(urdf)
    assert twin.geometry["boxcab__drawer__hull0"].path == str(pkg / "meshes" / "front.obj")
    assert twin.geometry["boxcab__drawer__hull0"].file == "package://cab_description/meshes/front.obj"
    # 2. a URDF elsewhere: ROS_PACKAGE_PATH, or --package-dir
    other = tmp_path / "elsewhere"
    other.mkdir()
    moved = other / "boxcab.urdf"
    moved.write_text(urdf.read_text())
    with pytest.raises(TwinFormatError, match=r"package 'cab_description' not found \(no package.xml named 'cab_description' .*ROS_PACKAGE_PATH unset; give --package-dir cab_description=PATH"):
        load_twin(moved)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ws" / "src"))
    assert load_twin(moved).geometry["boxcab__drawer__hull0"].path == str(pkg / "meshes" / "front.obj")
    monkeypatch.delenv("ROS_PACKAGE_PATH")
    assert load_twin(moved, parse_package_dirs([f"cab_description={pkg}"])).geometry["boxcab__drawer__hull0"].path == str(pkg / "meshes" / "front.obj")
    assert main(["check", str(moved), "--out", str(tmp_path / "out"), "--quiet", "--no-pictures", "--package-dir", f"cab_description={pkg}"]) == 3  # read; its drawer leaves_parent
    with pytest.raises(TwinFormatError, match="expected NAME=PATH"):
        parse_package_dirs(["cab_description"])


def test_package_found_by_folder_name_is_named(tmp_path, monkeypatch):
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    pkg = tmp_path / "cab_description"  # copied from a repository without its package.xml
    write_obj(pkg / "meshes" / "front.obj", drawer_front())
    twin = load_twin(box_cabinet_urdf(pkg / "urdf", front_uri="package://cab_description/meshes/front.obj", write_front=False))
    assert twin.geometry["boxcab__drawer__hull0"].path == str(pkg / "meshes" / "front.obj")
    assert codes(twin)["package_guess"] == [f"package 'cab_description': no package.xml names it: the URDF's ancestor folder {pkg} is taken as its root"]


def test_gazebo_model_paths(tmp_path, monkeypatch):
    for var in ("GZ_SIM_RESOURCE_PATH", "IGN_GAZEBO_RESOURCE_PATH", "GAZEBO_MODEL_PATH"):
        monkeypatch.delenv(var, raising=False)
    models = tmp_path / "models"
    write_obj(models / "cab" / "meshes" / "front.obj", drawer_front())
    urdf = box_cabinet_urdf(tmp_path / "robot", front_uri="model://cab/meshes/front.obj", write_front=False)
    with pytest.raises(TwinFormatError, match=r"Gazebo model 'cab' not found .*give --package-dir cab=PATH\)$"):
        load_twin(urdf)  # no model.config yet: a folder of that name is not a Gazebo model
    (models / "cab" / "model.config").write_text("<model><name>cab</name></model>")
    with pytest.raises(TwinFormatError, match="Gazebo model 'cab' not found"):
        load_twin(urdf)
    monkeypatch.setenv("GZ_SIM_RESOURCE_PATH", str(models))
    assert load_twin(urdf).geometry["boxcab__drawer__hull0"].path == str(models / "cab" / "meshes" / "front.obj")
    monkeypatch.delenv("GZ_SIM_RESOURCE_PATH")
    assert load_twin(urdf, {"cab": models / "cab"}).geometry["boxcab__drawer__hull0"].path == str(models / "cab" / "meshes" / "front.obj")


def test_mesh_name_differing_in_case_is_pointed_out(tmp_path):
    write_obj(tmp_path / "Meshes" / "Front.OBJ", drawer_front())
    with pytest.raises(TwinFormatError) as exc:
        load_twin(box_cabinet_urdf(tmp_path, front_uri="meshes/front.obj", write_front=False))
    msg = str(exc.value)
    assert f"not found (tried {tmp_path / 'meshes' / 'front.obj'}); {tmp_path / 'Meshes' / 'Front.OBJ'} exists: file names are case-sensitive" in msg
    write_obj(tmp_path / "Meshes" / "FRONT.obj", drawer_front())  # two candidates: no guess
    with pytest.raises(TwinFormatError, match=r"not found \(tried [^)]*\)$"):
        load_twin(box_cabinet_urdf(tmp_path, front_uri="meshes/front.obj", write_front=False))


def test_file_uri_and_relative_paths(tmp_path):
    resolver = PackageResolver(tmp_path, {}, {})
    (tmp_path / "m").mkdir()
    (tmp_path / "m" / "a b.obj").write_text("v 0 0 0\n")
    assert resolver.resolve("m/a b.obj", "x") == tmp_path / "m" / "a b.obj"
    assert resolver.resolve(f"file://{tmp_path}/m/a%20b.obj", "x") == tmp_path / "m" / "a b.obj"
    with pytest.raises(TwinFormatError, match="unsupported URI scheme"):
        resolver.resolve("http://example.com/a.obj", "x")
    urdf = box_cabinet_urdf(tmp_path / "cab", front_uri=f"file://{tmp_path / 'cab' / 'meshes' / 'front.obj'}")
    assert load_twin(urdf).geometry["boxcab__drawer__hull0"].kind == "mesh"


def test_joint_without_limits(tmp_path):
    # a prismatic joint without <limit>: named warning, swept over +- its extent along the axis
    twin = load_twin(box_cabinet_urdf(tmp_path / "a", drawer_limit=None))
    [msg] = codes(twin)["joint_without_limits"]
    j = twin.scene.objects[0].part("drawer").joint
    assert "joint 'drawer_slide'" in msg and j.type == "prismatic" and j.lower == -j.upper and 0.25 < j.upper < 0.35
    assert "boxcab/drawer" in twin.spans
    tr = check_twin(twin)  # pushed in, the drawer hits the carcass' back panel
    js = tr.report.joint("boxcab", "drawer")
    assert js.lower == j.lower and js.first_contact_lower is not None and js.first_contact_lower.partner == "boxcab__base"
    assert tr.to_dict()["joints"][0]["span"] == twin.spans["boxcab/drawer"]
    # a revolute joint without <limit>: a continuous joint, a full turn
    twin = load_twin(box_cabinet_urdf(tmp_path / "b", drawer_limit=None, drawer_type="revolute"))
    assert "full turn" in codes(twin)["joint_without_limits"][0]
    assert twin.scene.objects[0].part("drawer").joint.type == "continuous"
    # <limit> without lower / upper is [0, 0] in URDF: cannot move, not checked
    twin = load_twin(box_cabinet_urdf(tmp_path / "c", drawer_limit='<limit effort="1" velocity="1"/>'))
    [msg] = codes(twin)["joint_zero_range"]
    assert "[0, 0]" in msg and "not checked" in msg and twin.not_checked == {"boxcab/drawer": "range [0, 0] m"}
    tr = check_twin(twin)
    assert tr.report.joints == [] and tr.report.objects[0].skipped == {"drawer": "not checked: range [0, 0] m"}
    # a range without the rest pose: swept over the range and rest, named
    twin = load_twin(box_cabinet_urdf(tmp_path / "d", drawer_limit='<limit lower="0.05" upper="0.2" effort="1" velocity="1"/>'))
    assert "rest_outside_limits" in codes(twin) and twin.scene.objects[0].part("drawer").joint.limits == (0.0, 0.2)


def test_mesh_in_millimetres_is_named(tmp_path):
    front_mm = drawer_front()
    front_mm.vertices *= 1000.0  # exported from CAD in mm, referenced without a scale
    twin = load_twin(box_cabinet_urdf(tmp_path / "mm", front_mesh=front_mm))
    [msg] = codes(twin)["mesh_unit"]
    assert "link 'drawer' mesh 'meshes/front.obj'" in msg and "millimetres" in msg and 'scale="0.001' in msg
    # with the scale the same file is fine
    twin = load_twin(box_cabinet_urdf(tmp_path / "scaled", front_mesh=front_mm, scale="0.001 0.001 0.001"))
    assert "mesh_unit" not in codes(twin)
    assert twin.geometry["boxcab__drawer__hull0"].mesh.extents.max() < 0.5


def _collada_mm(path, mesh):
    """``mesh`` (m) written as a COLLADA file in millimetres with ``<unit meter="0.001">``, as CAD exports do."""
    mm = mesh.copy()
    mm.vertices *= 1000.0
    text = trimesh.exchange.dae.export_collada(mm)
    text = text.decode() if isinstance(text, bytes) else text
    assert "<asset>" in text and "<unit" not in text
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.replace("<asset>", '<asset><unit meter="0.001" name="millimeter"/>', 1))


def test_collada_unit_is_applied(tmp_path):
    _collada_mm(tmp_path / "mm" / "meshes" / "front.dae", drawer_front())
    twin = load_twin(box_cabinet_urdf(tmp_path / "mm", front_uri="meshes/front.dae", write_front=False))
    assert "mesh_unit" not in codes(twin)
    assert twin.geometry["boxcab__drawer__hull0"].mesh.bounds == pytest.approx(drawer_front().bounds, abs=1e-9)
    # the unit and a <mesh scale> both apply (as in RViz): the scale applied twice is named
    twin = load_twin(box_cabinet_urdf(tmp_path / "mm", front_uri="meshes/front.dae", write_front=False, scale="0.001 0.001 0.001"))
    assert "1e+03x smaller" in " ".join(codes(twin)["mesh_unit"])


def test_link_without_collision_is_named_even_when_its_handle_collides(tmp_path):
    path = box_cabinet_urdf(tmp_path)
    text = path.read_text()
    start, end = text.index('<link name="drawer">'), text.index('<link name="drawer_handle">')
    path.write_text(text[:start] + '<link name="drawer"><visual><geometry><mesh filename="meshes/front.obj"/></geometry></visual></link>\n  ' + text[end:])
    twin = load_twin(path)
    assert codes(twin)["no_collision"] == ["link 'drawer': has visual geometry but no collision geometry: nothing of it can collide"]
    assert len(twin.collision.hulls("boxcab", "drawer")) == 1  # the fixed handle link's grip, on the drawer's body


@pytest.mark.parametrize("edit, named", [
    (('filename="meshes/front.obj"', 'filename="$(find cab)/meshes/front.obj"'), '<mesh filename="$(find cab)/meshes/front.obj"> (line 4)'),
    (('upper="0.2"', 'upper="${travel}"'), '<limit upper="${travel}"> (line 6)'),
    (('<link name="carcass">', '<xacro:property name="travel" value="0.2"/><link name="carcass">'), "<xacro:property> (line 3)"),
])
def test_unexpanded_xacro_is_one_line(tmp_path, capsys, edit, named):
    path = box_cabinet_urdf(tmp_path)
    path.write_text(path.read_text().replace('<robot name="boxcab">', '<robot name="boxcab" xmlns:xacro="http://www.ros.org/wiki/xacro">').replace(*edit))
    assert main(["check", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"{named} is unexpanded xacro; expand it first" in err and not (tmp_path / "out").exists()


def test_xacro_left_in_gazebo_tags_is_not_read(tmp_path):
    path = box_cabinet_urdf(tmp_path)
    path.write_text(path.read_text().replace("</robot>", '<gazebo><plugin filename="$(find cab)/lib.so" name="p"/></gazebo></robot>'))
    assert load_twin(path).scene.objects[0].part("drawer").joint.type == "prismatic"


@pytest.mark.parametrize("kind, upper, named", [
    ("revolute", "90", "range [0, 90] rad is 14.3 turns: probably degrees read as radians ([0, 1.571] rad if so)"),
    ("prismatic", "200", "travel [0, 200] m while the object measures 0.4 m: probably millimetres ([0, 0.2] m if so)"),
])
def test_limits_in_another_unit_are_named(tmp_path, kind, upper, named):
    twin = load_twin(box_cabinet_urdf(tmp_path, drawer_type=kind, drawer_limit=f'<limit lower="0" upper="{upper}" effort="1" velocity="1"/>'))
    assert codes(twin)["limit_unit"] == [f"joint 'drawer_slide': {named}; checked as given"]
    assert twin.scene.objects[0].part("drawer").joint.limits == (0.0, float(upper))  # not clamped
    assert "limit_unit" not in codes(load_twin(box_cabinet_urdf(tmp_path / "fine")))
    wrist = '<limit lower="-6.2832" upper="6.2832" effort="1" velocity="1"/>'  # two turns, as a UR arm's wrist: not a unit slip
    assert "limit_unit" not in codes(load_twin(box_cabinet_urdf(tmp_path / "wrist", drawer_type="revolute", drawer_limit=wrist)))


def test_unsafe_or_broken_xml_is_refused(tmp_path):
    bomb = tmp_path / "bomb.urdf"
    bomb.write_text('<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;">]>\n<robot name="&b;"><link name="x"/></robot>\n')
    with pytest.raises(TwinFormatError, match="refused unsafe XML"):
        load_twin(bomb)
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(TwinFormatError, match="not well-formed XML"):
        load_twin(broken)
    two_roots = tmp_path / "two.urdf"
    two_roots.write_text("<robot name='x'><link name='a'/><link name='b'/></robot>")
    with pytest.raises(TwinFormatError, match=r"expected one root link .*found a, b"):
        load_twin(two_roots)
    (tmp_path / "robot.urdf.xacro").write_text("<robot/>")
    with pytest.raises(TwinFormatError, match="expand it first"):
        load_twin(tmp_path / "robot.urdf.xacro")


def test_revolute_door_sweeps_like_funart_scenes(tmp_path):
    """A hinged door in a hand-written URDF: opening outward is free, inward it hits the carcass."""
    urdf = tmp_path / "door.urdf"
    urdf.write_text("""<robot name="cupboard">
  <link name="body"><collision><origin xyz="0 0.25 0.5"/><geometry><box size="0.6 0.5 1.0"/></geometry></collision></link>
  <link name="door"><collision><origin xyz="0.3 -0.01 0"/><geometry><box size="0.6 0.02 1.0"/></geometry></collision></link>
  <joint name="hinge" type="revolute"><parent link="body"/><child link="door"/><origin xyz="-0.3 -0.002 0.5"/><axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/></joint>
</robot>""")
    tr = check_twin(load_twin(urdf))
    js = tr.report.joint("cupboard", "door")
    assert js.joint_type == "revolute" and js.free_range[0] == pytest.approx(-1.5) and js.free_range[1] < 0.1
    assert "wrong_range" in js.flags and js.first_contact_upper.partner == "cupboard__base"
    assert math.isclose(js.upper, 1.5)


def test_check_cli_options_on_a_twin(tmp_path, capsys):
    urdf = box_cabinet_urdf(tmp_path / "cab")
    rc = main(["check", str(urdf), "--out", str(tmp_path / "out"), "--quiet", "--no-pictures", "--swept-volumes"])
    assert rc == 3 and (tmp_path / "out" / "swept" / "boxcab__drawer.stl").is_file()  # flagged: leaves_parent
    capsys.readouterr()
    assert main(["check", str(urdf), "--out", str(tmp_path / "out2"), "--quiet", "--clip-ranges"]) == 2
    assert "--clip-ranges: not for a twin" in capsys.readouterr().err and not (tmp_path / "out2").exists()


def test_axis_not_unit_and_flat_collision(tmp_path):
    urdf = box_cabinet_urdf(tmp_path, front_uri="meshes/plate.obj", write_front=False)
    plate = trimesh.Trimesh([[-0.1, -0.15, 0.1], [0.1, -0.15, 0.1], [0.1, -0.15, 0.2], [-0.1, -0.15, 0.2]], [[0, 1, 2], [0, 2, 3]])
    from twin_helpers import write_obj

    write_obj(tmp_path / "meshes" / "plate.obj", plate)  # a flat quad: MuJoCo refuses to build its hull
    urdf.write_text(urdf.read_text().replace('<axis xyz="0 -1 0"/>', '<axis xyz="0 -0.1 0"/>'))
    twin = load_twin(urdf)
    found = codes(twin)
    assert "has length 0.1: normalised" in found["axis_not_unit"][0]
    assert twin.scene.objects[0].part("drawer").joint.axis == pytest.approx((0.0, -1.0, 0.0))
    [flat] = found["flat_collision"]
    assert "link 'drawer' collision mesh 'meshes/plate.obj'" in flat and "thickened to 1 mm" in flat and "coplanar" in flat
    assert twin.geometry["boxcab__drawer__hull0"].mesh.extents.min() == pytest.approx(0.001, abs=1e-6)
    assert check_twin(twin).ok  # MuJoCo compiles and sweeps it


@pytest.mark.parametrize("thickness_m, warned", [(0.00097, False), (0.0004, True)])
def test_thin_collision_meshes_near_the_thickening_are_taken_as_given(tmp_path, thickness_m, warned):
    """FunArt's exports thicken flat hulls to exactly 1 mm, and an OBJ round trip shaves a few
    micrometres off: such a hull is no flat_collision (an oven's export read back gave 57)."""
    urdf = box_cabinet_urdf(tmp_path, front_uri="meshes/plate.obj", write_front=False)
    from twin_helpers import box_mesh, write_obj

    write_obj(tmp_path / "meshes" / "plate.obj", box_mesh((-0.1, -0.15 - thickness_m, 0.1), (0.1, -0.15, 0.2)))
    twin = load_twin(urdf)
    flat = codes(twin).get("flat_collision", [])
    assert bool(flat) == warned, flat
    if warned:
        assert "0.4 mm thick): thinner than the 1 mm a sweep's contacts resolve" in flat[0]
    assert twin.geometry["boxcab__drawer__hull0"].mesh.extents.min() == pytest.approx(0.001 if warned else thickness_m, abs=1e-6)


def test_visual_elements_named_as_handles_are_fies(tmp_path):
    urdf = box_cabinet_urdf(tmp_path)
    knob = '<visual name="knob-7"><origin xyz="0.1 -0.17 0.15"/><geometry><box size="0.02 0.02 0.02"/></geometry></visual>'
    urdf.write_text(urdf.read_text().replace('<link name="drawer">', f'<link name="drawer">{knob}'))
    drawer = load_twin(urdf).scene.objects[0].part("drawer")
    assert sorted((f.name, f.label) for f in drawer.fies) == [("drawer_handle", "handle"), ("knob_7", "knob")]
    knob_fie = [f for f in drawer.fies if f.label == "knob"][0]
    assert np.allclose(drawer.mesh.triangles_center[knob_fie.face_indices].mean(0), (0.1, -0.17, 0.15), atol=1e-6)


def test_jointed_elements_are_jointed_fies_of_their_owner(tmp_path):
    """A knob on its own continuous joint and a lever handle on a hinge (FunArt's own exports write
    jointed FIEs as such links) are FIEs of the link they hang on, with their joints, never parts
    (CONVENTIONS "Functional elements"); the check sweeps them as jointed FIEs, and reports them."""
    urdf = box_cabinet_urdf(tmp_path)
    dial = '<origin xyz="0.1 0 0.31"/><geometry><cylinder radius="0.02" length="0.02"/></geometry>'
    lever = '<origin xyz="0 -0.19 0.15"/><geometry><box size="0.06 0.01 0.01"/></geometry>'
    extra = (f'<link name="top_knob"><visual name="top_knob__visual">{dial}</visual><collision>{dial}</collision></link>'
             f'<link name="drawer0_handle"><visual name="drawer0_handle__visual">{lever}</visual><collision>{lever}</collision></link>'
             '<joint name="top_knob" type="continuous"><parent link="carcass"/><child link="top_knob"/><origin xyz="0.1 0 0.31"/><axis xyz="0 0 1"/></joint>'
             '<joint name="drawer0_handle" type="revolute"><parent link="drawer"/><child link="drawer0_handle"/><origin xyz="0 -0.19 0.15"/>'
             '<axis xyz="0 1 0"/><limit lower="0" upper="0.5" effort="1" velocity="1"/></joint>')
    urdf.write_text(urdf.read_text().replace("</robot>", extra + "</robot>"))
    twin = load_twin(urdf)
    obj = twin.scene.objects[0]
    assert [p.name for p in obj.parts] == ["drawer"]
    elements = {f.name: (f.label, f.joint.type, f.joint.parent) for _, f in obj.jointed_fies}
    assert elements == {"top_knob": ("knob", "continuous", "base"), "drawer0_handle": ("handle", "revolute", "drawer")}
    assert [f.name for f in obj.base_fies if f.joint is not None] == ["top_knob"]
    lever_fie = next(f for f in obj.part("drawer").fies if f.name == "drawer0_handle")
    assert (lever_fie.joint.lower, lever_fie.joint.upper) == pytest.approx((0.0, 0.5))
    # the lever's visual origin is in its link's frame, which sits at its joint's origin: (0, -0.19, 0.15) twice
    assert np.allclose(obj.part("drawer").mesh.triangles_center[lever_fie.face_indices].mean(0), (0, -0.38, 0.30), atol=1e-6)
    assert [f.name for f in obj.part("drawer").fies].count("drawer0_handle") == 1  # its visual is not a second FIE
    tr = check_twin(twin)
    assert [j.part for j in tr.report.joints] == ["drawer"]
    assert sorted(j.part for j in tr.report.fie_joints) == ["drawer0_handle", "top_knob"]
    rows = {r["joint"]: r for r in tr.joint_rows()}
    assert rows[f"{obj.name}/top_knob"]["element"] and rows[f"{obj.name}/top_knob"]["source_joint"] == "top_knob"
    assert not rows[f"{obj.name}/drawer"]["element"]


def test_a_file_that_is_neither_scene_nor_twin_is_one_line(tmp_path, capsys):
    mesh = write_obj(tmp_path / "front.obj", drawer_front())
    for argv in (["check", str(mesh), "--out", str(tmp_path / "out")], ["plan", str(mesh), "a/b=0.1"]):
        assert main(argv) == 2
        [line] = capsys.readouterr().err.strip().splitlines()
        assert "front.obj: expected a scene folder (scene_graph.json) or a twin: a .urdf" in line
