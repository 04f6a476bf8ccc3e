"""``funart run`` end to end on a small captured scene (tiny random SC-VAE and predictor).

The weights are random, so these tests check the plumbing (every stage runs, outputs are
complete and consistent, bad input gives a labelled partial report), not accuracy.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from funart.cli import main
from funart.pipeline import RunConfig, run_pipeline
from funart.scene import Room, SceneGraph, load_scene


def _write_tiny_backbone(folder):
    from funart.backbone.vae_checkpoint import export_random_tiny

    export_random_tiny(folder)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    import torch

    from funart.capture import CaptureConfig, capture_to_disk
    from funart.model.checkpoint import save_weights
    from funart.model.config import get_preset
    from funart.model.predictor import FunArtPredictor
    from funart.procgen import generate_object

    root = tmp_path_factory.mktemp("pipeline")
    cab = generate_object("base_cabinet", 0, name="cab0")
    lo, hi = cab.bounds()
    cab.T_world_obj = np.eye(4)
    cab.T_world_obj[:3, 3] = [1.5, 3.0 - hi[1] - 0.05, 0.0]
    capture = CaptureConfig(frames=10, width=96, height=72, seed=0)
    capture_to_disk(SceneGraph("tiny_kitchen", [cab], room=Room(3.0, 3.0)), root / "seq", capture)
    capture_to_disk(SceneGraph("empty_room", [], room=Room(3.0, 3.0)), root / "empty", capture)
    torch.manual_seed(0)
    weights = save_weights(FunArtPredictor(get_preset("tiny")), root / "tiny.safetensors")
    _write_tiny_backbone(root / "bb")
    cfg = RunConfig(device="cpu", backbone=str(root / "bb"), weights=str(weights), preset="tiny", resolution=32,
                    min_frames_seen=1, min_score=0.0, progress=False)
    return root, cfg


def test_run_end_to_end_writes_every_output(setup):
    root, cfg = setup
    result = run_pipeline(root / "seq", root / "out", cfg)
    assert result.status == "ok", result.error
    out = root / "out"
    for rel in ("scene_graph.json", "report.json", "report.html", "export_report.json", "urdf", "mjcf", "usd", "sim/report.json", "previews/obj0.png"):
        assert (out / rel).exists(), rel
    scene = load_scene(out)
    assert scene.is_prediction and len(scene.objects) == 1 and scene.room is not None
    obj = scene.objects[0]
    assert obj.extras["gt_name"] == "cab0"
    report = json.loads((out / "report.json").read_text())
    assert [s["status"] for s in report["stages"]][:4] == ["ok", "ok", "ok", "ok"]
    assert report["num_movable_parts"] == len(obj.parts) >= 1
    for part in obj.parts:  # the sweep resolved and scored every predicted joint
        assert part.scores.simulation is not None and part.scores.fused is not None
        assert part.mesh is not None  # voxel surface, for the viewer
    assert report["repair"] == {"enabled": False, "judged": 0, "repaired": 0}
    # a second run resumes from the cached map; with --repair its report counts the repaired joints
    import dataclasses

    from funart.pipeline import print_summary

    again = run_pipeline(root / "seq", root / "out", dataclasses.replace(cfg, repair=True))
    assert again.status == "ok" and again.stages[0].status == "cached"
    rep = again.report["repair"]
    assert rep["enabled"] and rep["judged"] >= 1 and 0 <= rep["repaired"] <= rep["judged"]
    assert f"{rep['repaired']} of {rep['judged']} predicted joints repaired" in again.stages[3].detail
    lines: list[str] = []
    print_summary(again, lines.append)
    assert f"repair: {rep['repaired']} of {rep['judged']} predicted joints repaired" in lines
    parts = load_scene(root / "out").objects[0].parts
    assert sum("repair" in p.extras for p in parts) == rep["judged"]


def test_missing_frame_gives_labelled_partial_report(setup, tmp_path):
    root, cfg = setup
    seq = tmp_path / "seq"
    shutil.copytree(root / "seq", seq)
    victim = sorted((seq / "depth").iterdir())[3]
    victim.unlink()
    result = run_pipeline(seq, tmp_path / "out", cfg)
    assert result.status == "failed" and victim.name in result.error
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["failed_stage"] == "map" and report["status"] == "failed"
    assert {s["status"] for s in report["stages"][1:]} == {"not run"}
    assert "failed" in (tmp_path / "out" / "report.html").read_text()
    assert not (tmp_path / "out" / "scene_graph.json").exists()


def test_unreadable_weights_and_empty_scene(setup, tmp_path, capsys):
    root, cfg = setup
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"not a checkpoint")
    common = ["--device", "cpu", "--backbone", str(root / "bb"), "--resolution", "32", "--min-frames", "1", "--quiet"]
    assert main(["run", str(root / "seq"), "--out", str(tmp_path / "o1"), "--weights", str(bad), *common]) == 2
    report = json.loads((tmp_path / "o1" / "report.json").read_text())
    assert report["failed_stage"] == "predict" and "bad.safetensors" in report["error"]
    # a room with nothing in it: a valid report that says so
    assert main(["run", str(root / "empty"), "--out", str(tmp_path / "o2"), "--weights", str(root / "tiny.safetensors"), *common]) == 4
    report = json.loads((tmp_path / "o2" / "report.json").read_text())
    assert report["status"] == "ok" and report["num_objects"] == 0  # the pipeline ran ...
    assert report["verdict"]["status"] == "empty" and "depth units" in report["verdict"]["cause"]  # ... to an empty result
    assert "EMPTY RESULT" in (tmp_path / "o2" / "report.html").read_text()
    assert any("no objects" in n for n in report["notes"])
    assert load_scene(tmp_path / "o2").objects == []
    capsys.readouterr()
    # a failed rerun never replaces that good result: it goes to o2.failed beside it
    before = (tmp_path / "o2" / "report.json").read_bytes()
    assert main(["run", str(root / "empty"), "--out", str(tmp_path / "o2"), "--weights", str(bad), *common]) == 2
    assert (tmp_path / "o2" / "report.json").read_bytes() == before
    failed = json.loads((tmp_path / "o2.failed" / "report.json").read_text())
    assert failed["status"] == "failed" and "bad.safetensors" in failed["error"]
    assert str(tmp_path / "o2.failed" / "report.html") in capsys.readouterr().out
