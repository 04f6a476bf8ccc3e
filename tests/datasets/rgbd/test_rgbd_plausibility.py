"""Plausibility before fusion: wrong depth units, pose conventions and up axes stop with their likely cause."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from layout_helpers import write_replica, write_scannet, write_scannetpp

from funart.capture.demo import box_room_scene
from funart.capture.render import SceneRenderer, ShadingConfig
from funart.capture.trajectory import look_at
from funart.cli import main
from funart.datasets.rgbd import CameraIntrinsics, RGBDFrame, RGBDSequence, SequenceOptions, read_sequence
from funart.datasets.rgbd.plausibility import ImplausibleSequenceError, check_plausibility, require_plausible
from funart.mapping import load_map


def _scaled(seq: RGBDSequence, factor: float) -> RGBDSequence:
    frames = [dataclasses.replace(f, depth_m=(f.depth_m * factor).astype(np.float32)) for f in seq]
    out = RGBDSequence.from_frames(seq.intrinsics, frames)
    return dataclasses.replace(out, reader={"depth_scale": 1000.0, "depth_scale_source": "sequence.json.depth_scale"})


def test_the_capture_as_written_is_plausible(native):
    _, ref, _ = native
    r = check_plausibility(ref)
    assert r.ok and r.agreement > 0.6 and r.best_convention == "as read" and 0.8 < r.best_scale < 1.25
    assert r.scale_observable and r.pairs >= 5 and 0.5 < r.median_depth_m < 4 and r.valid_fraction > 0.9


@pytest.mark.parametrize("factor", [5.0, 2.0, 1 / 1.31, 0.2])
def test_a_depth_scale_off_by_a_few_x_is_named_with_the_scale_it_implies(native, factor):
    _, ref, _ = native
    r = check_plausibility(_scaled(ref, factor))
    assert len(r.problems) == 1 and r.problems[0].startswith("depth units: depth agrees across overlapping views for")
    implied = 1000.0 * factor  # depth read `factor` x too large means the true scale is `factor` x larger
    assert abs(np.log(r.best_scale * factor)) < np.log(1.1), (r.best_scale, factor)
    assert "instead of 1000 (sequence.json.depth_scale)" in r.problems[0]
    if factor == 5.0:
        assert "with depth scale 5000 (TUM RGB-D; measured ~" in r.problems[0]
    else:
        measured = float(r.problems[0].split("with depth scale ~")[1].split()[0])
        assert abs(np.log(measured / implied)) < np.log(1.1), (measured, implied)


def test_inverted_and_opengl_poses_are_named(native, tmp_path):
    _, ref, _ = native
    replica = write_replica(ref, tmp_path / "Replica", pose_convention="world-to-camera")
    with pytest.raises(ImplausibleSequenceError, match=r"room0: implausible RGB-D input: pose convention: depth agrees across overlapping "
                                                       r"views for \d+% of points as read, \d+% if the poses were world-to-camera"):
        require_plausible(read_sequence(replica))
    scene = write_scannetpp(ref, tmp_path / "scene", pose_convention="opengl")
    with pytest.raises(ImplausibleSequenceError, match=r"pose convention: .* if the poses were OpenGL camera axes \(FunArt reads aligned_pose"):
        require_plausible(read_sequence(scene))


def test_a_wrong_up_axis_is_named_with_the_axis_the_cameras_suggest(native, tmp_path):
    _, ref, _ = native
    replica = write_replica(ref, tmp_path / "Replica", world_up="x")
    seq = read_sequence(replica, SequenceOptions(up="z"))
    with pytest.raises(ImplausibleSequenceError, match=r"up axis: the cameras' horizon is tilted 90 deg .* up = z \(--up\); the cameras suggest --up x"):
        require_plausible(seq)
    assert read_sequence(replica).reader["up"] == "x"  # auto: estimated and snapped to the axis


def test_pure_rotation_cannot_tell_scales_apart_and_is_not_flagged():
    scene = box_room_scene(2)
    intr = CameraIntrinsics.from_fov(64, 48, 60.0)
    r = SceneRenderer(scene, ShadingConfig())
    eye = np.array([2.0, 1.6, 1.5])
    frames = []
    for i, yaw in enumerate(np.linspace(0, 1.2, 8)):
        T = look_at(eye, np.array([np.cos(yaw), np.sin(yaw), -0.3]))
        view = r.cast(T, intr)
        frames.append(RGBDFrame(i, f"{i:06d}", np.zeros((48, 64, 3), np.uint8), (view.depth_m * 3.0).astype(np.float32), T))
    report = check_plausibility(RGBDSequence.from_frames(intr, frames))
    assert report.ok and not report.scale_observable and report.agreement > 0.6


def test_single_frame_and_empty_depth(native):
    _, ref, _ = native
    one = RGBDSequence.from_frames(ref.intrinsics, [ref.frame(0)])
    assert check_plausibility(one).ok and check_plausibility(one).pairs == 0
    empty = RGBDSequence.from_frames(ref.intrinsics, [dataclasses.replace(f, depth_m=np.zeros_like(f.depth_m)) for f in ref])
    assert any(p.startswith("depth units or depth files: only 0.0% of the sampled depth pixels are valid") for p in check_plausibility(empty).problems)


def test_map_cli_stops_on_implausible_depth_and_force_proceeds(native, tmp_path, capsys):
    _, ref, _ = native
    scannet = write_scannet(ref, tmp_path / "scannet")
    args = ["map", str(scannet), "--voxel-size", "0.04", "--depth-scale", "5000"]
    assert main(args + ["--out", str(tmp_path / "map")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "implausible RGB-D input: depth units" in err and "depth scale 1000 (millimetres" in err
    assert "instead of 5000 (--depth-scale)" in err and not (tmp_path / "map").exists()
    assert main(args + ["--out", str(tmp_path / "map"), "--force"]) == 0
    assert load_map(tmp_path / "map").frames_integrated == len(ref)
    assert main(["map", str(scannet), "--voxel-size", "0.04", "--out", str(tmp_path / "map2"), "--layout", "scannet"]) == 0
    assert "map of 14 frames (geometric segmenter)" in capsys.readouterr().out


def test_run_stops_in_the_map_stage_with_the_cause(native, tmp_path):
    from funart.errors import InputError
    from funart.pipeline import RunConfig, run_pipeline

    _, ref, _ = native
    scannet = write_scannet(ref, tmp_path / "scannet")
    result = run_pipeline(scannet, tmp_path / "out", RunConfig(depth_scale=5000.0, progress=False, sim=False))
    assert result.status == "failed" and "implausible RGB-D input: depth units" in result.error
    assert result.stages[0].name == "map" and result.stages[0].status == "failed"
    with pytest.raises(InputError, match=r"--up: 'w' is not one of auto, x, -x"):
        RunConfig(up="w")
