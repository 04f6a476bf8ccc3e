"""TrainingExamples on disk: one deterministic .npz per example (building them is the slow part).

Keys: f0, f0_pos, z, z_pos, [voxel_pos], [canon_centre, canon_scale], part_instance,
fie_instance, classes, labels, axis, origin, limits, name (uint8 UTF-8), format_version.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from funart.errors import InputError
from funart.fsio import read_npz, write_npz
from funart.geometry import Canonicalization
from funart.model.targets import InstanceTargets
from funart.model.tokens import ObjectTokens
from funart.train.data import TrainingExample

FORMAT_VERSION = 1
_INSTANCE_KEYS = ("classes", "labels", "axis", "origin", "limits")


def example_arrays(ex: TrainingExample) -> dict[str, np.ndarray]:
    t = ex.tokens
    arrays = {
        "format_version": np.array(FORMAT_VERSION),
        "name": np.frombuffer(ex.name.encode(), dtype=np.uint8),
        "f0": t.f0, "f0_pos": t.f0_pos, "z": t.z, "z_pos": t.z_pos,
        "part_instance": ex.part_instance, "fie_instance": ex.fie_instance,
        **{k: getattr(ex.instances, k) for k in _INSTANCE_KEYS},
    }
    if t.voxel_pos is not None:
        arrays["voxel_pos"] = t.voxel_pos
    if t.canon is not None:
        arrays["canon_centre"] = t.canon.centre
        arrays["canon_scale"] = np.array(t.canon.scale)
    return arrays


def write_example(path: str | Path, ex: TrainingExample) -> None:
    write_npz(path, example_arrays(ex))


def read_example(path: str | Path) -> TrainingExample:
    try:
        a = read_npz(path)
    except Exception as exc:  # zipfile / numpy errors on damaged files
        raise InputError(f"{path}: not a readable training example: {exc}") from None
    version = int(np.asarray(a.get("format_version", -1)).reshape(-1)[0])  # fsio stores scalars as (1,)
    if version != FORMAT_VERSION:
        raise InputError(f"{path}: training example format {version}, expected {FORMAT_VERSION}")
    try:
        scale = float(np.asarray(a["canon_scale"]).reshape(-1)[0]) if "canon_scale" in a else None
        canon = Canonicalization(a["canon_centre"], scale) if scale is not None else None
        tokens = ObjectTokens(a["f0"], a["f0_pos"], a["z"], a["z_pos"], a.get("voxel_pos"), canon)
        inst = InstanceTargets(*(a[k] for k in _INSTANCE_KEYS))
        return TrainingExample(bytes(a["name"]).decode(), tokens, a["part_instance"], a["fie_instance"], inst)
    except KeyError as exc:
        raise InputError(f"{path}: training example lacks array {exc}") from None


def write_examples(folder: str | Path, examples: list[TrainingExample]) -> list[Path]:
    folder = Path(folder)
    paths = [folder / f"{i:05d}_{ex.name}.npz" for i, ex in enumerate(examples)]
    for p, ex in zip(paths, examples):
        write_example(p, ex)
    return paths


def read_examples(folder: str | Path) -> list[TrainingExample]:
    paths = sorted(Path(folder).glob("*.npz"))
    if not paths:
        raise InputError(f"{folder}: no training examples (*.npz)")
    return [read_example(p) for p in paths]
