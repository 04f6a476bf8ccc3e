"""Joint sweeps: step one joint through its range (others at rest) and record its contacts.

For every sample q the model runs ``mj_kinematics`` + ``mj_collision``; the contacts of the
moving subtree (the part's body and its descendants) against everything else are read as
arrays and reduced per sample. Contacts already present at rest are subtracted: a pair's
*excess penetration* is ``min(rest_dist, 0) - dist`` (pairs not within the probe at rest have
rest_dist = +inf, i.e. reference 0), and a sample *collides* when some pair's excess
penetration exceeds ``penetration_tol_m``. So a drawer whose hulls overlap its carcass by 3 mm
at rest is fine while the overlap stays, but a door turning the wrong way into the carcass it
touches at rest collides as soon as it sinks in by more than the tolerance. Where the authored
meshes of two bodies overlapped at rest by d before the exporter trimmed the overlap away
(``SimModel.rest_overlap_m``: a door's back sunk 6 mm into its frame's front sheets), every pair
of those two bodies is measured against d (up to ``authored_overlap_max_m``): the trimmed
geometry no longer overlaps, but the meshes are only that precise, so a neighbouring piece
meeting the part as deep as the authored overlap is the same interference, not a blockage. Contacts within
min(max(``hinge_zone_m``, t), ``hinge_zone_rel`` * reach) of a revolute axis are ignored, t = the
moving geometry's thickness across the axis (``hinge_thickness``): the edge of a door turns within
its own thickness of the hinge line (knuckles, a chamfer, a frame rebate, coarse hulls of both),
so contacts there are the hinge's; capped by the reach so that a small part keeps its contacts.

Step size: the farthest point of the moving geometry travels at most ``step_m`` per sample,
``step_m = clip(0.5 * thinnest moving hull extent, min_step_m, max_step_m)`` (so nothing
tunnels through a hull), and at most ``max_step_rad`` for rotations. Samples start at rest and
go outward in each direction; the first collision in each direction is refined by bisection.

Every overlapping pair (moving geom, partner geom) is also recorded over the sweep
(``PairPenetration``: its overlap at rest, its deepest overlap and where, its largest excess), so
a report can name the worst penetration of each joint per partner body (``JointSweep.partners``).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from funart.errors import SimCheckError, shown
from funart.sim_check.model import KIND_NONE, KIND_OBJECT, KIND_OBSTACLE, KIND_ROOM, PARTNER_CLASSES, SimModel
from funart.sim_check.pairs import PairPenetration, PairReference, PairTracker

log = logging.getLogger(__name__)

# partner-class codes (index into PARTNER_CLASSES), -1 = internal to the moving subtree / ignored
_PARENT, _SIBLING, _OBJECT, _ROOM, _OBSTACLE = range(5)


@dataclass(frozen=True)
class SweepConfig:
    """Sampling and contact-classification settings (m, rad)."""

    probe_m: float = 0.01
    """contacts are reported up to this distance (geom gap): the clearance horizon (a larger
    probe costs time: every hull pair within it gets a distance computation)"""
    penetration_tol_m: float = 0.002
    """excess penetration beyond rest that counts as a collision (hull approximation noise)"""
    rest_touch_m: float = 0.005
    """pairs closer than this at rest are 'adjacent at rest' and left out of the clearance"""
    max_step_m: float = 0.005
    """largest travel of the moving geometry's farthest point per sample"""
    min_step_m: float = 0.001
    max_step_rad: float = math.radians(2.0)
    max_samples_per_direction: int = 1000
    refine_iters: int = 6
    """bisection steps refining each direction's first-contact value"""
    near_rest_travel_m: float = 0.02
    """a first contact within this travel of the farthest point counts as 'next to rest'"""
    hinge_zone_m: float = 0.02
    """contacts closer than min(max(hinge_zone_m, the part's thickness across the axis),
    hinge_zone_rel * reach) to a revolute axis are ignored: hinge hardware and hull
    approximations overlap there, and a point that near the axis barely moves (relative, so that
    a small knob keeps its contacts)"""
    hinge_zone_rel: float = 0.1
    authored_overlap_max_m: float = 0.03
    """the authored rest overlap of two bodies (``SimModel.rest_overlap_m``) is discounted up to
    this depth: deeper is not authoring slop but a part inside another, and counts in full"""

    def __post_init__(self) -> None:
        for name in ("probe_m", "penetration_tol_m", "rest_touch_m", "max_step_m", "min_step_m", "max_step_rad", "near_rest_travel_m", "hinge_zone_m", "hinge_zone_rel",
                     "authored_overlap_max_m"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise SimCheckError(f"SweepConfig.{name}: expected a finite number >= 0, got {shown(v)}")
        if self.min_step_m <= 0 or self.max_step_m < self.min_step_m or self.max_step_rad <= 0:
            raise SimCheckError(
                f"SweepConfig: need 0 < min_step_m <= max_step_m and max_step_rad > 0, got {self.min_step_m}, {self.max_step_m}, {self.max_step_rad}"
            )
        if self.max_samples_per_direction < 2 or self.refine_iters < 0:
            raise SimCheckError("SweepConfig: max_samples_per_direction must be >= 2 and refine_iters >= 0")
        if self.probe_m < self.rest_touch_m:
            raise SimCheckError(f"SweepConfig: probe_m ({self.probe_m}) must be >= rest_touch_m ({self.rest_touch_m})")


@dataclass(frozen=True)
class Contact:
    """A blocking contact: joint value (rad or m), partner body/geom, its class, excess depth (m)."""

    value: float
    partner: str
    partner_class: str
    penetration_m: float
    geom: str


@dataclass(frozen=True)
class MirrorSweep:
    """Summary of the sweep of the mirrored range [-upper, -lower] (direction diagnosis)."""

    lower: float
    upper: float
    free_range: tuple[float, float]
    free_fraction: float
    first_contact: Contact | None
    blocked_near_rest: bool


@dataclass(frozen=True)
class JointSweep:
    """The sweep of one joint over [lower, upper] (joint units: rad or m), all others at rest.

    Per-sample arrays (S,) over ``values`` (ascending, includes 0): ``min_distance`` (smallest
    signed distance of any moving-subtree pair, m; inf when nothing is within the probe),
    ``clearance`` (the same over pairs not adjacent at rest), ``penetration`` (largest excess
    penetration beyond rest or the two bodies' authored rest overlap, m, >= 0), ``collided`` (penetration > tolerance), ``partner`` /
    ``partner_class`` (worst pair's partner: deepest when colliding, else nearest; "" when none).
    ``free_range``: the largest collision-free interval containing rest, within [lower, upper].
    ``first_contact_upper`` / ``_lower``: first blocking contact going up from rest / down.
    """

    object: str
    part: str
    joint_type: str
    lower: float
    upper: float
    values: np.ndarray
    min_distance: np.ndarray
    clearance: np.ndarray
    penetration: np.ndarray
    collided: np.ndarray
    partner: tuple[str, ...]
    partner_class: tuple[str, ...]
    free_range: tuple[float, float]
    first_contact_upper: Contact | None
    first_contact_lower: Contact | None
    max_penetration_m: float
    max_penetration_partner: str
    min_clearance_m: float
    free_fraction: float
    step: float
    reach_m: float
    """distance of the moving geometry's farthest point from the axis (revolute) or 1 (prismatic)"""
    seconds: float
    flags: tuple[str, ...] = ()
    confidence: float | None = None
    rest_parent_distance_m: float | None = None
    mirror: MirrorSweep | None = None
    notes: dict[str, Any] = field(default_factory=dict)
    penetrations: tuple[PairPenetration, ...] = ()
    """every pair that overlapped at some sample, deepest first"""

    @property
    def n_samples(self) -> int:
        return int(len(self.values))

    def partners(self) -> list[PairPenetration]:
        """The deepest overlapping pair per partner (body, room or obstacle geom), deepest first;
        ``rest_m`` and ``excess_m`` are the largest over that partner's pairs."""
        out: dict[str, PairPenetration] = {}
        for p in self.penetrations:  # deepest first: the first pair of a partner is its worst
            old = out.get(p.partner)
            out[p.partner] = p if old is None else replace(old, rest_m=max(old.rest_m, p.rest_m), excess_m=max(old.excess_m, p.excess_m))
        return list(out.values())

    def blocked_near_rest(self, direction: int, near_travel_m: float) -> bool:
        """True when the first contact going ``direction`` (+1 / -1) is within the near-rest travel."""
        c = self.first_contact_upper if direction > 0 else self.first_contact_lower
        return c is not None and abs(c.value) * self.reach_m <= near_travel_m + 1e-12

    def negated(self) -> "JointSweep":
        """The same sweep expressed for the joint with the opposite axis (q -> -q)."""

        def flip(c: Contact | None) -> Contact | None:
            return None if c is None else replace(c, value=-c.value)

        mirror = self.mirror
        if mirror is not None:
            mirror = replace(
                mirror, lower=-mirror.upper, upper=-mirror.lower, free_range=(-mirror.free_range[1], -mirror.free_range[0]), first_contact=flip(mirror.first_contact)
            )
        return replace(
            self,
            lower=-self.upper,
            upper=-self.lower,
            values=-self.values[::-1],
            min_distance=self.min_distance[::-1],
            clearance=self.clearance[::-1],
            penetration=self.penetration[::-1],
            collided=self.collided[::-1],
            partner=self.partner[::-1],
            partner_class=self.partner_class[::-1],
            free_range=(-self.free_range[1], -self.free_range[0]),
            first_contact_upper=flip(self.first_contact_lower),
            first_contact_lower=flip(self.first_contact_upper),
            mirror=mirror,
            penetrations=tuple(replace(p, value=-p.value) for p in self.penetrations),
        )

    def to_dict(self) -> dict:
        """JSON-ready dict (inf -> None)."""

        def num(x):
            x = float(x)
            return x if math.isfinite(x) else None

        def arr(a):
            return [num(v) for v in np.asarray(a, dtype=np.float64)]

        def contact(c):
            return None if c is None else {k: (num(v) if isinstance(v, float) else v) for k, v in asdict(c).items()}

        mirror = None
        if self.mirror is not None:
            mirror = {
                "lower": self.mirror.lower, "upper": self.mirror.upper, "free_range": list(self.mirror.free_range),
                "free_fraction": self.mirror.free_fraction, "first_contact": contact(self.mirror.first_contact),
                "blocked_near_rest": self.mirror.blocked_near_rest,
            }
        return {
            "object": self.object, "part": self.part, "joint_type": self.joint_type,
            "lower": self.lower, "upper": self.upper, "n_samples": self.n_samples, "step": self.step, "reach_m": self.reach_m,
            "free_range": list(self.free_range), "free_fraction": self.free_fraction,
            "first_contact_upper": contact(self.first_contact_upper), "first_contact_lower": contact(self.first_contact_lower),
            "max_penetration_m": self.max_penetration_m, "max_penetration_partner": self.max_penetration_partner,
            "min_clearance_m": num(self.min_clearance_m), "rest_parent_distance_m": None if self.rest_parent_distance_m is None else num(self.rest_parent_distance_m),
            "flags": list(self.flags), "confidence": self.confidence, "seconds": self.seconds,
            "mirror": mirror, "notes": self.notes,
            "partners": [asdict(p) for p in self.partners()],  # (every pair stays in memory: a cell part has hundreds)
            "samples": {
                "values": arr(self.values), "min_distance": arr(self.min_distance), "clearance": arr(self.clearance),
                "penetration": arr(self.penetration), "collided": [bool(c) for c in self.collided],
                "partner": list(self.partner), "partner_class": list(self.partner_class),
            },
        }


@dataclass(frozen=True)
class _Sample:
    min_distance: float
    clearance: float
    penetration: float
    collided: bool
    partner: int  # geom id (cell sweeps: partner code), -1 = none
    own: int
    unknown: float = 0.0
    """fraction of the moving geometry in space never observed (cell sweeps with an unknown grid)"""
    hits: int = 0
    """moving cells overlapping something (cell sweeps)"""


_EMPTY = _Sample(np.inf, np.inf, 0.0, False, -1, -1)


def hinge_thickness(points: np.ndarray, axis: np.ndarray) -> float:
    """Thickness (m) of (N, 3) points across a rotation axis: the smaller principal extent of
    their projection onto the plane perpendicular to the unit ``axis`` (a door's thickness,
    handle included, for its hinge axis); 0 for fewer than 3 points."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(p) < 3:
        return 0.0
    a = np.asarray(axis, dtype=np.float64)
    q = p - np.outer(p @ a, a)
    q = q - q.mean(axis=0)
    _, _, vt = np.linalg.svd(q, full_matrices=False)
    return float(np.ptp(q @ vt[1]))


class JointProbe:
    """Evaluates one joint of a SimModel at joint values q (others at the start state).

    Holds the moving-subtree mask, each geom's partner class for this joint and the pair
    reference taken at the start state (by default all joints at rest).
    """

    def __init__(self, sim: SimModel, obj: str, part: str, config: SweepConfig, q_start: dict[int, float] | None = None,
                 ignore_geoms: tuple[int, ...] = ()):
        self.sim, self.config = sim, config
        self.obj, self.part = obj, part
        m = sim.model
        self.joint = sim.joint_id(obj, part)
        self.body = int(m.jnt_bodyid[self.joint])
        if self.body != sim.part_body(obj, part):
            raise SimCheckError(f"joint {obj}__{part} is not on body {obj}__{part} in the MuJoCo model")
        self.q_start = dict(q_start or {})
        self.start_value = float(self.q_start.get(self.joint, 0.0))
        self.kind, _, _ = sim.joint_frame(self.joint)
        moving_bodies = sim.subtree(self.body)
        self.moving_body = np.zeros(m.nbody, dtype=bool)
        self.moving_body[moving_bodies] = True
        self.moving_geoms = sim.body_geoms(moving_bodies)
        if len(self.moving_geoms) == 0:
            raise SimCheckError(f"{obj}/{part}: the part has no collision geoms (nothing to sweep)")
        self.moving_geom = self.moving_body[m.geom_bodyid]  # (G,) bool
        self.moving_row = np.full(m.ngeom, -1, dtype=np.int64)  # geom -> row of the rest matrix
        self.moving_row[self.moving_geoms] = np.arange(len(self.moving_geoms))
        self.parent_body = int(m.body_parentid[self.body])
        self.parent_geoms = sim.body_geoms([self.parent_body])
        self.partner_class = self._partner_classes()
        self.partner_class[list(ignore_geoms)] = -1  # not obstacles of this joint (a jointed FIE's wrap in its owner's hulls)
        self._token = object()  # identifies this probe's collision mask on the model
        self._qpos_start = [(int(m.jnt_qposadr[j]), float(v)) for j, v in self.q_start.items()]
        self._qadr = int(m.jnt_qposadr[self.joint])
        self._set_state(self.start_value)
        self.reference = PairReference.at_current_state(sim)
        self.rest_matrix = self._rest_matrix()
        self.axis_world, self.anchor_world = sim.joint_frame(self.joint)[1:]
        self.rest_points = sim.points_of(self.moving_geoms)
        # the axis line in the world is fixed while this joint moves (its parent is at rest)
        self._hinge = self.kind == "hinge" and config.hinge_zone_m > 0 and config.hinge_zone_rel > 0
        if self._hinge:
            zone = max(config.hinge_zone_m, hinge_thickness(self.rest_points, self.axis_world))
            self._hinge_r2 = min(zone, config.hinge_zone_rel * self.reach()) ** 2
        else:
            self._hinge_r2 = 0.0
        self.pairs = PairTracker(m.ngeom)  # every overlapping (own, partner) pair seen
        authored = np.minimum(getattr(sim, "rest_overlap_m", np.zeros((m.nbody, m.nbody))), config.authored_overlap_max_m)
        self._authored = authored if authored.any() else None  # (B, B) authored rest overlap per body pair

    def _rest_matrix(self) -> np.ndarray:
        """(M, G) rest distance of (moving geom row, partner geom); +inf where not in contact."""
        G = self.sim.model.ngeom
        mat = np.full((len(self.moving_geoms), G), np.inf)
        ref = self.reference
        if len(ref.keys):
            a, b = ref.keys // ref.ngeom, ref.keys % ref.ngeom
            ra, rb = self.moving_row[a], self.moving_row[b]
            one = (ra >= 0) != (rb >= 0)
            own = np.where(ra >= 0, ra, rb)[one]
            other = np.where(ra >= 0, b, a)[one]
            mat[own, other] = ref.dist[one]
        return mat

    def _partner_classes(self) -> np.ndarray:
        sim, m = self.sim, self.sim.model
        own_obj = sim.body_object[self.body]
        cls = np.full(m.ngeom, -1, dtype=np.int64)
        gb = m.geom_bodyid
        kind = sim.geom_kind
        cls[kind == KIND_ROOM] = _ROOM
        cls[kind == KIND_OBSTACLE] = _OBSTACLE
        obj_geom = kind == KIND_OBJECT
        cls[obj_geom & (sim.geom_object != own_obj)] = _OBJECT
        same = obj_geom & (sim.geom_object == own_obj)
        cls[same] = _SIBLING
        cls[same & (gb == self.parent_body)] = _PARENT
        cls[self.moving_body[gb]] = -1  # internal to the moving subtree
        cls[kind == KIND_NONE] = -1
        return cls

    def _set_state(self, value: float) -> None:
        import mujoco

        sim = self.sim
        # only pairs with the moving subtree can change; another probe may have set its own mask
        sim.set_active(self.moving_geoms, self._token)
        qpos = sim.data.qpos
        qpos[:] = 0.0
        for adr, v in self._qpos_start:
            qpos[adr] = v
        qpos[self._qadr] = value
        mujoco.mj_kinematics(sim.model, sim.data)

    def reach(self) -> float:
        """Largest distance (m) of the moving geometry from the joint axis (1.0 for slides)."""
        if self.kind == "slide":
            return 1.0
        from funart.geometry import point_line_distance

        return float(max(point_line_distance(self.rest_points, self.anchor_world, self.axis_world).max(), 1e-6))

    def step(self) -> float:
        """Joint step (rad or m) so the farthest point travels at most the step length."""
        c = self.config
        thin = self.sim.thinnest_extent(self.moving_geoms)
        step_m = float(np.clip(0.5 * thin if np.isfinite(thin) else c.max_step_m, c.min_step_m, c.max_step_m))
        if self.kind == "slide":
            return step_m
        return min(step_m / self.reach(), c.max_step_rad)

    def evaluate(self, value: float) -> _Sample:
        """Contacts of the moving subtree at joint value ``value`` reduced to one sample.

        Vectorised over d.contact: (n, 2) geom ids and (n,) dist; a few numpy ops per sample.
        """
        self._set_state(value)
        self.sim.detect_contacts()  # may swap sim.model / sim.data for ones with a larger arena
        d = self.sim.data
        n = d.ncon
        if n == 0:
            return _EMPTY
        g = d.contact.geom[:n]
        dist = d.contact.dist[:n]
        # the collision mask pairs every contact with a moving geom; when geom[1] moves, it is ours
        flip = self.moving_geom[g[:, 1]]
        own = np.where(flip, g[:, 1], g[:, 0])
        partner = np.where(flip, g[:, 0], g[:, 1])
        keep = self.partner_class[partner] >= 0  # drops pairs inside the moving subtree
        if self._hinge:  # ignore the hinge zone around a revolute axis
            rel = d.contact.pos[:n] - self.anchor_world
            radial = rel - np.outer(rel @ self.axis_world, self.axis_world)
            keep &= np.einsum("ij,ij->i", radial, radial) > self._hinge_r2
        if not keep.all():
            if not keep.any():
                return _EMPTY
            own, partner, dist = own[keep], partner[keep], dist[keep]
        rest = self.rest_matrix[self.moving_row[own], partner]
        reference = np.minimum(rest, 0.0)
        if self._authored is not None:
            gb = self.sim.model.geom_bodyid
            reference = np.minimum(reference, -self._authored[gb[own], gb[partner]])
        excess = reference - dist
        overlapping = dist < 0
        if overlapping.any():
            self._track(value, own[overlapping], partner[overlapping], dist[overlapping], rest[overlapping], excess[overlapping])
        i_pen = int(excess.argmax())
        pen = max(float(excess[i_pen]), 0.0)
        collided = pen > self.config.penetration_tol_m
        free = rest > self.config.rest_touch_m
        clearance = float(dist[free].min()) if free.any() else np.inf
        i_min = int(dist.argmin())
        i = i_pen if collided else i_min
        return _Sample(float(dist[i_min]), clearance, pen, bool(collided), int(partner[i]), int(own[i]))

    def _track(self, value: float, own: np.ndarray, partner: np.ndarray, dist: np.ndarray, rest: np.ndarray, excess: np.ndarray) -> None:
        self.pairs.update(value, own, partner, dist, rest, excess)

    def penetrations(self) -> tuple[PairPenetration, ...]:
        """Every pair that overlapped at an evaluated state, deepest first."""
        return self.pairs.records(self.sim, self.partner_class)

    def contact(self, value: float, s: _Sample) -> Contact:
        sim = self.sim
        cls = PARTNER_CLASSES[int(self.partner_class[s.partner])]
        return Contact(float(value), sim.partner_label(s.partner), cls, float(s.penetration), sim.geom_names[s.own])

    def partner_info(self, s: _Sample) -> tuple[str, str]:
        """(partner label, partner class) of a sample's worst pair."""
        return self.sim.partner_label(s.partner), PARTNER_CLASSES[int(self.partner_class[s.partner])]

    def restore(self) -> None:
        self._set_state(self.start_value)


def direction_values(extent: float, step: float, max_samples: int) -> np.ndarray:
    """(n,) values 0 < step, 2 step, ..., extent (last exactly ``extent``); empty for extent 0."""
    extent = float(extent)
    if extent <= 0:
        return np.zeros(0)
    n = int(math.ceil(extent / step - 1e-9))
    if n > max_samples:
        log.warning("sweep: %d samples needed for extent %.4g at step %.4g; capped at %d", n, extent, step, max_samples)
        n = max_samples
    return extent * np.arange(1, n + 1) / n


def _check_interval(lower: float, upper: float, where: str) -> tuple[float, float]:
    for name, v in (("lower", lower), ("upper", upper)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)) or not math.isfinite(float(v)):
            raise SimCheckError(f"{where}: {name} limit must be a finite number, got {shown(v)}")
    lower, upper = float(lower), float(upper)
    if lower > upper:
        raise SimCheckError(f"{where}: lower limit {lower} > upper limit {upper}")
    return lower, upper


