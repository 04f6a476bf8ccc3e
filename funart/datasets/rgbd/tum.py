"""TUM RGB-D benchmark sequences (``rgbd_dataset_freiburg*``).

Layout::

    SEQ/ rgb.txt            'timestamp filename' per line ('#' comments), e.g. 1305031102.175304 rgb/1305031102.175304.png
         depth.txt          the same for depth/*.png: uint16, 5000 raw units per metre (depth scale 5000)
         groundtruth.txt    'timestamp tx ty tz qx qy qz qw': the colour camera's optical centre and
                            orientation in the motion-capture world (camera-to-world, OpenCV camera,
                            unit quaternion scalar last)
         rgb/ depth/        the images (640 x 480, colour and depth already registered)

What FunArt takes: one frame per depth image. Its colour is the rgb.txt entry nearest in time
and its pose the ground truth interpolated at the depth timestamp (linear in translation, slerp in
rotation, between the two samples around it); both must lie within ``--max-time-diff`` (default
0.02 s, as TUM's associate.py). Depth frames without such a colour image or pose are left out,
counted in ``reader["frames_left_out"]`` and named in a warning; none associating is an error.
TUM ships no intrinsics file: pass ``--intrinsics freiburg1|freiburg2|freiburg3`` (the published
calibration of the sensor the folder name says), ``kinect-default``, "fx,fy,cx,cy" or a JSON
file. The motion-capture world's up axis is not part of the format: FunArt estimates it from the
camera poses (``poses.estimate_up``) unless ``--up`` names it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from funart.datasets.rgbd.images import color_image, image_size, u16_depth
from funart.datasets.rgbd.options import NAMED_INTRINSICS, SequenceOptions, resolve_intrinsics
from funart.datasets.rgbd.poses import load_numbers, quaternion_pose
from funart.datasets.rgbd.sequence import RGBDFrame, RGBDSequence
from funart.errors import InputError

log = logging.getLogger(__name__)

DEPTH_SCALE = 5000.0
WORLD_UP = None  # the motion-capture world: estimated from the poses


@dataclass(frozen=True)
class _Stream:
    """An image list: (N,) float64 timestamps (s) and the image paths."""

    stamps: np.ndarray
    paths: list[Path]


def _image_list(root: Path, name: str) -> _Stream:
    path = root / name
    if not path.is_file():
        raise InputError(f"{path}: missing (TUM image list: 'timestamp filename' per line)")
    stamps, paths = [], []
    for k, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        try:
            t = float(parts[0])
        except ValueError:
            raise InputError(f"{path}:{k}: expected 'timestamp filename', got {line[:60]!r}") from None
        if len(parts) < 2:
            raise InputError(f"{path}:{k}: expected 'timestamp filename', got {line[:60]!r}")
        stamps.append(t)
        paths.append(root / parts[1])
    if not stamps:
        raise InputError(f"{path}: no entries")
    order = np.argsort(stamps, kind="stable")
    return _Stream(np.asarray(stamps)[order], [paths[i] for i in order])


def _nearest(sorted_stamps: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index of the nearest sample of ``sorted_stamps`` for each of ``t``, and the |time difference|."""
    i = np.clip(np.searchsorted(sorted_stamps, t), 1, len(sorted_stamps) - 1) if len(sorted_stamps) > 1 else np.zeros(len(t), int)
    if len(sorted_stamps) > 1:
        i = np.where(np.abs(sorted_stamps[i - 1] - t) <= np.abs(sorted_stamps[i] - t), i - 1, i)
    return i, np.abs(sorted_stamps[i] - t)


def _poses_at(gt: np.ndarray, t: np.ndarray, tol: float, where: str) -> tuple[np.ndarray, np.ndarray]:
    """(M, 4, 4) camera-to-world at times ``t`` and an (M,) bool of those that associate."""
    from scipy.spatial.transform import Rotation, Slerp

    stamps = gt[:, 0]
    mats = np.stack([quaternion_pose(r[1:4], r[4:8], f"{where} (timestamp {r[0]:.6f})") for r in gt])
    out = np.tile(np.eye(4), (len(t), 1, 1))
    idx, dt = _nearest(stamps, t)
    ok = dt <= tol
    out[ok] = mats[idx[ok]]
    j = np.searchsorted(stamps, t)
    inner = (j > 0) & (j < len(stamps))
    jj = np.clip(j, 1, len(stamps) - 1)
    interp = inner & ok & (stamps[jj] - stamps[jj - 1] <= 2 * tol) & (stamps[jj] > stamps[jj - 1])
    for m in np.flatnonzero(interp):
        a, b = jj[m] - 1, jj[m]
        w = (t[m] - stamps[a]) / (stamps[b] - stamps[a])
        rot = Slerp([0.0, 1.0], Rotation.from_matrix(mats[[a, b], :3, :3]))([w]).as_matrix()[0]
        out[m, :3, :3] = rot
        out[m, :3, 3] = (1 - w) * mats[a, :3, 3] + w * mats[b, :3, 3]
    return out, ok


