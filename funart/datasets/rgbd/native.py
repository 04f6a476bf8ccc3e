"""FunArt's own sequence layout (``sequence.json``): the reader and the atomic writer.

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

Cameras are OpenCV (``funart.datasets.rgbd.sequence``), poses camera-to-world in a Z-up world,
colour and depth on the same pixel grid. Frame file names come from the frame ``name``; names
match ``[A-Za-z0-9_.-]+``.

The reader checks cheap things eagerly (the JSON, that every listed file exists, that every pose
is a finite rigid transform) and each image when its frame is loaded (iteration is lazy): shape
against the intrinsics, NaN / negative depth, depth units that look wrong. Every failure is an
``InputError`` naming the file.
"""

from __future__ import annotations

import io
import json
import logging
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from funart.datasets.rgbd.images import color_image, float_depth, instance_image, u16_depth
from funart.datasets.rgbd.options import SequenceOptions, resolve_intrinsics
from funart.datasets.rgbd.poses import check_pose, load_numbers
from funart.datasets.rgbd.sequence import CameraIntrinsics, RGBDFrame, RGBDSequence
from funart.errors import InputError, listed, shown
from funart.fsio import atomic_output_dir, read_json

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
FRAME_NAME_RE = re.compile(r"^[A-Za-z0-9_.-]+$")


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
        raise InputError(f"{where}.{key}: expected {types}, got {shown(value)}")
    if not isinstance(value, types):
        raise InputError(f"{where}.{key}: expected {getattr(types, '__name__', types)}, got {type(value).__name__} {shown(value)}")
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


def _read_poses(root: Path, layout: str, names: Sequence[str]) -> np.ndarray:
    if layout == "per_frame":
        out = []
        for name in names:
            path = root / "poses" / f"{name}.txt"
            if not path.is_file():
                raise InputError(f"{path}: missing pose file of frame {name!r}")
            out.append(check_pose(load_numbers(path), str(path)))
        return np.stack(out)
    path = root / "poses.txt"
    if not path.is_file():
        raise InputError(f"{path}: missing pose file (pose_layout single_file)")
    data = load_numbers(path)
    if data.shape in ((len(names), 16), (4 * len(names), 4)):
        poses = data.reshape(-1, 4, 4)
    else:
        raise InputError(f"{path}: expected {len(names)} poses (one line of 16 numbers per frame), got an array of shape {data.shape}")
    return np.stack([check_pose(T, f"{path} (frame {i}, {names[i]!r})") for i, T in enumerate(poses)])


def _paths(root: Path, name: str, depth_format: str, color_format: str) -> dict[str, Path]:
    return {
        "color": root / "color" / f"{name}.{color_format}",
        "depth": root / "depth" / f"{name}{_DEPTH_EXT[depth_format]}",
        "instance": root / "instance" / f"{name}.png",
    }


def _frame_list(meta: dict, where: str) -> tuple[list[str], list[float | None]]:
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
        if not FRAME_NAME_RE.match(name):
            raise InputError(f"{where}.frames[{i}].name: {name!r} is not a valid frame name ([A-Za-z0-9_.-]+)")
        ts = _require(entry, "timestamp_s", (int, float), f"{where}.frames[{i}]", optional=True)
        names.append(name)
        stamps.append(None if ts is None else float(ts))
    if len(set(names)) != len(names):
        dupes = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"{where}.frames: duplicate frame names {dupes[:5]}")
    return names, stamps


def read_native(root: Path, options: SequenceOptions | None = None) -> RGBDSequence:
    """Open a FunArt sequence folder (module docstring). Frames load lazily on iteration."""
    opts = options or SequenceOptions()
    json_path = root / SEQUENCE_JSON
    meta = read_json(json_path, f"expected an RGB-D sequence folder with a {SEQUENCE_JSON}")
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
    intr_source = f"{where}.intrinsics"
    if opts.intrinsics is not None:
        intr, intr_source = resolve_intrinsics(opts.intrinsics, intr.width, intr.height)
    depth_format = _require(meta, "depth_format", str, where)
    if depth_format not in DEPTH_FORMATS:
        raise InputError(f"{where}.depth_format: {depth_format!r} is not one of {listed(DEPTH_FORMATS)}")
    depth_scale = float(_require(meta, "depth_scale", (int, float), where, optional=True, default=1000.0))
    if not math.isfinite(depth_scale) or depth_scale <= 0:
        raise InputError(f"{where}.depth_scale: expected a positive number (1000 for millimetre PNGs), got {depth_scale!r}")
    scale_source = f"{where}.depth_scale"
    if opts.depth_scale is not None:
        if depth_format != "png_u16":
            raise InputError(f"--depth-scale: {where} stores {depth_format} depth in metres; a depth scale applies to uint16 PNGs only")
        depth_scale, scale_source = float(opts.depth_scale), "--depth-scale"
    color_format = _require(meta, "color_format", str, where, optional=True, default="png")
    if color_format not in COLOR_FORMATS:
        raise InputError(f"{where}.color_format: {color_format!r} is not one of {listed(COLOR_FORMATS)}")
    layout = _require(meta, "pose_layout", str, where, optional=True, default="per_frame")
    if layout not in POSE_LAYOUTS:
        raise InputError(f"{where}.pose_layout: {layout!r} is not one of {listed(POSE_LAYOUTS)}")
    has_instance = bool(_require(meta, "has_instance", bool, where, optional=True, default=False))
    names, stamps = _frame_list(meta, where)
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
        if depth_format == "png_u16":
            depth = u16_depth(p["depth"], depth_scale, intr.shape, scale_source)
        else:
            depth = float_depth(p["depth"], intr.shape)
        return RGBDFrame(
            index=i,
            name=name,
            color=color_image(p["color"], intr.shape),
            depth_m=depth,
            T_world_cam=poses[i],
            instance=instance_image(p["instance"], intr.shape) if has_instance else None,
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
        reader={"layout": "funart", "intrinsics_source": intr_source, "depth_scale": depth_scale if depth_format == "png_u16" else None,
                "depth_scale_source": scale_source if depth_format == "png_u16" else f"{depth_format} metres",
                "pose_convention": "camera-to-world, OpenCV camera"},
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
    if not FRAME_NAME_RE.match(frame.name):
        raise InputError(f"{where}: invalid frame name (expected [A-Za-z0-9_.-]+)")
    if frame.color.shape != (*intr.shape, 3) or frame.color.dtype != np.uint8:
        raise InputError(f"{where}.color: expected ({intr.height}, {intr.width}, 3) uint8, got {frame.color.shape} {frame.color.dtype}")
    if frame.depth_m.shape != intr.shape:
        raise InputError(f"{where}.depth_m: expected shape {intr.shape} (height, width) from the intrinsics, got {frame.depth_m.shape}")
    if not np.all(np.isfinite(frame.depth_m)) or (frame.depth_m < 0).any():
        raise InputError(f"{where}.depth_m: expected finite metres >= 0 (0 = no return)")
    check_pose(frame.T_world_cam, f"{where}.T_world_cam")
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
        raise InputError(f"depth_format: {depth_format!r} is not one of {listed(DEPTH_FORMATS)}")
    if color_format not in COLOR_FORMATS:
        raise InputError(f"color_format: {color_format!r} is not one of {listed(COLOR_FORMATS)}")
    if pose_layout not in POSE_LAYOUTS:
        raise InputError(f"pose_layout: {pose_layout!r} is not one of {listed(POSE_LAYOUTS)}")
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
