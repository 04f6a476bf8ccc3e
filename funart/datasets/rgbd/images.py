"""Reading the images of a frame: depth in any supported encoding (with unit checks), colour, instance ids.

Every reader of every layout decodes through these functions, so a bad file gives the same kind
of one-line ``InputError`` naming it whichever layout it came from. Depth comes back as (H, W)
float32 metres along the optical axis, 0 = no return; colour as (H, W, 3) uint8 RGB.

Unit sanity (per image, cheap): a float depth file whose median valid value exceeds
``FLOAT_DEPTH_MAX_MEDIAN_M`` "metres" is almost surely millimetres; a uint16 PNG whose median raw
value is below ``U16_DEPTH_MIN_MEDIAN_RAW`` is almost surely metres written as integers. Subtler
unit errors (a depth scale off by 5x) need several frames and their poses:
``funart.datasets.rgbd.plausibility``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from funart.datasets.rgbd.sequence import CameraIntrinsics
from funart.errors import InputError

FLOAT_DEPTH_MAX_MEDIAN_M = 20.0
U16_DEPTH_MIN_MEDIAN_RAW = 10


def read_image(path: Path) -> np.ndarray:
    """The pixels of a PNG / JPEG as stored: (H, W) 8/16-bit or (H, W, 3) uint8 RGB."""
    from PIL import Image, UnidentifiedImageError

    if not path.is_file():
        raise InputError(f"{path}: missing image file")
    try:
        with Image.open(path) as im:
            im.load()
            if im.mode in ("I;16", "I;16B", "I;16L"):
                arr = np.asarray(im).astype(np.uint16)
            elif im.mode in ("I", "RGB", "L"):
                arr = np.asarray(im)
            else:
                arr = np.asarray(im.convert("RGB"))
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        raise InputError(f"{path}: unreadable image ({exc})") from exc
    return arr


def check_shape(arr: np.ndarray, shape: tuple[int, int], path: Path | str, what: str, against: str = "the intrinsics say") -> None:
    """``arr`` must be ``shape`` = (height, width) pixels."""
    if arr.shape[:2] != tuple(shape):
        raise InputError(
            f"{path}: {what} is {arr.shape[1]} x {arr.shape[0]} pixels but {against} {shape[1]} x {shape[0]} (width x height)"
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


def u16_depth(path: Path, depth_scale: float, shape: tuple[int, int] | None, scale_source: str = "depth_scale") -> np.ndarray:
    """A uint16 depth PNG (raw = metres x ``depth_scale``) as float32 metres.

    ``scale_source`` names where the scale came from (a field, a layout default, an option), so
    that a unit error points at what to change.
    """
    raw = read_image(path)
    if raw.ndim != 2 or raw.dtype.kind not in "ui":
        raise InputError(f"{path}: expected a single-channel 16-bit depth PNG, got {raw.dtype} with shape {raw.shape}")
    if raw.dtype != np.uint16:
        if raw.min() < 0 or raw.max() > 65535:
            raise InputError(f"{path}: depth PNG values outside the uint16 range")
        raw = raw.astype(np.uint16)
    if shape is not None:
        check_shape(raw, shape, path, "the depth image")
    valid = raw > 0
    if valid.any():
        med = float(np.median(raw[valid]))
        if med < U16_DEPTH_MIN_MEDIAN_RAW:
            raise InputError(
                f"{path}: median raw depth {med:g} with depth scale {depth_scale:g} is {med / depth_scale * 1000:.2g} mm; "
                "this looks like metres written as integers. Store millimetres in uint16 PNGs (depth scale 1000) or float32 metres in .npy"
            )
        if med / depth_scale > FLOAT_DEPTH_MAX_MEDIAN_M:
            raise InputError(
                f"{path}: median depth {med / depth_scale:.3g} m at depth scale {depth_scale:g} ({scale_source}) is implausible indoors; "
                "is the depth scale right (1000 for millimetre PNGs, 5000 for TUM, 6553.5 for Replica)?"
            )
    return (raw.astype(np.float32) / np.float32(depth_scale)).astype(np.float32)


def float_depth(path: Path, shape: tuple[int, int] | None) -> np.ndarray:
    """A float32 metres depth map from .npy or .exr, after the value checks."""
    if not path.is_file():
        raise InputError(f"{path}: missing depth file")
    if path.suffix == ".npy":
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
    if shape is not None:
        check_shape(arr, shape, path, "the depth image")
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
            raise InputError(f"{path}: median depth {med:.4g} looks like millimetres, not metres (expected float32 metres; divide by 1000)")
    return arr


def color_image(path: Path, shape: tuple[int, int] | None, against: str = "the intrinsics say") -> np.ndarray:
    """(H, W, 3) uint8 RGB (grey images are repeated into three channels)."""
    arr = read_image(path)
    if arr.ndim == 2:
        if arr.dtype != np.uint8:
            raise InputError(f"{path}: expected an 8-bit colour image, got {arr.dtype}")
        arr = np.repeat(arr[..., None], 3, axis=2)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise InputError(f"{path}: expected an 8-bit RGB image, got {arr.dtype} with shape {arr.shape}")
    if shape is not None:
        check_shape(arr, shape, path, "the colour image", against)
    return np.ascontiguousarray(arr)


def instance_image(path: Path, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) uint16 instance ids, 0 = none."""
    arr = read_image(path)
    if arr.ndim != 2 or arr.dtype.kind not in "ui":
        raise InputError(f"{path}: expected a single-channel 8/16-bit instance id image, got {arr.dtype} with shape {arr.shape}")
    if arr.min() < 0 or arr.max() > 65535:
        raise InputError(f"{path}: instance ids outside 0..65535")
    check_shape(arr, shape, path, "the instance image")
    return arr.astype(np.uint16)


def color_in_depth_camera(color: np.ndarray, color_intr: CameraIntrinsics, depth_intr: CameraIntrinsics) -> np.ndarray:
    """Resample a colour image into the depth camera's pixel grid (bilinear).

    Assumes both cameras share the optical centre and orientation (registered RGB-D, as ScanNet's
    SensReader export and ScanNet++'s iPhone frames are), so depth pixel (u, v) sees colour pixel
    (fx_c (u - cx_d) / fx_d + cx_c, ...). Depth pixels outside the colour image get black.
    color: (Hc, Wc, 3) uint8 -> (Hd, Wd, 3) uint8.
    """
    from scipy.ndimage import map_coordinates

    if color.shape[:2] == depth_intr.shape and color_intr == depth_intr:
        return color
    u = np.arange(depth_intr.width, dtype=np.float64)
    v = np.arange(depth_intr.height, dtype=np.float64)
    uc = color_intr.fx * (u - depth_intr.cx) / depth_intr.fx + color_intr.cx
    vc = color_intr.fy * (v - depth_intr.cy) / depth_intr.fy + color_intr.cy
    vv, uu = np.meshgrid(vc, uc, indexing="ij")
    out = np.empty((*depth_intr.shape, 3), dtype=np.uint8)
    for c in range(3):
        out[..., c] = np.clip(np.rint(map_coordinates(color[..., c].astype(np.float32), [vv, uu], order=1, mode="constant", cval=0.0)), 0, 255)
    return out


def image_size(path: Path) -> tuple[int, int]:
    """(width, height) of an image file, read from its header only."""
    from PIL import Image, UnidentifiedImageError

    if not path.is_file():
        raise InputError(f"{path}: missing image file")
    try:
        with Image.open(path) as im:
            return int(im.size[0]), int(im.size[1])
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        raise InputError(f"{path}: unreadable image ({exc})") from exc