def read_tum(root: Path, options: SequenceOptions | None = None) -> RGBDSequence:
    """Open a TUM RGB-D folder (module docstring); frames load lazily."""
    opts = options or SequenceOptions()
    tol = opts.max_time_diff_s
    rgb, depth = _image_list(root, "rgb.txt"), _image_list(root, "depth.txt")
    gt_path = root / "groundtruth.txt"
    if not gt_path.is_file():
        raise InputError(f"{gt_path}: missing (TUM ground-truth poses 'timestamp tx ty tz qx qy qz qw'; FunArt needs posed frames)")
    gt = load_numbers(gt_path, "ground-truth file")
    if gt.shape[1] != 8:
        raise InputError(f"{gt_path}: expected 8 numbers per line (timestamp tx ty tz qx qy qz qw), got {gt.shape[1]}")
    gt = gt[np.argsort(gt[:, 0], kind="stable")]
    ci, cdt = _nearest(rgb.stamps, depth.stamps)
    poses, pose_ok = _poses_at(gt, depth.stamps, tol, str(gt_path))
    keep = np.flatnonzero((cdt <= tol) & pose_ok)
    if len(keep) == 0:
        raise InputError(
            f"{root}: unassociable timestamps: no depth frame has both a colour frame and a ground-truth pose within {tol:g} s "
            f"(depth {depth.stamps[0]:.3f}..{depth.stamps[-1]:.3f}, rgb {rgb.stamps[0]:.3f}..{rgb.stamps[-1]:.3f}, "
            f"groundtruth {gt[0, 0]:.3f}..{gt[-1, 0]:.3f} s; --max-time-diff widens the window)"
        )
    left_out = [depth.paths[i].stem for i in range(len(depth.paths)) if i not in set(keep.tolist())]
    if left_out:
        log.warning("%s: %d of %d depth frames have no colour frame or pose within %g s and are left out (first: %s)",
                    root, len(left_out), len(depth.paths), tol, ", ".join(left_out[:5]))
    size = image_size(depth.paths[keep[0]])
    if opts.intrinsics is None:
        raise InputError(
            f"{root}: the TUM layout carries no intrinsics; pass --intrinsics {'|'.join(NAMED_INTRINSICS)} "
            "(TUM's published calibrations: the folder name rgbd_dataset_freiburgN_... tells the sensor), 'fx,fy,cx,cy' or a JSON file"
        )
    intr, intr_source = resolve_intrinsics(opts.intrinsics, *size)
    depth_scale = float(opts.depth_scale or DEPTH_SCALE)
    scale_source = "--depth-scale" if opts.depth_scale else "the TUM layout (5000 per metre)"
    names = [depth.paths[i].stem for i in keep]
    if len(set(names)) != len(names):
        names = [f"{i:06d}_{n}" for i, n in enumerate(names)]
    stamps = tuple(float(depth.stamps[i]) for i in keep)

    def load(k: int) -> RGBDFrame:
        i = keep[k]
        return RGBDFrame(
            index=k,
            name=names[k],
            color=color_image(rgb.paths[ci[i]], intr.shape, "the depth images are"),
            depth_m=u16_depth(depth.paths[i], depth_scale, intr.shape, scale_source),
            T_world_cam=poses[i],
            timestamp_s=stamps[k],
        )

    return RGBDSequence(
        intrinsics=intr,
        frame_names=tuple(names),
        poses=poses[keep],
        load_frame=load,
        timestamps_s=stamps,
        root=root,
        source={"kind": "tum_rgbd"},
        reader={"layout": "tum", "intrinsics_source": intr_source, "depth_scale": depth_scale, "depth_scale_source": scale_source,
                "pose_convention": "groundtruth.txt: camera-to-world, OpenCV camera, interpolated at the depth timestamps",
                "max_time_diff_s": tol, "frames_left_out": left_out},
    )
