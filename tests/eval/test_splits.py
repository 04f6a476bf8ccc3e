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


def test_synth_files_match_without_partnet():
    defs = split_definitions("/nonexistent")
    assert "pm-dev" not in defs and "pm-val" not in defs
    for name in ("funart-synth-train", "funart-synth-val", "funart-synth-test"):
        assert (SPLITS_DIR / f"{name}.json").read_text() == split_file_text(defs[name])


def test_val_split_contents_and_smoke_subset():
    val = load_split("funart-synth-val")
    assert val.version == 1 and len(val.fingerprint) == 64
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
    assert {s.pm_id for s in val.scenes} <= set(PM_HELDOUT_IDS)
    assert len({o.category for o in val.objects}) == len(val.scenes)  # one scanned room per category

