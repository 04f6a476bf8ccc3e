"""Labelling a predicted node: the open-vocabulary hook (a ``Labeller`` names a node from the RGB
frame where its mask projects largest; the default ``HeadLabeller`` returns the fine-label head's
answer) and ``label_node``, which asks the labeller and checks its answer.

Cameras follow the OpenCV convention: x right, y down, z forward (looking along +z);
``T_world_cam`` maps camera coordinates into the world frame (m); K is the (3, 3) pinhole matrix.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, Protocol, runtime_checkable

import numpy as np

from funart.errors import InputError
from funart.geometry import transform_points
from funart.model.config import FIE_LABEL_OFFSET, PART_LABEL_OFFSET
from funart.scene.objects import FIE_LABELS, PART_LABELS

if TYPE_CHECKING:
    from funart.model.decoding import QueryPrediction

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LabelFrame:
    """One posed RGB(-D) frame. rgb: (H, W, 3) uint8; K: (3, 3); T_world_cam: (4, 4);
    depth: optional (H, W) float32 metres (0 = unknown), used to skip occluded points."""

    rgb: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray
    depth: np.ndarray | None = None

    def __post_init__(self) -> None:
        rgb = np.asarray(self.rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise InputError(f"LabelFrame.rgb: expected (H, W, 3), got {rgb.shape}")
        if np.shape(self.K) != (3, 3) or np.shape(self.T_world_cam) != (4, 4):
            raise InputError(f"LabelFrame: expected K (3, 3) and T_world_cam (4, 4), got {np.shape(self.K)}, {np.shape(self.T_world_cam)}")
        if self.depth is not None and np.shape(self.depth) != rgb.shape[:2]:
            raise InputError(f"LabelFrame.depth: expected {rgb.shape[:2]}, got {np.shape(self.depth)}")


@dataclass(frozen=True)
class LabelRequest:
    """What a labeller gets for one predicted node.

    node_kind: "part" (movable part) or "fie". motion_class: rotational / prismatic / functional.
    head_label: the fine-label head's best label in the allowed vocabulary (part labels for
    parts, FIE labels for FIEs); label_probs: the head's distribution over that vocabulary.
    points_obj: (M, 3) float64 the node's voxel positions, object frame, m.
    frame / frame_index / pixel_bbox: the frame where the node projects onto most pixels, its
    index and the (x0, y0, x1, y1) pixel box of the projection (None when no frame sees it).
    """

    node_kind: Literal["part", "fie"]
    motion_class: str
    head_label: str
    label_probs: dict[str, float]
    points_obj: np.ndarray
    frame: LabelFrame | None = None
    frame_index: int | None = None
    pixel_bbox: tuple[int, int, int, int] | None = None


@runtime_checkable
class Labeller(Protocol):
    def __call__(self, request: LabelRequest) -> str | None:
        """A lowercase label for the node, or None to keep the head's label."""


class HeadLabeller:
    """The default: the fine-label head's label (ignores the image)."""

    def __call__(self, request: LabelRequest) -> str | None:
        return request.head_label


def project_points(points_world: np.ndarray, frame: LabelFrame) -> tuple[np.ndarray, np.ndarray]:
    """(M, 3) world points -> (M, 2) int pixel (x, y) and (M,) bool visible (in front, inside, unoccluded)."""
    T_cam_world = np.linalg.inv(np.asarray(frame.T_world_cam, dtype=np.float64))
    p = transform_points(T_cam_world, points_world)
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uvw = p @ np.asarray(frame.K, dtype=np.float64).T
        px = np.floor(uvw[:, :2] / uvw[:, 2:3])
    H, W = frame.rgb.shape[:2]
    ok = (z > 1e-6) & np.all(np.isfinite(px), axis=1)
    px = np.where(ok[:, None], px, -1).astype(np.int64)
    ok &= (px[:, 0] >= 0) & (px[:, 0] < W) & (px[:, 1] >= 0) & (px[:, 1] < H)
    if frame.depth is not None:
        d = np.zeros(len(p))
        d[ok] = np.asarray(frame.depth)[px[ok, 1], px[ok, 0]]
        # visible when depth is unknown or the point is not behind the observed surface (2 cm tolerance)
        ok &= (d <= 0) | (z <= d + 0.02)
    return px, ok


def best_frame(points_world: np.ndarray, frames: list[LabelFrame]) -> tuple[int | None, int, tuple[int, int, int, int] | None]:
    """(index, pixel count, pixel bbox) of the frame where the points cover the most distinct pixels."""
    best: tuple[int | None, int, tuple[int, int, int, int] | None] = (None, 0, None)
    for i, frame in enumerate(frames):
        px, ok = project_points(points_world, frame)
        if not ok.any():
            continue
        vis = px[ok]
        count = len(np.unique(vis[:, 1] * frame.rgb.shape[1] + vis[:, 0]))
        if count > best[1]:
            lo, hi = vis.min(0), vis.max(0)
            best = (i, count, (int(lo[0]), int(lo[1]), int(hi[0]) + 1, int(hi[1]) + 1))
    return best


def _vocab_block(pred: "QueryPrediction") -> tuple[tuple[str, ...], np.ndarray]:
    """The labels allowed for the prediction's class and the head's renormalised probabilities."""
    if pred.is_fie:
        names, p = FIE_LABELS, pred.label_probs[FIE_LABEL_OFFSET : FIE_LABEL_OFFSET + len(FIE_LABELS)]
    else:
        names, p = PART_LABELS, pred.label_probs[PART_LABEL_OFFSET : PART_LABEL_OFFSET + len(PART_LABELS)]
    return names, p / max(p.sum(), 1e-12)


def label_node(
    pred: "QueryPrediction", points_obj: np.ndarray, labeller: Labeller, frames: list[LabelFrame] | None, T_world_obj: np.ndarray
) -> str:
    """The node's label: the labeller's answer when it is a valid label for the node's kind
    (a lowercase name; for FIEs one of FIE_LABELS), else the fine-label head's best label in
    the node's vocabulary. points_obj: (M, 3) object frame, m."""
    names, p = _vocab_block(pred)
    head_label = names[int(np.argmax(p))]
    frame = idx = bbox = None
    if frames:
        idx, _, bbox = best_frame(transform_points(T_world_obj, points_obj), frames)
        frame = frames[idx] if idx is not None else None
    request = LabelRequest(
        node_kind="fie" if pred.is_fie else "part",
        motion_class=pred.kind,
        head_label=head_label,
        label_probs={n: float(v) for n, v in zip(names, p)},
        points_obj=points_obj,
        frame=frame,
        frame_index=idx,
        pixel_bbox=bbox,
    )
    label = labeller(request)
    if label is None:
        return head_label
    if not isinstance(label, str) or not re.match(r"^[a-z][a-z0-9_]*$", label) or (pred.is_fie and label not in FIE_LABELS):
        allowed = f"one of {list(FIE_LABELS)}" if pred.is_fie else "a lowercase [a-z][a-z0-9_]* label"
        log.warning("labeller returned %r for a %s (expected %s); keeping the head's %r", label, request.node_kind, allowed, head_label)
        return head_label
    return label
