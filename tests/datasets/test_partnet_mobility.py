"""PartNet-Mobility importer: a synthetic object folder built here, and the 59 shared objects.

The synthetic folder mimics the published layout (PartNet native frame Y-up with the front at
+z, a fixed base joint with rpy (pi/2, 0, -pi/2), visual names "<node>-<id>") so that frames,
scale, nested joints, FIEs and the rest-outside-range rule are checked without ../shared.
"""

from __future__ import annotations

import json
import math
import shutil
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
from funart.geometry import point_line_distance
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
    """A cabinet: door (revolute) with a handle leaf, drawer (prismatic) with a nested knob
    (continuous), and a rack whose rest lies outside its range [0.1, 0.5]."""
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
        "knob0": ("knob", "continuous"),
        "drawer1": ("drawer", "prismatic"),
    }
    knob = obj.part("knob0")
    assert knob.joint.parent == "drawer0"  # nested joint kept
    assert knob.joint.lower is None and knob.joint.upper is None  # continuous: no limits
    assert obj.part("drawer1").extras["source_label"] == "shelf"
    # a nested part moves with its parent
    T = obj.T_obj_part("knob0", {"drawer0": 0.2})
    np.testing.assert_allclose(T[:3, 3], 0.2 * np.array(obj.part("drawer0").joint.axis), atol=1e-12)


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
    assert handle.label == "handle" and handle.extras["source_node"] == 5
    np.testing.assert_array_equal(handle.face_indices, np.arange(12, 24))  # the handle box after the door box
    region = door.mesh.vertices[np.unique(door.mesh.faces[handle.face_indices])]
    np.testing.assert_allclose(handle.T_obj_fie[:3, 3], region.mean(0), atol=1e-9)
    np.testing.assert_allclose(handle.T_obj_fie[:3, 2], (0.0, -1.0, 0.0), atol=1e-6)  # z out of the door
    np.testing.assert_allclose(abs(handle.T_obj_fie[2, 0]), 1.0, atol=1e-6)  # x along the bar (vertical)
    knob = obj.part("knob0")
    assert [f.label for f in knob.fies] == ["knob"]
    np.testing.assert_array_equal(knob.fies[0].face_indices, np.arange(len(knob.mesh.faces)))  # the whole part
    np.testing.assert_allclose(knob.fies[0].T_obj_fie[:3, 2], (0.0, -1.0, 0.0), atol=1e-6)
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
        (lambda f: (f / "result.json").write_text("[{"), r"result\.json: malformed JSON"),
        (lambda f: (f / "mobility_v2.json").write_text("{not json"), r"mobility_v2\.json: malformed JSON"),
        (lambda f: (f / "mobility_v2.json").unlink(), r"mobility_v2\.json: missing"),
        (lambda f: (f / "mobility.urdf").write_text("<robot><link"), r"mobility\.urdf: malformed XML"),
        (lambda f: (f / "textured_objs" / "knob.obj").unlink(), r"knob\.obj: missing"),
        (lambda f: (f / "semantics.txt").write_text("link_0 hinge\n"), r"semantics\.txt: line 1"),
        (lambda f: (f / "result.json").write_text('[{"id": "x", "name": "a"}]'), r"result\.json: \[0\]\.id"),
        (lambda f: _edit(f, 'type="continuous"', 'type="spherical"'), r"joint\[joint_2\]\.type"),
        (lambda f: _edit(f, '<limit lower="0" upper="0.4"/>', ""), r"joint\[joint_1\]\.limit"),
        (lambda f: _edit(f, '<parent link="link_1"/>', '<parent link="nope"/>'), r"joint\[joint_2\]\.parent\.link"),
        (lambda f: _edit(f, '<axis xyz="0 -1 0"/>', '<axis xyz="0 one 0"/>'), r"joint\[joint_0\]\.axis\.xyz"),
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


# ------------------------------------------------------------------------------------------------
# the shared development objects
# ------------------------------------------------------------------------------------------------
KNOWN_LIMIT_DISAGREEMENTS = {("26608", "joint_7")}  # URDF [0, 0.232], mobility_v2.json [-0.124, 0.112]


# A fixed subset covering every category and every special case, about 2 s of CPU to import;
# all 59 objects (about 10 s of CPU, OBJ parsing dominates) run in test_all_objects (slow).
SUBSET = (
    "100162", "10905", "11622", "11826", "12249", "12553", "167", "22339", "26387",
    "26608", "41004", "44781", "45213", "45746", "46108", "7167", "7310", "102055",
)  # fmt: skip