def refine_first_contact(probe: JointProbe, free: float, hit: float, hit_sample: _Sample, iters: int) -> tuple[float, float, _Sample]:
    """Bisect ``iters`` times between a free joint value and a colliding one (the first contact
    lies between two samples): (last free value, first colliding value, its sample)."""
    lo, hi = free, hit
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        sm = probe.evaluate(mid)
        if sm.collided:
            hi, hit_sample = mid, sm
        else:
            lo = mid
    return lo, hi, hit_sample


def _sweep_direction(probe: JointProbe, values: np.ndarray, sign: int, samples: list, refine_iters: int) -> tuple[float, Contact | None]:
    """Walk ``sign * values`` outward from the start; append (q, _Sample); return (last free q, first contact)."""
    start = probe.start_value
    last_free = start
    first: Contact | None = None
    qs = start + sign * np.asarray(values, dtype=np.float64)
    batch = probe.evaluate_many(qs) if hasattr(probe, "evaluate_many") else None
    for k, q in enumerate(map(float, qs)):
        s = batch[k] if batch is not None else probe.evaluate(q)
        samples.append((q, s))
        if s.collided and first is None:
            last_free, hi, hit = refine_first_contact(probe, last_free, q, s, refine_iters)
            first = probe.contact(hi, hit)
        if first is None:
            last_free = q
    return last_free, first


