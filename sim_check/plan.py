"""Plan-check API: is a requested joint motion collision-free, and the joints' swept volumes.

``check_motion(sim, obj, part, target)`` sweeps one joint from its start value to ``target``
(other joints at their start values) against the scene and optional obstacles (a robot arm's
links as boxes, capsules, spheres or convex meshes at given poses, ``Obstacle``) and returns the
first blocking contact (value, partner, penetration). Contacts present at the start state are
subtracted as in the sweeps (``funart.sim_check.sweep``), except that obstacles are judged
against zero: an obstacle overlapping the part at the start blocks the motion at once.

``swept_volume(sim, obj, part, lower, upper)`` is the union of the moving hulls over the range:
for each hull and each pair of consecutive samples the convex hull of both poses, merged with
manifold3d into one watertight mesh (world frame, m) a motion planner can load as an obstacle.
A translation's piece is exact (the hull of two translated copies of a convex set is its sweep);
a rotation is sampled so the chord of the farthest point deviates at most ``chord_tol_m`` from
its arc (the arc bulges outside the piece by at most that).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from funart.errors import SimCheckError, shown
from funart.sim_check.model import KIND_OBSTACLE, Obstacle, SimModel
from funart.sim_check.checks import scene_joint_sign
from funart.sim_check.sweep import Contact, JointProbe, SweepConfig, _check_interval, direction_values, refine_first_contact

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MotionCheck:
    """Result of a joint-motion query (joint units: rad or m; distances m).

    free: the whole motion start -> target is collision-free. reached: the farthest value toward
    the target that is still free. first_block: the first blocking contact, None when free.
    values / min_distance / penetration: (S,) per sample from start toward target.
    """

    object: str
    part: str
    start: float
    target: float
    free: bool
    reached: float
    first_block: Contact | None
    within_limits: bool
    values: np.ndarray
    min_distance: np.ndarray
    penetration: np.ndarray
    seconds: float

    def to_dict(self) -> dict:
        def num(x):
            return float(x) if math.isfinite(float(x)) else None

        fb = None
        if self.first_block is not None:
            c = self.first_block
            fb = {"value": c.value, "partner": c.partner, "partner_class": c.partner_class, "penetration_m": c.penetration_m, "geom": c.geom}
        return {
            "object": self.object, "part": self.part, "start": self.start, "target": self.target, "free": self.free,
            "reached": self.reached, "first_block": fb, "within_limits": self.within_limits, "seconds": self.seconds,
            "samples": {"values": [num(v) for v in self.values], "min_distance": [num(v) for v in self.min_distance],
                        "penetration": [num(v) for v in self.penetration]},
        }


class _ObstacleStrictProbe(JointProbe):
    """A JointProbe whose start-state reference ignores obstacles (they are judged against 0)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        ref = self.reference
        if len(ref.keys):
            g1, g2 = ref.keys // ref.ngeom, ref.keys % ref.ngeom
            kind = self.sim.geom_kind
            keep = (kind[g1] != KIND_OBSTACLE) & (kind[g2] != KIND_OBSTACLE)
            ref.keys, ref.dist = ref.keys[keep], ref.dist[keep]
            self.rest_matrix = self._rest_matrix()


