"""Training examples from ground-truth objects: procgen object -> O-Voxel -> backbone features -> labels.

    obj = funart.procgen.generate_object("base_cabinet", seed)
    example = build_example(obj, extractor)       # extractor: funart.backbone.FeatureExtractor

Steps: the object's rest mesh (object frame) -> ``funart.ovoxel.mesh_to_ovoxel`` at
``resolution`` (its Canonicalization tau is fitted to the mesh) -> per-voxel GT labels by
``funart.ovoxel.transfer_labels`` -> features from the extractor (F0 row i = O-Voxel row i) ->
``instances_from_labels``: movable parts (revolute / continuous -> rotational, prismatic) and
every FIE become instances; kinematics are mapped into the canonical frame (origin tau(o),
prismatic limits x s, axes and revolute limits unchanged; continuous joints have no limits).
Fixed parts count as base. By the conventions (``funart.model.targets``) only movable parts are
rotational / prismatic queries: an FIE is a functional query even when it has its own joint (a
knob's turn is not a movable part), and void parts (wheels, casters) are no instance at all.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable

import numpy as np

from funart.errors import ModelError
from funart.geometry import Canonicalization, as_transform
from funart.model.adapters import tokens_from_features
from funart.model.config import FUNCTIONAL, PRISMATIC, ROTATIONAL, fine_label_index
from funart.model.targets import InstanceTargets
from funart.scene.objects import ArticulatedObject
from funart.train.data import TrainingExample

log = logging.getLogger(__name__)


def instances_from_labels(
    obj: ArticulatedObject,
    part_labels: np.ndarray,
    fie_labels: np.ndarray,
    canon: Canonicalization,
    T_frame_obj: np.ndarray | None = None,
) -> tuple[InstanceTargets, np.ndarray, np.ndarray]:
    """Instances and per-voxel instance ids from per-voxel GT labels.

    part_labels: (N,) int, 0 = base, i + 1 = obj.parts[i], -1 = background (funart.ovoxel.VoxelLabels.part).
    fie_labels: (N,) int, index into obj.all_fies, -1 = none (VoxelLabels.fie).
    canon: tau of the O-Voxel (its metric frame -> canonical); T_frame_obj: object frame -> that
    metric frame (identity when the O-Voxel was built in the object frame).
    Returns (InstanceTargets, part_instance (N,), fie_instance (N,)).
    """
    T = as_transform(T_frame_obj)
    R, t = T[:3, :3], T[:3, 3]
    part_labels, fie_labels = np.asarray(part_labels), np.asarray(fie_labels)
    classes, labels, axes, origins, limits = [], [], [], [], []
    part_instance = np.full(len(part_labels), -1, dtype=np.int64)
    fie_instance = np.full(len(fie_labels), -1, dtype=np.int64)
    for i, part in enumerate(obj.parts):
        if part.kind == "fixed" or part.is_void:
            continue
        g = len(classes)
        part_instance[part_labels == i + 1] = g
        j = part.joint
        classes.append(ROTATIONAL if part.kind == "rotational" else PRISMATIC)
        labels.append(fine_label_index(False, part.label))
        axes.append(R @ j.axis_array)
        origins.append(canon.forward((R @ j.origin_array + t)[None])[0])
        if j.limits is None:
            limits.append((np.nan, np.nan))
        elif j.type == "prismatic":
            limits.append((j.lower * canon.scale, j.upper * canon.scale))
        else:
            limits.append((j.lower, j.upper))
    for k, (_, fie) in enumerate(obj.all_fies):
        g = len(classes)
        fie_instance[fie_labels == k] = g
        classes.append(FUNCTIONAL)
        labels.append(fine_label_index(True, fie.label))
        axes.append(np.zeros(3))
        origins.append(np.zeros(3))
        limits.append((np.nan, np.nan))
    inst = InstanceTargets(
        np.array(classes, dtype=np.int64),
        np.array(labels, dtype=np.int64),
        np.array(axes, dtype=np.float64).reshape(-1, 3),
        np.array(origins, dtype=np.float64).reshape(-1, 3),
        np.array(limits, dtype=np.float64).reshape(-1, 2),
    )
    return inst, part_instance, fie_instance


def build_example(
    obj: ArticulatedObject,
    extractor: Callable,
    resolution: int = 64,
    label_distance_voxels: float = 2.0,
    name: str | None = None,
) -> TrainingExample:
    """One TrainingExample from a ground-truth object (see the module docstring).

    extractor: O-Voxel -> BackboneFeatures (``funart.backbone.FeatureExtractor``).
    label_distance_voxels: voxels farther than this many voxel sizes from every annotated
    surface are background.
    """
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel, transfer_labels

    ov = mesh_to_ovoxel(obj.mesh_at(), config=MeshToOVoxelConfig(resolution=resolution))
    if len(ov) == 0:
        raise ModelError(f"build_example: object {obj.name} gives an empty O-Voxel at resolution {resolution}")
    labels = transfer_labels(ov, obj, label_distance_voxels * ov.voxel_size_m)
    feats = extractor(ov)
    if len(feats.f0) != len(ov):
        raise ModelError(f"build_example: the extractor returned {len(feats.f0)} F0 rows for {len(ov)} voxels (they must align)")
    tokens = tokens_from_features(feats, ov.canonical, meta={"object": obj.name, "resolution": resolution})
    inst, part_instance, fie_instance = instances_from_labels(obj, labels.part, labels.fie, ov.canonical)
    return TrainingExample(name or obj.name, tokens, part_instance, fie_instance, inst)


def build_examples(objects: Iterable[ArticulatedObject], extractor: Callable, **kwargs) -> list[TrainingExample]:
    out = []
    for obj in objects:
        out.append(build_example(obj, extractor, **kwargs))
        log.info("built example %s: %d voxels, %d instances", obj.name, out[-1].tokens.num_surface, out[-1].instances.num_instances)
    return out


def procgen_examples(n: int, seed: int, extractor: Callable, categories: tuple[str, ...] | None = None, **kwargs) -> list[TrainingExample]:
    """``n`` procedural objects (categories cycled, seeds from ``seed``) turned into examples."""
    from funart.procgen import CATEGORIES, generate_object

    cats = categories or CATEGORIES
    rng = np.random.default_rng(seed)
    objs = [generate_object(cats[i % len(cats)], rng, name=f"{cats[i % len(cats)]}_{i}") for i in range(n)]
    return build_examples(objs, extractor, **kwargs)