def sweep_joint(
    sim: SimModel,
    obj: str,
    part: str,
    lower: float,
    upper: float,
    config: SweepConfig = SweepConfig(),
    joint_type: str | None = None,
    q_start: dict[int, float] | None = None,
    ignore_geoms: tuple[int, ...] = (),
) -> JointSweep:
    """Sweep joint ``{obj}__{part}`` of ``sim`` over [lower, upper] (rad or m), others at rest;
    ``ignore_geoms``: geoms that are no obstacle of this joint.

    The interval is widened to contain the start value (0 unless ``q_start`` says otherwise);
    sampling goes outward from it in both directions. Returns a JointSweep without flags or
    confidence (``funart.sim_check.runner`` adds those).
    """
    lower, upper = _check_interval(lower, upper, f"sweep {obj}/{part}")
    t0 = time.perf_counter()
    probe = JointProbe(sim, obj, part, config, q_start, ignore_geoms)
    return sweep_probe(probe, lower, upper, config, joint_type, t0)


def sweep_probe(probe, lower: float, upper: float, config: SweepConfig = SweepConfig(), joint_type: str | None = None,
                t0: float | None = None) -> JointSweep:
    """Sweep a probe (``JointProbe`` on MuJoCo, ``cells.CellProbe`` on cell geometry) over
    [lower, upper] outward from its start value; see ``sweep_joint``."""
    t0 = time.perf_counter() if t0 is None else t0
    lower, upper = _check_interval(lower, upper, f"sweep {probe.obj}/{probe.part}")
    start = probe.start_value
    lo, hi = min(lower, start), max(upper, start)
    step = probe.step()
    reach = probe.reach()
    up_vals = direction_values(hi - start, step, config.max_samples_per_direction)
    dn_vals = direction_values(start - lo, step, config.max_samples_per_direction)
    s0 = probe.evaluate(start)
    samples: list[tuple[float, _Sample]] = [(start, s0)]
    free_hi, first_up = _sweep_direction(probe, up_vals, +1, samples, config.refine_iters)
    free_lo, first_dn = _sweep_direction(probe, dn_vals, -1, samples, config.refine_iters)
    probe.restore()

    samples.sort(key=lambda t: t[0])
    values = np.array([q for q, _ in samples])
    ss = [s for _, s in samples]
    min_distance = np.array([s.min_distance for s in ss])
    clearance = np.array([s.clearance for s in ss])
    penetration = np.array([s.penetration for s in ss])
    collided = np.array([s.collided for s in ss], dtype=bool)
    info = [probe.partner_info(s) if s.partner >= 0 else ("", "") for s in ss]
    partner = tuple(i[0] for i in info)
    pclass = tuple(i[1] for i in info)
    in_free = (values >= free_lo - 1e-12) & (values <= free_hi + 1e-12)
    min_clear = float(clearance[in_free].min()) if in_free.any() else np.inf
    imax = int(np.argmax(penetration))
    span = hi - lo
    free_fraction = 1.0 if span <= 0 else float(np.clip((free_hi - free_lo) / span, 0.0, 1.0))
    notes: dict[str, Any] = {}
    unknown = np.array([s.unknown for s in ss])
    if unknown.any():
        notes["unknown_fraction"] = float(unknown[in_free].max()) if in_free.any() else float(unknown.max())
    return JointSweep(
        object=probe.obj,
        part=probe.part,
        joint_type=joint_type or ("prismatic" if probe.kind == "slide" else "revolute"),
        lower=lo,
        upper=hi,
        values=values,
        min_distance=min_distance,
        clearance=clearance,
        penetration=penetration,
        collided=collided,
        partner=partner,
        partner_class=pclass,
        free_range=(float(free_lo), float(free_hi)),
        first_contact_upper=first_up,
        first_contact_lower=first_dn,
        max_penetration_m=float(penetration[imax]),
        max_penetration_partner=partner[imax] if penetration[imax] > 0 else "",
        min_clearance_m=min_clear,
        free_fraction=free_fraction,
        step=float(step),
        reach_m=float(reach),
        seconds=time.perf_counter() - t0,
        penetrations=probe.penetrations(),
        notes=notes,
    )
