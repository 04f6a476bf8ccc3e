"""Check a scene: sweep every joint, run the plausibility checks, score, and write results back.

``check_scene(scene, collision, voxels=...)`` builds the sweep engine (``build_world``): the
MuJoCo model through ``funart.export.mjcf`` (``build_mjspec``) for hull geometry, or the cell
world of ``funart.sim_check.cells`` when every object is made of O-Voxel cells (mask-only
predicted parts: ``voxels``), then judges each movable part's joint over its range (continuous
joints: a full turn, [-pi, pi]) with ``verdict.check_joint``, and each jointed FIE's joint (a
knob, button, rocker) the same way on the same engine (``fies``): its sweep, or why it was not
checked. ``write_back`` stores the results in the scene graph, on the parts and on the FIEs.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from funart.errors import SimCheckError, listed
from funart.scene import ArticulatedObject, Joint, SceneGraph, Scores
from funart.sim_check import checks
from funart.sim_check.confidence import FusionModel
from funart.sim_check.model import KIND_OBJECT, KIND_ROOM, Obstacle, SimModel
from funart.sim_check.sweep import JointSweep
from funart.sim_check.verdict import CheckConfig, check_joint, joint_interval

__all__ = ["CheckConfig", "ObjectReport", "SceneReport", "build_sim", "build_world", "check_joint", "check_object", "check_scene",
           "joint_interval", "model_interval", "uses_cells", "write_back"]

log = logging.getLogger(__name__)


@dataclass
class ObjectReport:
    """Sweeps of one object's joints plus its placement check."""

    name: str
    category: str
    joints: list[JointSweep] = field(default_factory=list)
    placement: dict[str, Any] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    """part name -> why its joint could not be checked (e.g. no collision geometry)"""
    fie_joints: list[JointSweep] = field(default_factory=list)
    """sweeps of the jointed FIEs' joints (``JointSweep.part`` = the FIE's name)"""
    fie_skipped: dict[str, str] = field(default_factory=dict)
    """jointed FIE name -> why its joint was not checked"""
    seconds: float = 0.0

    def to_dict(self) -> dict:
        return {
            "name": self.name, "category": self.category, "seconds": self.seconds, "placement": self.placement,
            "skipped": self.skipped, "joints": [j.to_dict() for j in self.joints],
            "fie_skipped": self.fie_skipped, "fie_joints": [j.to_dict() for j in self.fie_joints],
        }


@dataclass
class SceneReport:
    """The result of ``check_scene``: per-object reports, timings (s) and model statistics."""

    scene: str
    objects: list[ObjectReport] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    model: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    config: dict[str, Any] = field(default_factory=dict)

    @property
    def joints(self) -> list[JointSweep]:
        """The sweeps of the movable parts' joints."""
        return [j for o in self.objects for j in o.joints]

    @property
    def fie_joints(self) -> list[JointSweep]:
        """The sweeps of the jointed FIEs' joints."""
        return [j for o in self.objects for j in o.fie_joints]

    def joint(self, obj: str, part: str) -> JointSweep:
        for j in self.joints:
            if j.object == obj and j.part == part:
                return j
        raise KeyError(f"no sweep for {obj}/{part}. Available: {listed([f'{j.object}/{j.part}' for j in self.joints])}")

    def worst(self) -> JointSweep | None:
        js = [j for j in self.joints if j.confidence is not None]
        return min(js, key=lambda j: (j.confidence, -j.max_penetration_m)) if js else None

    def to_dict(self) -> dict:
        return {
            "schema": "funart.sim_check.report", "version": 1, "scene": self.scene,
            "timings": self.timings, "model": self.model, "warnings": self.warnings, "config": self.config,
            "objects": [o.to_dict() for o in self.objects],
        }


