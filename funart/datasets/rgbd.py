"""Posed RGB-D sequences on disk: a documented folder layout, a lazy reader and an atomic writer.

Layout (close to what ScanNet++ / Articulate3D users already have after undistortion)::

    SEQ/ sequence.json                 see below
         color/000000.png | .jpg       (H, W, 3) 8-bit RGB
         depth/000000.png              (H, W) uint16, depth along the optical axis x depth_scale
                                       (depth_scale 1000: millimetres); 0 = no return
             | depth/000000.npy        (H, W) float32 metres; 0 = no return  (depth_format npy_f32)
             | depth/000000.exr        (H, W) float32 metres, single channel (exr_f32; needs the
                                       optional OpenEXR package to read or write)
         poses/000000.txt              4 x 4 camera-to-world T_world_cam, 4 rows of 4 numbers
             | poses.txt               (pose_layout single_file) one line of 16 numbers (row-major
                                       T_world_cam) per frame, in frame order; '#' lines ignored
         instance/000000.png           optional (H, W) uint16 instance ids, 0 = none / background

sequence.json::

    {"format": "funart-rgbd", "version": 1,
     "intrinsics": {"fx": 525.0, "fy": 525.0, "cx": 319.5, "cy": 239.5, "width": 640, "height": 480},
     "depth_format": "png_u16", "depth_scale": 1000.0, "color_format": "png",
     "pose_layout": "per_frame", "has_instance": true,
     "frames": [{"name": "000000", "timestamp_s": 0.0}, ...],      (timestamp_s optional)
     "instances": {"1": "cabinet_0", ...},                           (optional: id -> GT object name)
     "source": {...}}                                                (optional provenance)

Camera model: pinhole, OpenCV convention (x right, y down, z forward), pixel centres at integer
(u, v), no distortion; a camera point (x, y, z) projects to u = fx x / z + cx, v = fy y / z + cy.
Depth is z (along the optical axis), not the ray length. Frame file names come from the frame
``name``; names match ``[A-Za-z0-9_.-]+``.

The reader checks cheap things eagerly (the JSON, that every listed file exists, that every pose
is a finite rigid transform) and each image when its frame is loaded (iteration is lazy): shape
against the intrinsics, NaN / negative depth, depth units that look wrong (a float file whose
values look like millimetres; a uint16 PNG whose median raw value is below 10, i.e. metres
written as integers). Every failure is an ``InputError`` naming the file.
"""

from __future__ import annotations

import io
import json
import logging
import math
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from funart.errors import InputError
from funart.fsio import atomic_output_dir
from funart.geometry import is_rigid

log = logging.getLogger(__name__)

FORMAT_NAME = "funart-rgbd"
FORMAT_VERSION = 1
SEQUENCE_JSON = "sequence.json"

DepthFormat = Literal["png_u16", "npy_f32", "exr_f32"]
ColorFormat = Literal["png", "jpg"]
PoseLayout = Literal["per_frame", "single_file"]
DEPTH_FORMATS: tuple[str, ...] = get_args(DepthFormat)
COLOR_FORMATS: tuple[str, ...] = get_args(ColorFormat)
POSE_LAYOUTS: tuple[str, ...] = get_args(PoseLayout)
_DEPTH_EXT = {"png_u16": ".png", "npy_f32": ".npy", "exr_f32": ".exr"}
_FRAME_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")

