"""Object- and scene-level prediction: geometry -> O-Voxel -> backbone features -> parts.

Two inputs:
- a scene graph whose objects carry meshes (procedural / imported / reconstructed objects):
  each object's rest mesh (object frame) -> ``funart.ovoxel.mesh_to_ovoxel`` -> features ->
  ``PartPredictor``; the prediction keeps the object's name, category and ``T_world_obj``;
- a scene map (``funart.mapping``, MAP/map.json): every extracted instance -> the direct
  ``funart.ovoxel.tsdf_to_ovoxel`` (canonical frame fitted in the WORLD frame) -> features ->
  parts. The predicted object's frame is world-aligned with its origin at the centre of the
  instance's footprint on its lowest point (no yaw is estimated), so
  T_world_obj = translation(t) and the O-Voxel's tau is re-expressed in that frame.

With ``merge`` (what ``funart predict`` and ``funart run`` pass unless told ``--decoder-only``)
the geometric rules run on the same O-Voxel and their parts are merged with the decoder's
(``funart.model.ensemble``).

Predicted masks index the rows of the object's O-Voxel, which is returned with the prediction
(its tau re-expressed in the object frame, so its cells lie where the object's parts are) so that
callers can store it (``funart.prediction_folder``: ``ovoxels/<object>.npz`` next to the scene
graph, read back by ``funart check`` / ``funart export`` for the geometry of mask-only parts).
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from funart.errors import FunArtError, SceneFormatError
from funart.geometry import Canonicalization, make_transform
from funart.model.adapters import tokens_from_features
from funart.model.ensemble import MergeConfig, merge_predictions
from funart.model.assemble import empty_object
from funart.model.inference import PartPredictor
from funart.model.labelling import LabelFrame
from funart.scene import ArticulatedObject, SceneGraph

log = logging.getLogger(__name__)


@dataclass
class ObjectPrediction:
    """A predicted object and the O-Voxel its masks index, tau in the object frame (None when
    nothing could be voxelised)."""

    obj: ArticulatedObject
    ovoxel: object | None


def predict_ovoxel(
    predictor: PartPredictor, extractor, ovoxel, name: str, category: str,
    T_world_obj: np.ndarray | None = None, canon_obj: Canonicalization | None = None, frames: list[LabelFrame] | None = None,
    merge: MergeConfig | None = None, surface: str = "auto",
) -> ObjectPrediction:
    """Predict from one O-Voxel. canon_obj: object frame -> canonical (default: the O-Voxel's own tau).

    merge: also run the geometric rules on the same O-Voxel and merge their parts with the
    decoder's (``funart.model.ensemble``); surface: the rules' ``GeometricConfig.surface``
    ("mesh" for GT-mesh O-Voxels, "fused" for the TSDF route, "auto" to detect)."""
    in_object_frame = ovoxel if canon_obj is None else dataclasses.replace(ovoxel, canonical=canon_obj)
    if len(ovoxel) < predictor.config.min_voxels:
        return ObjectPrediction(empty_object(name, category, f"too few voxels: {len(ovoxel)} < {predictor.config.min_voxels}", T_world_obj), in_object_frame)
    feats = extractor(ovoxel)
    tokens = tokens_from_features(feats, canon_obj or ovoxel.canonical)
    obj = predictor.predict(tokens, name, category, T_world_obj, frames)
    if merge is not None:
        obj = merge_predictions(obj, _geometric_prediction(in_object_frame, name, category, T_world_obj, surface), merge,
                                predictor.config.min_score)
    if obj.extras.get("prediction", {}).get("status") == "ok":
        obj.extras["prediction"]["voxel_size_m"] = float(ovoxel.voxel_size_m)  # the resolution of the masks' geometry
    return ObjectPrediction(obj, in_object_frame)


def _geometric_prediction(ovoxel_obj, name: str, category: str, T_world_obj, surface: str) -> ArticulatedObject:
    """The rules' prediction on the O-Voxel with tau in the object frame, so their joints and
    masks are in the decoder's object frame."""
    from funart.model.rules import GeometricConfig, predict_geometric

    return predict_geometric(ovoxel_obj, name, category, T_world_obj, config=GeometricConfig(surface=surface))


def predict_object(predictor: PartPredictor, extractor, obj: ArticulatedObject, resolution: int, merge: MergeConfig | None = None) -> ObjectPrediction:
    """Predict the parts of an object that has meshes (its geometry at rest, object frame)."""
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel

    try:
        mesh = obj.mesh_at()
    except SceneFormatError as exc:
        return ObjectPrediction(empty_object(obj.name, obj.category, f"no geometry: {exc}", obj.T_world_obj), None)
    try:
        ov = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=resolution))
    except (FunArtError, ValueError) as exc:  # degenerate meshes (zero extent) end here
        return ObjectPrediction(empty_object(obj.name, obj.category, f"cannot voxelise: {exc}", obj.T_world_obj), None)
    return predict_ovoxel(predictor, extractor, ov, obj.name, obj.category, obj.T_world_obj, merge=merge, surface="mesh")


def predict_scene(predictor: PartPredictor, extractor, scene: SceneGraph, resolution: int,
                  merge: MergeConfig | None = None) -> tuple[SceneGraph, list[ObjectPrediction]]:
    """Predict every object of a scene graph; the result keeps the scene's name and room."""
    preds = [predict_object(predictor, extractor, obj, resolution, merge) for obj in scene.objects]
    out = SceneGraph(scene.name, [p.obj for p in preds], room=scene.room,
                     source={"predicted_from": "scene_graph", "input_scene": scene.name, "preset": predictor.cfg.name})
    return out, preds


def world_aligned_frame(points_world: np.ndarray) -> np.ndarray:
    """(4, 4) T_world_obj: world-aligned, origin at the footprint centre at the lowest point."""
    lo, hi = points_world.min(0), points_world.max(0)
    return make_transform(translation=np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]]))


def predict_map(predictor: PartPredictor, extractor, map_dir, resolution: int, name: str = "scene",
                merge: MergeConfig | None = None) -> tuple[SceneGraph, list[ObjectPrediction]]:
    """Predict every instance of a scene map (see the module docstring)."""
    from funart.mapping import extract_objects, load_map
    from funart.ovoxel import TSDFToOVoxelConfig, tsdf_to_ovoxel

    tsdf = load_map(map_dir)
    preds = []
    for inst in extract_objects(tsdf):
        obj_name = f"object{inst.instance_id}"
        T_world_obj = world_aligned_frame(inst.points_world)
        try:
            ov = tsdf_to_ovoxel(tsdf, inst.points_world, config=TSDFToOVoxelConfig(resolution=resolution))
        except FunArtError as exc:
            preds.append(ObjectPrediction(empty_object(obj_name, "object", f"cannot voxelise: {exc}", T_world_obj), None))
            continue
        pred = predict_ovoxel(predictor, extractor, ov, obj_name, "object", T_world_obj, ov.canonical.in_frame(T_world_obj), merge=merge, surface="fused")
        pred.obj.source = {"map_instance": inst.instance_id, "gt_name": inst.gt_name}
        preds.append(pred)
    out = SceneGraph(name, [p.obj for p in preds], source={"predicted_from": "scene_map", "preset": predictor.cfg.name})
    return out, preds
