"""Correct vs corrupted joints on a library of objects: the data behind AUC and the fusion fit.

Corruptions of a ground-truth joint (the errors a joint predictor makes):

- ``axis_rot90``: the axis rotated by 90 degrees (onto a perpendicular chosen by the seed:
  one of the object-frame axes perpendicular to it when the axis is axis-aligned);
- ``origin_wrong_edge``: a revolute origin mirrored through the part's box centre, across the
  axis (a door hinged on its opposite edge);
- ``range_flipped``: [lower, upper] -> [-upper, -lower] (opens the wrong way);
- ``prismatic_to_revolute``: a prismatic joint made revolute about its own axis through the
  part's centre, range [0, pi/2].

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

from funart.errors import SimCheckError
from funart.scene import ArticulatedObject, Joint, Part, SceneGraph
from funart.sim_check.runner import CheckConfig, build_sim, check_joint

log = logging.getLogger(__name__)

CORRUPTIONS: tuple[str, ...] = ("axis_rot90", "origin_wrong_edge", "range_flipped", "prismatic_to_revolute")


def _perpendicular(axis: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A unit vector perpendicular to ``axis``: an object-frame axis if one is, else a random one."""
    axis = axis / np.linalg.norm(axis)
    cands = [e for e in np.eye(3) if abs(float(np.dot(e, axis))) < 1e-6]
    if cands:
        return cands[int(rng.integers(len(cands)))]
    v = rng.normal(size=3)
    v -= np.dot(v, axis) * axis
    return v / np.linalg.norm(v)


def corrupt_joint(joint: Joint, part_mesh, kind: str, rng: np.random.Generator) -> Joint | None:
    """The corrupted copy of ``joint`` (object frame), or None when ``kind`` does not apply."""
    if joint.type == "fixed":
        return None
    axis = joint.axis_array
    if kind == "axis_rot90":
        return Joint(joint.type, tuple(_perpendicular(axis, rng)), joint.origin, joint.lower, joint.upper, joint.parent)
    if kind == "origin_wrong_edge":
        if joint.type != "revolute" or part_mesh is None:
            return None
        c = part_mesh.bounds.mean(0)
        o = joint.origin_array
        d = c - o
        d_perp = d - np.dot(d, axis) * axis
        if np.linalg.norm(d_perp) < 1e-3:  # the axis passes through the centre: no other edge
            return None
        return Joint(joint.type, joint.axis, tuple(o + 2 * d_perp), joint.lower, joint.upper, joint.parent)
    if kind == "range_flipped":
        if joint.limits is None or joint.upper == -joint.lower:
            return None
        return joint.with_limits(-joint.upper, -joint.lower)
    if kind == "prismatic_to_revolute":
        if joint.type != "prismatic" or part_mesh is None:
            return None
        return Joint("revolute", joint.axis, tuple(part_mesh.bounds.mean(0)), 0.0, math.pi / 2, joint.parent)
    raise SimCheckError(f"unknown corruption {kind!r}, expected one of {list(CORRUPTIONS)}")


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


def _timed_check(sim, obj, part, config):
    t0 = time.perf_counter()
    sweep = check_joint(sim, obj, part, config)
    return sweep, time.perf_counter() - t0


def joint_cases(
    obj: ArticulatedObject,
    collision,
    config: CheckConfig = CheckConfig(include_room=False),
    corruptions: Sequence[str] = CORRUPTIONS,
    seed: int = 0,
    on_case: Callable[[Case], None] | None = None,
) -> list[Case]:
    """Sweep every movable ground-truth joint of ``obj`` and each applicable corruption of it.

    collision: the object's SceneCollision (ground-truth hulls). One MuJoCo model per variant
    (the joint lives in the model); the object is checked alone (no room).
    """
    rng = np.random.default_rng([seed, 7])
    cases: list[Case] = []
    scene = SceneGraph(obj.name, [obj])
    sim, _ = build_sim(scene, collision, config)
    for part in obj.movable_parts:
        cases.append(_case(obj, part, "gt", *_timed_check(sim, obj, part, config)))
        if on_case:
            on_case(cases[-1])
        for kind in corruptions:
            bad = corrupt_joint(part.joint, part.mesh, kind, rng)
            if bad is None:
                continue
            obj_bad = _with_joint(obj, part.name, bad)
            sim_bad, _ = build_sim(SceneGraph(obj.name, [obj_bad]), collision, config)
            cases.append(_case(obj, part, kind, *_timed_check(sim_bad, obj_bad, obj_bad.part(part.name), config)))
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
