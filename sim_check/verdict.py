"""The verdict on one joint: its sweep, the plausibility flags and the simulation confidence.

``check_joint(world, obj, part, config)`` sweeps the part's joint in whichever engine ``world``
is (a ``model.SimModel`` for hull geometry, a ``cells.CellWorld`` for O-Voxel cells; see
``parts``), diagnoses the direction (``checks.direction_flags``, with a mirrored sweep when a
one-sided range is blocked next to rest), runs the geometric plausibility checks of
``plausibility`` on the part's own geometry (mesh samples or cells, the same for both engines)
and the motion prior of ``priors``, and scores it (``confidence.simulation_confidence``).

Direction of predicted joints (../shared/CONVENTIONS.md): the predictor's axis is sign-invariant
and its range only a span. With ``resolve_direction`` a predicted revolute/prismatic joint is
swept over [-span, span]; the side with the larger collision-free extent from rest is kept (a
tie goes to the side that moves less into the object, then to the predicted orientation) and
the joint is rewritten as ``(+-axis, [0, span])`` so that positive q opens;
``notes["direction"]`` records what was done. Ground truth is never changed.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from funart.errors import SimCheckError, shown
from funart.scene import ArticulatedObject, Joint, Part
from funart.sim_check import checks, plausibility
from funart.sim_check.cells import CellConfig
from funart.sim_check.confidence import ConfidenceConfig, simulation_confidence
from funart.sim_check.sweep import JointSweep, MirrorSweep, SweepConfig

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class CheckConfig:
    """Settings of a scene check (lengths m)."""

    sweep: SweepConfig = SweepConfig()
    confidence: ConfidenceConfig = ConfidenceConfig()
    cells: CellConfig = CellConfig()
    engine: str = "auto"
    """"mujoco" (hulls), "cells" (O-Voxel cells of mask-only parts) or "auto": cells when every
    object of the scene is made of cells and there are no obstacles"""
    detach_m: float = 0.01
    """a part farther than this from its parent at rest is 'detached'"""
    rest_penetration_m: float = 0.01
    """overlap at rest beyond this is 'penetrating_at_rest'"""
    axis_far_m: float = 0.05
    axis_far_rel: float = 0.1
    """a revolute axis farther than max(axis_far_m, axis_far_rel * part box diagonal) from every
    edge of the part's box is 'axis_far_from_part'"""
    inward_m: float = 0.03
    inward_rel: float = 0.2
    """a moving point that goes deeper into the object than max(inward_m, min(the part's depth
    along its face normal, inward_rel * its largest extent)) is 'opens_into_parent' (a door's
    back edge may pass its hinge line by its thickness)"""
    attach_m: float = 0.02
    attach_cells: float = 1.0
    attach_depth: float = 1.5
    """a part that moves farther from its parent over its range than its rest gap plus
    max(attach_m, attach_cells * the geometry's cell, for rotating joints attach_depth * the
    part's depth along its face normal: a hinge on the door's front face sits a door's
    thickness off the carcass) is 'detaches_in_range'"""
    prior_min: float = 0.02
    """a motion class less probable than this under the motion prior is 'against_prior'"""
    duplicate_iou: float = 0.5
    """cell sweeps: a part whose cells overlap a more confident predicted part's with an IoU
    above this (two predictions of one door: the duplicate, as the evaluator would match both
    to one door) is 'penetrating_at_rest' (``parts.CellPart.outranked_by``). Nested alternatives
    (a half or a quarter of a panel predicted beside the whole panel) are other hypotheses, not
    duplicates: each is judged on its own"""
    spin_offset_rel: float = 0.25
    """a round part spinning about an axis farther than this fraction of its size from its
    centre is 'axis_off_centre'"""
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
    """the neutral confidence: of a joint the sweep cannot resolve, and of the share of a cell
    sweep's free motion that passes through space the capture never observed
    (``notes["unknown_fraction"]``): conf <- (1 - u) conf + u * neutral"""

    def __post_init__(self) -> None:
        if not 0.0 <= self.small_motion_confidence <= 1.0:
            raise SimCheckError(f"CheckConfig.small_motion_confidence: expected a score in [0, 1], got {self.small_motion_confidence!r}")
        if self.engine not in ("auto", "mujoco", "cells"):
            raise SimCheckError(f"CheckConfig.engine: {self.engine!r}, expected 'auto', 'mujoco' or 'cells'")
        for name in ("detach_m", "rest_penetration_m", "axis_far_m", "axis_far_rel", "min_travel_m", "inward_m", "inward_rel",
                     "attach_m", "attach_cells", "attach_depth", "prior_min", "spin_offset_rel", "duplicate_iou"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise SimCheckError(f"CheckConfig.{name}: expected a finite number >= 0, got {shown(v)}")


DEPTH_FLAGS: tuple[str, ...] = ("leaves_parent", "detaches_in_range")
"""flags that assume the part's extent along its slide is known: not applied to a slide whose
part continues into space the capture never observed (``CellPart.hidden_depth``)"""


def joint_interval(joint: Joint) -> tuple[float, float]:
    """The interval a joint is swept over: its limits, or a full turn [-pi, pi] for continuous."""
    if joint.type == "continuous":
        return -math.pi, math.pi
    if joint.limits is None:
        raise SimCheckError(f"a {joint.type} joint has no range to sweep")
    return joint.limits


def part_view(world, obj: ArticulatedObject, part: Part, config: CheckConfig):
    """The engine's view of one part (``parts.MujocoPart`` or ``parts.CellPart``)."""
    from funart.sim_check.cells import CellWorld
    from funart.sim_check.parts import CellPart, MujocoPart

    if isinstance(world, CellWorld):
        return CellPart(world, obj, part, config.sweep)
    return MujocoPart(world, obj, part, config.sweep)


def flipped(joint: Joint, span: float) -> Joint:
    return Joint(joint.type, tuple(-a for a in joint.axis), joint.origin, 0.0, span, joint.parent)


def _resolve_direction(view, joint: Joint, geometry) -> tuple[Joint, dict]:
    """Sweep [-span, span]; keep the freer side; return the rewritten joint and a record."""
    lo, hi = joint.limits  # type: ignore[misc]
    span = hi - lo
    positive = Joint(joint.type, joint.axis, joint.origin, 0.0, span, joint.parent)
    both = view.sweep(positive.with_limits(-span, span), -span, span)
    ext_up, ext_dn = both.free_range[1], -both.free_range[0]
    original_up = hi >= -lo
    tie = abs(ext_up - ext_dn) <= 1e-9 * max(span, 1.0)
    inward_up = inward_dn = 0.0
    if geometry is not None:
        inward_up = plausibility.inward_depth(geometry, positive, np.array([span]))
        inward_dn = plausibility.inward_depth(geometry, positive, np.array([-span]))
    if not tie:
        up = ext_up > ext_dn
    elif abs(inward_up - inward_dn) > 0.01:  # both sides free: open away from the object
        up = inward_up < inward_dn
    else:
        up = original_up
    new = positive if up else flipped(joint, span)
    changed = not (up and lo == 0.0 and hi == span)
    record = {
        "resolved": True, "flipped": not up, "changed": changed, "span": span,
        "free_extent_positive": ext_up, "free_extent_negative": ext_dn,
        "inward_positive_m": inward_up, "inward_negative_m": inward_dn,
        "original": {"axis": list(joint.axis), "lower": lo, "upper": hi},
        "axis": list(new.axis), "lower": 0.0, "upper": span,
    }
    return new, record


def plausibility_flags(joint: Joint, part: Part, obj: ArticulatedObject, geometry, config: CheckConfig, prior, notes: dict) -> list[str]:
    """The geometric and prior flags of ``joint`` on the part's geometry (``plausibility``)."""
    flags: list[str] = []
    if geometry is None:
        notes["plausibility"] = "the part has no geometry: geometric checks skipped"
        return flags
    # an authored part standing open at rest (a PartNet-Mobility door posed open) is judged from
    # where it closes; a predicted part stands as it was observed
    closed = plausibility.closed_value(geometry, joint) if part.scores is None else 0.0
    if closed != 0.0:
        notes["closed_at"] = closed
        geometry = geometry.moved_to(joint, closed)
        joint = joint.with_limits(joint.lower - closed, joint.upper - closed)
    classes = plausibility.motion_classes(joint, geometry)
    notes["motion_classes"] = list(classes)
    extent = float(np.ptp(geometry.part, axis=0).max())
    if joint.type == "prismatic" and len(geometry.parent):
        limits = joint_interval(joint)
        if checks.leaves_parent(geometry.moving, geometry.parent, joint.axis_array, limits):
            flags.append("leaves_parent")
    if joint.type in ("revolute", "continuous"):
        if classes[0] == "spin":
            offset, across = plausibility.spin_offset(geometry, joint)
            notes["spin_offset_m"] = offset
            if plausibility.is_round(geometry, joint) and offset > config.spin_offset_rel * across:
                flags.append("axis_off_centre")
        else:
            dist = checks.axis_edge_distance(geometry.part, joint.origin_array, joint.axis_array, parallel_only=True)
            notes["axis_edge_distance_m"] = dist
            if dist > checks.axis_far_threshold(geometry.part, config.axis_far_m, config.axis_far_rel):
                flags.append("axis_far_from_part")
    inward = plausibility.inward_depth(geometry, joint)
    notes["inward_depth_m"] = inward
    depth = max(geometry.extent_along(n) for n in geometry.normals[:1])
    if inward > max(config.inward_m, min(depth, config.inward_rel * extent)):
        flags.append("opens_into_parent")
    rest_gap, gap = plausibility.attachment_gap(geometry, joint)
    notes["attachment_gap_m"] = {"rest": rest_gap, "largest": gap}
    hinge_allowance = config.attach_depth * geometry.extent_along(geometry.normal) if joint.type != "prismatic" else 0.0
    if gap - rest_gap > max(config.attach_m, config.attach_cells * geometry.cell, hinge_allowance):
        flags.append("detaches_in_range")
    if "spin" not in classes:
        cleared, detail = plausibility.opening_cleared(geometry, joint)
        notes["opening"] = detail
        if not cleared:
            flags.append("does_not_clear_opening")
    if prior is not None:
        motion, p = prior.best(classes, part.label, obj.category)
        notes["prior"] = {"class": motion, "probability": p}
        if p < config.prior_min:
            flags.append("against_prior")
    return flags


def check_joint(world, obj: ArticulatedObject, part: Part, config: CheckConfig = CheckConfig(), joint: Joint | None = None,
                geometry=None, prior=None, skip_flags: tuple[str, ...] = (), view=None) -> JointSweep | None:
    """Sweep one part's joint with all checks; None for fixed joints.

    world: a ``SimModel`` or a ``CellWorld``. joint: the joint to judge (default the part's;
    the MuJoCo engine only takes the part's own joint). geometry: the part's
    ``plausibility.PartGeometry`` (computed when None). prior: a ``priors.MotionPrior``
    (default the shipped one). skip_flags: checks that do not apply to this joint (a jointed
    FIE's, ``fies.FIE_SKIPPED_FLAGS``), left out before scoring. view: the engine's view of the
    part (default ``part_view``). The returned sweep is in the units of the joint that should be
    written back: the judged joint, or the direction-resolved one (``notes["direction"]``).
    """
    joint = part.joint if joint is None else joint
    if joint.type == "fixed":
        return None
    where = f"{obj.name}/{part.name}"
    view = part_view(world, obj, part, config) if view is None else view
    if geometry is None:
        from funart.sim_check.cells import CellWorld

        geometry = plausibility.PartGeometry.of(obj, part.name, world.objects.get(obj.name) if isinstance(world, CellWorld) else None)
    if prior is None:
        from funart.sim_check.priors import load_prior

        prior = load_prior()
    notes: dict[str, Any] = {}
    predicted = part.scores is not None
    if config.resolve_direction and predicted and joint.type in ("revolute", "prismatic") and joint.upper - joint.lower > 0:
        joint, notes["direction"] = _resolve_direction(view, joint, geometry)
    lower, upper = joint_interval(joint)
    main = view.sweep(joint, lower, upper)
    notes.update(main.notes)
    scfg = config.sweep
    near = scfg.near_rest_travel_m
    covered_up, covered_dn = upper > 0, lower < 0
    blocked_up = covered_up and main.blocked_near_rest(+1, near)
    blocked_dn = covered_dn and main.blocked_near_rest(-1, near)
    mirror = None
    if config.mirror_sweep and (blocked_up or blocked_dn) and not (covered_up and covered_dn):
        ms = view.sweep(joint, -upper, -lower)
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
    if view.mismatch:
        flags.append("axis_mismatch")
        notes["axis_mismatch"] = "the MuJoCo model's joint axis differs from the scene graph's"
    rest_parent = view.rest_parent_distance(max(10 * config.detach_m, scfg.probe_m))
    if rest_parent is None:
        notes["detached"] = "parent has no collision geometry: not checked"
    elif checks.detached(rest_parent, config.detach_m):
        flags.append("detached")
    rest_idx = int(np.argmin(np.abs(main.values)))
    rest_pen = max(-float(main.min_distance[rest_idx]), 0.0) if np.isfinite(main.min_distance[rest_idx]) else 0.0
    if checks.penetrating_at_rest(rest_pen, config.rest_penetration_m) or notes.get("duplicate_iou", 0.0) > config.duplicate_iou:
        flags.append("penetrating_at_rest")
    flags += plausibility_flags(joint, part, obj, geometry, config, prior, notes)
    hidden = view.hidden_depth(joint) if joint.type == "prismatic" and hasattr(view, "hidden_depth") else 0.0
    if hidden > 0.5:  # a scanned drawer is its front: how deep it runs behind it nobody saw
        notes["depth_unobserved"] = hidden
        skip_flags = (*skip_flags, *DEPTH_FLAGS)
    if skip_flags:
        flags = [f for f in flags if f not in skip_flags]
        notes["checks_not_applied"] = list(skip_flags)
    if checks.kind_label_mismatch(part.label, joint.kind):
        flags.append("kind_label_mismatch")
    travel = max(abs(lower), abs(upper)) * main.reach_m
    notes["travel_m"] = travel
    if travel < config.min_travel_m:
        flags.append("small_motion")
        conf = config.small_motion_confidence * (config.confidence.flag_weights.get("kind_label_mismatch", 1.0) if "kind_label_mismatch" in flags else 1.0)
    else:
        framed = view.framed_fraction(geometry.normal) if predicted and geometry is not None else None
        if framed is not None:
            notes["framed_fraction"] = framed
        conf = simulation_confidence(main.free_fraction, main.max_penetration_m, main.min_clearance_m, flags, scfg.penetration_tol_m,
                                     config.confidence, framed)
        unseen = float(notes.get("unknown_fraction", 0.0))
        if unseen > 0:  # motion through space the capture never observed is evidence of nothing: neutral there
            notes["confidence_before_unobserved"] = conf
            conf = (1.0 - unseen) * conf + unseen * config.small_motion_confidence
    log.debug("%s: free %.2f pen %.4f flags %s conf %.3f", where, main.free_fraction, main.max_penetration_m, flags, conf)
    return replace(main, flags=tuple(flags), confidence=conf, rest_parent_distance_m=rest_parent, mirror=mirror, notes=notes)