@pytest.fixture(scope="module")
def pm_objects(partnet_dir: Path):
    """The SUBSET of the shared objects, by id."""
    return {obj.source["id"]: obj for obj in iter_partnet_mobility(partnet_dir, ids=SUBSET)}


def _similarity(obj) -> np.ndarray:
    """(4, 4) p_obj = s R p_urdf + t as a matrix."""
    m = obj.source["urdf_to_obj"]
    S = np.eye(4)
    S[:3, :3] = m["scale"] * np.asarray(m["rotation"])
    S[:3, 3] = m["translation_m"]
    return S


def _check_imports_upright_and_metric(pm_objects, partnet_dir):
    index = [e for e in read_index(partnet_dir) if e.id in pm_objects]
    assert len(index) == len(pm_objects)
    for entry in index:
        obj = pm_objects[entry.id]
        assert obj.name == f"pm_{entry.id}"
        assert len(obj.movable_parts) == entry.movable_joints, entry.id
        assert obj.source["dataset"] == "partnet-mobility" and obj.source["category"] == entry.category
        assert all(p.mesh is not None for p in obj.parts), entry.id
        lo, hi = obj.bounds()
        assert lo[2] == pytest.approx(0.0, abs=1e-9), entry.id
        np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-9)
        size = size_for(entry.category, entry.subcategory)
        ref = obj.base_mesh.bounds if size.measured_on == "base" else np.stack([lo, hi])
        ext = ref[1] - ref[0]
        measured = {"height": ext[2], "width": ext[0], "max": ext.max()}[size.dimension]
        assert measured == pytest.approx(size.size_m), entry.id
        assert 0.05 < max(hi - lo) < 4.0, entry.id  # metric and plausible
        for p in obj.parts:
            if p.joint.limits:
                assert p.joint.lower <= 0.0 <= p.joint.upper
            if p.joint.type == "continuous":
                assert p.joint.limits is None


def test_uprightness_of_the_readme_examples(pm_objects):
    fridge = pm_objects["10905"]
    lo, hi = fridge.base_mesh.bounds
    assert hi[2] - lo[2] > max(hi[:2] - lo[:2])  # taller than wide
    assert abs(fridge.part("door0").joint.axis[2]) == pytest.approx(1.0)  # vertical hinge
    assert abs(pm_objects["41004"].part("door0").joint.axis[2]) == pytest.approx(1.0)
    for p in pm_objects["46108"].parts:  # flap doors: horizontal hinges
        assert p.label == "flap" and abs(p.joint.axis[2]) < 1e-9
    dishwasher = pm_objects["11622"].part("door0")
    assert abs(dishwasher.joint.axis[2]) < 1e-9 and dishwasher.label == "door"
    assert dishwasher.joint.origin[2] < 0.2 * pm_objects["11622"].bounds()[1][2]  # hinged at the bottom
    # the front faces -Y: drawers slide out along -Y
    for oid in ("22339", "26387", "44781", "45746"):
        for p in pm_objects[oid].parts:
            if p.label == "drawer":
                np.testing.assert_allclose(np.array(p.joint.axis) * np.sign(p.joint.upper), (0.0, -1.0, 0.0), atol=1e-9)
    assert pm_objects["26387"].source["front_axis_urdf"] == "+x"  # its drawers face URDF +x


def test_special_cases_are_recorded(pm_objects):
    racks = [p for p in pm_objects["11826"].parts if p.extras.get("source_rest_outside_range")]
    assert len(racks) == 2 and all(p.extras["rest_offset"] > 0 for p in racks)
    assert any(p.extras.get("source_axis_norm") == pytest.approx(0.1) for p in pm_objects["45213"].parts)
    assert any("collision mesh" in n for n in pm_objects["12249"].extras["geometry_notes"])
    assert any("primitive" in n for n in pm_objects["10905"].extras["geometry_notes"])
    assert any("joint_7" in n for n in pm_objects["26608"].extras["geometry_notes"])


