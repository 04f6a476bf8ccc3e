"""Correct vs corrupted joints on a library of objects: the data behind AUC and the fusion fit.

Corruptions of a ground-truth joint (the errors a joint predictor makes; ``corrupt_joint``):

- ``axis_rot90_a`` / ``_b``: the axis turned onto each of its two perpendiculars (the
  object-frame axes perpendicular to it when it is axis-aligned), origin and range kept;
- ``origin_wrong_edge``: a revolute origin mirrored through the part's box centre, across the
  axis (a door hinged on its opposite edge);
- ``origin_shifted``: a revolute / continuous origin moved across the axis by half the part's
  extent around it, in a direction drawn from the seed (an axis through the middle of a door,
  a knob turning about a point off its centre);
- ``range_reversed``: [lower, upper] -> [-upper, -lower] (opens the wrong way: a drawer pushed
  into its carcass);
- ``range_beyond``: the opening side extended past what the part can do: to 0.95 of a full
  turn for a revolute joint (a door or lid turning through its own carcass; half a turn is
  possible for a door hinged at an outer corner), the part's own depth along the slide more for
  a prismatic one (it leaves what holds it);
- ``prismatic_to_revolute``: a prismatic joint made revolute about its own axis through the
  part's centre, [0, pi/2];
- ``prismatic_to_hinge``: a prismatic part swung like a door about an edge of its face
  (vertical for a front face, in-plane for a top), opening outward, [0, pi/2];
- ``revolute_to_prismatic_axis``: a rotating part sliding along its own axis by 0.3 of its
  length (a door sliding along its hinge: it touches nothing);
- ``revolute_to_prismatic_normal``: a rotating part pulled straight out along its face's
  normal as far as its farthest point swung (at most 0.5 m; a knob by its own depth).

``joint_cases`` sweeps each ground-truth joint and each applicable corruption (only the one
joint is changed; the hulls are the ground truth's) and returns one ``Case`` per joint variant.

The calibration set with real predictor scores (a predictor's joints labelled by the evaluator)
is built where the predictions are made, ``funart.train.fusion.prediction_cases``, so this
checker does not depend on what it checks; ``fit_fusion`` on such cases (every ``Case`` with a
``predictor`` score) fits the two-feature fusion (kind "logistic2") instead of calibrating the
simulation alone.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from funart.errors import SimCheckError, listed
from funart.scene import ArticulatedObject, Joint, Part, SceneGraph
from funart.sim_check.runner import CheckConfig, build_sim, check_joint

log = logging.getLogger(__name__)

CORRUPTIONS: tuple[str, ...] = (
    "axis_rot90_a",
    "axis_rot90_b",
    "origin_wrong_edge",
    "origin_shifted",
    "range_reversed",
    "range_beyond",
    "prismatic_to_revolute",
    "prismatic_to_hinge",
    "revolute_to_prismatic_axis",
    "revolute_to_prismatic_normal",
)
"""The corruption set (module docstring); ``LEGACY_CORRUPTIONS`` are the four used until issue 18."""
LEGACY_CORRUPTIONS: tuple[str, ...] = ("axis_rot90_a", "origin_wrong_edge", "range_reversed", "prismatic_to_revolute")


def perpendiculars(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors perpendicular to ``axis`` and to each other: the object-frame axes
    perpendicular to it (in index order) when it is axis-aligned, else a fixed orthonormal pair."""
    axis = axis / np.linalg.norm(axis)
    cands = [e for e in np.eye(3) if abs(float(np.dot(e, axis))) < 1e-6]
    if len(cands) == 2:
        return cands[0], cands[1]
    e = np.eye(3)[int(np.argmin(np.abs(axis)))]
    a = np.cross(axis, e)
    a /= np.linalg.norm(a)
    return a, np.cross(axis, a)


def _outward_sign(points: np.ndarray, axis: np.ndarray, origin: np.ndarray, normal: np.ndarray) -> float:
    """+1 when a small positive turn about (axis, origin) moves the points' centre along ``normal``."""
    from funart.geometry import rotation_about_axis

    c = points.mean(0)
    R = rotation_about_axis(axis, 0.05)
    return 1.0 if float((R @ (c - origin) + origin - c) @ normal) >= 0 else -1.0


