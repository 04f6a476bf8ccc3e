"""ScanNet++ iPhone captures (``SCENE/iphone/`` of the ScanNet++ release, after the toolkit's
``iphone.prepare_iphone_data`` extracted the frames).

Layout (the scene folder or its ``iphone/`` folder)::

    iphone/ pose_intrinsic_imu.json     {"frame_000000": {"aligned_pose": 4 x 4, "intrinsic": 3 x 3,
                                          "timestamp": s, "pose": ..., "imu": ...}, ...}
            rgb/frame_000000.jpg ...    colour (1920 x 1440), or rgb.mp4 (decoded with the optional
                                        PyAV package: pip install av)
            depth/frame_000000.png ...  uint16 LiDAR depth in millimetres, 256 x 192

What FunArt takes: ``aligned_pose``, the camera-to-world pose of an OpenCV camera in the laser
scan's Z-up world (the ScanNet++ toolkit back-projects with it as it is); the raw ARKit ``pose``
is not used. ``intrinsic`` is given per frame for the colour resolution; FunArt uses one pinhole
model, the per-frame median (the largest deviation is recorded in ``reader``), rescaled to the
depth images (``CameraIntrinsics.scaled_to``), and resamples colour into the depth camera (the
same camera, so a pure resize). The colour frames define the sequence: every colour frame needs
a depth image and a pose; depth frames without colour (the toolkit may extract colour for a
subset) are left out and counted. Depth scale 1000 unless ``--depth-scale``.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from funart.datasets.rgbd.images import check_shape, color_image, color_in_depth_camera, image_size, u16_depth
from funart.datasets.rgbd.files import numbered_files
from funart.datasets.rgbd.options import SequenceOptions, resolve_intrinsics
from funart.datasets.rgbd.poses import check_pose
from funart.datasets.rgbd.sequence import CameraIntrinsics, RGBDFrame, RGBDSequence
from funart.errors import InputError
from funart.fsio import read_json

log = logging.getLogger(__name__)

POSES_JSON = "pose_intrinsic_imu.json"
DEPTH_SCALE = 1000.0
WORLD_UP = "z"
_FRAME = r"frame_(\d+)"


def iphone_folder(path: Path) -> Path:
    """The folder holding pose_intrinsic_imu.json: ``path`` itself or ``path/iphone``."""
    return path / "iphone" if not (path / POSES_JSON).is_file() and (path / "iphone" / POSES_JSON).is_file() else path


def _frame_entries(path: Path) -> dict[int, dict]:
    data = read_json(path, "ScanNet++ iPhone poses and intrinsics")
    if not isinstance(data, dict) or not data:
        raise InputError(f"{path}: expected an object mapping frame names (frame_000000) to pose and intrinsic entries")
    out: dict[int, dict] = {}
    for key, entry in data.items():
        if not (isinstance(key, str) and key.startswith("frame_") and key[6:].isdigit()) or not isinstance(entry, dict):
            raise InputError(f"{path}: entry {key!r}: expected 'frame_NNNNNN': {{'aligned_pose': ..., 'intrinsic': ...}}")
        out[int(key[6:])] = entry
    return dict(sorted(out.items()))


def _matrix(entry: dict, field: str, shape: tuple[int, int], where: str) -> np.ndarray:
    if field not in entry:
        hint = " (the raw ARKit 'pose' is in another world and is not used)" if field == "aligned_pose" else ""
        raise InputError(f"{where}: missing field {field!r}{hint}")
    try:
        m = np.asarray(entry[field], dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}.{field}: expected a {shape[0]} x {shape[1]} matrix of numbers") from exc
    if m.size != shape[0] * shape[1]:
        raise InputError(f"{where}.{field}: expected a {shape[0]} x {shape[1]} matrix, got {m.size} numbers")
    return m.reshape(shape)


class _Video:
    """Frames of rgb.mp4 decoded in order with PyAV (optional dependency); seeking back reopens the file."""

    def __init__(self, path: Path):
        try:
            import av  # noqa: F401
        except ImportError as exc:
            raise InputError(f"{path}: decoding the colour video needs the optional PyAV package (pip install av); "
                             "or extract the frames into rgb/ with the ScanNet++ toolkit (python -m iphone.prepare_iphone_data)") from exc
        self.path = path
        self._container = None
        self._frames = None
        self._next = 0
        with self._open() as c:
            stream = c.streams.video[0]
            self.count = int(stream.frames)
            self.size = (int(stream.codec_context.width), int(stream.codec_context.height))

    def _open(self):
        import av

        try:
            return av.open(str(self.path))
        except Exception as exc:  # PyAV raises its own error classes per failure
            raise InputError(f"{self.path}: unreadable video ({exc})") from exc

    def frame(self, index: int) -> np.ndarray:
        if self._frames is None or index < self._next:
            if self._container is not None:
                self._container.close()
            self._container = self._open()
            self._frames = self._container.decode(video=0)
            self._next = 0
        for frame in self._frames:
            self._next += 1
            if self._next - 1 == index:
                return frame.to_ndarray(format="rgb24")
        raise InputError(f"{self.path}: the video ends before frame {index}")


def read_scannetpp(path: Path, options: SequenceOptions | None = None) -> RGBDSequence:
    """Open a ScanNet++ iPhone folder (module docstring); frames load lazily."""
    opts = options or SequenceOptions()
    root = iphone_folder(path)
    json_path = root / POSES_JSON
    entries = _frame_entries(json_path)
    depth_files = numbered_files(root / "depth", _FRAME + r"\.png", "depth image")
    video = None
    if (root / "rgb").is_dir():
        color_files = numbered_files(root / "rgb", _FRAME + r"\.(?:jpg|jpeg|png)", "colour image")
        numbers = list(color_files)
        color_size = image_size(color_files[numbers[0]])
    elif (root / "rgb.mp4").is_file():
        video = _Video(root / "rgb.mp4")
        if video.count and video.count != len(entries):  # 0: the container does not say
            raise InputError(f"{root / 'rgb.mp4'}: mismatched frame counts: the video has {video.count} frames, {json_path.name} {len(entries)}")
        color_files, numbers, color_size = {}, list(entries), video.size
    else:
        raise InputError(f"{root}: missing colour frames (expected rgb/frame_000000.jpg ... or rgb.mp4)")
    for stream, have in (("depth/", depth_files), (POSES_JSON, entries)):
        missing = [n for n in numbers if n not in have]
        if missing:
            raise InputError(f"{root}: mismatched frame counts (colour {len(numbers)}, {stream} {len(have)}): {stream} lacks frame_"
                             f"{missing[0]:06d}{f' and {len(missing) - 1} more' if len(missing) > 1 else ''}")
    left_out = [n for n in depth_files if n not in set(numbers)]
    if left_out:
        log.info("%s: %d depth frames have no colour frame and are left out", root, len(left_out))
    Ks = np.stack([_matrix(entries[n], "intrinsic", (3, 3), f"{json_path} frame_{n:06d}") for n in numbers])
    K = np.median(Ks, axis=0)
    deviation = float(np.abs(Ks[:, :2, :] - K[:2, :]).max())
    color_intr = CameraIntrinsics.from_matrix(K, color_size[0], color_size[1], f"{json_path} (median intrinsic)")
    depth_size = image_size(depth_files[numbers[0]])
    if abs(depth_size[0] / depth_size[1] - color_size[0] / color_size[1]) > 0.01:
        raise InputError(f"{depth_files[numbers[0]]}: depth is {depth_size[0]} x {depth_size[1]} but colour {color_size[0]} x {color_size[1]}; "
                         "expected the same aspect ratio (the same camera)")
    depth_intr, intr_source = color_intr.scaled_to(*depth_size), f"{json_path} intrinsic (median, scaled to the depth images)"
    if opts.intrinsics is not None:
        depth_intr, intr_source = resolve_intrinsics(opts.intrinsics, *depth_size)
    poses = np.stack([check_pose(_matrix(entries[n], "aligned_pose", (4, 4), f"{json_path} frame_{n:06d}"),
                                 f"{json_path} frame_{n:06d}.aligned_pose") for n in numbers])
    depth_scale = float(opts.depth_scale or DEPTH_SCALE)
    scale_source = "--depth-scale" if opts.depth_scale else "the ScanNet++ layout (millimetres)"
    stamps = tuple(float(entries[n]["timestamp"]) if isinstance(entries[n].get("timestamp"), (int, float)) else None for n in numbers)

    def load(i: int) -> RGBDFrame:
        n = numbers[i]
        if video is not None:
            color = video.frame(n)
            check_shape(color, color_intr.shape, root / "rgb.mp4", f"frame {n}")
        else:
            color = color_image(color_files[n], color_intr.shape, "the first colour frame says")
        return RGBDFrame(
            index=i,
            name=f"frame_{n:06d}",
            color=color_in_depth_camera(color, color_intr, depth_intr),
            depth_m=u16_depth(depth_files[n], depth_scale, depth_intr.shape, scale_source),
            T_world_cam=poses[i],
            timestamp_s=stamps[i],
        )

    return RGBDSequence(
        intrinsics=depth_intr,
        frame_names=tuple(f"frame_{n:06d}" for n in numbers),
        poses=poses,
        load_frame=load,
        timestamps_s=stamps,
        root=root,
        source={"kind": "scannetpp_iphone"},
        reader={"layout": "scannetpp", "intrinsics_source": intr_source, "color_intrinsics": color_intr.to_dict(),
                "intrinsic_max_deviation_px": round(deviation, 3), "depth_scale": depth_scale, "depth_scale_source": scale_source,
                "pose_convention": "aligned_pose: camera-to-world, OpenCV camera, laser-scan world",
                "frames_left_out": [f"frame_{n:06d}" for n in left_out]},
    )