# ------------------------------------------------------------------------------------------------
# objects and scenes
# ------------------------------------------------------------------------------------------------
def check_placement(sim: SimModel, obj: str, tol_m: float = 0.002) -> dict[str, Any]:
    """Static overlaps of an object's base with the room and other objects at rest.

    Static-static pairs are never checked by mj_collision, so this uses mj_geomDistance on
    geom pairs whose boxes come within the probe. Returns {"flags": [...], "min_room_distance_m",
    "overlaps": {other object: depth m}}.
    """
    sim.reset()
    base = sim.body_id(f"{obj}__base")
    own = sim.body_geoms([base])
    out: dict[str, Any] = {"flags": [], "min_room_distance_m": None, "overlaps": {}}
    if len(own) == 0:
        return out
    oi = sim.objects.index(obj)
    boxes = sim.rest_boxes()
    own_box = checks.aabb(np.concatenate([boxes[int(g)] for g in own]))
    margin = sim.probe_m

    def near(g: int) -> bool:
        b = boxes[g]
        return bool(np.all(b[0] <= own_box[1] + margin) and np.all(b[1] >= own_box[0] - margin))

    room = [g for g in map(int, sim.collision_geoms) if sim.geom_kind[g] == KIND_ROOM and near(g)]
    if room:
        d = sim.min_distance(own, room, margin)[0]
        out["min_room_distance_m"] = d if math.isfinite(d) else None
        if d < -tol_m:
            out["flags"].append("base_penetrates_room")
    others = [g for g in map(int, sim.collision_geoms) if sim.geom_kind[g] == KIND_OBJECT and sim.geom_object[g] not in (-1, oi)
              and sim.body_names[int(sim.model.geom_bodyid[g])].endswith("__base") and near(g)]
    for g in others:
        for ga in own:
            d = sim.geom_distance(int(ga), g, margin)
            if d < -tol_m:
                name = sim.objects[int(sim.geom_object[g])]
                out["overlaps"][name] = min(out["overlaps"].get(name, 0.0), d)
    if out["overlaps"]:
        out["flags"].append("base_overlaps_object")
    return out


def check_object(world, obj: ArticulatedObject, config: CheckConfig = CheckConfig(), on_joint: Callable[[str], None] | None = None) -> ObjectReport:
    """Judge every movable joint of ``obj`` and every jointed FIE's joint (``world``: a SimModel
    or a CellWorld)."""
    from funart.sim_check.cells import CellWorld
    from funart.sim_check.plausibility import PartGeometry
    from funart.sim_check.priors import load_prior

    t0 = time.perf_counter()
    report = ObjectReport(obj.name, obj.category)
    cells = world.objects.get(obj.name) if isinstance(world, CellWorld) else None
    points: dict = {}  # each body's points, shared by the object's parts
    prior = load_prior()
    for part in obj.parts:
        if part.joint.type == "fixed":
            continue
        try:
            geometry = PartGeometry.of(obj, part.name, cells, points)
            sweep = check_joint(world, obj, part, config, geometry=geometry, prior=prior)
        except SimCheckError as exc:  # one unusable joint must not sink the scene's check
            log.warning("%s/%s: not checked: %s", obj.name, part.name, exc)
            report.skipped[part.name] = str(exc)
            sweep = None
        if sweep is not None:
            report.joints.append(sweep)
        if on_joint is not None:
            on_joint(f"{obj.name}/{part.name}")
    if obj.jointed_fies:
        check_fies(world, obj, report, config, prior, on_joint)
    if isinstance(world, SimModel):
        report.placement = check_placement(world, obj.name, config.sweep.penetration_tol_m)
    report.seconds = time.perf_counter() - t0
    return report


