"""PartNet-Mobility importer: a synthetic object folder built here, and the 59 shared objects.

The synthetic folder mimics the published layout (PartNet native frame Y-up with the front at
+z, a fixed base joint with rpy (pi/2, 0, -pi/2), visual names "<node>-<id>") so that frames,
scale, nested joints, FIEs and the rest-outside-range rule are checked without ../shared.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from funart.datasets.partnet_mobility import (
    SIZE_TABLE,
    category_label,
    fie_label,
    iter_partnet_mobility,
    load_partnet_mobility,
    part_label,
    read_index,
    size_for,
)
from funart.errors import InputError
from funart.scene import load_scene, save_scene, single_object_scene


# ------------------------------------------------------------------------------------------------
# a synthetic object folder
# ------------------------------------------------------------------------------------------------
def _write_box(path: Path, lo, hi) -> None:
    box = trimesh.creation.box(bounds=np.array([lo, hi], dtype=float))
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in box.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in box.faces]
    path.write_text("\n".join(lines) + "\n")


# Native-frame geometry (x width, y up, z depth with the front at z = +0.3), units.
BOXES = {
    "body": ((-0.5, -0.4, -0.3), (0.5, 0.4, 0.3)),
    "door": ((-0.5, -0.4, 0.3), (0.0, 0.4, 0.32)),
    "handle": ((-0.1, -0.1, 0.32), (-0.05, 0.1, 0.36)),
    "drawer": ((0.05, -0.35, -0.25), (0.45, 0.0, 0.3)),
    "knob": ((0.2, -0.2, 0.3), (0.3, -0.1, 0.34)),
    "rack": ((0.05, 0.05, -0.25), (0.45, 0.35, 0.25)),
}
HINGE = (-0.5, 0.0, 0.31)


def _visual(name: str, stem: str, offset=(0.0, 0.0, 0.0)) -> str:
    return (
        f'<visual name="{name}"><origin xyz="{offset[0]} {offset[1]} {offset[2]}"/>'
        f'<geometry><mesh filename="textured_objs/{stem}.obj"/></geometry></visual>'
    )


def make_object(folder: Path) -> Path:
    """A cabinet: door (revolute) with a handle leaf, drawer (prismatic) with a knob link on its
    own continuous joint (an FIE of the drawer), and a rack whose rest lies outside its range
    [0.1, 0.5]."""
    (folder / "textured_objs").mkdir(parents=True)
    for stem, (lo, hi) in BOXES.items():
        _write_box(folder / "textured_objs" / f"{stem}.obj", lo, hi)
    neg_hinge = tuple(-h for h in HINGE)
    urdf = f"""<?xml version="1.0" ?>
<robot name="synthetic">
  <link name="base"/>
  <link name="link_0">{_visual("door_frame-4", "door", neg_hinge)}{_visual("handle-5", "handle", neg_hinge)}</link>
  <joint name="joint_0" type="revolute">
    <origin xyz="{HINGE[0]} {HINGE[1]} {HINGE[2]}"/><axis xyz="0 -1 0"/>
    <child link="link_0"/><parent link="link_9"/><limit lower="0.0" upper="1.5707963267948966"/>
  </joint>
  <link name="link_1">{_visual("drawer_front-6", "drawer")}</link>
  <joint name="joint_1" type="prismatic">
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <child link="link_1"/><parent link="link_9"/><limit lower="0" upper="0.4"/>
  </joint>
  <link name="link_2">{_visual("knob-7", "knob", (-0.25, 0.15, -0.3))}</link>
  <joint name="joint_2" type="continuous">
    <origin xyz="0.25 -0.15 0.3"/><axis xyz="0 0 1"/>
    <child link="link_2"/><parent link="link_1"/>
  </joint>
  <link name="link_3">{_visual("shelf-8", "rack")}</link>
  <joint name="joint_3" type="prismatic">
    <origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <child link="link_3"/><parent link="link_9"/><limit lower="0.1" upper="0.5"/>
  </joint>
  <link name="link_9">{_visual("frame-3", "body")}</link>
  <joint name="joint_9" type="fixed">
    <origin rpy="1.570796326794897 0 -1.570796326794897" xyz="0 0 0"/>
    <child link="link_9"/><parent link="base"/>
  </joint>
