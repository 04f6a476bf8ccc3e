"""Native SC-VAE data folders: the plan (held-out ids never train), building, resuming, extending."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from funart.backbone.native import NativeArchitecture
from funart.backbone.train_vae import TrainConfig, train
from funart.backbone.vae_data import (
    DataConfig,
    build_dataset,
    interleave,
    item_path,
    plan_units,
    read_manifest,
    split_items,
)
from funart.backbone.vae_scans import ScanConfig, object_room_scene
from funart.errors import ConfigError, InputError
from funart.eval.splits import PM_EXTRA_HELDOUT_IDS, PM_HELDOUT_IDS

NO_SCANS = dict(partnet_scans=0, partnet_val_scans=0, procgen_scan_scenes=0)


def fake_partnet(root: Path, ids) -> Path:
    root.mkdir(parents=True)
    (root / "INDEX.tsv").write_text("id\tcategory\tmovable_joints\tsource_folder\n" + "".join(f"{i}\tBox\t1\t{i}\n" for i in ids))
    for i in ids:
        (root / i).mkdir()
    return root


def test_plan_holds_out_pm_val_and_pm_extra_val(tmp_path):
    pm = fake_partnet(tmp_path / "pm", ["100129", "100162", *PM_HELDOUT_IDS[:3]])
    extra = fake_partnet(tmp_path / "extra", ["9128", *PM_EXTRA_HELDOUT_IDS[:2]])
    cfg = DataConfig(procgen_train=5, procgen_eval=2, procgen_eval_posed=1, partnet_dir=str(pm), partnet_extra_dir=str(extra),
                     partnet_poses=2, partnet_scans=1, partnet_val_scans=1, procgen_scan_scenes=2)
    units = plan_units(cfg)
    assert units == plan_units(cfg)
    assert len({u["name"] for u in units}) == len(units)
    held = set(PM_HELDOUT_IDS) | set(PM_EXTRA_HELDOUT_IDS)
    train_ids = {u["source"].get("pm_id") for u in units if u["split"] == "train"} - {None}
    assert train_ids == {"100129", "100162", "9128"} and not train_ids & held
    eval_ids = {u["source"]["pm_id"] for u in units if u["split"] == "eval" and "pm_id" in u["source"]}
    assert eval_ids == set(PM_HELDOUT_IDS[:3])  # pm-extra-val is never planned (its own benchmark)
    groups = [u["group"] for u in units]
    assert groups.count("pm_val") == 3 and groups.count("pm_val_scan") == 3 and groups.count("scan_partnet_extra") == 1
    assert groups.count("partnet") == 4 and groups.count("partnet_extra") == 2 and groups.count("scan_procgen") == 2
    # the held-out sets come first, then the training kinds spread over the build
    splits = [u["split"] for u in units]
    assert splits == sorted(splits)  # "eval" < "train"
    kinds = [u["kind"] for u in units if u["split"] == "train"]
    assert {"procgen", "partnet", "scan_object", "scan_scene"} <= set(kinds[: len(kinds) // 2])
    # procedural training seeds: the funart-synth-train range, disjoint from the held-out ones
    procgen = [u for u in units if u["kind"] == "procgen"]
    assert all((u["source"]["seed"] < 100_000) == (u["split"] == "train") for u in procgen)
    assert all(u["source"]["seed"] >= 2**31 for u in procgen if u["split"] == "eval")
    # more of one kind never changes the units of another (each unit's randomness is its own)
    bigger = plan_units(DataConfig(**{**cfg.__dict__, "procgen_train": 8, "partnet_scans": 2}))
    assert all(u in bigger for u in units)


def test_interleave_keeps_order_and_spreads():
    out = interleave(list("abcdef"), [1, 2])
    assert [x for x in out if isinstance(x, str)] == list("abcdef") and [x for x in out if isinstance(x, int)] == [1, 2]
    assert out.index(1) < 4 and out.index(2) >= 3 and interleave([], [1]) == [1]


def test_config_checks():
    with pytest.raises(ConfigError, match="multiples of 16"):
        DataConfig(resolutions=(20,))
    with pytest.raises(ConfigError, match="procgen_train"):
        DataConfig(procgen_train=-1)
    with pytest.raises(ConfigError, match="distance_m"):
        ScanConfig(distance_m=(2.0, 1.0))
    cfg = DataConfig(resolutions=(16, 32), procgen_train=3)
    assert DataConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg


def test_build_resume_extend_and_train(tmp_path):
    cfg = DataConfig(resolutions=(16, 32), procgen_train=2, procgen_eval=1, procgen_eval_posed=0, **NO_SCANS)
    m = build_dataset(tmp_path / "d", cfg)
    assert m["pending_units"] == 0 and not m["failed"]
    assert [i["name"] for i in m["items"]] == [u["name"] for u in plan_units(cfg)]
    for it in m["items"]:
        assert item_path(tmp_path / "d", it, 16).is_file() and item_path(tmp_path / "d", it, 32).is_file()
        assert it["voxels"]["32"] > it["voxels"]["16"] > 0
    closed = [it for it in m["items"] if not it["pose"]]
    assert all(np.allclose(np.asarray(it["T_frame_obj"])[3], [0, 0, 0, 1]) for it in closed)
    stamp = {p: p.stat().st_mtime_ns for p in (tmp_path / "d").rglob("*.npz")}
    m2 = build_dataset(tmp_path / "d", cfg)  # nothing to do: every file kept
    assert m2["items"] == m["items"] and stamp == {p: p.stat().st_mtime_ns for p in (tmp_path / "d").rglob("*.npz")}
    grown = DataConfig(**{**cfg.__dict__, "procgen_train": 3})
    assert build_dataset(tmp_path / "d", grown, kinds=())["pending_units"] == 1  # --kinds: others stay pending
    m3 = build_dataset(tmp_path / "d", grown)
    assert len(split_items(tmp_path / "d", "train")) == 3 and len(m3["items"]) == 4
    with pytest.raises(InputError, match="no 'val' items"):
        split_items(tmp_path / "d", "val")
    with pytest.raises(InputError, match="no R = 64 file"):
        item_path(tmp_path / "d", m3["items"][0], 64)
    # a trainer reads the folder at both resolutions
    tiny = NativeArchitecture((8, 8, 16, 16, 16), (0, 1, 0, 0, 1), (16, 16, 16, 8, 8), (1, 0, 0, 1, 0), 4)
    tc = TrainConfig(arch=tiny, resolution=16, fine_resolution=32, fine_fraction=1.0, fine_from_step=1, steps=3,
                     checkpoint_every=1, log_every=1, warmup_steps=1)
    train(tc, tmp_path / "d", tmp_path / "run")
    state = json.loads((tmp_path / "run" / "checkpoint" / "state.json").read_text())
    assert state["data_segments"][0]["count"] == 3
    assert [r["resolution"] for r in json.loads((tmp_path / "run" / "curves.json").read_text())] == [16, 32, 32]


def test_manifest_version_is_checked(tmp_path):
    (tmp_path / "manifest.json").write_text(json.dumps({"version": 1, "items": []}))
    with pytest.raises(InputError, match="manifest version 1"):
        read_manifest(tmp_path)
    with pytest.raises(InputError, match="no manifest.json"):
        read_manifest(tmp_path / "nothing")


def test_room_scene_backs_the_object_against_a_wall():
    from funart.procgen import generate_object

    for seed in range(4):
        obj = generate_object("nightstand", 3)
        scene = object_room_scene(obj, "t", np.random.default_rng(seed), ScanConfig())
        lo, hi = _world_bounds(scene.objects[0])
        size = scene.room.size_x_m
        assert lo.min() >= -1e-6 and hi[0] <= size + 1e-6 and hi[1] <= size + 1e-6 and abs(lo[2]) < 1e-6
        gaps = [lo[0], lo[1], size - hi[0], size - hi[1]]
        assert min(gaps) < 0.03  # touching (2 cm from) one wall


def _world_bounds(obj):
    from funart.geometry import transform_points

    lo, hi = obj.bounds()
    c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    w = transform_points(obj.T_world_obj, c)
    return w.min(0), w.max(0)


@pytest.mark.slow
def test_a_scanned_procedural_scene_gives_tsdf_ovoxels():
    from funart.backbone.vae_scans import scan_procedural_scene

    found = scan_procedural_scene(5, 2, [0, 9, 0], (32,), ScanConfig(frames=10, width=128, height=96))
    assert found and all(len(r["ovoxels"][32].coords) > 50 for r in found.values())
    assert all(set(r["scan"]) >= {"noise_scale", "distance_m", "object"} for r in found.values())


def test_a_manifest_rewritten_mid_build_keeps_training(tmp_path, monkeypatch):
    """A build lists every unit already done in its first manifest, and a trainer that finds a
    manifest without training items keeps its current segment instead of stopping."""
    import funart.backbone.vae_data as vd

    cfg = DataConfig(resolutions=(16,), procgen_train=2, procgen_eval=1, procgen_eval_posed=0, **NO_SCANS)
    build_dataset(tmp_path / "d", cfg)
    seen = []
    real_write = vd._write_manifest

    def spy(out, cfg_, units, done, failed, seconds):
        seen.append(len(done))
        return real_write(out, cfg_, units, done, failed, seconds)

    monkeypatch.setattr(vd, "_write_manifest", spy)
    build_dataset(tmp_path / "d", DataConfig(**{**cfg.__dict__, "procgen_train": 3}))
    assert seen[0] == 3  # the first manifest of the second build already lists the 3 built units
    monkeypatch.undo()
    calls = {"n": 0}
    real_split = vd.split_items

    def flaky(data_dir, split, groups=None):
        calls["n"] += 1
        if calls["n"] > 1:
            raise InputError(f"SC-VAE data {data_dir}: no '{split}' items")
        return real_split(data_dir, split, groups)

    monkeypatch.setattr(vd, "split_items", flaky)
    tiny = NativeArchitecture((8, 8, 16, 16, 16), (0, 1, 0, 0, 1), (16, 16, 16, 8, 8), (1, 0, 0, 1, 0), 4)
    res = train(TrainConfig(arch=tiny, resolution=16, steps=3, checkpoint_every=1, warmup_steps=1), tmp_path / "d", tmp_path / "run")
    assert res.steps_done == 3 and calls["n"] >= 3
    state = json.loads((tmp_path / "run" / "checkpoint" / "state.json").read_text())
    assert [(s["from_step"], s["count"]) for s in state["data_segments"]] == [(0, 3)]


def test_an_extra_object_without_mobility_json_builds(tmp_path, partnet_extra_dir):
    """The busybot copies in partnet-mobility-extra carry only the URDF and meshes; the data
    builder reads them through the PartNet-Mobility importer package instead of failing the unit."""
    bare = [p.name for p in sorted(partnet_extra_dir.iterdir())
            if p.is_dir() and not (p / "mobility_v2.json").exists() and p.name not in PM_EXTRA_HELDOUT_IDS]
    if not bare:
        pytest.skip("no partnet-mobility-extra training object lacks mobility_v2.json")
    extra = tmp_path / "extra"
    extra.mkdir()
    (extra / "INDEX.tsv").write_text(f"id\tcategory\tmovable_joints\tsource_folder\n{bare[0]}\tSwitch\t1\t{bare[0]}\n")
    (extra / bare[0]).symlink_to(partnet_extra_dir / bare[0])
    cfg = DataConfig(resolutions=(32,), procgen_train=0, procgen_eval=0, procgen_eval_posed=0, partnet_extra_dir=str(extra),
                     partnet_poses=1, **NO_SCANS)
    manifest = build_dataset(tmp_path / "d", cfg)
    assert manifest["failed"] == [] and manifest["pending_units"] == 0
    (item,) = manifest["items"]
    assert item["group"] == "partnet_extra" and item["source"]["pm_id"] == bare[0] and item["voxels"]["32"] > 0