def corrupt_joint(joint: Joint, geometry, kind: str, rng: np.random.Generator) -> Joint | None:
    """The corrupted copy of ``joint`` (object frame), or None when ``kind`` does not apply.

    geometry: the part's ``plausibility.PartGeometry`` (its points and exposure normal; None:
    only the corruptions that need no geometry apply).
    """
    if kind not in CORRUPTIONS:
        raise SimCheckError(f"unknown corruption {kind!r}, expected one of {listed(CORRUPTIONS)}")
    if joint.type == "fixed":
        return None
    axis = joint.axis_array / np.linalg.norm(joint.axis_array)
    pts = None if geometry is None else geometry.part
    rotating = joint.type in ("revolute", "continuous")
    if kind in ("axis_rot90_a", "axis_rot90_b"):
        perp = perpendiculars(axis)[0 if kind.endswith("_a") else 1]
        return Joint(joint.type, tuple(perp), joint.origin, joint.lower, joint.upper, joint.parent)
    if kind in ("range_reversed", "range_beyond"):
        if joint.limits is None:
            return None
        lo, hi = joint.limits
        if kind == "range_reversed":
            return None if hi == -lo else joint.with_limits(-hi, -lo)
        opening_up = hi >= -lo
        if joint.type == "revolute":  # most of a full turn: through whatever holds the part
            extra = max(1.9 * math.pi - (hi - lo), 0.0)
        elif pts is None:
            return None
        else:  # past the part's own depth along the slide: it leaves what holds it
            extra = float(np.ptp(pts @ axis))
        return joint.with_limits(lo, hi + extra) if opening_up else joint.with_limits(lo - extra, hi)
    if pts is None:
        return None
    centre = 0.5 * (pts.min(0) + pts.max(0))
    o = joint.origin_array
    if kind == "origin_wrong_edge":
        if joint.type != "revolute":
            return None
        d = centre - o
        d_perp = d - np.dot(d, axis) * axis
        if np.linalg.norm(d_perp) < 1e-3:  # the axis passes through the centre: no other edge
            return None
        return Joint(joint.type, joint.axis, tuple(o + 2 * d_perp), joint.lower, joint.upper, joint.parent)
    if kind == "origin_shifted":
        if not rotating:
            return None
        rel = pts - centre
        across = float(np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1).max())
        u, v = perpendiculars(axis)
        phi = float(rng.uniform(0.0, 2.0 * math.pi))
        shift = 0.5 * across * (math.cos(phi) * u + math.sin(phi) * v)
        return Joint(joint.type, joint.axis, tuple(o + shift), joint.lower, joint.upper, joint.parent)
    if kind == "prismatic_to_revolute":
        if joint.type != "prismatic":
            return None
        return Joint("revolute", joint.axis, tuple(centre), 0.0, math.pi / 2, joint.parent)
    n = geometry.normal
    if kind == "prismatic_to_hinge":
        if joint.type != "prismatic":
            return None
        up = np.array([0.0, 0.0, 1.0])
        hinge = up if abs(float(n @ up)) < 0.7 else perpendiculars(n)[0]
        side = np.cross(hinge, n)
        side /= np.linalg.norm(side)
        s = 1.0 if rng.uniform() < 0.5 else -1.0
        edge = centre + 0.5 * float(np.ptp(pts @ n)) * n + s * 0.5 * float(np.ptp(pts @ side)) * side
        sign = _outward_sign(pts, hinge, edge, n)
        return Joint("revolute", tuple(sign * hinge), tuple(edge), 0.0, math.pi / 2, joint.parent)
    if not rotating:
        return None
    from funart.geometry import point_line_distance

    reach = float(point_line_distance(pts, o, axis).max())
    span = 2.0 * math.pi if joint.type == "continuous" else float(joint.upper - joint.lower)
    if kind == "revolute_to_prismatic_axis":  # sliding along the hinge, a third of the part's length
        return Joint("prismatic", tuple(axis), tuple(centre), 0.0, 0.3 * float(np.ptp(pts @ axis)), joint.parent)
    # revolute_to_prismatic_normal: pulled straight out like a drawer, as far as its edge swung
    travel = float(np.ptp(pts @ n)) if joint.type == "continuous" else min(span * reach, 0.5)
    return Joint("prismatic", tuple(n), tuple(centre), 0.0, travel, joint.parent)


@dataclass(frozen=True)
class Case:
    """One swept joint variant: label 1 = ground truth, 0 = corrupted."""

    object: str
    category: str
    part: str
    variant: str  # "gt" or a corruption name
    label: int
    confidence: float
    free_fraction: float
    max_penetration_m: float
    flags: tuple[str, ...]
    seconds: float
    """time of the main sweep (s)"""
    n_samples: int
    check_seconds: float = 0.0
    """time of the whole check of the joint: sweep, mirror sweep, geometry checks (s)"""
    predictor: float | None = None
    extras: dict = field(default_factory=dict)


def _with_joint(obj: ArticulatedObject, part_name: str, joint: Joint) -> ArticulatedObject:
    parts = [replace(p, joint=joint) if p.name == part_name else p for p in obj.parts]
    return replace(obj, parts=parts)


def _case(obj: ArticulatedObject, part: Part, variant: str, sweep, check_seconds: float) -> Case:
    return Case(
        object=obj.name, category=obj.category, part=part.name, variant=variant, label=int(variant == "gt"),
        confidence=float(sweep.confidence), free_fraction=sweep.free_fraction, max_penetration_m=sweep.max_penetration_m,
        flags=tuple(sweep.flags), seconds=sweep.seconds, n_samples=sweep.n_samples, check_seconds=check_seconds,
        extras={"joint_type": sweep.joint_type},
    )