def check_fies(world, obj: ArticulatedObject, report: ObjectReport, config: CheckConfig, prior, on_joint: Callable[[str], None] | None = None) -> None:
    """Sweep each jointed FIE of ``obj`` against its owner and neighbours into ``report``
    (``fie_joints``; ``fie_skipped`` with the reason where it cannot be swept soundly: no body of
    its own in the engine, or a travel below ``config.min_travel_m``, which hulls and cells do
    not resolve, so a button's press is not checked rather than flagged). On MuJoCo the owner's
    hulls touching the element at rest are no obstacle (``fies.owner_wrap_geoms``)."""
    from funart.sim_check.cells import CellWorld
    from funart.sim_check.fies import FIE_SKIPPED_FLAGS, fie_cell_object, fie_view, owner_wrap_geoms
    from funart.sim_check.parts import MujocoPart
    from funart.sim_check.plausibility import PartGeometry

    cells = None
    if isinstance(world, CellWorld):
        view = fie_view(obj, "cells")
        if view.parts:
            cells = fie_cell_object(world.objects[obj.name], view)
            world = CellWorld(world.scene, {**world.objects, obj.name: cells}, world.config)
    else:
        view = fie_view(obj, "mujoco", lambda fie: f"{obj.name}__{fie}" in world.joint_names)
    report.fie_skipped.update(view.skipped)
    points: dict = {}
    for name in view.parts:
        part = view.obj.part(name)
        try:
            geometry = PartGeometry.of(view.obj, name, cells, points)
            engine = None
            if isinstance(world, SimModel):
                engine = MujocoPart(world, view.obj, part, config.sweep, owner_wrap_geoms(world, obj.name, name, config.sweep.rest_touch_m))
            sweep = check_joint(world, view.obj, part, config, geometry=geometry, prior=prior, skip_flags=FIE_SKIPPED_FLAGS, view=engine)
            if sweep is not None and engine is not None:
                sweep.notes["owner_hulls_ignored"] = len(engine.ignore_geoms)
        except SimCheckError as exc:
            log.warning("%s/%s: FIE joint not checked: %s", obj.name, name, exc)
            report.fie_skipped[name] = str(exc)
            sweep = None
        if sweep is not None and "small_motion" in sweep.flags:
            travel = 1000 * sweep.notes["travel_m"]
            report.fie_skipped[name] = (f"its farthest point travels {travel:.1f} mm over the range, below the {1000 * config.min_travel_m:g} mm "
                                        "that the sweep's hulls / cells resolve: not checked")
        elif sweep is not None:
            report.fie_joints.append(sweep)
        if on_joint is not None:
            on_joint(f"{obj.name}/{name}")


def build_sim(scene: SceneGraph, collision, config: CheckConfig = CheckConfig(), obstacles: tuple[Obstacle, ...] = ()) -> tuple[SimModel, dict[str, float]]:
    """Build the MjSpec through funart.export and compile it for sweeps; returns (sim, timings)."""
    from funart.export.mjcf import build_mjspec

    t0 = time.perf_counter()
    spec = build_mjspec(scene, collision, include_room=config.include_room)
    t1 = time.perf_counter()
    sim = SimModel(spec, config.sweep.probe_m, obstacles)
    sim.set_rest_overlaps(collision)
    t2 = time.perf_counter()
    return sim, {"build_spec_s": t1 - t0, "compile_s": t2 - t1}


def build_world(scene: SceneGraph, collision=None, config: CheckConfig = CheckConfig(), obstacles: tuple[Obstacle, ...] = (),
                voxels=None, unknown=None) -> tuple[object, dict[str, float]]:
    """The sweep engine for ``scene`` and its build timings (s): a ``CellWorld`` of the O-Voxel
    cells (``voxels``: object name -> ``ObjectVoxels``; ``unknown``: object name -> its
    unobserved-space grid) when ``config.engine`` is "cells", or "auto" and every object is made
    of mask-only bodies with cells given and there are no obstacles; else the MuJoCo model."""
    from funart.sim_check.cells import CellWorld

    t0 = time.perf_counter()
    if uses_cells(scene, voxels, config, obstacles):
        if obstacles:
            raise SimCheckError("cell sweeps do not take obstacles; use engine 'mujoco' for plan checks with obstacles")
        world = CellWorld.build(scene, voxels or {}, config.cells, unknown)
        return world, {"build_cells_s": time.perf_counter() - t0}
    if collision is None:
        raise SimCheckError("check_scene: the MuJoCo engine needs the scene's collision hulls (SceneCollision)")
    return build_sim(scene, collision, config, obstacles)


def uses_cells(scene: SceneGraph, voxels, config: CheckConfig = CheckConfig(), obstacles: tuple[Obstacle, ...] = ()) -> bool:
    """Whether ``build_world`` sweeps ``scene`` on cells: ``config.engine`` "cells", or "auto"
    with the cells of every object given, every body mask-only and no obstacles."""
    if config.engine != "auto":
        return config.engine == "cells"
    return bool(voxels) and not obstacles and all(_cell_only(o, voxels) for o in scene.objects)