def check_finite(value, what: str) -> float:
    """``value`` as a float; SimCheckError naming ``what`` unless it is a finite number."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(float(value)):
        raise SimCheckError(f"{what}: expected a finite number, got {shown(value)}")
    return float(value)


def _start_state(sim: SimModel, obj: str, start: Mapping[str, float] | None) -> dict[int, float]:
    out: dict[int, float] = {}
    for part, v in (start or {}).items():
        out[sim.joint_id(obj, part)] = check_finite(v, f"start[{part!r}]")
    return out


def check_motion(
    sim: SimModel,
    obj: str,
    part: str,
    target: float,
    start: Mapping[str, float] | None = None,
    config: SweepConfig = SweepConfig(),
    limits: tuple[float, float] | None = None,
) -> MotionCheck:
    """Sweep joint ``{obj}__{part}`` from its start value to ``target`` (rad or m).

    start: part name -> joint value of the object's joints at the start (missing = 0).
    limits: the joint's range (defaults to the model's joint range when limited); only
    reported in ``within_limits``.
    """
    t0 = time.perf_counter()
    target = check_finite(target, f"plan {obj}/{part}: target")
    probe = _ObstacleStrictProbe(sim, obj, part, config, _start_state(sim, obj, start))
    q0 = probe.start_value
    if limits is None and bool(sim.model.jnt_limited[probe.joint]):
        limits = tuple(float(x) for x in sim.model.jnt_range[probe.joint])  # type: ignore[assignment]
    within = True if limits is None else bool(limits[0] - 1e-9 <= target <= limits[1] + 1e-9)
    sign = 1 if target >= q0 else -1
    vals = direction_values(abs(target - q0), probe.step(), config.max_samples_per_direction)
    samples = [(q0, probe.evaluate(q0))]
    first: Contact | None = None
    reached = q0
    if samples[0][1].collided:
        first = probe.contact(q0, samples[0][1])
    for v in vals:
        if first is not None:
            break
        q = q0 + sign * float(v)
        s = probe.evaluate(q)
        samples.append((q, s))
        if s.collided:
            reached, hi, hit = refine_first_contact(probe, reached, q, s, config.refine_iters)
            first = probe.contact(hi, hit)
        else:
            reached = q
    probe.restore()
    return MotionCheck(
        object=obj, part=part, start=q0, target=target, free=first is None, reached=float(reached), first_block=first,
        within_limits=within, values=np.array([q for q, _ in samples]), min_distance=np.array([s.min_distance for _, s in samples]),
        penetration=np.array([s.penetration for _, s in samples]), seconds=time.perf_counter() - t0,
    )


def check_scene_motion(
    sim: SimModel,
    scene,
    obj: str,
    part: str,
    target: float,
    start: Mapping[str, float] | None = None,
    config: SweepConfig = SweepConfig(),
) -> MotionCheck:
    """``check_motion`` with values in the scene graph's joint units (its axis sign and limits),
    whatever the sign of the model's joint (e.g. after a direction was resolved and written back)."""
    from dataclasses import replace

    try:
        p = scene.object(obj).part(part)
    except KeyError as exc:
        raise SimCheckError(str(exc)) from None
    if p.joint.type == "fixed":
        raise SimCheckError(f"plan {obj}/{part}: the part has a fixed joint; nothing can move")
    target = check_finite(target, f"plan {obj}/{part}: target")
    o = scene.object(obj)
    sign = scene_joint_sign(sim, o, part)[1]
    start_m = {k: scene_joint_sign(sim, o, k)[1] * check_finite(v, f"start[{k!r}]") for k, v in (start or {}).items()}
    r = check_motion(sim, obj, part, sign * target, start_m, config)
    lim = p.joint.limits
    within = True if lim is None else bool(lim[0] - 1e-9 <= target <= lim[1] + 1e-9)
    if sign > 0:
        return replace(r, within_limits=within)
    fb = None if r.first_block is None else replace(r.first_block, value=-r.first_block.value)
    return replace(r, start=-r.start, target=-r.target, reached=-r.reached, first_block=fb, within_limits=within, values=-r.values)


def plan_check(
    scene,
    collision,
    obj: str,
    part: str,
    target: float,
    obstacles: Sequence[Obstacle] = (),
    start: Mapping[str, float] | None = None,
    config: SweepConfig = SweepConfig(),
    include_room: bool = True,
) -> MotionCheck:
    """Is moving ``obj/part`` from ``start`` (default rest) to ``target`` collision-free?

    scene + its collision hulls (funart.export), extra ``obstacles`` (text and JSON forms:
    ``funart.sim_check.plan_cli``); values in the scene graph's
    joint units (rad or m), limits are the part's.
    """
    from funart.export.mjcf import build_mjspec

    scene.object(obj)  # KeyError with the available names
    sim = SimModel(build_mjspec(scene, collision, include_room=include_room), config.probe_m, obstacles)
    return check_scene_motion(sim, scene, obj, part, target, start, config)


# ------------------------------------------------------------------------------------------------
# swept volumes
# ------------------------------------------------------------------------------------------------
def swept_samples(kind: str, lower: float, upper: float, reach_m: float, chord_tol_m: float, max_step_rad: float) -> np.ndarray:
    """(S,) joint values covering [lower, upper], both ends included.

    Slides need only the ends (exact); hinges step so the farthest point's chord stays within
    ``chord_tol_m`` of its arc: step = min(2 acos(1 - tol / r), max_step_rad).
    """
    if upper - lower <= 0:
        return np.array([lower])
    if kind == "slide":
        return np.array([lower, upper])
    ratio = min(chord_tol_m / max(reach_m, 1e-9), 1.0)
    step = min(2.0 * math.acos(1.0 - ratio), max_step_rad)
    n = max(1, int(math.ceil((upper - lower) / step - 1e-9)))
    return np.linspace(lower, upper, n + 1)


