"""ScanNet's exported frames (the SensReader output of a ``.sens`` file).

Layout::

    SCENE/ color/0.jpg ...              colour, 1296 x 968 in ScanNet v2 (any size: see intrinsics)
           depth/0.png ...              uint16 depth in millimetres (depth scale 1000), 640 x 480
           pose/0.txt ...               4 x 4 camera-to-world, OpenCV camera (x right, y down, z forward)
           intrinsic/intrinsic_depth.txt   4 x 4 (top-left 3 x 3 = K) of the depth images
           intrinsic/intrinsic_color.txt   4 x 4 of the colour images

What FunArt takes: frames are the numbers present in all of color/, depth/ and pose/ (a frame
missing from one is an error). Geometry is fused at the depth camera's resolution with
intrinsic_depth.txt; colour is resampled into the depth camera assuming the two share an optical
centre (the export's extrinsic_*.txt are identities in ScanNet v2; a non-identity pair is
reported, not applied). Poses are used as they are (ScanNet's world is the scan's Z-up mesh
frame). ScanNet marks frames whose tracking failed with -inf poses: those frames are left out
and counted in ``reader["frames_left_out"]`` (a warning names them).
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from funart.datasets.rgbd.images import color_image, color_in_depth_camera, image_size, u16_depth
from funart.datasets.rgbd.files import common_frames, numbered_files
from funart.datasets.rgbd.options import SequenceOptions, resolve_intrinsics
from funart.datasets.rgbd.poses import check_pose, matrix_file
from funart.datasets.rgbd.sequence import CameraIntrinsics, RGBDFrame, RGBDSequence
from funart.errors import InputError

log = logging.getLogger(__name__)

DEPTH_SCALE = 1000.0
WORLD_UP = "z"


def _intrinsics_file(path: Path, size: tuple[int, int], what: str) -> CameraIntrinsics:
    if not path.is_file():
        raise InputError(f"{path}: missing (the intrinsics of the {what} images, written by ScanNet's SensReader)")
    intr = CameraIntrinsics.from_matrix(matrix_file(path), size[0], size[1], str(path))
    if not (0 < intr.cx < intr.width and 0 < intr.cy < intr.height):
        raise InputError(
            f"{path}: principal point ({intr.cx:g}, {intr.cy:g}) lies outside the {intr.width} x {intr.height} {what} images; "
            "were the images resized after export?"
        )
    return intr


def read_scannet(root: Path, options: SequenceOptions | None = None) -> RGBDSequence:
    """Open a ScanNet export folder (module docstring); frames load lazily."""
    opts = options or SequenceOptions()
    streams = {
        "color/": numbered_files(root / "color", r"(\d+)\.(?:jpg|jpeg|png)", "colour image"),
        "depth/": numbered_files(root / "depth", r"(\d+)\.png", "depth image"),
        "pose/": numbered_files(root / "pose", r"(\d+)\.txt", "pose"),
    }
    numbers = common_frames(streams, root)
    color_files, depth_files, pose_files = (streams[k] for k in ("color/", "depth/", "pose/"))
    depth_size = image_size(depth_files[numbers[0]])
    color_size = image_size(color_files[numbers[0]])
    depth_intr = _intrinsics_file(root / "intrinsic" / "intrinsic_depth.txt", depth_size, "depth")
    intr_source = str(root / "intrinsic" / "intrinsic_depth.txt")
    if opts.intrinsics is not None:
        depth_intr, intr_source = resolve_intrinsics(opts.intrinsics, *depth_size)
    color_intr = _intrinsics_file(root / "intrinsic" / "intrinsic_color.txt", color_size, "colour")
    _report_extrinsics(root)
    depth_scale = float(opts.depth_scale or DEPTH_SCALE)
    scale_source = "--depth-scale" if opts.depth_scale else "the ScanNet layout (millimetres)"

    kept, poses, left_out = [], [], []
    for n in numbers:
        T = matrix_file(pose_files[n])
        if not np.all(np.isfinite(T)):
            left_out.append(n)
            continue
        kept.append(n)
        poses.append(check_pose(T, str(pose_files[n])))
    if not kept:
        raise InputError(f"{root / 'pose'}: every pose is invalid (non-finite: ScanNet's mark of lost tracking)")
    if left_out:
        log.warning("%s: left out %d of %d frames whose pose is -inf / NaN (lost tracking): %s%s", root, len(left_out), len(numbers),
                    ", ".join(map(str, left_out[:10])), " ..." if len(left_out) > 10 else "")

    def load(i: int) -> RGBDFrame:
        n = kept[i]
        color = color_image(color_files[n], color_intr.shape, "intrinsic_color.txt and the first colour image say")
        return RGBDFrame(
            index=i,
            name=str(n),
            color=color_in_depth_camera(color, color_intr, depth_intr),
            depth_m=u16_depth(depth_files[n], depth_scale, depth_intr.shape, scale_source),
            T_world_cam=poses[i],
        )

    return RGBDSequence(
        intrinsics=depth_intr,
        frame_names=tuple(str(n) for n in kept),
        poses=np.stack(poses),
        load_frame=load,
        root=root,
        source={"kind": "scannet_export"},
        reader={"layout": "scannet", "intrinsics_source": intr_source, "color_intrinsics": color_intr.to_dict(),
                "depth_scale": depth_scale, "depth_scale_source": scale_source,
                "pose_convention": "camera-to-world, OpenCV camera (as stored)", "frames_left_out": [str(n) for n in left_out]},
    )


def _report_extrinsics(root: Path) -> None:
    paths = [root / "intrinsic" / f"extrinsic_{k}.txt" for k in ("color", "depth")]
    if all(p.is_file() for p in paths):
        a, b = (matrix_file(p) for p in paths)
        if np.all(np.isfinite(a)) and np.all(np.isfinite(b)) and not np.allclose(np.linalg.inv(a) @ b, np.eye(4), atol=1e-6):
            log.warning("%s: the colour and depth extrinsics differ; FunArt assumes registered cameras and resamples colour "
                        "into the depth camera without them (geometry is unaffected)", root / "intrinsic")