def _cell_only(obj: ArticulatedObject, voxels) -> bool:
    return obj.name in voxels and obj.base_mesh is None and all(p.mesh is None for p in obj.parts)


def check_scene(
    scene: SceneGraph,
    collision=None,
    config: CheckConfig = CheckConfig(),
    sim=None,
    progress: bool = False,
    voxels=None,
    unknown=None,
) -> SceneReport:
    """Sweep and check every movable joint of ``scene``.

    collision: the ``funart.export.collision.SceneCollision`` of the scene (hulls per body);
    voxels: object name -> ``ObjectVoxels`` of objects whose bodies are O-Voxel masks (swept on
    their cells, ``build_world``); or pass a prepared ``sim`` (a SimModel following the export
    naming contract, or a CellWorld).
    """
    from funart.progress import progress_bar
    from funart.sim_check.cells import CellWorld

    timings: dict[str, float] = {}
    if sim is None:
        if collision is None and not voxels:
            raise SimCheckError("check_scene: give the scene's collision hulls (SceneCollision), its O-Voxel cells or a SimModel")
        sim, timings = build_world(scene, collision, config, voxels=voxels, unknown=unknown)
    missing = [o.name for o in scene.objects if o.name not in sim.objects]
    if missing:
        raise SimCheckError(f"check_scene: objects {listed(missing)} are not in the {'MuJoCo' if isinstance(sim, SimModel) else 'cell'} model; model objects: {listed(sorted(sim.objects))}")
    report = SceneReport(scene.name, timings=timings)
    if isinstance(sim, CellWorld):
        report.model = {"engine": "cells", "cells": int(sum(len(o.centres) for o in sim.objects.values()))}
    else:
        report.model = {"engine": "mujoco", "ngeom": int(sim.model.ngeom), "nbody": int(sim.model.nbody), "njnt": int(sim.model.njnt),
                        "collision_geoms": int(len(sim.collision_geoms))}
    if collision is not None and hasattr(collision, "warnings"):
        report.warnings.extend(collision.warnings)
    n_joints = sum(1 for o in scene.objects for p in o.parts if p.joint.type != "fixed") + sum(len(o.jointed_fies) for o in scene.objects)
    t0 = time.perf_counter()
    with progress_bar(n_joints, "sweeps", enabled=progress) as advance:
        for obj in scene.objects:
            report.objects.append(check_object(sim, obj, config, advance))
    report.timings["sweep_s"] = time.perf_counter() - t0
    report.config = _config_dict(config)
    return report


def _config_dict(config: CheckConfig) -> dict:
    from dataclasses import asdict

    d = asdict(config)
    d["confidence"]["flag_weights"] = dict(config.confidence.flag_weights)
    return d


