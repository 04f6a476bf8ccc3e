"""RGB-D sequence folders: round trip, laziness, and the reader's errors (each naming the file)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from PIL import Image

from funart.datasets.rgbd import CameraIntrinsics, RGBDFrame, RGBDSequence, read_sequence, write_sequence
from funart.errors import InputError
from funart.geometry import make_transform, rotation_about_axis
from funart.manifest import MANIFEST_NAME

W, H = 16, 12


def make_sequence(n=3, with_instance=True) -> RGBDSequence:
    rng = np.random.default_rng(0)
    intr = CameraIntrinsics.from_fov(W, H, 60.0)
    frames = []
    for i in range(n):
        depth = rng.uniform(0.5, 3.0, (H, W)).astype(np.float32)
        depth[0, :3] = 0.0  # no return
        T = make_transform(rotation_about_axis((0, 0, 1), 0.3 * i), (0.1 * i, 0.0, 1.5))
        inst = rng.integers(0, 4, (H, W)).astype(np.uint16) if with_instance else None
        color = rng.integers(0, 256, (H, W, 3)).astype(np.uint8)
        frames.append(RGBDFrame(i, f"{i:06d}", color, depth, T, inst, timestamp_s=0.1 * i))
    return RGBDSequence.from_frames(intr, frames, instance_names={1: "cab0", 2: "table0"}, source={"note": "test"})


@pytest.mark.parametrize(
    "depth_format,pose_layout,color_format",
    [("png_u16", "per_frame", "png"), ("npy_f32", "single_file", "png"), ("png_u16", "single_file", "jpg")],
)
def test_round_trip(tmp_path, depth_format, pose_layout, color_format):
    seq = make_sequence()
    write_sequence(seq, tmp_path / "seq", depth_format=depth_format, pose_layout=pose_layout, color_format=color_format)
    back = read_sequence(tmp_path / "seq")
    assert back.intrinsics == seq.intrinsics and len(back) == 3
    assert back.instance_names == {1: "cab0", 2: "table0"} and back.source == {"note": "test"}
    assert back.has_instance and back.timestamps_s == pytest.approx((0.0, 0.1, 0.2))
    for a, b in zip(seq, back):
        assert b.name == a.name
        np.testing.assert_allclose(b.T_world_cam, a.T_world_cam, atol=1e-12)
        tol = 0.5e-3 if depth_format == "png_u16" else 0.0  # millimetre quantisation
        np.testing.assert_allclose(b.depth_m, a.depth_m, atol=tol + 1e-7)
        assert b.depth_m.dtype == np.float32 and (b.depth_m[0, :3] == 0).all()
        np.testing.assert_array_equal(b.instance, a.instance)
        if color_format == "png":
            np.testing.assert_array_equal(b.color, a.color)
        else:
            assert b.color.shape == (H, W, 3) and b.color.dtype == np.uint8


def test_write_is_deterministic_and_replaces(tmp_path):
    seq = make_sequence(2)
    write_sequence(seq, tmp_path / "a")
    write_sequence(seq, tmp_path / "b")
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*") if p.is_file() and p.name != MANIFEST_NAME)
    assert files and all((tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes() for f in files)
    write_sequence(make_sequence(1), tmp_path / "a")
    assert len(read_sequence(tmp_path / "a")) == 1
    assert not list(tmp_path.glob(".a.*"))  # no temp folders left behind


def test_frames_load_lazily(tmp_path):
    write_sequence(make_sequence(), tmp_path / "seq")
    (tmp_path / "seq" / "color" / "000002.png").write_bytes(b"not a png")
    seq = read_sequence(tmp_path / "seq")  # opening does not decode images
    frames = iter(seq)
    assert next(frames).name == "000000"
    assert next(frames).name == "000001"
    with pytest.raises(InputError, match=r"000002\.png: unreadable image"):
        next(frames)


def _write(tmp_path, **kw):
    write_sequence(make_sequence(), tmp_path / "seq", **kw)
    return tmp_path / "seq"


def test_missing_frame_files(tmp_path):
    root = _write(tmp_path)
    (root / "depth" / "000001.png").unlink()
    with pytest.raises(InputError, match=r"depth/000001\.png: missing depth file of frame '000001'"):
        read_sequence(root)
    root = _write(tmp_path)
    (root / "poses" / "000002.txt").unlink()
    with pytest.raises(InputError, match=r"000002\.txt: missing pose file"):
        read_sequence(root)
    root = _write(tmp_path)
    (root / "sequence.json").unlink()
    with pytest.raises(InputError, match=r"seq: not an RGB-D sequence folder of any accepted layout: funart \(sequence\.json.*; tum \("):
        read_sequence(root)
    with pytest.raises(InputError, match="sequence.json: missing"):
        read_sequence(root, layout="funart")


def test_single_pose_file_with_too_few_poses(tmp_path):
    root = _write(tmp_path, pose_layout="single_file")
    lines = (root / "poses.txt").read_text().splitlines()
    (root / "poses.txt").write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(InputError, match=r"poses\.txt: expected 3 poses"):
        read_sequence(root)


def test_depth_shape_must_match_intrinsics(tmp_path):
    root = _write(tmp_path)
    Image.fromarray(np.full((H, W + 2), 1500, np.uint16)).save(root / "depth" / "000000.png")
    seq = read_sequence(root)
    with pytest.raises(InputError, match=r"000000\.png: the depth image is 18 x 12 pixels but the intrinsics say 16 x 12"):
        seq.frame(0)


def test_non_rigid_and_non_finite_poses(tmp_path):
    root = _write(tmp_path)
    T = np.eye(4)
    T[0, 0] = 2.0  # a scale is not a rigid transform
    np.savetxt(root / "poses" / "000001.txt", T)
    with pytest.raises(InputError, match=r"000001\.txt: the pose is not a rigid transform"):
        read_sequence(root)
    T = np.eye(4)
    T[1, 3] = np.nan
    np.savetxt(root / "poses" / "000001.txt", T)
    with pytest.raises(InputError, match=r"000001\.txt: the pose has non-finite entries"):
        read_sequence(root)


def test_nan_and_negative_depth(tmp_path):
    root = _write(tmp_path, depth_format="npy_f32")
    d = np.full((H, W), 1.5, np.float32)
    d[3, 4] = np.nan
    np.save(root / "depth" / "000001.npy", d)
    with pytest.raises(InputError, match=r"000001\.npy: 1 depth values are NaN or inf"):
        read_sequence(root).frame(1)
    d[3, 4] = -0.2
    np.save(root / "depth" / "000001.npy", d)
    with pytest.raises(InputError, match=r"000001\.npy: 1 depth values are negative"):
        read_sequence(root).frame(1)


def test_wrong_depth_units(tmp_path):
    root = _write(tmp_path, depth_format="npy_f32")
    np.save(root / "depth" / "000000.npy", np.full((H, W), 1500.0, np.float32))  # millimetres
    with pytest.raises(InputError, match=r"000000\.npy: median depth 1500 looks like millimetres"):
        read_sequence(root).frame(0)
    root = _write(tmp_path)
    Image.fromarray(np.full((H, W), 2, np.uint16)).save(root / "depth" / "000002.png")  # metres as integers
    with pytest.raises(InputError, match=r"000002\.png: median raw depth 2 .* looks like metres written as integers"):
        read_sequence(root).frame(2)
    root = _write(tmp_path, depth_format="npy_f32")
    np.save(root / "depth" / "000000.npy", np.ones((H, W), np.int32))
    with pytest.raises(InputError, match=r"000000\.npy: expected float depth in metres"):
        read_sequence(root).frame(0)


def test_bad_json_fields(tmp_path):
    root = _write(tmp_path)
    meta = json.loads((root / "sequence.json").read_text())
    meta["intrinsics"]["fx"] = -3
    (root / "sequence.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match=r"intrinsics\.fx: expected a positive finite focal length"):
        read_sequence(root)
    meta["intrinsics"]["fx"] = 10.0
    meta["depth_format"] = "tiff"
    (root / "sequence.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match=r"depth_format: 'tiff' is not one of"):
        read_sequence(root)
    meta["depth_format"] = "png_u16"
    meta["frames"] = []
    (root / "sequence.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match=r"frames: empty"):
        read_sequence(root)


def test_writer_refuses_bad_frames(tmp_path):
    seq = make_sequence(1)
    f = seq.frame(0)
    bad = RGBDFrame(0, "000000", f.color, f.depth_m[:, :-1], f.T_world_cam, f.instance)
    with pytest.raises(InputError, match=r"depth_m: expected shape \(12, 16\)"):
        write_sequence(RGBDSequence.from_frames(seq.intrinsics, [bad]), tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_exr_depth_when_openexr_is_installed(tmp_path):
    pytest.importorskip("OpenEXR")
    seq = make_sequence()
    write_sequence(seq, tmp_path / "seq", depth_format="exr_f32")
    for a, b in zip(seq, read_sequence(tmp_path / "seq")):
        np.testing.assert_array_equal(b.depth_m, a.depth_m)
