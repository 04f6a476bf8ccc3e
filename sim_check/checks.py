"""Plausibility checks of one joint, each a small function over numpy arrays or a SimModel.

Flags (strings written into ``JointSweep.flags`` and the report):

- ``detached``: the part's hulls are farther than ``detach_m`` from its parent's at rest (on a
  scan's cells, across space the capture observed: unobserved cells may be the parent's,
  ``parts.CellPart.rest_parent_distance``);
- ``rest_outside_range``: q = 0 is not inside [lower, upper];
- ``leaves_parent``: a prismatic part's box no longer overlaps its parent's box at a limit;
- ``blocked_near_rest``: a covered direction collides within ``near_rest_travel_m`` of rest;
- ``wrong_direction``: every covered direction is blocked next to rest but the mirrored range
  is not (the part opens the other way);
- ``wrong_range``: a two-sided range with one side blocked next to rest and the other free
  (the range includes a side the part cannot move to);
- ``blocked_both_directions``: blocked next to rest whichever way it moves (axis, origin or
  type wrong, or the part is jammed);
- ``collides_in_range``: a collision inside the range, later than next to rest;
- ``axis_far_from_part``: a revolute axis line far from every edge of the part's box that runs
  parallel to it (axis-aligned or oriented box);
- ``opens_into_parent``: some point of the part goes deeper into the object than the part is
  thick over its range (it opens inward; the sweep cannot see this when the cavity is empty;
  ``plausibility.inward_depth``);
- ``detaches_in_range``: over its range the part moves away from its parent by more than the
  threshold beyond its rest gap (a hinge line off the seam between them carries the whole part
  away from what holds it; ``plausibility.attachment_gap``);
- ``does_not_clear_opening``: the motion never uncovers what the part closes (a door sliding
  along its hinge; ``plausibility.opening_cleared``);
- ``against_prior``: parts with this label (and object category) do not move this way (a
  drawer swinging, a door spinning in its plane; ``priors.MotionPrior``);
- ``axis_off_centre``: a round part (a knob) spins about an axis away from its centre;
- ``penetrating_at_rest``: the part overlaps something by more than ``rest_penetration_m`` at rest;
- ``axis_mismatch``: the model's joint axis differs from the scene graph's (export bug);
- ``kind_label_mismatch``: the part's label moves one way only (a drawer, button or sliding door
  translates; a knob, lid, flap or seat rotates) and the joint moves the other way (a semantic
  prior, the one check not from geometry: a button spinning about its own axis is collision-free);
- ``small_motion``: the part travels less than the hulls resolve (a button's few mm); the
  runner then gives the neutral confidence instead of the formula.
"""

from __future__ import annotations

import itertools

import numpy as np

FLAGS: tuple[str, ...] = (
    "detached",
    "rest_outside_range",
    "leaves_parent",
    "blocked_near_rest",
    "wrong_direction",
    "wrong_range",
    "blocked_both_directions",
    "collides_in_range",
    "axis_far_from_part",
    "opens_into_parent",
    "detaches_in_range",
    "does_not_clear_opening",
    "against_prior",
    "axis_off_centre",
    "penetrating_at_rest",
    "axis_mismatch",
    "kind_label_mismatch",
    "small_motion",
)

# Labels whose motion kind is unambiguous. "door" and "window" are left out: doors and windows
# both swing and slide (PartNet-Mobility has translation doors).
LABEL_KINDS: dict[str, str] = {
    "drawer": "prismatic",
    "sliding_door": "prismatic",
    "button": "prismatic",
    "knob": "rotational",
    "lid": "rotational",
    "flap": "rotational",
    "seat": "rotational",
}


def below_resolution(flags) -> bool:
    """True when a joint's sweep cannot judge it (``small_motion``: its travel is below what the
    hulls / cells resolve). Such a joint is neither verified nor flagged but *not checked*, for
    movable parts as for jointed FIEs (``runner.check_fies`` lists those as not checked): a
    button's 3 mm press says nothing about whether it is right, and calling it flagged would
    raise a false alarm on every button. Its confidence stays the neutral
    ``CheckConfig.small_motion_confidence`` so that the fused score keeps the predictor's."""
    return "small_motion" in flags