# Unit sanity limits (indoor RGB-D): a float depth file whose median valid value exceeds this
# many "metres" is almost surely millimetres; a uint16 PNG whose median raw value is below the
# other is almost surely metres written as integers.
FLOAT_DEPTH_MAX_MEDIAN_M = 20.0
U16_DEPTH_MIN_MEDIAN_RAW = 10


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels (OpenCV convention, pixel centres at integer coordinates)."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise InputError(f"intrinsics.{name}: expected a positive finite focal length in pixels, got {v!r}")
        for name in ("cx", "cy"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise InputError(f"intrinsics.{name}: expected a finite principal point in pixels, got {v!r}")
        for name in ("width", "height"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v <= 0:
                raise InputError(f"intrinsics.{name}: expected a positive integer number of pixels, got {v!r}")

    @classmethod
    def from_fov(cls, width: int, height: int, horizontal_fov_deg: float) -> "CameraIntrinsics":
        """Square pixels, centred principal point, the given horizontal field of view."""
        if not 1.0 < horizontal_fov_deg < 179.0:
            raise InputError(f"horizontal_fov_deg: expected a value in (1, 179) degrees, got {horizontal_fov_deg!r}")
        f = (width / 2.0) / math.tan(math.radians(horizontal_fov_deg) / 2.0)
        return cls(f, f, (width - 1) / 2.0, (height - 1) / 2.0, int(width), int(height))

    @property
    def shape(self) -> tuple[int, int]:
        """(height, width) of the images."""
        return (self.height, self.width)

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 camera matrix."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def pixel_rays(self) -> np.ndarray:
        """(H, W, 3) float64 camera-frame ray directions with z = 1 (depth z gives the point)."""
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64))
        return np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u)], axis=-1)

    def to_dict(self) -> dict:
        return {"fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy, "width": self.width, "height": self.height}


@dataclass(frozen=True, eq=False)
class RGBDFrame:
    """One posed RGB-D frame.

    color: (H, W, 3) uint8 RGB. depth_m: (H, W) float32 metres along the optical axis, 0 = no
    return. T_world_cam: (4, 4) float64 camera-to-world (OpenCV camera). instance: optional
    (H, W) uint16 instance ids (0 = none).
    """

    index: int
    name: str
    color: np.ndarray
    depth_m: np.ndarray
    T_world_cam: np.ndarray
    instance: np.ndarray | None = None
    timestamp_s: float | None = None


@dataclass(frozen=True, eq=False)
class RGBDSequence:
    """A posed RGB-D sequence whose frames are produced lazily by ``load_frame(i)``.

    poses: (N, 4, 4) float64 T_world_cam of every frame (small, kept in memory).
    instance_names: instance id -> ground-truth object name, when known (virtual captures).
    source: free provenance (JSON-able), e.g. the scene and capture config of a virtual capture.
    """

    intrinsics: CameraIntrinsics
    frame_names: tuple[str, ...]
    poses: np.ndarray
    load_frame: Callable[[int], RGBDFrame] = field(repr=False)
    has_instance: bool = False
    instance_names: Mapping[int, str] = field(default_factory=dict)
    timestamps_s: tuple[float | None, ...] | None = None
    source: Mapping[str, Any] = field(default_factory=dict)
    root: Path | None = None

    def __post_init__(self) -> None:
        if len(self.frame_names) == 0:
            raise InputError(f"sequence{_at(self.root)}: no frames")
        if len(set(self.frame_names)) != len(self.frame_names):
            dupes = sorted({n for n in self.frame_names if self.frame_names.count(n) > 1})
            raise InputError(f"sequence{_at(self.root)}: duplicate frame names {dupes[:5]}")
        poses = np.asarray(self.poses, dtype=np.float64)
        if poses.shape != (len(self.frame_names), 4, 4):
            raise InputError(f"sequence{_at(self.root)}: expected ({len(self.frame_names)}, 4, 4) poses, got {poses.shape}")

    def __len__(self) -> int:
        return len(self.frame_names)

    def __iter__(self) -> Iterator[RGBDFrame]:
        for i in range(len(self)):
            yield self.load_frame(i)

    def frame(self, index: int) -> RGBDFrame:
        if not 0 <= index < len(self):
            raise IndexError(f"frame {index} out of range for a sequence of {len(self)} frames")
        return self.load_frame(index)

    @classmethod
    def from_frames(
        cls,
        intrinsics: CameraIntrinsics,
        frames: Sequence[RGBDFrame],
        instance_names: Mapping[int, str] | None = None,
        source: Mapping[str, Any] | None = None,
    ) -> "RGBDSequence":
        """An in-memory sequence (frames already loaded)."""
        frames = list(frames)
        if not frames:
            raise InputError("sequence: no frames")
        return cls(
            intrinsics=intrinsics,
            frame_names=tuple(f.name for f in frames),
            poses=np.stack([np.asarray(f.T_world_cam, dtype=np.float64) for f in frames]) if frames else np.zeros((0, 4, 4)),
            load_frame=lambda i: frames[i],
            has_instance=all(f.instance is not None for f in frames),
            instance_names=dict(instance_names or {}),
            timestamps_s=tuple(f.timestamp_s for f in frames),
            source=dict(source or {}),
        )


def _at(root: Path | None) -> str:
    return f" {root}" if root is not None else ""


# ------------------------------------------------------------------------------------------------
# Reading
# ------------------------------------------------------------------------------------------------


def _require(d: Mapping, key: str, types, where: str, optional: bool = False, default=None):
    if key not in d:
        if optional:
            return default
        raise InputError(f"{where}: missing field {key!r}")
    value = d[key]
    if isinstance(value, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
        raise InputError(f"{where}.{key}: expected {types}, got {value!r}")
    if not isinstance(value, types):
        raise InputError(f"{where}.{key}: expected {getattr(types, '__name__', types)}, got {type(value).__name__} {value!r}")
    return value


def _read_intrinsics(d: Any, where: str) -> CameraIntrinsics:
    if not isinstance(d, dict):
        raise InputError(f"{where}: expected an object with fx, fy, cx, cy, width, height")
    num = (int, float)
    return CameraIntrinsics(
        fx=float(_require(d, "fx", num, where)),
        fy=float(_require(d, "fy", num, where)),
        cx=float(_require(d, "cx", num, where)),
        cy=float(_require(d, "cy", num, where)),
        width=_require(d, "width", int, where),
        height=_require(d, "height", int, where),
    )


def _check_pose(T: np.ndarray, where: str) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise InputError(f"{where}: expected a 4 x 4 camera-to-world matrix, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise InputError(f"{where}: the pose has non-finite entries (NaN or inf)")
    if not is_rigid(T, tol=1e-3):
        raise InputError(
            f"{where}: the pose is not a rigid transform (expected an orthonormal rotation with det +1 and last row 0 0 0 1)"
        )
    return T


def _load_txt(path: Path) -> np.ndarray:
    try:
        return np.loadtxt(path, comments="#", dtype=np.float64, ndmin=2)
    except (ValueError, OSError) as exc:
        raise InputError(f"{path}: cannot parse the pose file as numbers ({exc})") from exc


def _read_poses(root: Path, layout: str, names: Sequence[str]) -> np.ndarray:
    if layout == "per_frame":
        out = []
        for name in names:
            path = root / "poses" / f"{name}.txt"
            if not path.is_file():
                raise InputError(f"{path}: missing pose file of frame {name!r}")
            out.append(_check_pose(_load_txt(path), str(path)))
        return np.stack(out)
    path = root / "poses.txt"
    if not path.is_file():
        raise InputError(f"{path}: missing pose file (pose_layout single_file)")
    data = _load_txt(path)
    if data.shape == (len(names), 16):
        poses = data.reshape(-1, 4, 4)
    elif data.shape == (4 * len(names), 4):
        poses = data.reshape(-1, 4, 4)
    else:
        raise InputError(f"{path}: expected {len(names)} poses (one line of 16 numbers per frame), got an array of shape {data.shape}")
    return np.stack([_check_pose(T, f"{path} (frame {i}, {names[i]!r})") for i, T in enumerate(poses)])


def _read_image(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    if not path.is_file():
        raise InputError(f"{path}: missing image file")
    try:
        with Image.open(path) as im:
            im.load()
            if im.mode in ("I;16", "I;16B", "I;16L"):
                arr = np.asarray(im).astype(np.uint16)
            elif im.mode == "I":
                arr = np.asarray(im)
            elif im.mode in ("RGB", "L"):
                arr = np.asarray(im)
            else:
                arr = np.asarray(im.convert("RGB"))
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        raise InputError(f"{path}: unreadable image ({exc})") from exc
    return arr


def _check_shape(arr: np.ndarray, intr: CameraIntrinsics, path: Path, what: str) -> None:
    if arr.shape[:2] != intr.shape:
        raise InputError(
            f"{path}: {what} is {arr.shape[1]} x {arr.shape[0]} pixels but the intrinsics say {intr.width} x {intr.height} (width x height)"
        )


def _read_exr(path: Path) -> np.ndarray:
    try:
        import OpenEXR  # optional dependency
    except ImportError as exc:
        raise InputError(f"{path}: reading .exr depth needs the optional OpenEXR package (pip install OpenEXR); or store depth as .npy float32 metres") from exc
    try:
        with OpenEXR.File(str(path)) as f:
            channels = f.channels()
            key = next((k for k in ("Z", "Y", "R", "depth") if k in channels), None) or next(iter(channels))
            return np.asarray(channels[key].pixels, dtype=np.float32)
    except Exception as exc:  # OpenEXR raises plain RuntimeErrors
        raise InputError(f"{path}: unreadable EXR depth ({exc})") from exc


def _depth_from_file(path: Path, depth_format: str, depth_scale: float, intr: CameraIntrinsics) -> np.ndarray:
    """(H, W) float32 metres, 0 = no return, after the unit and value checks."""
    if not path.is_file():
        raise InputError(f"{path}: missing depth file")
    if depth_format == "png_u16":
        raw = _read_image(path)
        if raw.ndim != 2 or raw.dtype.kind not in "ui":
            raise InputError(f"{path}: expected a single-channel 16-bit depth PNG, got {raw.dtype} with shape {raw.shape}")
        if raw.dtype != np.uint16:
            if raw.min() < 0 or raw.max() > 65535:
                raise InputError(f"{path}: depth PNG values outside the uint16 range")
            raw = raw.astype(np.uint16)
        _check_shape(raw, intr, path, "the depth image")
        valid = raw > 0
        if valid.any():
            med = float(np.median(raw[valid]))
            if med < U16_DEPTH_MIN_MEDIAN_RAW:
                raise InputError(
                    f"{path}: median raw depth {med:g} with depth_scale {depth_scale:g} is {med / depth_scale * 1000:.2g} mm; "
                    "this looks like metres written as integers. Store millimetres in uint16 PNGs (depth_scale 1000) or float32 metres in .npy"
                )
            if med / depth_scale > FLOAT_DEPTH_MAX_MEDIAN_M:
                raise InputError(
                    f"{path}: median depth {med / depth_scale:.3g} m with depth_scale {depth_scale:g} is implausible indoors; "
                    "is depth_scale in sequence.json right (1000 for millimetre PNGs)?"
                )
        return (raw.astype(np.float32) / np.float32(depth_scale)).astype(np.float32)
    if depth_format == "npy_f32":
        try:
            arr = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise InputError(f"{path}: unreadable .npy depth ({exc})") from exc
        if arr.dtype.kind != "f":
            raise InputError(f"{path}: expected float depth in metres (float32), got dtype {arr.dtype}; integer depth belongs in uint16 PNGs")
    else:
        arr = _read_exr(path)
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[..., 0]
    if arr.ndim != 2:
        raise InputError(f"{path}: expected a (H, W) depth array, got shape {arr.shape}")
    _check_shape(arr, intr, path, "the depth image")
    arr = arr.astype(np.float32)
    if not np.all(np.isfinite(arr)):
        n = int((~np.isfinite(arr)).sum())
        raise InputError(f"{path}: {n} depth values are NaN or inf; write 0 for pixels without a return")
    if (arr < 0).any():
        raise InputError(f"{path}: {int((arr < 0).sum())} depth values are negative (min {float(arr.min()):.3g}); expected metres >= 0, 0 = no return")
    valid = arr > 0
    if valid.any():
        med = float(np.median(arr[valid]))
        if med > FLOAT_DEPTH_MAX_MEDIAN_M:
            raise InputError(
                f"{path}: median depth {med:.4g} looks like millimetres, not metres (expected float32 metres; divide by 1000)"
            )
    return arr


def _color_from_file(path: Path, intr: CameraIntrinsics) -> np.ndarray:
    arr = _read_image(path)
    if arr.ndim == 2:
        if arr.dtype != np.uint8:
            raise InputError(f"{path}: expected an 8-bit colour image, got {arr.dtype}")
        arr = np.repeat(arr[..., None], 3, axis=2)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise InputError(f"{path}: expected an 8-bit RGB image, got {arr.dtype} with shape {arr.shape}")
    _check_shape(arr, intr, path, "the colour image")
    return np.ascontiguousarray(arr)


def _instance_from_file(path: Path, intr: CameraIntrinsics) -> np.ndarray:
    arr = _read_image(path)
    if arr.ndim != 2 or arr.dtype.kind not in "ui":
        raise InputError(f"{path}: expected a single-channel 8/16-bit instance id image, got {arr.dtype} with shape {arr.shape}")
    if arr.min() < 0 or arr.max() > 65535:
        raise InputError(f"{path}: instance ids outside 0..65535")
    _check_shape(arr, intr, path, "the instance image")
    return arr.astype(np.uint16)


def _paths(root: Path, name: str, depth_format: str, color_format: str) -> dict[str, Path]:
    return {
        "color": root / "color" / f"{name}.{color_format}",
        "depth": root / "depth" / f"{name}{_DEPTH_EXT[depth_format]}",
        "instance": root / "instance" / f"{name}.png",
    }


def read_sequence(path: str | Path) -> RGBDSequence:
    """Open a sequence folder (see the module docstring). Frames load lazily on iteration."""
    root = Path(path)
    json_path = root / SEQUENCE_JSON
    if not json_path.is_file():
        raise InputError(f"{json_path}: missing (expected an RGB-D sequence folder with a {SEQUENCE_JSON})")
    try:
        meta = json.loads(json_path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{json_path}: not valid JSON ({exc})") from exc
    where = str(json_path)
    if not isinstance(meta, dict):
        raise InputError(f"{where}: expected a JSON object")
    fmt = meta.get("format")
    if fmt != FORMAT_NAME:
        raise InputError(f"{where}.format: expected {FORMAT_NAME!r}, got {fmt!r}")
    version = _require(meta, "version", int, where)
    if version > FORMAT_VERSION:
        raise InputError(f"{where}.version: {version} is newer than this reader ({FORMAT_VERSION})")
    intr = _read_intrinsics(meta.get("intrinsics"), f"{where}.intrinsics")
    depth_format = _require(meta, "depth_format", str, where)
    if depth_format not in DEPTH_FORMATS:
        raise InputError(f"{where}.depth_format: {depth_format!r} is not one of {list(DEPTH_FORMATS)}")
    depth_scale = float(_require(meta, "depth_scale", (int, float), where, optional=True, default=1000.0))
    if not math.isfinite(depth_scale) or depth_scale <= 0:
        raise InputError(f"{where}.depth_scale: expected a positive number (1000 for millimetre PNGs), got {depth_scale!r}")
    color_format = _require(meta, "color_format", str, where, optional=True, default="png")
    if color_format not in COLOR_FORMATS:
        raise InputError(f"{where}.color_format: {color_format!r} is not one of {list(COLOR_FORMATS)}")
    layout = _require(meta, "pose_layout", str, where, optional=True, default="per_frame")
    if layout not in POSE_LAYOUTS:
        raise InputError(f"{where}.pose_layout: {layout!r} is not one of {list(POSE_LAYOUTS)}")
    has_instance = bool(_require(meta, "has_instance", bool, where, optional=True, default=False))
    frames = _require(meta, "frames", list, where)
    if not frames:
        raise InputError(f"{where}.frames: empty (expected at least one frame)")
    names: list[str] = []
    stamps: list[float | None] = []
    for i, entry in enumerate(frames):
        if isinstance(entry, str):
            entry = {"name": entry}
        if not isinstance(entry, dict):
            raise InputError(f"{where}.frames[{i}]: expected an object with a name, got {entry!r}")
        name = _require(entry, "name", str, f"{where}.frames[{i}]")
        if not _FRAME_NAME_RE.match(name):
            raise InputError(f"{where}.frames[{i}].name: {name!r} is not a valid frame name ([A-Za-z0-9_.-]+)")
        ts = _require(entry, "timestamp_s", (int, float), f"{where}.frames[{i}]", optional=True)
        names.append(name)
        stamps.append(None if ts is None else float(ts))
    if len(set(names)) != len(names):
        dupes = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"{where}.frames: duplicate frame names {dupes[:5]}")
    for name in names:  # missing frames fail now, not after an hour of integration
        p = _paths(root, name, depth_format, color_format)
        for key in ("color", "depth") + (("instance",) if has_instance else ()):
            if not p[key].is_file():
                raise InputError(f"{p[key]}: missing {key} file of frame {name!r} (listed in {json_path})")
    poses = _read_poses(root, layout, names)
    inst_raw = _require(meta, "instances", dict, where, optional=True, default={})
    try:
        instance_names = {int(k): str(v) for k, v in inst_raw.items()}
    except ValueError as exc:
        raise InputError(f"{where}.instances: keys must be integer instance ids ({exc})") from exc
    source = _require(meta, "source", dict, where, optional=True, default={})

    def load(i: int) -> RGBDFrame:
        name = names[i]
        p = _paths(root, name, depth_format, color_format)
        return RGBDFrame(
            index=i,
            name=name,
            color=_color_from_file(p["color"], intr),
            depth_m=_depth_from_file(p["depth"], depth_format, depth_scale, intr),
            T_world_cam=poses[i],
            instance=_instance_from_file(p["instance"], intr) if has_instance else None,
            timestamp_s=stamps[i],
        )

    return RGBDSequence(
        intrinsics=intr,
        frame_names=tuple(names),
        poses=poses,
        load_frame=load,
        has_instance=has_instance,
        instance_names=instance_names,
        timestamps_s=tuple(stamps),
        source=source,
        root=root,
    )


# ------------------------------------------------------------------------------------------------
# Writing
# ------------------------------------------------------------------------------------------------


def _png_bytes(arr: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="PNG", compress_level=6)
    return buf.getvalue()


def _jpg_bytes(arr: np.ndarray) -> bytes:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="JPEG", quality=95)
    return buf.getvalue()


def _write_exr(path: Path, depth: np.ndarray) -> None:
    try:
        import OpenEXR
    except ImportError as exc:
        raise InputError(f"{path}: writing .exr depth needs the optional OpenEXR package; use depth_format 'npy_f32'") from exc
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"Z": np.ascontiguousarray(depth, dtype=np.float32)}) as f:
        f.write(str(path))


def _check_frame(frame: RGBDFrame, intr: CameraIntrinsics, has_instance: bool) -> None:
    where = f"frame {frame.index} ({frame.name!r})"
    if not _FRAME_NAME_RE.match(frame.name):
        raise InputError(f"{where}: invalid frame name (expected [A-Za-z0-9_.-]+)")
    if frame.color.shape != (*intr.shape, 3) or frame.color.dtype != np.uint8:
        raise InputError(f"{where}.color: expected ({intr.height}, {intr.width}, 3) uint8, got {frame.color.shape} {frame.color.dtype}")
    if frame.depth_m.shape != intr.shape:
        raise InputError(f"{where}.depth_m: expected shape {intr.shape} (height, width) from the intrinsics, got {frame.depth_m.shape}")
    if not np.all(np.isfinite(frame.depth_m)) or (frame.depth_m < 0).any():
        raise InputError(f"{where}.depth_m: expected finite metres >= 0 (0 = no return)")
    _check_pose(frame.T_world_cam, f"{where}.T_world_cam")
    if has_instance:
        if frame.instance is None or frame.instance.shape != intr.shape:
            raise InputError(f"{where}.instance: expected a {intr.shape} uint16 instance image")


def write_sequence(
    seq: RGBDSequence,
    path: str | Path,
    *,
    depth_format: DepthFormat = "png_u16",
    color_format: ColorFormat = "png",
    pose_layout: PoseLayout = "per_frame",
    depth_scale: float = 1000.0,
) -> Path:
    """Write ``seq`` to the folder ``path`` atomically (streams frames; replaces an old folder).

    png_u16 stores round(depth_m * depth_scale) (1 mm steps at 1000; depths over 65.535 m fail).
    Returns the folder.
    """
    if depth_format not in DEPTH_FORMATS:
        raise InputError(f"depth_format: {depth_format!r} is not one of {list(DEPTH_FORMATS)}")
    if color_format not in COLOR_FORMATS:
        raise InputError(f"color_format: {color_format!r} is not one of {list(COLOR_FORMATS)}")
    if pose_layout not in POSE_LAYOUTS:
        raise InputError(f"pose_layout: {pose_layout!r} is not one of {list(POSE_LAYOUTS)}")
    intr = seq.intrinsics
    out = Path(path)
    frames_meta: list[dict] = []
    pose_lines: list[str] = []
    with atomic_output_dir(out) as tmp:
        for sub in ("color", "depth") + (("instance",) if seq.has_instance else ()) + (("poses",) if pose_layout == "per_frame" else ()):
            (tmp / sub).mkdir()
        for frame in seq:
            _check_frame(frame, intr, seq.has_instance)
            p = _paths(tmp, frame.name, depth_format, color_format)
            p["color"].write_bytes(_png_bytes(frame.color) if color_format == "png" else _jpg_bytes(frame.color))
            depth = np.asarray(frame.depth_m, dtype=np.float32)
            if depth_format == "png_u16":
                raw = np.rint(depth.astype(np.float64) * depth_scale)
                if raw.max(initial=0) > 65535:
                    raise InputError(f"frame {frame.name!r}: depth {float(depth.max()):.3g} m does not fit a uint16 PNG at depth_scale {depth_scale:g}")
                p["depth"].write_bytes(_png_bytes(raw.astype(np.uint16)))
            elif depth_format == "npy_f32":
                with open(p["depth"], "wb") as fh:
                    np.lib.format.write_array(fh, np.ascontiguousarray(depth), allow_pickle=False)
            else:
                _write_exr(p["depth"], depth)
            if seq.has_instance:
                p["instance"].write_bytes(_png_bytes(np.asarray(frame.instance, dtype=np.uint16)))
            T = np.asarray(frame.T_world_cam, dtype=np.float64)
            if pose_layout == "per_frame":
                (tmp / "poses" / f"{frame.name}.txt").write_text(_pose_text(T), encoding="utf-8")
            else:
                pose_lines.append(" ".join(_fmt(v) for v in T.reshape(-1)))
            entry: dict[str, Any] = {"name": frame.name}
            if frame.timestamp_s is not None:
                entry["timestamp_s"] = float(frame.timestamp_s)
            frames_meta.append(entry)
        if pose_layout == "single_file":
            (tmp / "poses.txt").write_text("# T_world_cam row-major, one frame per line\n" + "\n".join(pose_lines) + "\n", encoding="utf-8")
        meta = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "intrinsics": intr.to_dict(),
            "depth_format": depth_format,
            "depth_scale": float(depth_scale),
            "color_format": color_format,
            "pose_layout": pose_layout,
            "has_instance": bool(seq.has_instance),
            "frames": frames_meta,
            "instances": {str(k): v for k, v in sorted(seq.instance_names.items())},
            "source": dict(seq.source),
        }
        (tmp / SEQUENCE_JSON).write_text(json.dumps(meta, indent=1, sort_keys=False) + "\n", encoding="utf-8")
    log.info("wrote %d frames to %s", len(frames_meta), out)
    return out


def _fmt(v: float) -> str:
    return repr(float(v))


def _pose_text(T: np.ndarray) -> str:
    return "\n".join(" ".join(_fmt(v) for v in row) for row in T) + "\n"


__all__ = [
    "COLOR_FORMATS",
    "DEPTH_FORMATS",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "POSE_LAYOUTS",
    "CameraIntrinsics",
    "RGBDFrame",
    "RGBDSequence",
    "read_sequence",
    "write_sequence",
]