def joint_cases(
    obj: ArticulatedObject,
    collision,
    config: CheckConfig = CheckConfig(include_room=False),
    corruptions: Sequence[str] = CORRUPTIONS,
    seed: int = 0,
    on_case: Callable[[Case], None] | None = None,
    voxels=None,
) -> list[Case]:
    """Sweep every movable ground-truth joint of ``obj`` and each applicable corruption of it.

    collision: the object's SceneCollision (ground-truth hulls): one MuJoCo model per variant
    (the joint lives in the model). voxels: instead, the ``ObjectVoxels`` of an object whose
    parts are O-Voxel masks (collision None): every variant is swept on the same cells
    (``cells.CellWorld``). The object is checked alone (no room).
    """
    from funart.sim_check.plausibility import PartGeometry
    from funart.sim_check.priors import load_prior
    from funart.sim_check.runner import build_world

    rng = np.random.default_rng([seed, 7])
    cases: list[Case] = []
    scene = SceneGraph(obj.name, [obj])
    cells = None
    if voxels is not None:
        config = replace(config, engine="cells")
        sim, _ = build_world(scene, None, config, voxels={obj.name: voxels})
        cells = sim.objects[obj.name]
    else:
        sim, _ = build_sim(scene, collision, config)
    prior, points = load_prior(), {}

    def judge(world, o, part, joint, geometry):
        t0 = time.perf_counter()
        sweep = check_joint(world, o, part, config, joint=joint, geometry=geometry, prior=prior)
        return sweep, time.perf_counter() - t0

    for part in obj.movable_parts:
        geometry = PartGeometry.of(obj, part.name, cells, points=points)
        cases.append(_case(obj, part, "gt", *judge(sim, obj, part, None, geometry)))
        if on_case:
            on_case(cases[-1])
        for kind in corruptions:
            bad = corrupt_joint(part.joint, geometry, kind, rng)
            if bad is None:
                continue
            if cells is not None:  # any joint sweeps on the same cells
                sweep = judge(sim, obj, part, bad, geometry)
            else:
                obj_bad = _with_joint(obj, part.name, bad)
                sim_bad, _ = build_sim(SceneGraph(obj.name, [obj_bad]), collision, config)
                sweep = judge(sim_bad, obj_bad, obj_bad.part(part.name), None, geometry)
            cases.append(_case(obj, part, kind, *sweep))
            if on_case:
                on_case(cases[-1])
    return cases


def library_cases(
    objects: Sequence[ArticulatedObject],
    collision_config=None,
    cache_dir=None,
    config: CheckConfig = CheckConfig(include_room=False),
    seed: int = 0,
    progress: bool = False,
) -> tuple[list[Case], dict[str, float]]:
    """``joint_cases`` over many objects (hulls from funart.export's CoACD, cached); also the
    decomposition seconds per object."""
    from funart.export.collision import CollisionConfig, decompose_scene

    cc = collision_config or CollisionConfig()
    cases: list[Case] = []
    decomp: dict[str, float] = {}
    for i, obj in enumerate(objects):
        t0 = time.perf_counter()
        collision = decompose_scene(SceneGraph(obj.name, [obj]), cc, cache_dir=cache_dir, progress=progress)
        decomp[obj.name] = time.perf_counter() - t0
        cases.extend(joint_cases(obj, collision, config, seed=seed + i))
        log.info("%s: %d cases (%.1f s decomposition)", obj.name, len(cases), decomp[obj.name])
    return cases, decomp


def fit_fusion(cases: Sequence[Case], info: dict | None = None):
    """Fit the fusion coefficients (``funart.sim_check.confidence``) on labelled cases.

    Without predictor scores: P(correct | sim) = sigmoid(a + b logit(sim)) and the calibration
    prior; with predictor scores on every case: the 2-feature logistic regression.
    """
    from funart.sim_check.confidence import FusionModel, fit_logistic, logit, roc_auc

    y = np.array([c.label for c in cases], dtype=np.float64)
    s = np.array([c.confidence for c in cases])
    if len(cases) == 0 or y.min() == y.max():
        raise SimCheckError("fit_fusion: need cases of both labels (correct and wrong joints: GT and corrupted, or true and false positives)")
    meta = dict(info or {})
    meta.update({"n": len(cases), "n_correct": int(y.sum()), "n_wrong": int(len(y) - y.sum()), "auc_sim": roc_auc(s, y)})
    if all(c.predictor is not None for c in cases):
        p = np.array([c.predictor for c in cases])
        w = fit_logistic(np.stack([logit(p), logit(s)], 1), y)
        model = FusionModel(kind="logistic2", w=tuple(float(x) for x in w), info=meta)
        fused = np.array([model.fuse(float(a), float(b)) for a, b in zip(p, s)])
        meta.update({"auc_predictor": roc_auc(p, y), "auc_fused": roc_auc(fused, y)})  # on the fitting set: optimistic
        return model
    a, b = fit_logistic(logit(s)[:, None], y)
    prior = float(np.log(y.sum() / (len(y) - y.sum())))
    return FusionModel(kind="naive_bayes_logistic", a=float(a), b=float(b), prior_logit=prior, info=meta)
