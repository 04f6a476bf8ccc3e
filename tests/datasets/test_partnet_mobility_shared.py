"""PartNet-Mobility importer on the shared objects: the 59 development objects and the extra set
(doors, lamps, switches). Skips cleanly when ../shared is absent."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
import trimesh

from funart.datasets.partnet_mobility import iter_partnet_mobility, load_partnet_mobility, read_index, size_for
from funart.errors import InputError
from funart.geometry import point_line_distance
from funart.scene import BASE


def jointed(obj):
    """(name, joint, extras, owner) of every movable part, void part and jointed FIE."""
    out = [(p.name, p.joint, p.extras, p.joint.parent) for p in obj.parts if p.kind != "fixed"]
    out += [(f.name, f.joint, f.extras, f.joint.parent) for _, f in obj.jointed_fies]
    return out


def T_obj_moving(obj, name, joint, q):
    """(4, 4) pose of a part's or jointed FIE's body at joint values ``q`` (by name)."""
    owner = joint.parent
    T_owner = np.eye(4) if owner == BASE else obj.T_obj_part(owner, {k: v for k, v in q.items() if k in {p.name for p in obj.parts}})
    return T_owner @ joint.motion(float(q.get(name, 0.0)))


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
        report = obj.extras["import_report"]
        assert len(report["links"]) == entry.movable_joints, entry.id  # every movable joint: a part, a jointed FIE or void
        assert len(jointed(obj)) == entry.movable_joints, entry.id
        assert not [p.name for p in obj.parts if p.label in ("knob", "button", "switch")], entry.id  # FIEs, never parts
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
        for _, joint, _, _ in jointed(obj):
            if joint.limits:
                assert joint.lower <= 0.0 <= joint.upper
            if joint.type == "continuous":
                assert joint.limits is None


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
    notes = {oid: obj.extras["import_report"]["notes"] for oid, obj in pm_objects.items()}
    assert any("collision mesh" in n for n in notes["12249"])
    assert any("primitive" in n for n in notes["10905"])
    assert any("joint_7" in n for n in notes["26608"])


def test_conventions_knobs_buttons_switches_wheels(pm_objects, partnet_dir):
    """Knobs, buttons and switches are FIEs with their joint; wheels are void parts."""
    oven = pm_objects["102055"]  # a cooktop: four knobs and nothing that opens
    assert oven.movable_parts == [] and [f.label for _, f in oven.jointed_fies] == ["knob"] * 4
    assert all(f.joint.type == "continuous" and f.joint.parent == "base" for _, f in oven.jointed_fies)
    faucet = pm_objects["167"]  # two lever switches on the base and a spout
    assert sorted(f.label for _, f in faucet.jointed_fies) == ["switch", "switch"]
    assert [p.label for p in faucet.movable_parts] == ["other"] and faucet.movable_parts[0].extras["source_label"] == "spout"
    dishwasher = pm_objects["12553"]
    (button,) = [f for _, f in dishwasher.jointed_fies]
    assert button.label == "button" and button.joint.type == "prismatic"
    table = load_partnet_mobility(partnet_dir / "25959")
    assert table.movable_parts == [] and [p.label for p in table.parts] == ["wheel"] * 4
    assert all(p.is_void and p.joint.type == "continuous" for p in table.parts)


def _check_joints_match_mobility_v2(pm_objects, partnet_dir):
    """Axis direction (up to the published sign flip), origin line and limits equal mobility_v2.json,
    for parts and jointed FIEs alike."""
    for oid, obj in pm_objects.items():
        s = obj.source["scale_m_per_unit"]
        S = _similarity(obj)
        R_native = np.asarray(obj.source["R_urdf_native"])
        mv = {e["id"]: e for e in json.loads((partnet_dir / oid / "mobility_v2.json").read_text())}
        for name, joint, extras, _ in jointed(obj):
            entry = mv[int(extras["source_link"].split("_")[1])]["jointData"]
            d = np.asarray(entry["axis"]["direction"], float)
            d_obj = S[:3, :3] @ R_native @ d / (s * np.linalg.norm(d))
            dot = float(d_obj @ joint.axis_array)
            assert abs(dot) == pytest.approx(1.0, abs=1e-9), (oid, name)
            if joint.kind == "rotational":
                o_obj = S[:3, :3] @ R_native @ np.asarray(entry["axis"]["origin"], float) + S[:3, 3]
                assert point_line_distance(o_obj, joint.origin_array, joint.axis_array) < 1e-9, (oid, name)
            lim = entry["limit"]
            if joint.type == "continuous":
                assert lim["noLimit"], (oid, name)
                continue
            if (oid, extras["source_joint"]) in KNOWN_LIMIT_DISAGREEMENTS:
                continue
            lo, hi = sorted((lim["a"], lim["b"]))
            if joint.type == "revolute":
                lo, hi = math.radians(lo), math.radians(hi)
            else:
                lo, hi = lo * s, hi * s
            if dot < 0:
                lo, hi = -hi, -lo
            mine = np.array(extras.get("source_limits", joint.limits))
            diff = mine - (lo, hi)
            if joint.type == "revolute":  # mobility_v2.json sometimes wraps by 360 degrees
                diff = diff - 2 * math.pi * np.round(diff / (2 * math.pi))
            np.testing.assert_allclose(diff, 0.0, atol=1e-6, err_msg=f"{oid} {name}")


def _check_forward_kinematics_matches_yourdfpy(pm_objects, partnet_dir):
    """Parts and jointed FIEs move as yourdfpy's FK of the same URDF after the similarity S."""
    yourdfpy = pytest.importorskip("yourdfpy")
    rng = np.random.default_rng(0)
    probe = np.array([[0, 0, 0, 1], [1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 1, 1]], float).T  # link-frame points
    for oid, obj in pm_objects.items():
        s = obj.source["scale_m_per_unit"]
        S = _similarity(obj)
        root = partnet_dir if (partnet_dir / oid).is_dir() else None
        urdf = yourdfpy.URDF.load(str(root / oid / "mobility.urdf"), load_meshes=False, build_collision_scene_graph=False)
        moving = jointed(obj)
        urdf.update_cfg({extras["source_joint"]: 0.0 for _, _, extras, _ in moving})
        T_rest = {name: urdf.get_transform(extras["source_link"], urdf.base_link) for name, _, extras, _ in moving}
        for trial in range(3):
            q, cfg = {}, {}
            for name, j, extras, _ in moving:
                value = rng.uniform(-3, 3) if j.type == "continuous" else (j.upper if trial == 0 else rng.uniform(j.lower, j.upper))
                q[name] = value
                source_q = value + extras.get("rest_offset", 0.0)
                if j.type == "prismatic":  # yourdfpy moves q * axis with the axis as published (not unit)
                    source_q = source_q / s / extras.get("source_axis_norm", 1.0)
                cfg[extras["source_joint"]] = source_q
            urdf.update_cfg(cfg)
            for name, j, extras, _ in moving:
                # a re-posed joint's rest is the source at q = rest_offset
                M = j.motion(extras["rest_offset"]) if "rest_offset" in extras else np.eye(4)
                mine = T_obj_moving(obj, name, j, q) @ M @ S @ T_rest[name] @ probe
                ref = S @ urdf.get_transform(extras["source_link"], urdf.base_link) @ probe
                np.testing.assert_allclose(mine, ref, atol=1e-9, err_msg=f"{oid} {name} trial {trial}")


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
            if fie.joint is not None:  # a jointed element covers exactly its link's faces
                assert fie.joint.parent == (part.name if part else "base")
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
    with pytest.raises(InputError, match=r"41004/mobility_v2\.json: not valid JSON"):
        load_partnet_mobility(folder)


