"""Check a scene: sweep every joint, run the plausibility checks, score, and write results back.

``check_scene(scene, collision)`` builds the MuJoCo model through ``funart.export.mjcf``
(``build_mjspec``), sweeps each movable part's joint over its range (continuous joints: a full
turn, [-pi, pi]), adds the flags of ``funart.sim_check.checks`` and the confidence of
``funart.sim_check.confidence``. ``write_back`` stores the results in the scene graph.

Direction of predicted joints (../shared/CONVENTIONS.md): the predictor's axis is sign-invariant
and its range only a span. With ``resolve_direction`` a predicted revolute/prismatic joint is
swept over [-span, span]; the side with the larger collision-free extent from rest is kept (ties
keep the predicted orientation) and the joint is rewritten as ``(+-axis, [0, span])`` so that
positive q opens; ``notes["direction"]`` records what was done. Ground truth is never changed.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from funart.errors import SimCheckError
from funart.scene import ArticulatedObject, Joint, Part, SceneGraph, Scores
from funart.sim_check import checks
from funart.sim_check.confidence import ConfidenceConfig, FusionModel, simulation_confidence
from funart.sim_check.model import KIND_OBJECT, KIND_ROOM, Obstacle, SimModel
from funart.sim_check.sweep import JointSweep, MirrorSweep, SweepConfig, sweep_joint

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CheckConfig:
    """Settings of a scene check (lengths m)."""

    sweep: SweepConfig = SweepConfig()
    confidence: ConfidenceConfig = ConfidenceConfig()
    detach_m: float = 0.01
    """a part farther than this from its parent at rest is 'detached'"""
    rest_penetration_m: float = 0.01
    """overlap at rest beyond this is 'penetrating_at_rest'"""
    axis_far_m: float = 0.05
    axis_far_rel: float = 0.1
    """a revolute axis farther than max(axis_far_m, axis_far_rel * part box diagonal) from every
    edge of the part's box is 'axis_far_from_part'"""
    include_room: bool = True
    resolve_direction: bool = False
    """resolve the opening direction of predicted joints (parts with scores)"""
    mirror_sweep: bool = True
    """when a one-sided range is blocked next to rest, also sweep the mirrored range"""
    min_travel_m: float = 0.01
    """a joint whose farthest point travels less than this over its range (a button's few mm)
    is below what convex hulls resolve (CoACD's concavity threshold is 8 mm): it is flagged
    'small_motion' and gets the neutral ``small_motion_confidence``"""
    small_motion_confidence: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 <= self.small_motion_confidence <= 1.0:
            raise SimCheckError(f"CheckConfig.small_motion_confidence: expected a score in [0, 1], got {self.small_motion_confidence!r}")
        for name in ("detach_m", "rest_penetration_m", "axis_far_m", "axis_far_rel", "min_travel_m"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise SimCheckError(f"CheckConfig.{name}: expected a finite number >= 0, got {v!r}")


@dataclass
class ObjectReport:
    """Sweeps of one object's joints plus its placement check."""

    name: str
    category: str
    joints: list[JointSweep] = field(default_factory=list)
    placement: dict[str, Any] = field(default_factory=dict)
    skipped: dict[str, str] = field(default_factory=dict)
    """part name -> why its joint could not be checked (e.g. no collision geometry)"""
    seconds: float = 0.0

    def to_dict(self) -> dict:
        return {
            "name": self.name, "category": self.category, "seconds": self.seconds, "placement": self.placement,
            "skipped": self.skipped, "joints": [j.to_dict() for j in self.joints],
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
        return [j for o in self.objects for j in o.joints]

    def joint(self, obj: str, part: str) -> JointSweep:
        for j in self.joints:
            if j.object == obj and j.part == part:
                return j
        raise KeyError(f"no sweep for {obj}/{part}. Available: {[f'{j.object}/{j.part}' for j in self.joints]}")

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
# one joint
# ------------------------------------------------------------------------------------------------
def joint_interval(joint: Joint) -> tuple[float, float]:
    """The interval a joint is swept over: its limits, or a full turn [-pi, pi] for continuous."""
    if joint.type == "continuous":
        return -math.pi, math.pi
    if joint.limits is None:
        raise SimCheckError(f"a {joint.type} joint has no range to sweep")
    return joint.limits


def _base_frame(sim: SimModel, obj: str) -> tuple[np.ndarray, np.ndarray]:
    b = sim.body_id(f"{obj}__base")
    return np.array(sim.data.xmat[b]).reshape(3, 3), np.array(sim.data.xpos[b])


def _to_local(points: np.ndarray, frame: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    R, t = frame
    return (np.asarray(points) - t) @ R


class _ScenePart:
    """Sweeps of one part in scene units (q along the scene graph's axis)."""

    def __init__(self, sim: SimModel, obj: ArticulatedObject, part: Part, config: CheckConfig):
        self.sim, self.obj, self.part, self.config = sim, obj, part, config
        self.jid = jid = sim.joint_id(obj.name, part.name)
        self.mismatch, self.sign = checks.scene_joint_sign(sim, obj, part.name)
        body = int(sim.model.jnt_bodyid[jid])
        self.own = sim.body_geoms([body])
        self.moving = sim.body_geoms(sim.subtree(body))
        self.parent = sim.body_geoms([int(sim.model.body_parentid[body])])
        self.frame = _base_frame(sim, obj.name)

    def local_points(self, geoms: np.ndarray, q: float = 0.0) -> np.ndarray:
        """(N, 3) points of ``geoms`` in the object (base body) frame with this joint at scene value q."""
        sim = self.sim
        sim.data.qpos[:] = 0.0
        sim.set_q(self.jid, self.sign * q)
        sim.forward_kinematics()
        pts = _to_local(sim.points_of(geoms), self.frame)
        sim.reset()
        return pts

    def inward(self, q: float) -> float:
        """Inward displacement (m) of the moving geometry's box centre at scene value q (checks)."""
        if len(self.parent) == 0 or q == 0.0:
            return 0.0
        parent = self.local_points(self.parent)
        rest = checks.aabb(self.local_points(self.moving)).mean(0)
        moved = checks.aabb(self.local_points(self.moving, q)).mean(0)
        return checks.inward_displacement(parent, rest, moved)

    def sweep(self, lower: float, upper: float) -> JointSweep:
        cfg, jt = self.config.sweep, self.part.joint.type
        if self.sign > 0:
            return sweep_joint(self.sim, self.obj.name, self.part.name, lower, upper, cfg, jt)
        return sweep_joint(self.sim, self.obj.name, self.part.name, -upper, -lower, cfg, jt).negated()


def _resolve_direction(sp: _ScenePart, joint: Joint) -> tuple[Joint, dict]:
    """Sweep [-span, span]; keep the freer side; return the rewritten joint and a record."""
    lo, hi = joint.limits  # type: ignore[misc]
    span = hi - lo
    both = sp.sweep(-span, span)
    ext_up, ext_dn = both.free_range[1], -both.free_range[0]
    original_up = hi >= -lo
    tie = abs(ext_up - ext_dn) <= 1e-9 * max(span, 1.0)
    inward_up, inward_dn = sp.inward(span), sp.inward(-span)
    if not tie:
        up = ext_up > ext_dn
    elif abs(inward_up - inward_dn) > 0.01:  # both sides free: open away from the parent
        up = inward_up < inward_dn
    else:
        up = original_up
    axis = joint.axis if up else tuple(-a for a in joint.axis)
    new = Joint(joint.type, axis, joint.origin, 0.0, span, joint.parent)
    changed = not (up and lo == 0.0 and hi == span)
    record = {
        "resolved": True, "flipped": not up, "changed": changed, "span": span,
        "free_extent_positive": ext_up, "free_extent_negative": ext_dn,
        "inward_positive_m": inward_up, "inward_negative_m": inward_dn,
        "original": {"axis": list(joint.axis), "lower": lo, "upper": hi},
        "axis": list(axis), "lower": 0.0, "upper": span,
    }
    return new, record


def check_joint(sim: SimModel, obj: ArticulatedObject, part: Part, config: CheckConfig = CheckConfig()) -> JointSweep | None:
    """Sweep one part's joint with all checks; None for fixed joints.

    The returned sweep is in the units of the joint that should be written back: the part's own
    joint, or the direction-resolved one (``notes["direction"]``).
    """
    joint = part.joint
    if joint.type == "fixed":
        return None
    where = f"{obj.name}/{part.name}"
    sp = _ScenePart(sim, obj, part, config)
    notes: dict[str, Any] = {}
    predicted = part.scores is not None
    if config.resolve_direction and predicted and joint.type in ("revolute", "prismatic") and joint.upper - joint.lower > 0:
        joint, notes["direction"] = _resolve_direction(sp, joint)
        if notes["direction"]["flipped"]:
            sp.sign = -sp.sign  # the rewritten joint's axis is the opposite of the model's
    lower, upper = joint_interval(joint)
    main = sp.sweep(lower, upper)
    scfg = config.sweep
    near = scfg.near_rest_travel_m
    covered_up, covered_dn = upper > 0, lower < 0
    blocked_up = covered_up and main.blocked_near_rest(+1, near)
    blocked_dn = covered_dn and main.blocked_near_rest(-1, near)
    mirror = None
    if config.mirror_sweep and (blocked_up or blocked_dn) and not (covered_up and covered_dn):
        ms = sp.sweep(-upper, -lower)
        side = -1 if covered_up else +1
        mirror = MirrorSweep(
            ms.lower, ms.upper, ms.free_range, ms.free_fraction,
            ms.first_contact_lower if side < 0 else ms.first_contact_upper, ms.blocked_near_rest(side, near),
        )
    flags = checks.direction_flags(covered_up, covered_dn, blocked_up, blocked_dn, None if mirror is None else mirror.blocked_near_rest)
    if checks.collides_in_range(main.free_fraction, blocked_up or blocked_dn):
        flags.append("collides_in_range")
    if checks.rest_outside_range(lower, upper):
        flags.append("rest_outside_range")
    if sp.mismatch:
        flags.append("axis_mismatch")
        notes["axis_mismatch"] = "the MuJoCo model's joint axis differs from the scene graph's"

    # geometry checks at rest (object frame)
    own, moving, parent = sp.own, sp.moving, sp.parent
    rest_parent = None
    if len(parent) and len(own):
        sim.reset()
        dmax = max(10 * config.detach_m, scfg.probe_m)
        rest_parent = sim.min_distance(own, parent, dmax)[0]
        if checks.detached(rest_parent, config.detach_m):
            flags.append("detached")
    else:
        notes["detached"] = "parent has no collision geometry: not checked"
    rest_idx = int(np.argmin(np.abs(main.values)))
    rest_pen = max(-float(main.min_distance[rest_idx]), 0.0) if np.isfinite(main.min_distance[rest_idx]) else 0.0
    if checks.penetrating_at_rest(rest_pen, config.rest_penetration_m):
        flags.append("penetrating_at_rest")
    moving_pts = sp.local_points(moving)
    if joint.type == "prismatic" and len(parent):
        if checks.leaves_parent(moving_pts, sp.local_points(parent), joint.axis_array, (lower, upper)):
            flags.append("leaves_parent")
    if joint.type == "revolute" and len(own):
        own_pts = sp.local_points(own)
        dist = checks.axis_edge_distance(own_pts, joint.origin_array, joint.axis_array, parallel_only=True)
        thr = checks.axis_far_threshold(own_pts, config.axis_far_m, config.axis_far_rel)
        notes["axis_edge_distance_m"] = dist
        if dist > thr:
            flags.append("axis_far_from_part")
    if joint.type in ("revolute", "prismatic") and len(parent) and (lower == 0.0 or upper == 0.0):
        # only when rest is a limit (the closed state): a two-sided range also closes from rest
        inward = max(sp.inward(lower), sp.inward(upper))
        notes["inward_displacement_m"] = inward
        if checks.opens_into_parent(inward, float(np.ptp(moving_pts, axis=0).max())):
            flags.append("opens_into_parent")
    if checks.kind_label_mismatch(part.label, joint.kind):
        flags.append("kind_label_mismatch")
    travel = max(abs(lower), abs(upper)) * main.reach_m
    notes["travel_m"] = travel
    if travel < config.min_travel_m:
        flags.append("small_motion")
        conf = config.small_motion_confidence * (config.confidence.flag_weights.get("kind_label_mismatch", 1.0) if "kind_label_mismatch" in flags else 1.0)
    else:
        conf = simulation_confidence(main.free_fraction, main.max_penetration_m, main.min_clearance_m, flags, scfg.penetration_tol_m, config.confidence)
    log.debug("%s: free %.2f pen %.4f flags %s conf %.3f", where, main.free_fraction, main.max_penetration_m, flags, conf)
    return replace(main, flags=tuple(flags), confidence=conf, rest_parent_distance_m=rest_parent, mirror=mirror, notes=notes)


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


def check_object(sim: SimModel, obj: ArticulatedObject, config: CheckConfig = CheckConfig(), on_joint: Callable[[str], None] | None = None) -> ObjectReport:
    t0 = time.perf_counter()
    report = ObjectReport(obj.name, obj.category)
    for part in obj.parts:
        if part.joint.type == "fixed":
            continue
        try:
            sweep = check_joint(sim, obj, part, config)
        except SimCheckError as exc:  # one unusable joint must not sink the scene's check
            log.warning("%s/%s: not checked: %s", obj.name, part.name, exc)
            report.skipped[part.name] = str(exc)
            sweep = None
        if sweep is not None:
            report.joints.append(sweep)
        if on_joint is not None:
            on_joint(f"{obj.name}/{part.name}")
    report.placement = check_placement(sim, obj.name, config.sweep.penetration_tol_m)
    report.seconds = time.perf_counter() - t0
    return report


def build_sim(scene: SceneGraph, collision, config: CheckConfig = CheckConfig(), obstacles: tuple[Obstacle, ...] = ()) -> tuple[SimModel, dict[str, float]]:
    """Build the MjSpec through funart.export and compile it for sweeps; returns (sim, timings)."""
    from funart.export.mjcf import build_mjspec

    t0 = time.perf_counter()
    spec = build_mjspec(scene, collision, include_room=config.include_room)
    t1 = time.perf_counter()
    sim = SimModel(spec, config.sweep.probe_m, obstacles)
    t2 = time.perf_counter()
    return sim, {"build_spec_s": t1 - t0, "compile_s": t2 - t1}


def check_scene(
    scene: SceneGraph,
    collision=None,
    config: CheckConfig = CheckConfig(),
    sim: SimModel | None = None,
    progress: bool = False,
) -> SceneReport:
    """Sweep and check every movable joint of ``scene``.

    collision: the ``funart.export.collision.SceneCollision`` of the scene (hulls per body);
    or pass a prepared ``sim`` (a SimModel following the export naming contract).
    """
    from funart.progress import progress_bar

    timings: dict[str, float] = {}
    if sim is None:
        if collision is None:
            raise SimCheckError("check_scene: give the scene's collision hulls (SceneCollision) or a SimModel")
        sim, timings = build_sim(scene, collision, config)
    missing = [o.name for o in scene.objects if o.name not in sim.objects]
    if missing:
        raise SimCheckError(f"check_scene: objects {missing} are not in the MuJoCo model (bodies '{{obj}}__base'); model objects: {sim.objects}")
    report = SceneReport(scene.name, timings=timings)
    report.model = {"ngeom": int(sim.model.ngeom), "nbody": int(sim.model.nbody), "njnt": int(sim.model.njnt), "collision_geoms": int(len(sim.collision_geoms))}
    if collision is not None and hasattr(collision, "warnings"):
        report.warnings.extend(collision.warnings)
    n_joints = sum(1 for o in scene.objects for p in o.parts if p.joint.type != "fixed")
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
    ``extras["sim_check"]`` = {confidence, flags, free_range, first contacts, direction}.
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
        record: dict[str, Any] = {
            "confidence": js.confidence, "flags": list(js.flags), "free_range": list(js.free_range),
            "free_fraction": js.free_fraction, "max_penetration_m": js.max_penetration_m,
            "first_contact_upper": None if js.first_contact_upper is None else js.first_contact_upper.value,
            "first_contact_lower": None if js.first_contact_lower is None else js.first_contact_lower.value,
        }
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