def _check_joints_match_mobility_v2(pm_objects, partnet_dir):
    """Axis direction (up to the published sign flip), origin line and limits equal mobility_v2.json."""
    for oid, obj in pm_objects.items():
        s = obj.source["scale_m_per_unit"]
        S = _similarity(obj)
        R_native = np.asarray(obj.source["R_urdf_native"])
        mv = {e["id"]: e for e in json.loads((partnet_dir / oid / "mobility_v2.json").read_text())}
        for p in obj.movable_parts:
            entry = mv[int(p.extras["source_link"].split("_")[1])]["jointData"]
            d = np.asarray(entry["axis"]["direction"], float)
            d_obj = S[:3, :3] @ R_native @ d / (s * np.linalg.norm(d))
            dot = float(d_obj @ p.joint.axis_array)
            assert abs(dot) == pytest.approx(1.0, abs=1e-9), (oid, p.name)
            if p.kind == "rotational":
                o_obj = S[:3, :3] @ R_native @ np.asarray(entry["axis"]["origin"], float) + S[:3, 3]
                assert point_line_distance(o_obj, p.joint.origin_array, p.joint.axis_array) < 1e-9, (oid, p.name)
            lim = entry["limit"]
            if p.joint.type == "continuous":
                assert lim["noLimit"], (oid, p.name)
                continue
            if (oid, p.extras["source_joint"]) in KNOWN_LIMIT_DISAGREEMENTS:
                continue
            lo, hi = sorted((lim["a"], lim["b"]))
            if p.joint.type == "revolute":
                lo, hi = math.radians(lo), math.radians(hi)
            else:
                lo, hi = lo * s, hi * s
            if dot < 0:
                lo, hi = -hi, -lo
            mine = np.array(p.extras.get("source_limits", p.joint.limits))
            diff = mine - (lo, hi)
            if p.joint.type == "revolute":  # mobility_v2.json sometimes wraps by 360 degrees
                diff = diff - 2 * math.pi * np.round(diff / (2 * math.pi))
            np.testing.assert_allclose(diff, 0.0, atol=1e-6, err_msg=f"{oid} {p.name}")


def _check_forward_kinematics_matches_yourdfpy(pm_objects, partnet_dir):
    """obj.T_obj_part(q) equals yourdfpy's FK of the same URDF after the similarity S."""
    yourdfpy = pytest.importorskip("yourdfpy")
    rng = np.random.default_rng(0)
    probe = np.array([[0, 0, 0, 1], [1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1]], float).T  # link-frame points
    for oid, obj in pm_objects.items():
        s = obj.source["scale_m_per_unit"]
        S = _similarity(obj)
        urdf = yourdfpy.URDF.load(str(partnet_dir / oid / "mobility.urdf"), load_meshes=False, build_collision_scene_graph=False)
        zero = {p.extras["source_joint"]: 0.0 for p in obj.movable_parts}
        urdf.update_cfg(zero)
        T_rest = {p.name: urdf.get_transform(p.extras["source_link"], urdf.base_link) for p in obj.movable_parts}
        for trial in range(3):
            q, cfg = {}, {}
            for p in obj.movable_parts:
                j = p.joint
                value = rng.uniform(-3, 3) if j.type == "continuous" else (j.upper if trial == 0 else rng.uniform(j.lower, j.upper))
                q[p.name] = value
                source_q = value + p.extras.get("rest_offset", 0.0)
                if j.type == "prismatic":  # yourdfpy moves q * axis with the axis as published (not unit)
                    source_q = source_q / s / p.extras.get("source_axis_norm", 1.0)
                cfg[p.extras["source_joint"]] = source_q
            urdf.update_cfg(cfg)
            for p in obj.movable_parts:
                # a re-posed part's rest is the source at q = rest_offset
                M = p.joint.motion(p.extras.get("rest_offset", 0.0)) if "rest_offset" in p.extras else np.eye(4)
                mine = obj.T_obj_part(p.name, q) @ M @ S @ T_rest[p.name] @ probe
                ref = S @ urdf.get_transform(p.extras["source_link"], urdf.base_link) @ probe
                np.testing.assert_allclose(mine, ref, atol=1e-9, err_msg=f"{oid} {p.name} trial {trial}")


