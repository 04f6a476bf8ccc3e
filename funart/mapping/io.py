"""Instance maps on disk: ``MAP/map.json`` (configs, instance metadata) + ``MAP/voxels.npz``.

voxels.npz (deterministic, compressed): block_coords (B, 3) int32, tsdf (B, b^3) float32 m,
weight (B, b^3) float32, slot_label (B, b^3, K) uint16, slot_count (B, b^3, K) float32, with
b = block_voxels and voxel index inside a block (x * b + y) * b + z. The folder is written
atomically; ``objects.json`` may sit beside them (``funart map`` writes it) and is ignored here.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

from funart.errors import InputError, shown
from funart.fsio import atomic_output_dir, npz_bytes, read_npz
from funart.mapping.surface import SurfaceConfig
from funart.mapping.tsdf import InstanceMeta, InstanceTSDF, TSDFConfig

MAP_FORMAT = "funart-instance-tsdf"
MAP_VERSION = 1
MAP_JSON = "map.json"
VOXELS_NPZ = "voxels.npz"


def _clean(value):
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def map_to_json(tsdf: InstanceTSDF, extra: dict | None = None) -> dict:
    return {
        "format": MAP_FORMAT,
        "version": MAP_VERSION,
        "voxel_size_m": tsdf.voxel_size_m,
        "truncation_m": tsdf.truncation_m,
        "tsdf_config": dataclasses.asdict(tsdf.config),
        "surface_config": dataclasses.asdict(tsdf.surface_config),
        "frames_integrated": tsdf.frames_integrated,
        "instances": {str(k): dataclasses.asdict(v) for k, v in sorted(tsdf.instance_meta.items())},
        "source": _clean(tsdf.source),
        **(extra or {}),
    }


def save_map(tsdf: InstanceTSDF, folder: str | Path, extra_files: dict[str, bytes] | None = None) -> Path:
    """Write the map folder atomically (replacing an old one); ``extra_files`` go beside it."""
    folder = Path(folder)
    with atomic_output_dir(folder) as tmp:
        (tmp / VOXELS_NPZ).write_bytes(npz_bytes(tsdf.state_arrays()))
        (tmp / MAP_JSON).write_text(json.dumps(map_to_json(tsdf), indent=1) + "\n", encoding="utf-8")
        for name, data in (extra_files or {}).items():
            (tmp / name).write_bytes(data)
    return folder


def load_map(folder: str | Path) -> InstanceTSDF:
    """Read a map folder written by ``save_map``."""
    folder = Path(folder)
    jp = folder / MAP_JSON
    if not jp.is_file():
        raise InputError(f"{jp}: missing (expected a map folder written by save_map / funart map)")
    try:
        meta = json.loads(jp.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{jp}: not valid JSON ({exc})") from exc
    if not isinstance(meta, dict) or meta.get("format") != MAP_FORMAT:
        raise InputError(f"{jp}.format: expected {MAP_FORMAT!r}, got {meta.get('format') if isinstance(meta, dict) else meta!r}")
    if not isinstance(meta.get("version"), int) or meta["version"] > MAP_VERSION:
        raise InputError(f"{jp}.version: expected an integer <= {MAP_VERSION}, got {shown(meta.get('version'))}")
    try:
        config = TSDFConfig(**meta["tsdf_config"])
        surface = SurfaceConfig(**meta["surface_config"])
        instances = {int(k): InstanceMeta(**v) for k, v in meta.get("instances", {}).items()}
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{jp}: bad tsdf_config / surface_config / instances ({exc})") from exc
    npz = folder / VOXELS_NPZ
    if not npz.is_file():
        raise InputError(f"{npz}: missing voxel arrays")
    try:
        arrays = read_npz(npz)
    except (ValueError, OSError) as exc:
        raise InputError(f"{npz}: unreadable ({exc})") from exc
    tsdf = InstanceTSDF.from_state(config, surface, arrays, where=str(npz))
    tsdf.frames_integrated = int(meta.get("frames_integrated", 0))
    tsdf.instance_meta = instances
    tsdf.source = meta.get("source", {})
    return tsdf
