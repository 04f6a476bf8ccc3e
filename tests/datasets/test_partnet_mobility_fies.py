"""FIE patterns seen on PartNet-Mobility objects outside ../shared, rebuilt as tiny folders, and
copies with only mobility.urdf + meshes (the extra set's doors, switches and lamps).

- microwave 7128: a visual name's number (``glass-5``) is not a result.json node id; taking it
  as one made six spurious buttons;
- door 8867: handles are non-leaf ``handle`` nodes whose leaves are ``fixed_part`` pieces;
- fridge 11231: two handle leaves whose visuals share one name; only one was resolved.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from pm_fixtures import joint, leaf, link, node, visual, write_object

from funart.cli import main
from funart.datasets.partnet_mobility import SIZE_TABLE, load_partnet_mobility
from funart.scene import load_scene

BODY = ((-0.5, -0.4, -0.3), (0.5, 0.4, 0.3))
DOOR = ((-0.5, -0.4, 0.3), (0.0, 0.4, 0.32))
HINGE = (-0.5, 0.0, 0.31)
OFF = tuple(-h for h in HINGE)  # door visuals in the hinge link frame


def _door_object(folder, door_visuals: list[str], boxes: dict, result) -> object:
    body = link("link_1", visual("frame-1", "body"))
    body += link("link_0", *door_visuals)
    body += joint("joint_0", "revolute", "link_0", "link_1", HINGE, (0, -1, 0))
    write_object(folder, {"body": BODY, "door": DOOR, **boxes}, body, "link_1", result=result,
                 semantics="link_0 hinge rotation_door\nlink_1 heavy body\n", meta={"model_cat": "Microwave"})
    return load_partnet_mobility(folder)


def test_microwave_7128_visual_number_is_not_a_node_id(tmp_path):
    """``glass-5`` (stem listed under node 4 "glass") and ``glass-6`` (stem listed nowhere) must not
    become the buttons 5 and 6; the real button piece ``button-5`` still is one."""
    boxes = {"glass": ((-0.4, -0.3, 0.32), (-0.1, 0.3, 0.325)), "glass2": ((-0.45, -0.35, 0.32), (-0.42, 0.3, 0.325)),
             "button": ((0.2, 0.1, 0.3), (0.25, 0.15, 0.32)), "button2": ((0.3, 0.1, 0.3), (0.35, 0.15, 0.32))}
    door_visuals = [visual("door_frame-3", "door", OFF), visual("glass-5", "glass", OFF), visual("glass-6", "glass2", OFF)]
    result = [node(0, "microwave", [leaf(1, "frame", ["body"]),
                                    node(2, "door", [leaf(3, "door_frame", ["door"]), leaf(4, "glass", ["glass"])]),
                                    node(7, "control_panel", [leaf(5, "button", ["button"]), leaf(6, "button", ["button2"])])])]
    folder = tmp_path / "7128"
    obj = _door_object(folder, door_visuals, boxes, result)
    assert obj.part("door0").fies == []  # no spurious buttons on the door
    # the buttons on the body (their pieces are frame visuals)
    text = (folder / "mobility.urdf").read_text().replace(visual("frame-1", "body"), visual("frame-1", "body") + visual("button-5", "button") + visual("button-6", "button2"))
    (folder / "mobility.urdf").write_text(text)
    obj = load_partnet_mobility(folder)
    assert [(f.name, f.extras["source_node"]) for f in obj.base_fies] == [("base_button0", 5), ("base_button1", 6)]
    assert obj.part("door0").fies == []


def test_door_8867_handles_are_non_leaf_nodes(tmp_path):
    """Two ``handle`` nodes, each with a ``fixed_part`` leaf: two handle FIEs on the door."""
    boxes = {"knob_a": ((-0.1, -0.05, 0.32), (-0.05, 0.05, 0.36)), "knob_b": ((-0.1, -0.05, 0.26), (-0.05, 0.05, 0.3))}
    door_visuals = [visual("surface_board-3", "door", OFF), visual("fixed_part-6", "knob_a", OFF), visual("fixed_part-7", "knob_b", OFF)]
    result = [node(0, "door_set", [leaf(1, "outside_frame", ["body"]),
                                   node(2, "door", [leaf(3, "surface_board", ["door"]),
                                                    node(4, "handle", [leaf(6, "fixed_part", ["knob_a"])]),
                                                    node(5, "handle", [leaf(7, "fixed_part", ["knob_b"])])])])]
    obj = _door_object(tmp_path / "8867", door_visuals, boxes, result)
    fies = obj.part("door0").fies
    assert [(f.name, f.label, f.extras["source_node"], f.extras["source_name"]) for f in fies] == [
        ("door0_handle0", "handle", 4, "handle"), ("door0_handle1", "handle", 5, "handle")]
    assert [len(f.face_indices) for f in fies] == [12, 12]


def test_fridge_11231_two_handle_leaves_sharing_a_visual_name(tmp_path):
    boxes = {"handle_a": ((-0.1, 0.1, 0.32), (-0.05, 0.3, 0.36)), "handle_b": ((-0.1, -0.3, 0.32), (-0.05, -0.1, 0.36))}
    door_visuals = [visual("door-3", "door", OFF), visual("handle-5", "handle_a", OFF), visual("handle-5", "handle_b", OFF)]
    result = [node(0, "fridge", [leaf(1, "body", ["body"]),
                                 node(2, "door", [leaf(3, "door", ["door"]), leaf(5, "handle", ["handle_a"]), leaf(7, "handle", ["handle_b"])])])]
    obj = _door_object(tmp_path / "11231", door_visuals, boxes, result)
    assert [f.extras["source_node"] for f in obj.part("door0").fies] == [5, 7]
    a, b = obj.part("door0").fies
    assert a.T_obj_fie[2, 3] > b.T_obj_fie[2, 3]  # handle_a sits higher (native +y is up)


# ------------------------------------------------------------------------------------------------
# copies with only mobility.urdf + meshes
# ------------------------------------------------------------------------------------------------
FRAME = ((-0.45, -0.9, -0.03), (0.45, 0.9, 0.03))
LEAF = ((-0.4, -0.85, -0.02), (0.4, 0.85, 0.02))
LEVER = ((0.25, -0.02, 0.02), (0.35, 0.0, 0.06))


def make_busybot_door(folder):
    """Frame (fixed), leaf hinged on the frame, lever hinged on the leaf: no annotation files."""
    body = link("link_0", visual("outside_frame-1", "frame"))
    body += link("link_2", visual("surface_board-7", "leaf", (0.4, 0.0, 0.0)))
    body += joint("joint_2", "revolute", "link_2", "link_0", (-0.4, 0.0, 0.0), (0, -1, 0), (0.0, 1.5707963267948966))
    body += link("link_1", visual("movable_part-6", "lever", (-0.3, 0.01, -0.04)))
    body += joint("joint_1", "revolute", "link_1", "link_2", (0.7, -0.01, 0.04), (0, 0, 1), (0.0, 1.0))
    return write_object(folder, {"frame": FRAME, "leaf": LEAF, "lever": LEVER}, body, "link_0", object_meta={"Category": "Door"})


def make_busybot_switch(folder):
    """A plate with two rockers, each hinged on the plate."""
    plate = ((-0.7, -0.7, -0.05), (0.7, 0.7, 0.05))
    rocker = lambda x: ((x - 0.1, -0.2, 0.05), (x + 0.1, 0.2, 0.12))  # noqa: E731
    body = link("link_2", visual("base_body-3", "plate"))
    for i, x in enumerate((-0.3, 0.3)):
        body += link(f"link_{i}", visual(f"switch-{i + 1}", f"rocker{i}", (-x, 0.0, -0.08)))
        body += joint(f"joint_{i}", "revolute", f"link_{i}", "link_2", (x, 0.0, 0.08), (1, 0, 0), (0.0, 0.3))
    return write_object(folder, {"plate": plate, "rocker0": rocker(-0.3), "rocker1": rocker(0.3)}, body, "link_2",
                        object_meta={"Category": "Switch"})


def make_busybot_lamp(folder):
    """A stand and a shade swivelling on it (continuous)."""
    body = link("link_0", visual("lamp_body_solid-7", "stand"))
    body += link("link_1", visual("lamp_shade-6", "shade"))
    body += joint("joint_1", "continuous", "link_1", "link_0", (0.0, 0.0, 0.0), (0, 1, 0))
    boxes = {"stand": ((-0.3, -1.0, -0.3), (0.3, 0.5, 0.3)), "shade": ((-0.4, 0.5, -0.4), (0.4, 1.0, 0.4))}
    return write_object(folder, boxes, body, "link_0", object_meta={"Category": "Lamp"})


def test_busybot_door_leaf_and_lever_handle(tmp_path):
    obj = load_partnet_mobility(make_busybot_door(tmp_path / "8893"))
    assert obj.category == "door" and [(p.name, p.label) for p in obj.parts] == [("door0", "door")]
    (lever,) = obj.part("door0").fies
    assert (lever.name, lever.label, lever.joint.type, lever.joint.parent) == ("door0_handle0", "handle", "revolute", "door0")
    assert lever.joint.upper == pytest.approx(1.0)
    np.testing.assert_allclose(np.abs(lever.joint.axis), (0.0, 1.0, 0.0), atol=1e-12)  # the lever turns about the leaf's normal
    assert abs(obj.part("door0").joint.axis[2]) == pytest.approx(1.0)  # upright: a vertical hinge
    lo, hi = obj.bounds()
    assert hi[2] - lo[2] == pytest.approx(SIZE_TABLE["Door"].size_m, rel=1e-6) and hi[2] > hi[0] - lo[0]
    report = obj.extras["import_report"]
    assert report["missing_files"] == ["result.json", "semantics.txt", "mobility_v2.json", "meta.json"]
    assert [(d["link"], d["role"], d["rule"][:13]) for d in report["links"]] == [("link_2", "part", "category Door"), ("link_1", "fie", "category Door")]


def test_busybot_switch_rockers_are_switch_fies(tmp_path):
    obj = load_partnet_mobility(make_busybot_switch(tmp_path / "100904"))
    assert obj.parts == [] and obj.movable_parts == []
    assert [(f.name, f.label, f.joint.type, f.joint.parent) for f in obj.base_fies] == [
        ("base_switch0", "switch", "revolute", "base"), ("base_switch1", "switch", "revolute", "base")]
    assert [len(f.face_indices) for f in obj.base_fies] == [12, 12]
    lo, hi = obj.base_mesh.bounds
    assert obj.source["size_reference"]["size_m"] == SIZE_TABLE["Switch"].size_m
    assert hi[2] - lo[2] == pytest.approx(SIZE_TABLE["Switch"].size_m * 1.0, rel=0.3)  # the plate (+ rockers) about 9 cm tall
    for f in obj.base_fies:  # grasp frames point out of the plate, to the front (-Y)
        assert f.T_obj_fie[1, 2] < -0.9


def test_busybot_lamp_shade_is_a_movable_part(tmp_path):
    obj = load_partnet_mobility(make_busybot_lamp(tmp_path / "14127"))
    (shade,) = obj.parts
    assert (shade.label, shade.joint.type, shade.extras["source_label"]) == ("other", "continuous", "lamp_shade")
    assert abs(shade.joint.axis[2]) == pytest.approx(1.0)  # it swivels about the vertical
    lo, hi = obj.bounds()
    assert hi[2] - lo[2] == pytest.approx(SIZE_TABLE["Lamp"].size_m)


def test_assets_import_cli_on_a_root_without_annotations(tmp_path, capsys):
    root = tmp_path / "extra"
    make_busybot_door(root / "8893")
    make_busybot_switch(root / "100904")
    make_busybot_lamp(root / "14127")
    (root / "INDEX.tsv").write_text("id\tcategory\tmovable_joints\tsource_folder\n8893\tDoor\t2\tDoor/8893\n"
                                    "100904\tSwitch\t2\tSwitch/100904\n14127\tLamp\t1\tLamp/14127\n")
    assert main(["assets", "import", str(root), "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert "imported 3 object(s)" in out and "missing result.json: 3" in out
    for name in ("pm_8893", "pm_100904", "pm_14127"):
        assert (tmp_path / "out" / name / "preview.png").is_file()
    from PIL import Image

    tiles = np.asarray(Image.open(tmp_path / "out" / "pm_100904" / "preview.png").convert("RGB"))
    w = tiles.shape[1] // 3
    assert np.abs(tiles[20:, :w - 4].astype(int) - tiles[20:, 2 * w:3 * w - 4].astype(int)).sum() > 0  # the rockers tilt in the preview
    door = load_scene(tmp_path / "out" / "pm_8893").objects[0]
    assert door.part("door0").fies[0].joint.type == "revolute"
    summary = json.loads((tmp_path / "out" / "import_report.json").read_text())
    assert summary["summary"]["objects"] == 3 and summary["summary"]["jointed_fies"] == 3
    assert [r["object_id"] for r in summary["objects"]] == ["8893", "100904", "14127"]


def test_an_element_on_an_element_joins_it(tmp_path):
    """A button hinged on a knob (no real object does this yet): one FIE, both pieces, a note."""
    knob_box, button_box = ((0.2, -0.2, 0.3), (0.3, -0.1, 0.34)), ((0.23, -0.17, 0.34), (0.27, -0.13, 0.35))
    body = link("link_1", visual("frame-1", "body"))
    body += link("link_0", visual("knob-2", "knob", (-0.25, 0.15, -0.3)))
    body += joint("joint_0", "continuous", "link_0", "link_1", (0.25, -0.15, 0.3), (0, 0, 1))
    body += link("link_2", visual("button-3", "button"))
    body += joint("joint_2", "prismatic", "link_2", "link_0", (0.0, 0.0, 0.0), (0, 0, -1), (0.0, 0.005))
    folder = write_object(tmp_path / "90002", {"body": BODY, "knob": knob_box, "button": button_box}, body, "link_1",
                          semantics="link_0 hinge knob\nlink_1 heavy body\nlink_2 slider button\n", meta={"model_cat": "Oven"})
    obj = load_partnet_mobility(folder)
    (knob,) = obj.base_fies
    assert knob.label == "knob" and knob.joint.type == "continuous" and len(knob.face_indices) == 24
    assert any("link_2" in n and "joins that element" in n for n in obj.extras["import_report"]["notes"])
