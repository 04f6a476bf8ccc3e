"""The folder ``funart predict`` writes: a scene graph plus each object's O-Voxel.

A predicted part is often only a mask over its object's O-Voxel cells (no mesh). The O-Voxel is
stored as ``ovoxels/<object>.npz`` (tau in the object frame) and named by the object's
``extras["prediction"]["ovoxel"]``, so that ``funart check`` and ``funart export`` can build the
parts' collision and visual geometry from it later. Light imports only (no torch).
"""

from __future__ import annotations

from pathlib import Path, PurePosixPath

from funart.errors import SceneFormatError, shown
from funart.scene import SceneGraph


def write_prediction(out, graph: SceneGraph, preds) -> None:
    """Write ``graph`` to the folder ``out`` (atomically) with each prediction's O-Voxel in
    ``ovoxels/<object>.npz``, recorded as ``extras["prediction"]["ovoxel"]``.

    preds: objects with ``.obj`` (a node of ``graph``) and ``.ovoxel`` (None: nothing stored),
    e.g. ``funart.pipeline.ObjectPrediction``."""
    from funart.fsio import atomic_output_dir
    from funart.ovoxel import write_ovoxel
    from funart.scene import write_scene

    with atomic_output_dir(out) as tmp:
        for p in preds:
            if p.ovoxel is not None:
                rel = f"ovoxels/{p.obj.name}.npz"
                write_ovoxel(tmp / rel, p.ovoxel)
                p.obj.extras.setdefault("prediction", {}).update({"ovoxel": rel, "ovoxel_frame": "object"})
        write_scene(graph, tmp)


def read_prediction_ovoxels(scene_dir, scene: SceneGraph) -> dict:
    """Object name -> its stored O-Voxel (object frame) for the objects ``write_prediction``
    stored one for; {} for a scene without predictions (e.g. ground truth)."""
    from funart.ovoxel import read_ovoxel

    out = {}
    for obj in scene.objects:
        info = obj.extras.get("prediction", {})
        where = f"{Path(scene_dir) / 'scene_graph.json'}: object {obj.name!r}: extras.prediction"
        if not isinstance(info, dict):
            raise SceneFormatError(f"{where}: expected an object, got {type(info).__name__}")
        rel = info.get("ovoxel")
        if rel is None:
            continue
        if not isinstance(rel, str) or PurePosixPath(rel).is_absolute() or ".." in PurePosixPath(rel).parts:
            raise SceneFormatError(f"{where}.ovoxel = {rel!r}, expected a path inside the scene folder such as 'ovoxels/{obj.name}.npz'")
        if info.get("ovoxel_frame") != "object":  # folders of older versions stored scene-map O-Voxels in the world frame
            raise SceneFormatError(f"{where}.ovoxel_frame = {shown(info.get('ovoxel_frame'))}, expected \"object\" "
                                   "(written by an older funart predict, whose O-Voxels may be in the world frame: rerun funart predict)")
        path = Path(scene_dir) / rel
        if not path.is_file():
            raise SceneFormatError(f"{path}: the O-Voxel of predicted object {obj.name!r} is missing (its masks index it; copy the whole folder funart predict wrote)")
        out[obj.name] = read_ovoxel(path)
    return out


def prediction_voxels(scene_dir, scene: SceneGraph) -> dict:
    """Object name -> ``funart.export.voxels.ObjectVoxels`` of its stored O-Voxel: the
    ``voxels`` argument of ``funart.export.collision.decompose_scene``."""
    from funart.export.voxels import ObjectVoxels

    return {name: ObjectVoxels.from_ovoxel(ov) for name, ov in read_prediction_ovoxels(scene_dir, scene).items()}
