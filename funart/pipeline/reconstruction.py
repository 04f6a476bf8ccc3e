"""Sequence -> instance map -> map instances + their O-Voxels, cached under a stage cache folder.

``reconstruct(seq_dir, config, cache)`` is what ``funart run`` and the accuracy benchmark's
reconstructed setting both use; the map and the O-Voxels are cached under keys derived from the
sequence's fingerprint and the settings that change them (the map key is computed once and
carried in ``Reconstruction.map_key``). ``fit_room`` turns the map's background into a room box
for the sweeps.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from funart.errors import FunArtError
from funart.pipeline.config import RunConfig
from funart.scene import Room

log = logging.getLogger(__name__)


def sequence_fingerprint(seq_dir: Path) -> str:
    """Content fingerprint of a sequence folder: every file's relative path and bytes.

    Names and sizes alone are not enough: a re-captured sequence stored as ``.npy`` frames has the
    same names and sizes, and would read back the old sequence's cached map. Hashing costs far
    less than fusing the frames it protects.
    """
    h = hashlib.sha256()
    for p in sorted(seq_dir.rglob("*")):
        if p.is_file():
            h.update(f"{p.relative_to(seq_dir).as_posix()}\0".encode())
            with open(p, "rb") as fh:
                h.update(hashlib.file_digest(fh, "sha256").digest())
    return h.hexdigest()[:16]


def cache_key(*parts: Any) -> str:
    """A short stable key of JSON-able parts (names the stage cache folders)."""
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


@dataclass
class MapResult:
    """The instance-labelled TSDF of a sequence and how it was made."""

    tsdf: Any
    sequence: Any
    segmenter: str
    cached: bool
    key: str
    """the cache key of this map (sequence fingerprint, voxel size, segmenter, sequence options)"""


@dataclass
class Reconstruction:
    """Map instances kept (seen in enough frames) and their O-Voxels (tau in the WORLD frame)."""

    map: MapResult
    instances: list = field(default_factory=list)
    ovoxels: list = field(default_factory=list)
    dropped: list[int] = field(default_factory=list)
    """instance ids of the map left out (seen in too few frames, or no surface)"""


def build_map(seq_dir: Path, cfg: RunConfig, cache: Path) -> MapResult:
    """The instance-labelled TSDF of a sequence (cached under ``cache/map_<key>``), read as
    ``cfg.sequence_options()`` say and checked for plausibility first (``cfg.force`` fuses anyway;
    the findings are in ``sequence.reader["plausibility"]``)."""
    from funart.datasets.rgbd import read_sequence
    from funart.datasets.rgbd.plausibility import require_plausible
    from funart.mapping import TSDFConfig, load_map, make_segmenter, save_map
    from funart.mapping import build_map as fuse

    seq = read_sequence(seq_dir, cfg.sequence_options())
    plausibility = require_plausible(seq, cfg.force)
    seq = dataclasses.replace(seq, reader={**seq.reader, "plausibility": plausibility.to_dict()})
    segmenter = make_segmenter(cfg.segmenter, bool(getattr(seq, "has_instance", False)), str(seq_dir))
    key = cache_key(sequence_fingerprint(seq_dir), cfg.voxel_size_m, segmenter.name, cfg.sequence_options().key())
    folder = cache / f"map_{key}"
    if (folder / "map.json").is_file() or any(folder.glob("*.json")):
        try:
            return MapResult(load_map(folder), seq, segmenter.name, True, key)
        except FunArtError as exc:
            log.warning("cached map %s unreadable (%s): rebuilding", folder, exc)
    from funart.progress import sequence_progress

    with sequence_progress(seq, "integrate", enabled=cfg.progress) as frames:
        tsdf, _stats = fuse(frames, segmenter, TSDFConfig(voxel_size_m=cfg.voxel_size_m))
    save_map(tsdf, folder)
    return MapResult(tsdf, seq, segmenter.name, False, key)


def extract_instances(result: MapResult, cfg: RunConfig, cache: Path) -> Reconstruction:
    """Objects of the map and their O-Voxels (direct TSDF route), cached per map and resolution."""
    from funart.mapping import extract_objects
    from funart.ovoxel import TSDFToOVoxelConfig, read_ovoxel, tsdf_to_ovoxel, write_ovoxel

    tsdf = result.tsdf
    objects = extract_objects(tsdf, min_frames_seen=cfg.min_frames_seen)
    dropped = sorted(set(int(i) for i in tsdf.instance_ids()) - {o.instance_id for o in objects})
    folder = cache / f"ovoxel_{cache_key(result.key, cfg.resolution, cfg.min_frames_seen)}"
    ovoxels = []
    for obj in objects:
        path = folder / f"instance{obj.instance_id}.npz"
        ov = None
        if path.is_file():
            try:
                ov = read_ovoxel(path)
            except FunArtError as exc:
                log.warning("cached O-Voxel %s unreadable (%s): converting again", path, exc)
        if ov is None:
            ov = tsdf_to_ovoxel(tsdf, obj.points_world, None, TSDFToOVoxelConfig(resolution=cfg.resolution))
            write_ovoxel(path, ov)
        ovoxels.append(ov)
    return Reconstruction(result, objects, ovoxels, dropped)


def reconstruct(seq_dir: str | Path, cfg: RunConfig, cache: str | Path) -> Reconstruction:
    """``build_map`` then ``extract_instances``: a sequence folder to map instances + O-Voxels."""
    cache = Path(cache)
    cache.mkdir(parents=True, exist_ok=True)
    return extract_instances(build_map(Path(seq_dir), cfg, cache), cfg, cache)


def fit_room(tsdf, margin_m: float = 0.02) -> Room | None:
    """An axis-aligned room box around the map's background surface (label 0), or None.

    Floor and ceiling from the 1st / 99th height percentiles, walls from the x / y percentiles;
    good for rectangular rooms scanned whole, a coarse bound otherwise (recorded in the report).
    """
    crossings = tsdf.crossings()
    pts = crossings.points[crossings.labels == 0]
    if len(pts) < 100:
        return None
    lo = np.percentile(pts, 1, axis=0) - margin_m
    hi = np.percentile(pts, 99, axis=0) + margin_m
    size = hi - lo
    if np.any(size[:2] < 0.5) or size[2] < 0.5:
        return None
    return Room(float(size[0]), float(size[1]), float(size[2]), origin_m=tuple(float(v) for v in lo), has_ceiling=False)