def kind_label_mismatch(label: str, kind: str) -> bool:
    """True when ``label`` has one motion kind (LABEL_KINDS) and the joint's kind is another."""
    expected = LABEL_KINDS.get(label)
    return expected is not None and kind != "fixed" and kind != expected


def rest_outside_range(lower: float, upper: float, tol: float = 1e-9) -> bool:
    """True when the rest state q = 0 lies outside [lower, upper]."""
    return bool(lower > tol or upper < -tol)


def detached(rest_distance_m: float, detach_m: float) -> bool:
    """True when the part is farther than ``detach_m`` from its parent at rest (dist in m)."""
    return bool(rest_distance_m > detach_m)


def aabb(points: np.ndarray) -> np.ndarray:
    """(2, 3) [min, max] of (N, 3) points."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.stack([p.min(0), p.max(0)])


def aabb_overlap(a: np.ndarray, b: np.ndarray, tol: float = 0.0) -> bool:
    """True when boxes (2, 3) ``a`` and ``b`` overlap (share volume deeper than ``tol`` per axis)."""
    return bool(np.all(np.minimum(a[1], b[1]) - np.maximum(a[0], b[0]) > tol))


def leaves_parent(part_points: np.ndarray, parent_points: np.ndarray, axis: np.ndarray, limits: tuple[float, float], tol: float = 0.0) -> bool:
    """True when a prismatic part translated to either limit no longer overlaps its parent's box.

    part_points: (N, 3) moving geometry at rest; parent_points: (M, 3); both in one frame
    (ideally the object frame, where furniture boxes are tight); axis: unit (3,); limits in m.
    """
    parent_box = aabb(parent_points)
    axis = np.asarray(axis, dtype=np.float64)
    for q in limits:
        if q == 0:
            continue
        if not aabb_overlap(aabb(part_points + q * axis), parent_box, tol):
            return True
    return False


def _segment_line_distance(p0: np.ndarray, p1: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> float:
    """Distance between segment [p0, p1] and the infinite line origin + t axis (unit axis)."""
    d = p1 - p0
    # Distance from the line as a function of the segment parameter s: project out the axis.
    w0 = p0 - origin
    w0p = w0 - np.dot(w0, axis) * axis
    dp = d - np.dot(d, axis) * axis
    denom = float(np.dot(dp, dp))
    s = 0.0 if denom < 1e-18 else float(np.clip(-np.dot(w0p, dp) / denom, 0.0, 1.0))
    return float(np.linalg.norm(w0p + s * dp))


def box_edges(box: np.ndarray, T: np.ndarray | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """The 12 edges of the box (2, 3) [min, max] (in its own frame, mapped by the (4, 4) ``T``
    when given) as (start, end) point pairs."""
    lo, hi = box
    corners = {c: np.array([(lo, hi)[c[i]][i] for i in range(3)]) for c in itertools.product((0, 1), repeat=3)}
    if T is not None:
        corners = {c: T[:3, :3] @ p + T[:3, 3] for c, p in corners.items()}
    edges = []
    for c in corners:
        for i in range(3):
            if c[i] == 0:
                c2 = tuple(1 if k == i else c[k] for k in range(3))
                edges.append((corners[c], corners[c2]))
    return edges


def part_boxes(part_points: np.ndarray) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """Edges of the part's axis-aligned box and of its oriented bounding box (same frame)."""
    import trimesh

    pts = np.asarray(part_points, dtype=np.float64)
    out = [box_edges(aabb(pts))]
    try:
        to_origin, extents = trimesh.bounds.oriented_bounds(pts)
        half = np.asarray(extents) / 2
        out.append(box_edges(np.stack([-half, half]), np.linalg.inv(to_origin)))
    except Exception:  # degenerate point sets: the axis-aligned box alone
        pass
    return out