# ------------------------------------------------------------------------------------------------
# the extra set: doors, lamps, switches, mostly without annotation files
# ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def extra_objects(partnet_extra_dir: Path):
    return {obj.source["id"]: obj for obj in iter_partnet_mobility(partnet_extra_dir)}


def test_extra_set_imports_upright_with_the_conventions(extra_objects, partnet_extra_dir):
    index = read_index(partnet_extra_dir)
    assert len(extra_objects) == len(index) == 34
    for entry in index:
        obj = extra_objects[entry.id]
        report = obj.extras["import_report"]
        assert len(report["links"]) == entry.movable_joints == len(jointed(obj)), entry.id
        if entry.id != "9128":  # the one copy with full annotations
            assert set(report["missing_files"]) == {"result.json", "semantics.txt", "mobility_v2.json", "meta.json"}, entry.id
        lo, hi = obj.bounds()
        assert lo[2] == pytest.approx(0.0, abs=1e-9), entry.id
        if entry.category == "Switch":  # every moving element is a switch FIE on the plate; the plate faces -Y
            assert obj.parts == [] and obj.base_fies and all(f.label == "switch" and f.joint is not None for f in obj.base_fies), entry.id
            assert all(f.T_obj_fie[1, 2] < -0.5 for f in obj.base_fies), entry.id
            ext = obj.base_mesh.bounds[1] - obj.base_mesh.bounds[0]
            assert ext[2] == pytest.approx(size_for("Switch").size_m), entry.id
        elif entry.category == "Door":  # leaves on vertical hinges, levers as jointed handle FIEs
            doors = obj.movable_parts
            assert doors and all(p.label == "door" and abs(p.joint.axis[2]) > 0.99 for p in doors), entry.id
            assert all(f.label == "handle" and f.joint.parent.startswith("door") for _, f in obj.jointed_fies), entry.id
            assert max(hi - lo) == pytest.approx(size_for("Door").size_m), entry.id
        else:  # lamps: the shade swivels about the vertical, a movable part as the URDF says
            (shade,) = obj.parts
            assert shade.label == "other" and shade.joint.type == "continuous" and abs(shade.joint.axis[2]) > 0.99, entry.id
            assert hi[2] - lo[2] == pytest.approx(size_for("Lamp").size_m), entry.id
    handles = [f for p in extra_objects["9128"].parts for f in p.fies]
    assert len(handles) == 4 and {f.extras["source_name"] for f in handles} == {"handle"}  # non-leaf handle nodes
    assert [f.joint.type for _, f in extra_objects["8994"].jointed_fies] == ["continuous"]  # a knob-type door handle


def test_extra_set_kinematics_match_yourdfpy(extra_objects, partnet_extra_dir):
    _check_forward_kinematics_matches_yourdfpy(extra_objects, partnet_extra_dir)