# ------------------------------------------------------------------------------------------------
# write-back
# ------------------------------------------------------------------------------------------------
def write_back(
    scene: SceneGraph,
    report: SceneReport,
    fusion: FusionModel | None = None,
    clip_ranges: bool = False,
    score_ground_truth: bool = False,
) -> list[str]:
    """Store the check in ``scene`` in place; returns what was changed (one line per change).

    Predicted parts (with scores): ``scores.simulation`` = confidence, ``scores.fused`` =
    ``fusion.fuse(predictor, simulation)``, direction-resolved joints rewritten; with
    ``clip_ranges`` the joint limits and ``free_range`` become the collision-free interval (the
    original limits are kept in ``extras["sim_check"]["original_limits"]``). Ground-truth parts
    get only ``extras["sim_check"]`` unless ``score_ground_truth``. Every part gets
    ``extras["sim_check"]`` = {confidence, flags, free_range, first contacts, direction}; so does
    every swept jointed FIE, and one that was not checked gets ``{"not_checked": reason}``.
    """
    from funart.sim_check.confidence import load_fusion

    fusion = fusion or load_fusion()
    changes: list[str] = []
    for js in report.joints:
        obj = scene.object(js.object)
        part = obj.part(js.part)
        where = f"{js.object}/{js.part}"
        predicted = part.scores is not None
        direction = js.notes.get("direction")
        if direction is not None and predicted and direction.get("changed"):
            part.joint = Joint(part.joint.type, tuple(direction["axis"]), part.joint.origin, direction["lower"], direction["upper"], part.joint.parent)
            changes.append(f"{where}: direction resolved (axis {direction['axis']}, range [0, {direction['upper']:.4g}])")
        record = _sweep_record(js)
        if direction is not None:
            record["direction"] = direction
        if predicted or score_ground_truth:
            old = part.scores or Scores()
            fused = fusion.fuse(old.predictor, js.confidence)
            part.scores = Scores(predictor=old.predictor, simulation=js.confidence, fused=fused, class_probs=dict(old.class_probs))
            changes.append(f"{where}: scores.simulation={js.confidence:.3f} fused={fused:.3f}")
        if clip_ranges and predicted and part.joint.type in ("revolute", "prismatic"):
            lo, hi = js.free_range
            jl, ju = part.joint.limits  # type: ignore[misc]
            lo, hi = max(lo, jl), min(hi, ju)
            if (lo, hi) != (jl, ju):
                record["original_limits"] = [jl, ju]
                part.joint = part.joint.with_limits(lo, hi)
                changes.append(f"{where}: range clipped [{jl:.4g}, {ju:.4g}] -> [{lo:.4g}, {hi:.4g}]")
            part.free_range = (lo, hi)
        elif clip_ranges and predicted and part.joint.type == "continuous" and js.free_fraction < 1.0:
            part.free_range = js.free_range
            changes.append(f"{where}: free_range {js.free_range}")
        part.extras = {**part.extras, "sim_check": record}
    changes += _write_back_fies(scene, report, fusion, score_ground_truth)
    return changes


def _sweep_record(js: JointSweep) -> dict[str, Any]:
    """What ``write_back`` stores of one sweep in ``extras["sim_check"]``."""
    return {
        "confidence": js.confidence, "flags": list(js.flags), "free_range": list(js.free_range),
        "free_fraction": js.free_fraction, "max_penetration_m": js.max_penetration_m,
        "first_contact_upper": None if js.first_contact_upper is None else js.first_contact_upper.value,
        "first_contact_lower": None if js.first_contact_lower is None else js.first_contact_lower.value,
    }


def _write_back_fies(scene: SceneGraph, report: SceneReport, fusion: FusionModel, score_ground_truth: bool) -> list[str]:
    """Each jointed FIE's sweep in ``fie.extras["sim_check"]`` (scores as for parts; joints are
    judged as given, never rewritten), or ``{"not_checked": reason}``."""
    from funart.sim_check.fies import find_fie

    changes: list[str] = []
    for o in report.objects:
        obj = scene.object(o.name)
        for js in o.fie_joints:
            fie = find_fie(obj, js.part)
            if fie.scores is not None or score_ground_truth:
                old = fie.scores or Scores()
                fused = fusion.fuse(old.predictor, js.confidence)
                fie.scores = Scores(predictor=old.predictor, simulation=js.confidence, fused=fused, class_probs=dict(old.class_probs))
                changes.append(f"{o.name}/{js.part}: scores.simulation={js.confidence:.3f} fused={fused:.3f}")
            fie.extras = {**fie.extras, "sim_check": _sweep_record(js)}
        for name, reason in o.fie_skipped.items():
            fie = find_fie(obj, name)
            fie.extras = {**fie.extras, "sim_check": {"not_checked": reason}}
    return changes


def model_interval(sim: SimModel, scene: SceneGraph, js: JointSweep, interval: tuple[float, float] | None = None) -> tuple[float, float]:
    """``interval`` (default: the sweep's free range), in the sweep's joint units, as the MuJoCo
    joint's (q_model = +-q when the model's axis is the same / the opposite)."""
    obj = scene.object(js.object)
    part = obj.part(js.part)
    d = js.notes.get("direction")
    axis = np.asarray(d["axis"] if d is not None else part.joint.axis, dtype=np.float64)
    if d is not None and tuple(d["original"]["axis"]) != tuple(part.joint.axis):  # already written back
        axis = np.asarray(part.joint.axis, dtype=np.float64)
    lo, hi = interval if interval is not None else js.free_range
    return (lo, hi) if checks.scene_joint_sign(sim, obj, js.part, axis)[1] > 0 else (-hi, -lo)