def _handle_leaf_ids(folder: Path) -> set[int]:
    """Ids of result.json leaves named *handle* whose pieces appear as URDF visuals."""
    import re
    import xml.etree.ElementTree as ET

    leaves: dict[int, str] = {}

    def walk(n):
        if not n.get("children"):
            leaves[n["id"]] = n["name"]
        for c in n.get("children", []):
            walk(c)

    for tree in json.loads((folder / "result.json").read_text()):
        walk(tree)
    used = set()
    for v in ET.parse(folder / "mobility.urdf").getroot().iter("visual"):
        m = re.match(r"^(.*)-(\d+)$", v.get("name") or "")
        if m and v.find("geometry/mesh") is not None:
            used.add(int(m.group(2)))
    return {i for i, name in leaves.items() if "handle" in name and i in used}


def _check_fies_found_for_result_json_handles(pm_objects, partnet_dir):
    n_total = 0
    for oid, obj in pm_objects.items():
        expected = _handle_leaf_ids(partnet_dir / oid)
        found = {f.extras["source_node"] for _, f in obj.all_fies if f.label == "handle" and "source_node" in f.extras}
        assert found == expected, oid
        n_total += len(expected)
        for part, fie in obj.all_fies:
            mesh = obj.base_mesh if part is None else part.mesh
            assert fie.face_indices.max() < len(mesh.faces)
            assert np.linalg.det(fie.T_obj_fie[:3, :3]) == pytest.approx(1.0)
            if fie.label == "handle":  # handles are on fronts: z out of the surface, towards -Y
                assert fie.T_obj_fie[1, 2] < -0.5, (oid, fie.name)
    return n_total


_CHECKS = (
    _check_imports_upright_and_metric,
    _check_joints_match_mobility_v2,
    _check_forward_kinematics_matches_yourdfpy,
    _check_fies_found_for_result_json_handles,
)


@pytest.mark.parametrize("check", _CHECKS, ids=lambda c: c.__name__[len("_check_"):])
def test_subset(check, pm_objects, partnet_dir):
    check(pm_objects, partnet_dir)


@pytest.mark.slow
def test_all_objects(partnet_dir):
    """Every shared object imports and passes every check (FUNART_SLOW=1)."""
    objects = {obj.source["id"]: obj for obj in iter_partnet_mobility(partnet_dir)}
    assert len(objects) == 59
    for check in _CHECKS[:-1]:
        check(objects, partnet_dir)
    assert _check_fies_found_for_result_json_handles(objects, partnet_dir) >= 50


def test_fie_region_is_the_source_piece(pm_objects, partnet_dir):
    """The faces of a handle FIE are exactly its OBJ pieces, placed by the URDF and S."""
    yourdfpy = pytest.importorskip("yourdfpy")
    for oid in ("44781", "7310", "46108"):
        obj = pm_objects[oid]
        S = _similarity(obj)
        urdf = yourdfpy.URDF.load(str(partnet_dir / oid / "mobility.urdf"), load_meshes=False, build_collision_scene_graph=False)
        nodes = {}

        def walk(n):
            nodes[n["id"]] = n
            for c in n.get("children", []):
                walk(c)

        for tree in json.loads((partnet_dir / oid / "result.json").read_text()):
            walk(tree)
        for part in obj.parts:
            link = part.extras["source_link"]
            T = S @ urdf.get_transform(link, urdf.base_link)
            for fie in part.fies:
                if "source_node" not in fie.extras:
                    continue
                pts = []
                for stem in nodes[fie.extras["source_node"]]["objs"]:
                    m = trimesh.load(partnet_dir / oid / "textured_objs" / f"{stem}.obj", force="mesh", process=False, skip_materials=True)
                    origin = next(v.origin for v in urdf.link_map[link].visuals if v.geometry.mesh.filename.endswith(f"/{stem}.obj"))
                    To = T @ (origin if origin is not None else np.eye(4))
                    pts.append(m.vertices @ To[:3, :3].T + To[:3, 3])
                src = np.concatenate(pts)
                region = part.mesh.vertices[np.unique(part.mesh.faces[fie.face_indices])]
                np.testing.assert_allclose(region.min(0), src.min(0), atol=1e-9)
                np.testing.assert_allclose(region.max(0), src.max(0), atol=1e-9)


def test_errors_on_a_copy_of_a_real_object(partnet_dir, tmp_path):
    folder = tmp_path / "41004"
    shutil.copytree(partnet_dir / "41004", folder)
    assert load_partnet_mobility(folder).source["id"] == "41004"
    (folder / "mobility_v2.json").write_text('[{"id": 0, "jointData": ')
    with pytest.raises(InputError, match=r"41004/mobility_v2\.json: malformed JSON"):
        load_partnet_mobility(folder)
