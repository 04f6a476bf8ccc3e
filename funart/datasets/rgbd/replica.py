"""The Replica sequences as NICE-SLAM / iMAP distribute them (and other datasets converted to that layout).

Layout::

    Replica/ cam_params.json              {"camera": {"w": 1200, "h": 680, "fx": 600.0, "fy": 600.0,
                                            "cx": 599.5, "cy": 339.5, "scale": 6553.5}}
             room0/ traj.txt              one line of 16 numbers per frame: row-major 4 x 4 camera-to-world
                    results/frame000000.jpg   colour
                    results/depth000000.png   uint16 depth, ``scale`` raw units per metre (6553.5)

What FunArt takes: cam_params.json from the sequence folder or its parent (or ``--intrinsics`` /
``--depth-scale``, e.g. the ``cam:`` values of a NICE-SLAM config); frame i pairs frame%06d.jpg,
depth%06d.png and line i of traj.txt, and every one of the three must have the same frames. The
poses are OpenCV camera-to-world (NICE-SLAM flips their y and z axes to get its internal OpenGL
convention, so the file itself is OpenCV). The release does not state its world's up axis, so
FunArt estimates it from the camera poses unless ``--up`` names it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from funart.datasets.rgbd.images import color_image, image_size, u16_depth
from funart.datasets.rgbd.files import common_frames, numbered_files
from funart.datasets.rgbd.options import SequenceOptions, resolve_intrinsics
from funart.datasets.rgbd.poses import check_pose, load_numbers
from funart.datasets.rgbd.sequence import CameraIntrinsics, RGBDFrame, RGBDSequence
from funart.errors import InputError, shown
from funart.fsio import read_json

CAM_PARAMS = "cam_params.json"
DEPTH_SCALE = 6553.5
WORLD_UP = None  # not documented by the release: estimated from the poses


def _cam_params(root: Path) -> tuple[dict | None, Path | None]:
    for path in (root / CAM_PARAMS, root.parent / CAM_PARAMS):
        if path.is_file():
            d = read_json(path, "camera parameters")
            cam = d.get("camera") if isinstance(d, dict) else None
            if not isinstance(cam, dict):
                raise InputError(f"{path}: expected {{\"camera\": {{\"w\", \"h\", \"fx\", \"fy\", \"cx\", \"cy\", \"scale\"}}}}")
            for k in ("w", "h", "fx", "fy", "cx", "cy"):
                if not isinstance(cam.get(k), (int, float)) or isinstance(cam.get(k), bool):
                    raise InputError(f"{path}: camera.{k}: expected a number, got {shown(cam.get(k))}")
            return cam, path
    return None, None


def read_replica(root: Path, options: SequenceOptions | None = None) -> RGBDSequence:
    """Open a Replica / NICE-SLAM sequence folder (module docstring); frames load lazily."""
    opts = options or SequenceOptions()
    results = root / "results"
    streams = {
        "results/frame*.jpg": numbered_files(results, r"frame(\d+)\.(?:jpg|png)", "colour image"),
        "results/depth*.png": numbered_files(results, r"depth(\d+)\.png", "depth image"),
    }
    numbers = common_frames(streams, root)
    color_files, depth_files = streams["results/frame*.jpg"], streams["results/depth*.png"]
    traj = load_numbers(root / "traj.txt", "trajectory file")
    if traj.shape[1] != 16:
        raise InputError(f"{root / 'traj.txt'}: expected 16 numbers per line (a row-major 4 x 4 camera-to-world), got {traj.shape[1]}")
    if numbers != list(range(len(numbers))):
        raise InputError(f"{results}: frame numbers must run 0..{len(numbers) - 1} to pair with traj.txt lines, "
                         f"got {numbers[0]}..{numbers[-1]} with gaps")
    if len(traj) != len(numbers):
        raise InputError(f"{root}: mismatched frame counts: {len(numbers)} frames in results/ but {len(traj)} poses in traj.txt")
    poses = np.stack([check_pose(row.reshape(4, 4), f"{root / 'traj.txt'} line {i + 1}") for i, row in enumerate(traj)])
    size = image_size(depth_files[0])
    cam, cam_path = _cam_params(root)
    if opts.intrinsics is not None:
        intr, intr_source = resolve_intrinsics(opts.intrinsics, *size)
    elif cam is not None:
        if (int(cam["w"]), int(cam["h"])) != size:
            raise InputError(f"{cam_path}: camera w x h {cam['w']} x {cam['h']} but the depth images are {size[0]} x {size[1]}")
        intr, intr_source = CameraIntrinsics(float(cam["fx"]), float(cam["fy"]), float(cam["cx"]), float(cam["cy"]), *size), str(cam_path)
    else:
        raise InputError(f"{root}: no {CAM_PARAMS} here or in the parent folder; pass --intrinsics fx,fy,cx,cy (and --depth-scale) "
                         "from the dataset's camera config")
    if opts.depth_scale is not None:
        depth_scale, scale_source = float(opts.depth_scale), "--depth-scale"
    elif cam is not None and "scale" in cam:
        depth_scale, scale_source = float(cam["scale"]), f"{cam_path} camera.scale"
    else:
        depth_scale, scale_source = DEPTH_SCALE, "the Replica layout default (6553.5 per metre)"

    def load(i: int) -> RGBDFrame:
        return RGBDFrame(
            index=i,
            name=f"{i:06d}",
            color=color_image(color_files[i], intr.shape, "the depth images are"),
            depth_m=u16_depth(depth_files[i], depth_scale, intr.shape, scale_source),
            T_world_cam=poses[i],
        )

    return RGBDSequence(
        intrinsics=intr,
        frame_names=tuple(f"{i:06d}" for i in numbers),
        poses=poses,
        load_frame=load,
        root=root,
        source={"kind": "replica_nice_slam"},
        reader={"layout": "replica", "intrinsics_source": intr_source, "depth_scale": depth_scale, "depth_scale_source": scale_source,
                "pose_convention": "traj.txt: camera-to-world, OpenCV camera"},
    )
