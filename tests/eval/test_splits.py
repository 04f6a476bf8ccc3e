"""Benchmark splits: committed, versioned, fingerprinted files that materialise deterministically."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from funart.errors import InputError
from funart.eval.splits import (
    SPLITS_DIR,
    articulate3d_split,
    available_splits,
    load_split,
    read_split,
    split_definitions,
    split_file_text,
)
from funart.procgen import CATEGORIES


def test_committed_files_match_the_definitions(partnet_dir):
    defs = split_definitions(partnet_dir)
    assert set(defs) <= set(available_splits())
    for name, content in defs.items():
        assert (SPLITS_DIR / f"{name}.json").read_text() == split_file_text(content), f"{name}: regenerate with python -m funart.eval.splits --write"


def test_synth_files_match_without_partnet(monkeypatch, tmp_path):
    import funart.eval.splits as splits

    monkeypatch.setattr(splits, "PARTNET_DIR", tmp_path / "absent")
    monkeypatch.setattr(splits, "PARTNET_EXTRA_DIR", tmp_path / "absent_extra")
    defs = split_definitions()
    assert set(defs) == {"funart-synth-train", "funart-synth-val", "funart-synth-test"}
    with pytest.raises(InputError, match="--partnet-dir .*no INDEX.tsv"):
        split_definitions(tmp_path / "absent")
    for name in ("funart-synth-train", "funart-synth-val", "funart-synth-test"):
        assert (SPLITS_DIR / f"{name}.json").read_text() == split_file_text(defs[name])


def test_val_split_contents_and_smoke_subset():
    val = load_split("funart-synth-val")
    assert val.version == 2 and len(val.fingerprint) == 64
    assert len(val.objects) == 2 * len(CATEGORIES)
    assert sorted({o.category for o in val.objects}) == sorted(CATEGORIES)
    assert 4 <= len(val.scenes) <= 6
    train = load_split("funart-synth-train")
    assert not any(o.seed in train.object_seeds for o in val.objects)
    assert not any(s.seed in train.scene_seeds for s in val.scenes)
    test = load_split("funart-synth-test")
    assert not {o.seed for o in test.objects} & {o.seed for o in val.objects}
    smoke = load_split("funart-synth-val", smoke=True)
    assert smoke.smoke and 1 <= len(smoke.objects) <= 4 and len(smoke.scenes) == 1
    assert smoke.scenes[0].capture.frames <= 16
    assert load_split("funart-synth-val") == val  # loading is deterministic


def test_materialised_items_are_deterministic():
    split = load_split("funart-synth-val", smoke=True)
    item = split.objects[0]
    a, b = split.materialise_object(item), split.materialise_object(item)
    assert a.name == item.id and a.category == item.category and a.source["seed"] == item.seed
    ma, mb = a.mesh_at(), b.mesh_at()
    np.testing.assert_array_equal(ma.vertices, mb.vertices)
    np.testing.assert_array_equal(ma.faces, mb.faces)
    train = load_split("funart-synth-train")
    objs = train.train_objects(3, offset=5)
    assert [o.category for o in objs] == list(CATEGORIES[:3]) and objs[0].source["seed"] == 5


def test_edited_file_is_rejected(tmp_path):
    src = SPLITS_DIR / "funart-synth-val.json"
    data = json.loads(src.read_text())
    data["objects"] = data["objects"][:-1]  # an item removed without a new fingerprint
    bad = tmp_path / "edited.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(InputError, match="fingerprint mismatch"):
        read_split(bad)
    data = json.loads(src.read_text())
    data["generator"]["procgen_object"] = 999
    text = split_file_text({k: v for k, v in data.items() if k not in ("schema", "schema_version", "fingerprint")})
    (tmp_path / "old.json").write_text(text)
    with pytest.raises(InputError, match="generator versions"):
        read_split(tmp_path / "old.json")
    with pytest.raises(InputError, match="unknown split 'nope'.*funart-synth-val"):
        load_split("nope")


def test_articulate3d_split_names_what_is_missing(tmp_path):
    for scan in ("scanB", "scanA"):
        (tmp_path / "scans" / scan).mkdir(parents=True)
    split = load_split(f"articulate3d:{tmp_path}")
    assert [s.id for s in split.scenes] == ["scanA", "scanB"] and split.scenes[0].source == "articulate3d"
    assert len(articulate3d_split(tmp_path, smoke=True).scenes) == 1
    assert split.materialise_scene(split.scenes[0]) is None
    with pytest.raises(InputError, match=r"scanA.*no posed RGB-D sequence.*rgbd"):
        split.sequence(split.scenes[0], tmp_path / "cache")
    shutil.rmtree(tmp_path / "scans")
    with pytest.raises(InputError, match="not a folder"):
        load_split(f"articulate3d:{tmp_path / 'scans'}")


def test_pm_dev_objects_and_room(partnet_dir):
    split = load_split("pm-dev", smoke=True, partnet_dir=partnet_dir)
    item = split.objects[0]
    obj = split.materialise_object(item)
    assert obj.name == item.id and obj.source["id"] == item.pm_id
    scene = split.materialise_scene(split.scenes[0])
    (obj,) = scene.objects
    lo, hi = obj.bounds()
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    world = corners @ obj.T_world_obj[:3, :3].T + obj.T_world_obj[:3, 3]
    room = scene.room
    assert world.min(0)[2] == pytest.approx(0.0, abs=1e-9)
    assert 0 < world.min(0)[0] and world.max(0)[0] < room.size_x_m
    assert room.size_y_m - 0.05 < world.max(0)[1] < room.size_y_m  # back against the north wall
    full = load_split("pm-dev", partnet_dir=partnet_dir)
    assert len(full.objects) == 59 and len(full.scenes) >= 8


def test_pm_val_is_the_held_out_subset_of_pm_dev(partnet_dir):
    from funart.eval.splits import PM_HELDOUT_IDS

    dev, val = load_split("pm-dev", partnet_dir=partnet_dir), load_split("pm-val", partnet_dir=partnet_dir)
    assert sorted(o.pm_id for o in val.objects) == sorted(PM_HELDOUT_IDS)
    assert {o.id for o in val.objects} <= {o.id for o in dev.objects}
    placed = [p for s in val.scenes for p in s.pm_placements]
    assert sorted(p.pm_id for p in placed) == sorted(PM_HELDOUT_IDS)  # every pm-val object scanned, once
    assert len(val.scenes) > 6
    assert len({p.wall for p in placed}) == 4 and any(p.along in (0.0, 1.0) for p in placed)  # every wall, corners too
    assert len({round(p.yaw_offset_deg) for p in placed}) > 5  # varied yaw


def _placed_boxes(scene):
    out = []
    for obj in scene.objects:
        lo, hi = obj.bounds()
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        world = corners @ obj.T_world_obj[:3, :3].T + obj.T_world_obj[:3, 3]
        out.append((world.min(0), world.max(0)))
    return out


def test_pm_extra_val_rooms(partnet_extra_dir):
    from funart.eval.splits import PM_EXTRA_HELDOUT_IDS

    split = load_split("pm-extra-val")
    assert split.pm_root == partnet_extra_dir
    assert sorted(o.pm_id for o in split.objects) == sorted(PM_EXTRA_HELDOUT_IDS)
    placed = [p for s in split.scenes for p in s.pm_placements]
    assert sorted(p.pm_id for p in placed) == sorted(PM_EXTRA_HELDOUT_IDS)
    cats = {o.pm_id: o.category for o in split.objects}
    assert all((p.height_m > 1.0) == (cats[p.pm_id] == "switch") for p in placed)  # switches on the walls
    for item in split.scenes[:2]:
        scene = split.materialise_scene(item)
        boxes = _placed_boxes(scene)
        room = scene.room
        for (lo, hi), p in zip(boxes, item.placements):
            assert lo[2] == pytest.approx(p.height_m, abs=1e-9)
            assert np.all(lo[:2] > -1e-6) and hi[0] < room.size_x_m + 1e-6 and hi[1] < room.size_y_m + 1e-6
            wall_gap = {"north": room.size_y_m - hi[1], "south": lo[1], "east": room.size_x_m - hi[0], "west": lo[0]}[p.wall]
            assert wall_gap < 0.021  # against its wall
        for i in range(len(boxes)):
            for j in range(i):
                a, b = boxes[i], boxes[j]
                assert not (np.all(a[0] < b[1]) and np.all(b[0] < a[1])), (item.id, i, j)


def _tiny_root(root):
    """A PartNet-Mobility root of two box objects with a door each (URDF + meshes only)."""
    import trimesh

    for oid in ("900", "901"):
        folder = root / oid
        (folder / "textured_objs").mkdir(parents=True)
        for stem, bounds in (("body", ((-0.5, -0.4, -0.3), (0.5, 0.4, 0.3))), ("door", ((-0.5, -0.4, 0.3), (0.5, 0.4, 0.32)))):
            trimesh.creation.box(bounds=np.array(bounds)).export(folder / "textured_objs" / f"{stem}.obj")
        (folder / "mobility.urdf").write_text(
            '<robot name="t"><link name="base"/><link name="link_1"><visual name="body-1"><geometry><mesh filename="textured_objs/body.obj"/>'
            '</geometry></visual></link><joint name="j1" type="fixed"><origin rpy="1.570796326794897 0 -1.570796326794897"/>'
            '<child link="link_1"/><parent link="base"/></joint><link name="link_0"><visual name="door-2"><origin xyz="0.5 0 -0.31"/>'
            '<geometry><mesh filename="textured_objs/door.obj"/></geometry></visual></link><joint name="j0" type="revolute">'
            '<origin xyz="-0.5 0 0.31"/><axis xyz="0 -1 0"/><child link="link_0"/><parent link="link_1"/><limit lower="0" upper="1.5"/></joint></robot>')
    (root / "INDEX.tsv").write_text("id\tcategory\tmovable_joints\tsource_folder\n900\tStorageFurniture\t1\tx/900\n901\tMicrowave\t1\tx/901\n")
    return root


def test_any_partnet_root_gets_a_user_split(tmp_path):
    """A root without the pm-val objects: pm-user (its objects, all scanned) instead of an IndexError."""
    from funart.eval.splits import main

    root = _tiny_root(tmp_path / "my_pm")
    out = tmp_path / "splits"
    assert main(["--write", str(out), "--partnet-dir", str(root), "--partnet-extra-dir", str(tmp_path / "none")]) == 2  # named extra root absent
    assert main(["--write", str(out), "--partnet-dir", str(root)]) == 0
    assert not (out / "pm-val.json").exists() and not (out / "pm-dev.json").exists()
    split = load_split(str(out / "pm-user.json"))
    assert split.partnet_root == str(root.resolve()) and split.pm_root == root.resolve()
    assert [o.pm_id for o in split.objects] == ["900", "901"] and len(split.scenes) == 1
    obj = split.materialise_object(split.objects[1])
    assert obj.category == "microwave" and [p.label for p in obj.parts] == ["door"]
    scene = split.materialise_scene(split.scenes[0])
    assert sorted(o.name for o in scene.objects) == ["pm_900", "pm_901"]
    assert main(["--write", str(out), "--partnet-dir", str(tmp_path / "nope")]) == 2
