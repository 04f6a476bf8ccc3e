"""Test helpers: write an in-memory RGB-D sequence in another dataset's layout, as that dataset ships it;
reconstruct a sequence the same way for every layout.

Each writer takes a sequence in FunArt's conventions (OpenCV camera-to-world, Z-up world, depth
in metres) and produces the files of one layout with that layout's own conventions (units, file
names, intrinsics files, pose encoding, world axes), so that reading the folder back must undo
each convention to give the same reconstruction. ``world_up`` puts the written world's up axis
on another axis (the layout's reader must find it again); colour may be written at a larger
resolution than depth, as ScanNet and ScanNet++ ship it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from PIL import Image

from funart.datasets.rgbd import RGBDSequence
from funart.datasets.rgbd.poses import up_rotation
from funart.mapping import GeometricSegmenter, TSDFConfig, build_map, extract_objects

VOXEL = 0.03


def reconstruct(seq: RGBDSequence):
    """(TSDF, extracted objects) of ``seq`` with the geometric segmenter at ``VOXEL``."""
    tsdf, _ = build_map(seq, GeometricSegmenter(), TSDFConfig(voxel_size_m=VOXEL))
    return tsdf, extract_objects(tsdf)


def _world(seq: RGBDSequence, world_up: str) -> np.ndarray:
    """(N, 4, 4) poses in a world whose ``world_up`` axis is FunArt's +Z."""
    T_layout_zup = np.linalg.inv(up_rotation(world_up))
    return np.einsum("ij,njk->nik", T_layout_zup, np.asarray(seq.poses))


def _png16(path: Path, depth_m: np.ndarray, scale: float) -> None:
    raw = np.rint(depth_m.astype(np.float64) * scale)
    assert raw.max() <= 65535
    Image.fromarray(raw.astype(np.uint16)).save(path)


def _color(path: Path, color: np.ndarray, factor: int) -> None:
    im = Image.fromarray(color)
    if factor != 1:
        im = im.resize((color.shape[1] * factor, color.shape[0] * factor), Image.BILINEAR)
    im.save(path, quality=95) if path.suffix == ".jpg" else im.save(path)


def _matrix_text(M: np.ndarray) -> str:
    return "\n".join(" ".join(repr(float(v)) for v in row) for row in M) + "\n"


