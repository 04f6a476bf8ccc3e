"""2D work on rendered images: joint-axis segments drawn over them, labels, grids, PNG files."""

from __future__ import annotations

import io
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from funart.errors import InputError
from funart.fsio import atomic_write_bytes
from funart.render.raster import RGB


def draw_segments(
    image: np.ndarray,
    segments_world: np.ndarray,
    K: np.ndarray,
    T_world_cam: np.ndarray,
    colors: RGB | Sequence[RGB] = (215, 25, 28),
    width_px: int = 2,
    near_m: float = 1e-3,
) -> np.ndarray:
    """Draw (N, 2, 3) world-frame segments on a copy of ``image`` (clipped at the near plane).

    Each segment gets a dot at its first end point (a joint origin, by convention).
    """
    from PIL import Image, ImageDraw

    seg = np.asarray(segments_world, dtype=np.float64).reshape(-1, 2, 3)
    if len(seg) == 0:
        return image.copy()
    cols = [tuple(colors)] * len(seg) if np.asarray(colors).ndim == 1 else [tuple(c) for c in colors]  # type: ignore[arg-type]
    if len(cols) != len(seg):
        raise InputError(f"draw_segments: {len(seg)} segments but {len(cols)} colours")
    T_cam_world = np.linalg.inv(T_world_cam)
    cam = seg @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]  # [N, 2, 3] camera frame
    pil = Image.fromarray(image)
    draw = ImageDraw.Draw(pil)
    for (a, b), col in zip(cam, cols):
        if a[2] < near_m and b[2] < near_m:
            continue
        if a[2] < near_m or b[2] < near_m:  # clip to the near plane
            t = (near_m - a[2]) / (b[2] - a[2])
            clipped = a + t * (b - a)
            a, b = (clipped, b) if a[2] < near_m else (a, clipped)
        pa = (a[:2] / a[2]) * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
        pb = (b[:2] / b[2]) * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
        draw.line([tuple(pa), tuple(pb)], fill=tuple(int(c) for c in col), width=width_px)
        r = width_px + 1
        draw.ellipse([pa[0] - r, pa[1] - r, pa[0] + r, pa[1] + r], fill=tuple(int(c) for c in col))
    return np.asarray(pil)


def label_image(image: np.ndarray, text: str, color: RGB = (30, 30, 30)) -> np.ndarray:
    """A copy of ``image`` with ``text`` in its top-left corner."""
    from PIL import Image, ImageDraw

    pil = Image.fromarray(image)
    ImageDraw.Draw(pil).text((4, 3), text, fill=color)
    return np.asarray(pil)


def tile_images(images: Sequence[np.ndarray], cols: int, pad: int = 2, background: RGB = (120, 120, 120)) -> np.ndarray:
    """Images of one size in a grid of ``cols`` columns (row-major), separated by ``pad`` pixels."""
    if not images:
        raise InputError("tile_images: no images")
    h, w = images[0].shape[:2]
    if any(im.shape[:2] != (h, w) for im in images):
        raise InputError("tile_images: images differ in size")
    cols = max(1, min(cols, len(images)))
    rows = math.ceil(len(images) / cols)
    out = np.empty((rows * h + (rows + 1) * pad, cols * w + (cols + 1) * pad, 3), np.uint8)
    out[:] = background
    for k, im in enumerate(images):
        r, c = divmod(k, cols)
        y, x = pad + r * (h + pad), pad + c * (w + pad)
        out[y : y + h, x : x + w] = im[..., :3]
    return out


def save_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an (H, W, 3) uint8 image as PNG atomically; returns the path."""
    from PIL import Image

    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] not in (3, 4) or image.dtype != np.uint8:
        raise InputError(f"save_png: expected an (H, W, 3) uint8 image, got {image.dtype} {image.shape}")
    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG")
    path = Path(path)
    atomic_write_bytes(path, buf.getvalue())
    return path


__all__ = ["draw_segments", "label_image", "save_png", "tile_images"]
