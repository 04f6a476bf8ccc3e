"""Objects, scenes, scene maps and map instances -> predicted objects: the only way in.

Every caller (``funart run``, ``funart predict``, the accuracy benchmark, the fusion fit, the
training evaluation) goes through these functions with a ``funart.pipeline.methods`` method:

- ``predict_ovoxel``: one O-Voxel whose tau is in the object frame -> one ``ObjectPrediction``;
- ``predict_object`` / ``predict_scene``: objects with meshes (procedural / imported /
  reconstructed): each rest mesh (object frame) -> ``mesh_to_ovoxel`` -> the method;
- ``predict_instances``: map instances and their TSDF-route O-Voxels (tau fitted in the WORLD
  frame) -> objects whose frame is world-aligned with its origin at the centre of the instance's
  footprint on its lowest point (no yaw is estimated), so T_world_obj = translation(t) and the
  O-Voxel's tau is re-expressed in that frame once, here;
- ``predict_map``: a scene map folder (MAP/map.json) -> every instance through ``predict_instances``.

Predicted masks index the rows of the object's O-Voxel, which is returned with the prediction
(tau in the object frame) so callers can store it (``funart.prediction_folder``) or build the
mask-only parts' collision geometry from it (``ObjectVoxels.from_ovoxel``).
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from funart.errors import FunArtError, SceneFormatError
from funart.geometry import make_transform
from funart.scene import ArticulatedObject, SceneGraph

log = logging.getLogger(__name__)


@dataclass
class ObjectPrediction:
    """A predicted object and the O-Voxel its masks index, tau in the object frame (None when
    nothing could be voxelised); ``instance``: the map instance it was predicted from, if any."""

    obj: ArticulatedObject
    ovoxel: object | None
    instance: object | None = None


def _empty(name: str, category: str, reason: str, T_world_obj) -> ArticulatedObject:
    from funart.model.assemble import empty_object

    return empty_object(name, category, reason, T_world_obj)


def predict_ovoxel(method, ovoxel, name: str, category: str, T_world_obj: np.ndarray | None = None, surface: str = "auto",
                   gt=None) -> ObjectPrediction:
    """Predict one object from its O-Voxel (tau in the object frame)."""
    return ObjectPrediction(method.predict(ovoxel, name, category, T_world_obj, surface, gt), ovoxel)


def predict_object(method, obj: ArticulatedObject, resolution: int) -> ObjectPrediction:
    """Predict the parts of an object that has meshes (its geometry at rest, object frame)."""
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel

    try:
        mesh = obj.mesh_at()
    except SceneFormatError as exc:
        return ObjectPrediction(_empty(obj.name, obj.category, f"no geometry: {exc}", obj.T_world_obj), None)
    try:
        ov = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=resolution))
    except (FunArtError, ValueError) as exc:  # degenerate meshes (zero extent) end here
        return ObjectPrediction(_empty(obj.name, obj.category, f"cannot voxelise: {exc}", obj.T_world_obj), None)
    return predict_ovoxel(method, ov, obj.name, obj.category, obj.T_world_obj, surface="mesh")


def predict_scene(method, scene: SceneGraph, resolution: int, progress: bool = False) -> tuple[SceneGraph, list[ObjectPrediction]]:
    """Predict every object of a scene graph; the result keeps the scene's name and room.
    progress: a bar with one step per object (on a terminal only, ``funart.progress``)."""
    from funart.progress import progress_bar

    preds = []
    with progress_bar(len(scene.objects), f"predict {scene.name}", enabled=progress) as advance:
        for obj in scene.objects:
            preds.append(predict_object(method, obj, resolution))
            advance(obj.name)
    out = SceneGraph(scene.name, [p.obj for p in preds], room=scene.room,
                     source={"predicted_from": "scene_graph", "input_scene": scene.name, **_preset(method)})
    return out, preds


def world_aligned_frame(points_world: np.ndarray) -> np.ndarray:
    """(4, 4) T_world_obj: world-aligned, origin at the footprint centre at the lowest point."""
    lo, hi = points_world.min(0), points_world.max(0)
    return make_transform(translation=np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]))


def predict_instances(method, instances: Sequence, ovoxels: Sequence, names: Sequence[str] | None = None, gt: Sequence | None = None,
                      errors: list[str] | None = None, progress: bool = False) -> list[ObjectPrediction]:
    """Predict every map instance from its TSDF-route O-Voxel (tau in the world frame).

    names: the predicted objects' names (default ``obj<i>``); gt: per instance what the method
    may read as ground truth (oracles only); errors: when a list, a ``FunArtError`` on one
    instance is recorded there and that object predicted empty, else it is raised. progress: a
    bar with one step per instance (on a terminal only, ``funart.progress``).
    Returns one ``ObjectPrediction`` per instance (its O-Voxel re-expressed in the object frame).
    """
    from funart.progress import progress_bar

    with progress_bar(len(instances), "predict", enabled=progress) as advance:
        return [_predict_instance(method, inst, ov, names[i] if names is not None else f"obj{i}", None if gt is None else gt[i], errors, advance)
                for i, (inst, ov) in enumerate(zip(instances, ovoxels))]


def _predict_instance(method, inst, ov, name: str, gt, errors: list[str] | None, advance) -> ObjectPrediction:
    """One map instance of ``predict_instances``."""
    T_world_obj = world_aligned_frame(inst.points_world)
    ov_obj = dataclasses.replace(ov, canonical=ov.canonical.in_frame(T_world_obj))
    try:
        obj = method.predict(ov_obj, name, "object", T_world_obj, "fused", gt)
    except FunArtError as exc:
        if errors is None:
            raise
        errors.append(f"{name}: {method.name}: {exc}")
        obj = _empty(name, "object", f"{method.name} failed: {exc}", T_world_obj)
    advance(name)
    return ObjectPrediction(obj, ov_obj, inst)


def predict_map(method, map_dir, resolution: int, name: str = "scene", progress: bool = False) -> tuple[SceneGraph, list[ObjectPrediction]]:
    """Predict every instance of a scene map folder (instances that cannot be voxelised are
    predicted empty, saying why); progress: a bar with one step per predicted instance."""
    from funart.mapping import extract_objects, load_map
    from funart.ovoxel import TSDFToOVoxelConfig, tsdf_to_ovoxel

    tsdf = load_map(map_dir)
    preds: list[ObjectPrediction | None] = []
    kept, ovoxels = [], []
    for inst in extract_objects(tsdf):
        try:
            ovoxels.append(tsdf_to_ovoxel(tsdf, inst.points_world, config=TSDFToOVoxelConfig(resolution=resolution)))
        except FunArtError as exc:
            empty = _empty(f"object{inst.instance_id}", "object", f"cannot voxelise: {exc}", world_aligned_frame(inst.points_world))
            preds.append(ObjectPrediction(empty, None, inst))
            continue
        kept.append(inst)
        preds.append(None)
    done = iter(predict_instances(method, kept, ovoxels, names=[f"object{i.instance_id}" for i in kept], progress=progress))
    preds = [p if p is not None else next(done) for p in preds]
    for p in preds:
        if p.ovoxel is not None:
            p.obj.source = {"map_instance": p.instance.instance_id, "gt_name": p.instance.gt_name}
    out = SceneGraph(name, [p.obj for p in preds], source={"predicted_from": "scene_map", **_preset(method)})
    return out, preds


def _preset(method) -> dict:
    predictor = getattr(method, "predictor", None)
    return {"preset": predictor.cfg.name} if predictor is not None else {"method": method.name}