def axis_edge_distance(part_points: np.ndarray, origin: np.ndarray, axis: np.ndarray, parallel_only: bool = False, parallel_deg: float = 25.0) -> float:
    """Smallest distance (m) from the axis line to an edge of the part's box.

    With ``parallel_only`` only edges within ``parallel_deg`` of the axis count (a hinge runs
    along an edge), over both the axis-aligned and the oriented box; a box without such an
    edge falls back to all its edges. Without it: every edge of the axis-aligned box.
    """
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    origin = np.asarray(origin, dtype=np.float64)
    if not parallel_only:
        return min(_segment_line_distance(a, b, origin, axis) for a, b in box_edges(aabb(part_points)))
    cos_tol = np.cos(np.radians(parallel_deg))
    best = np.inf
    for edges in part_boxes(part_points):
        par = [(a, b) for a, b in edges if np.linalg.norm(b - a) > 1e-9 and abs(np.dot(b - a, axis)) >= cos_tol * np.linalg.norm(b - a)]
        best = min(best, min(_segment_line_distance(a, b, origin, axis) for a, b in (par or edges)))
    return float(best)


def axis_far_threshold(part_points: np.ndarray, abs_m: float, rel: float) -> float:
    """max(abs_m, rel * box diagonal) (m)."""
    box = aabb(part_points)
    return max(abs_m, rel * float(np.linalg.norm(box[1] - box[0])))


def axis_far_from_part(part_points: np.ndarray, origin: np.ndarray, axis: np.ndarray, abs_m: float = 0.05, rel: float = 0.1) -> bool:
    """True when a revolute axis runs farther than the threshold from every edge of the part's
    box that is parallel to it (a hinge lies along an edge of what it carries)."""
    return axis_edge_distance(part_points, origin, axis, parallel_only=True) > axis_far_threshold(part_points, abs_m, rel)


def direction_flags(
    covered_up: bool,
    covered_down: bool,
    blocked_up: bool,
    blocked_down: bool,
    mirror_blocked: bool | None,
) -> list[str]:
    """Diagnose the direction from which sides the range covers and which are blocked next to rest.

    covered_*: the range extends above / below rest; blocked_*: that side collides next to rest;
    mirror_blocked: the mirrored range's result (None when it was not swept).
    """
    flags: list[str] = []
    blocked = [b for c, b in ((covered_up, blocked_up), (covered_down, blocked_down)) if c]
    if not any(blocked):
        return flags
    flags.append("blocked_near_rest")
    if covered_up and covered_down:
        flags.append("blocked_both_directions" if all(blocked) else "wrong_range")
        return flags
    if mirror_blocked is None:
        return flags
    flags.append("blocked_both_directions" if mirror_blocked else "wrong_direction")
    return flags


def collides_in_range(free_fraction: float, blocked_near: bool, tol: float = 1e-6) -> bool:
    """True when the range is not collision-free although rest's neighbourhood is."""
    return bool(free_fraction < 1.0 - tol and not blocked_near)


def penetrating_at_rest(rest_penetration_m: float, threshold_m: float) -> bool:
    """True when the part overlaps something by more than ``threshold_m`` (m) at rest."""
    return bool(rest_penetration_m > threshold_m)


def axis_mismatch(axis_model: np.ndarray, axis_scene: np.ndarray, tol_rad: float = 1e-3) -> tuple[bool, float]:
    """(mismatch, sign): sign = +1 when the model's joint axis equals the scene's, -1 if opposite.

    Both are unit (3,) vectors in the world frame.
    """
    c = float(np.dot(axis_model, axis_scene) / (np.linalg.norm(axis_model) * np.linalg.norm(axis_scene)))
    sign = 1.0 if c >= 0 else -1.0
    return bool(abs(c) < np.cos(tol_rad)), sign


def scene_joint_sign(sim, obj, part: str, axis: np.ndarray | None = None) -> tuple[bool, float]:
    """(mismatch, sign) of the MuJoCo joint ``{obj}__{part}`` against the scene graph's joint, the
    one place the two are related: q_model = sign * q_scene (and an interval [lo, hi] becomes
    [-hi, -lo] when sign < 0). ``obj``: the ArticulatedObject; ``axis``: the scene axis to compare
    (object frame; default the part's joint axis, e.g. a direction-resolved one before it is
    written back). The model's axis is read at rest (``sim.reset()``)."""
    from funart.geometry import transform_directions

    sim.reset()
    _, axis_model, _ = sim.joint_frame(sim.joint_id(obj.name, part))
    axis_obj = obj.part(part).joint.axis_array if axis is None else np.asarray(axis, dtype=np.float64)
    return axis_mismatch(axis_model, transform_directions(obj.T_world_obj, axis_obj))