def dedupe_points(points: np.ndarray, tol_m: float = 1e-6) -> np.ndarray:
    """(M, 3) points with near-coincident ones (within ``tol_m``) merged.

    Points on a hinge edge do not move, and MuJoCo stores mesh vertices in float32, so the two
    poses of a hull share points up to ~1e-8 m; qhull then returns a hull that is not watertight.
    """
    from scipy.spatial import cKDTree

    pts = np.asarray(points, dtype=np.float64)
    drop = np.zeros(len(pts), dtype=bool)
    for i, j in cKDTree(pts).query_pairs(tol_m):
        if not drop[min(i, j)]:
            drop[max(i, j)] = True
    return pts[~drop]


def swept_pieces(sim: SimModel, obj: str, part: str, values: np.ndarray) -> list:
    """Convex pieces (trimesh) of the moving hulls between consecutive ``values`` (world frame)."""
    import trimesh

    probe = JointProbe(sim, obj, part, SweepConfig(probe_m=sim.probe_m, rest_touch_m=min(sim.probe_m, 0.005)))
    states = []
    for q in values:
        probe._set_state(float(q))
        states.append([sim.geom_points(int(g)) for g in probe.moving_geoms])
    probe.restore()
    pieces = []
    pairs = [(0, 0)] if len(states) == 1 else [(k, k + 1) for k in range(len(states) - 1)]
    for a, b in pairs:
        for ga, gb in zip(states[a], states[b]):
            pts = dedupe_points(np.concatenate([ga, gb]))
            try:
                pieces.append(trimesh.convex.convex_hull(pts))
            except Exception as exc:  # qhull on degenerate points
                log.warning("swept volume %s/%s: skipped a degenerate piece (%s)", obj, part, exc)
    return pieces


def union_pieces(pieces: list) -> tuple[object, bool]:
    """(mesh, watertight): the manifold3d union of convex pieces, or their concatenation if it fails."""
    import trimesh

    if not pieces:
        raise SimCheckError("swept volume: no pieces to merge")
    try:
        mesh = trimesh.boolean.union(pieces, engine="manifold")
        if mesh.is_watertight and len(mesh.faces):
            return mesh, True
        log.warning("swept volume: manifold union is not watertight; returning the concatenated pieces")
    except Exception as exc:
        log.warning("swept volume: manifold union failed (%s); returning the concatenated pieces", exc)
    return trimesh.util.concatenate(pieces), False


@dataclass(frozen=True)
class SweptVolume:
    """A joint's swept volume: ``mesh`` (world frame, m), the sampled ``values``, ``watertight``."""

    object: str
    part: str
    lower: float
    upper: float
    values: np.ndarray
    mesh: object
    watertight: bool
    n_pieces: int
    seconds: float


def swept_volume(
    sim: SimModel,
    obj: str,
    part: str,
    lower: float,
    upper: float,
    chord_tol_m: float = 0.002,
    max_step_rad: float = math.radians(10.0),
) -> SweptVolume:
    """The union of the part's (and its children's) hulls over [lower, upper] (model joint units)."""
    t0 = time.perf_counter()
    lower, upper = _check_interval(lower, upper, f"swept volume {obj}/{part}")
    check_finite(chord_tol_m, "chord_tol_m")
    if chord_tol_m <= 0:
        raise SimCheckError(f"swept volume: chord_tol_m must be > 0, got {chord_tol_m}")
    probe = JointProbe(sim, obj, part, SweepConfig(probe_m=sim.probe_m, rest_touch_m=min(sim.probe_m, 0.005)))
    values = swept_samples(probe.kind, lower, upper, probe.reach(), chord_tol_m, max_step_rad)
    pieces = swept_pieces(sim, obj, part, values)
    mesh, watertight = union_pieces(pieces)
    return SweptVolume(obj, part, lower, upper, values, mesh, watertight, len(pieces), time.perf_counter() - t0)