def write_scannet(seq: RGBDSequence, root: Path, color_factor: int = 2) -> Path:
    """SensReader output: color/N.jpg (color_factor x the depth size), depth/N.png mm, pose/N.txt, intrinsic/."""
    for sub in ("color", "depth", "pose", "intrinsic"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    intr = seq.intrinsics
    color_intr = intr.scaled_to(intr.width * color_factor, intr.height * color_factor)
    for name, K in (("intrinsic_depth.txt", intr.K), ("intrinsic_color.txt", color_intr.K)):
        M = np.eye(4)
        M[:3, :3] = K
        (root / "intrinsic" / name).write_text(_matrix_text(M))
    for name in ("extrinsic_depth.txt", "extrinsic_color.txt"):
        (root / "intrinsic" / name).write_text(_matrix_text(np.eye(4)))
    for i, f in enumerate(seq):
        _color(root / "color" / f"{i}.jpg", f.color, color_factor)
        _png16(root / "depth" / f"{i}.png", f.depth_m, 1000.0)
        (root / "pose" / f"{i}.txt").write_text(_matrix_text(seq.poses[i]))
    return root


def write_scannetpp(seq: RGBDSequence, scene: Path, color_factor: int = 2, pose_convention: str = "opencv") -> Path:
    """SCENE/iphone/: pose_intrinsic_imu.json (aligned_pose, colour-resolution intrinsic), rgb/, depth/ mm.

    pose_convention "opengl" writes OpenGL camera axes (a wrong export, for the plausibility test).
    """
    root = scene / "iphone"
    for sub in ("rgb", "depth"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    intr = seq.intrinsics
    color_intr = intr.scaled_to(intr.width * color_factor, intr.height * color_factor)
    entries = {}
    for i, f in enumerate(seq):
        T = np.asarray(seq.poses[i]) @ (np.diag([1.0, -1.0, -1.0, 1.0]) if pose_convention == "opengl" else np.eye(4))
        entries[f"frame_{i:06d}"] = {"timestamp": 0.1 * i, "intrinsic": color_intr.K.tolist(), "aligned_pose": T.tolist(),
                                     "pose": np.eye(4).tolist()}
        _color(root / "rgb" / f"frame_{i:06d}.jpg", f.color, color_factor)
        _png16(root / "depth" / f"frame_{i:06d}.png", f.depth_m, 1000.0)
    (root / "pose_intrinsic_imu.json").write_text(json.dumps(entries))
    return scene


def _quaternion_line(t: float, T: np.ndarray) -> str:
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(T[:3, :3]).as_quat()  # x y z w
    return f"{t:.6f} " + " ".join(f"{v:.9f}" for v in (*T[:3, 3], *q))


def write_tum(seq: RGBDSequence, root: Path, world_up: str = "y", rgb_offset_s: float = 0.007, depth_scale: float = 5000.0) -> Path:
    """rgb.txt / depth.txt / groundtruth.txt with their own clocks: colour stamped ``rgb_offset_s`` after depth,
    ground truth sampled 5 ms before and after each depth frame; depth at ``depth_scale`` per metre."""
    for sub in ("rgb", "depth"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    poses = _world(seq, world_up)
    t0 = 1305031102.0
    rgb_lines, depth_lines, gt_lines = ["# color images"], ["# depth maps"], ["# timestamp tx ty tz qx qy qz qw"]
    for i, f in enumerate(seq):
        td = t0 + i / 30.0
        tr = td + rgb_offset_s
        Image.fromarray(f.color).save(root / "rgb" / f"{tr:.6f}.png")
        _png16(root / "depth" / f"{td:.6f}.png", f.depth_m, depth_scale)
        rgb_lines.append(f"{tr:.6f} rgb/{tr:.6f}.png")
        depth_lines.append(f"{td:.6f} depth/{td:.6f}.png")
        gt_lines += [_quaternion_line(td - 0.005, poses[i]), _quaternion_line(td + 0.005, poses[i])]
    for name, lines in (("rgb.txt", rgb_lines), ("depth.txt", depth_lines), ("groundtruth.txt", gt_lines)):
        (root / name).write_text("\n".join(lines) + "\n")
    return root


def write_replica(seq: RGBDSequence, dataset: Path, scene: str = "room0", world_up: str = "x",
                  pose_convention: str = "camera-to-world") -> Path:
    """dataset/cam_params.json + dataset/scene/{traj.txt, results/frameN.jpg, depthN.png} at 6553.5 per metre.

    pose_convention "world-to-camera" writes inverted poses (a wrong export, for the plausibility test).
    """
    root = dataset / scene
    (root / "results").mkdir(parents=True, exist_ok=True)
    intr = seq.intrinsics
    cam = {"w": intr.width, "h": intr.height, "fx": intr.fx, "fy": intr.fy, "cx": intr.cx, "cy": intr.cy, "scale": 6553.5}
    (dataset / "cam_params.json").write_text(json.dumps({"camera": cam}))
    poses = _world(seq, world_up)
    if pose_convention == "world-to-camera":
        poses = np.linalg.inv(poses)
    for i, f in enumerate(seq):
        _color(root / "results" / f"frame{i:06d}.jpg", f.color, 1)
        _png16(root / "results" / f"depth{i:06d}.png", f.depth_m, 6553.5)
    (root / "traj.txt").write_text("".join(" ".join(repr(float(v)) for v in T.reshape(-1)) + "\n" for T in poses))
    return root


def encode_rgb_video(iphone: Path) -> Path:
    """Replace iphone/rgb/frame_*.jpg by rgb.mp4 (MPEG-4 part 2, as PyAV ships it), as the ScanNet++ release has them."""
    import av

    frames = sorted((iphone / "rgb").glob("frame_*.jpg"))
    first = np.asarray(Image.open(frames[0]))
    with av.open(str(iphone / "rgb.mp4"), "w") as out:
        stream = out.add_stream("mpeg4", rate=10)
        stream.width, stream.height, stream.pix_fmt = first.shape[1], first.shape[0], "yuv420p"
        stream.options = {"qscale": "2"}
        for p in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(np.asarray(Image.open(p)), format="rgb24")):
                out.mux(packet)
        for packet in stream.encode():
            out.mux(packet)
    for p in frames:
        p.unlink()
    (iphone / "rgb").rmdir()
    return iphone / "rgb.mp4"
