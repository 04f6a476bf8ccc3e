"""Per-instance objects out of the map: surface points, canonical frame, bounds, provenance."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funart.geometry import Canonicalization
from funart.mapping.tsdf import InstanceTSDF


@dataclass(frozen=True, eq=False)
class ExtractedObject:
    """One object instance of the map.

    points_world: (M, 3) float64 surface points, world, m (small components removed, see
    ``SurfaceConfig``). canonicalization: tau(x) = s (x - t) mapping them into [-0.5, 0.5]^3.
    bbox_world: (2, 3) axis-aligned min / max corners, world, m. frames_seen: frames the object
    was visible in. gt_name: ground-truth object name when the capture knew it.
    """

    instance_id: int
    points_world: np.ndarray
    canonicalization: Canonicalization
    bbox_world: np.ndarray
    frames_seen: int
    gt_name: str | None = None

    def canonical_points(self) -> np.ndarray:
        """(M, 3) points in the canonical cube [-0.5, 0.5]^3."""
        return self.canonicalization.forward(self.points_world)

    def to_dict(self) -> dict:
        return {
            "instance_id": self.instance_id,
            "num_points": int(len(self.points_world)),
            "bbox_world": self.bbox_world.tolist(),
            "canonicalization": self.canonicalization.to_dict(),
            "frames_seen": self.frames_seen,
            "gt_name": self.gt_name,
        }


def extract_objects(tsdf: InstanceTSDF, min_frames_seen: int = 0) -> list[ExtractedObject]:
    """Every instance of the map (sorted by id) seen in at least ``min_frames_seen`` frames."""
    out = []
    for i in tsdf.instance_ids():
        pts = tsdf.surface_points(int(i))
        meta = tsdf.instance_meta.get(int(i))
        frames = meta.frames_seen if meta is not None else 0
        if frames < min_frames_seen or len(pts) == 0:
            continue
        try:
            canon = Canonicalization.from_points(pts)
        except ValueError:  # all points on one spot: nothing to canonicalise
            continue
        out.append(
            ExtractedObject(
                instance_id=int(i),
                points_world=pts,
                canonicalization=canon,
                bbox_world=np.stack([pts.min(0), pts.max(0)]),
                frames_seen=frames,
                gt_name=meta.gt_name if meta is not None else None,
            )
        )
    return out