</robot>
"""
    (folder / "mobility.urdf").write_text(urdf)
    leaf = lambda i, name, objs: {"id": i, "name": name, "text": name, "objs": objs}  # noqa: E731
    result = [
        {
            "id": 0,
            "name": "cabinet",
            "text": "Cabinet",
            "children": [
                leaf(3, "frame", ["body"]),
                {"id": 1, "name": "door", "text": "Door", "children": [leaf(4, "door_frame", ["door"]), leaf(5, "handle", ["handle"])]},
                {"id": 2, "name": "drawer", "text": "Drawer", "children": [leaf(6, "drawer_front", ["drawer"]), leaf(7, "knob", ["knob"])]},
                leaf(8, "shelf", ["rack"]),
            ],
        }
    ]
    (folder / "result.json").write_text(json.dumps(result))
    mobility = [
        {"id": 0, "parent": 9, "joint": "hinge", "name": "door", "jointData": {"axis": {"origin": list(HINGE), "direction": [0, -1, 0]}, "limit": {"a": 0, "b": 90, "noLimit": False}}},
        {"id": 1, "parent": 9, "joint": "slider", "name": "drawer", "jointData": {"axis": {"origin": [0, 0, 0], "direction": [0, 0, 1]}, "limit": {"a": 0, "b": 0.4, "noLimit": False}}},
        {"id": 2, "parent": 1, "joint": "hinge", "name": "knob", "jointData": {"axis": {"origin": [0.25, -0.15, 0.3], "direction": [0, 0, 1]}, "limit": {"a": 0, "b": 0, "noLimit": True}}},
        {"id": 3, "parent": 9, "joint": "slider", "name": "shelf", "jointData": {"axis": {"origin": [0, 0, 0], "direction": [0, 0, 1]}, "limit": {"a": 0.1, "b": 0.5, "noLimit": False}}},
        {"id": 9, "parent": -1, "joint": "heavy", "name": "frame", "jointData": {}},
    ]
    (folder / "mobility_v2.json").write_text(json.dumps(mobility))
    (folder / "semantics.txt").write_text("link_0 hinge rotation_door\nlink_1 slider drawer\nlink_2 hinge knob\nlink_3 slider shelf\nlink_9 heavy furniture_body\n")
    (folder / "meta.json").write_text(json.dumps({"model_cat": "StorageFurniture", "model_id": "synthetic"}))
    return folder


@pytest.fixture
def synthetic(tmp_path: Path) -> Path:
    return make_object(tmp_path / "90001")


@pytest.fixture
def synthetic_obj(synthetic: Path):
    return load_partnet_mobility(synthetic)


def test_synthetic_structure_labels_and_nesting(synthetic_obj):
    obj = synthetic_obj
    assert obj.name == "pm_90001" and obj.category == "storage_furniture"
    assert {p.name: (p.label, p.joint.type) for p in obj.parts} == {
        "door0": ("door", "revolute"),
        "drawer0": ("drawer", "prismatic"),
        "drawer1": ("drawer", "prismatic"),
    }
    assert obj.part("drawer1").extras["source_label"] == "shelf"
    # the knob link is an FIE of the drawer with its own continuous joint, never a part
    (knob,) = [f for f in obj.part("drawer0").fies if f.label == "knob"]
    assert knob.name == "drawer0_knob0" and knob.extras["source_link"] == "link_2"
    assert knob.joint.type == "continuous" and knob.joint.parent == "drawer0"
    assert knob.joint.lower is None and knob.joint.upper is None  # continuous: no limits
    np.testing.assert_allclose(np.abs(knob.joint.axis), (0.0, 1.0, 0.0), atol=1e-12)  # the knob turns about the front normal
    report = obj.extras["import_report"]
    assert report["counts"] == {"parts": 3, "jointed_fies": 1, "void": 0, "notes": 0}
    assert [d["role"] for d in report["links"]] == ["part", "part", "fie", "part"]


def test_synthetic_frame_scale_and_front(synthetic_obj):
    obj = synthetic_obj
    s = obj.source["scale_m_per_unit"]
    assert s == pytest.approx(SIZE_TABLE["StorageFurniture"].size_m / 0.8)  # body height 0.8 units
    assert obj.source["front_from"] == "motion" and obj.source["front_axis_urdf"] == "-x"
    lo, hi = obj.bounds()
    assert lo[2] == pytest.approx(0.0, abs=1e-12)  # bottom on the floor
    np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-12)  # footprint centred
    body = obj.base_mesh.bounds
    np.testing.assert_allclose(body[1] - body[0], np.array([1.0, 0.6, 0.8]) * s, atol=1e-9)  # width x, depth y, height z
    # the front faces -Y: the drawer slides out along -Y, the door hinge is vertical
    np.testing.assert_allclose(obj.part("drawer0").joint.axis, (0.0, -1.0, 0.0), atol=1e-12)
    assert abs(obj.part("door0").joint.axis[2]) == pytest.approx(1.0)
    assert obj.part("drawer0").joint.upper == pytest.approx(0.4 * s)
    # the door opens outwards (towards -Y): its centroid moves to smaller y
    door = obj.part("door0")
    c0 = door.mesh.vertices.mean(0)
    T = obj.T_obj_part("door0", {"door0": 1.0})
    c1 = T[:3, :3] @ c0 + T[:3, 3]
    assert c1[1] < c0[1] - 0.1 * s


def test_synthetic_rest_outside_range_is_reposed(synthetic_obj):
    obj = synthetic_obj
    s = obj.source["scale_m_per_unit"]
    rack = obj.part("drawer1")
    assert rack.extras["source_rest_outside_range"] is True
    assert rack.extras["rest_offset"] == pytest.approx(0.1 * s)
    np.testing.assert_allclose(rack.extras["source_limits"], [0.1 * s, 0.5 * s])
    assert (rack.joint.lower, rack.joint.upper) == pytest.approx((0.0, 0.4 * s))
    # the mesh sits at the source's lower limit: 0.1 units out of the front (-Y)
    body_front_y = obj.base_mesh.bounds[0][1]
    assert rack.mesh.bounds[0][1] == pytest.approx(body_front_y + (0.3 - 0.25 - 0.1) * s)


def test_synthetic_fies(synthetic_obj):
    obj = synthetic_obj
    door = obj.part("door0")
    assert [f.name for f in door.fies] == ["door0_handle0"]
    handle = door.fies[0]
    assert handle.label == "handle" and handle.extras["source_node"] == 5 and handle.joint is None
    np.testing.assert_array_equal(handle.face_indices, np.arange(12, 24))  # the handle box after the door box
    region = door.mesh.vertices[np.unique(door.mesh.faces[handle.face_indices])]
    np.testing.assert_allclose(handle.T_obj_fie[:3, 3], region.mean(0), atol=1e-9)
    np.testing.assert_allclose(handle.T_obj_fie[:3, 2], (0.0, -1.0, 0.0), atol=1e-6)  # z out of the door
    np.testing.assert_allclose(abs(handle.T_obj_fie[2, 0]), 1.0, atol=1e-6)  # x along the bar (vertical)
    drawer = obj.part("drawer0")
    (knob,) = drawer.fies
    np.testing.assert_array_equal(knob.face_indices, np.arange(12, 24))  # the knob box appended to the drawer box
    np.testing.assert_allclose(knob.T_obj_fie[:3, 2], (0.0, -1.0, 0.0), atol=1e-6)
    # the knob sits where the URDF puts it: drawer front at native z = 0.3, the knob 0.04 in front
    s = obj.source["scale_m_per_unit"]
    kv = drawer.mesh.vertices[np.unique(drawer.mesh.faces[knob.face_indices])]
    assert np.ptp(kv[:, 1]) == pytest.approx(0.04 * s)
    assert obj.base_fies == []


def test_synthetic_roundtrip(synthetic_obj, tmp_path):
    save_scene(single_object_scene(synthetic_obj), tmp_path / "scene")
    obj = load_scene(tmp_path / "scene").objects[0]
    assert obj.source["scale_m_per_unit"] == synthetic_obj.source["scale_m_per_unit"]
    np.testing.assert_array_equal(obj.part("door0").fies[0].face_indices, synthetic_obj.part("door0").fies[0].face_indices)
    assert obj.part("drawer1").extras["rest_offset"] == synthetic_obj.part("drawer1").extras["rest_offset"]


def test_index_subcategory_picks_the_size_row(tmp_path):
    make_object(tmp_path / "90001")
    (tmp_path / "INDEX.tsv").write_text("id\tcategory\tmovable_joints\tsource_folder\n90001\tStorageFurniture\t4\tCabinetTall/90001\n")
    (obj,) = list(iter_partnet_mobility(tmp_path))
    assert obj.source["subcategory"] == "CabinetTall"
    assert obj.base_mesh.bounds[1][2] == pytest.approx(SIZE_TABLE["StorageFurniture/CabinetTall"].size_m)
    # the same folder loaded alone finds its row in the parent's INDEX.tsv
    assert load_partnet_mobility(tmp_path / "90001").source["subcategory"] == "CabinetTall"
    with pytest.raises(InputError, match="no rows for ids"):
        list(iter_partnet_mobility(tmp_path, ids=["123"]))


# ------------------------------------------------------------------------------------------------
# errors
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "breaker, match",
    [
        (lambda f: (f / "mobility.urdf").unlink(), r"mobility\.urdf: missing"),
        (lambda f: (f / "result.json").write_text("[{"), r"result\.json: not valid JSON"),
        (lambda f: (f / "mobility_v2.json").write_text("{not json"), r"mobility_v2\.json: not valid JSON"),
        (lambda f: (f / "mobility.urdf").write_text("<robot><link"), r"mobility\.urdf: malformed XML"),
        (lambda f: (f / "textured_objs" / "knob.obj").unlink(), r"knob\.obj: missing"),
        (lambda f: (f / "semantics.txt").write_text("link_0 hinge\n"), r"semantics\.txt: line 1"),
        (lambda f: (f / "result.json").write_text('[{"id": "x", "name": "a"}]'), r"result\.json: \[0\]\.id"),
        (lambda f: _edit(f, 'type="continuous"', 'type="spherical"'), r"joint\[joint_2\]\.type"),
        (lambda f: _edit(f, '<limit lower="0" upper="0.4"/>', ""), r"joint\[joint_1\]\.limit"),
        (lambda f: _edit(f, '<parent link="link_1"/>', '<parent link="nope"/>'), r"joint\[joint_2\]\.parent\.link"),
        (lambda f: _edit(f, '<axis xyz="0 -1 0"/>', '<axis xyz="0 one 0"/>'), r"mobility\.urdf: malformed URDF: .*'one'"),
        (lambda f: _edit(f, '<axis xyz="0 -1 0"/>', '<axis xyz="0 0 0"/>'), r"joint\[joint_0\]\.axis\.xyz: zero axis"),
        # user-supplied XML is parsed with defusedxml: no entities (file reads, XML bombs)
        (lambda f: _edit(f, "<robot", '<!DOCTYPE robot [<!ENTITY leak SYSTEM "file:///etc/hostname">]>\n<robot'), r"mobility\.urdf: refused unsafe XML"),
        (lambda f: _edit(f, 'filename="textured_objs/knob.obj"', 'filename="../../../../etc/hostname"'), r"mesh \.\./\.\./\.\./\.\./etc/hostname is outside the object folder"),
    ],
)
def test_errors_name_the_file_and_field(synthetic: Path, breaker, match):
    breaker(synthetic)
    with pytest.raises(InputError, match=match):
        load_partnet_mobility(synthetic)


def _edit(folder: Path, old: str, new: str) -> None:
    path = folder / "mobility.urdf"
    text = path.read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))


def test_missing_folder_and_index(tmp_path):
    with pytest.raises(InputError, match="not a folder"):
        load_partnet_mobility(tmp_path / "nope")
    with pytest.raises(InputError, match=r"INDEX\.tsv: missing"):
        read_index(tmp_path)
    (tmp_path / "INDEX.tsv").write_text("id\tcategory\n\tBox\n")
    with pytest.raises(InputError, match="line 2"):
        read_index(tmp_path)


def test_label_maps():
    assert part_label("rotation_door") == "door" and part_label("drawer_box") == "drawer"
    assert part_label("rotation_lid") == "lid" and part_label("spout") == "other"
    assert fie_label("control_button") == "button" and fie_label("handle") == "handle" and fie_label("door_frame") is None
    assert category_label("StorageFurniture") == "storage_furniture"
    assert size_for("Refrigerator", "MiniFridge").size_m < size_for("Refrigerator", "Fridge").size_m
    assert size_for("Unknown").dimension == "max"


def test_missing_annotation_files_are_notes(synthetic: Path):
    for name in ("mobility_v2.json", "semantics.txt", "meta.json"):
        (synthetic / name).unlink()
    obj = load_partnet_mobility(synthetic, category="StorageFurniture")
    report = obj.extras["import_report"]
    assert report["missing_files"] == ["semantics.txt", "mobility_v2.json", "meta.json"]
    assert any(n.startswith("semantics.txt missing") for n in report["notes"])
    # labels fall back to the visual names: door_frame -> door, drawer_front -> drawer, knob -> FIE
    assert {p.name for p in obj.parts} == {"door0", "drawer0", "drawer1"}  # shelf-8 -> drawer
    assert [d["label_from"] for d in report["links"]] == ["visual_names"] * 4
    assert [f.label for f in obj.part("drawer0").fies] == ["knob"]
