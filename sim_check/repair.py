"""Simulation-backed joint repair: sweep the joints a predicted part could have, keep the best.

A predicted part's mask is often right while its joint is not: the hinge on the wrong edge, a
flap read as a door, a drawer read as a door. For each predicted mask-only part this module
builds the competing hypotheses from the part's own cells (``hypotheses``):

- the predicted joint itself ("as_predicted");
- a revolute hinge on each of the four boundary edges of the part's front face (the front is
  the exposure normal, ``plausibility.PartGeometry``, that the predicted joint opens,
  ``front_normal``): on an upright front the two
  vertical edges are doors, the bottom and top edges flaps; on a front facing up or down all
  four edges are lids;
- on an upright front, prismatic along the front normal (a drawer).

Each hypothesis is judged by ``verdict.check_joint`` on the object's O-Voxel cells with the
opening direction resolved (both motion directions swept, the freer kept), so the simulation
confidence, the flags and the motion prior are exactly those of ``funart check`` / ``funart
run``. The decision is the fused score (``confidence.FusionModel.fuse``): the predicted joint
is fused with the predictor's score p; the predictor gave no score to the alternatives, so
they share its doubt, ``min(p, (1 - p) / n_alternatives)`` each. The hypothesis with the
highest fused score wins; ties keep the predicted joint, and among tied alternatives the one
that keeps the predicted label (then its kind of motion) wins, the smallest change the
simulation cannot tell from the others. Every alternative and why it lost
(its fused score, confidence and flags) is recorded in ``part.extras["repair"]``.

Only mask-only parts on cells are repaired (the MuJoCo engine sweeps a part's own joint only);
ground-truth parts (no scores) and parts labelled knob / button / switch are never touched.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from funart.errors import SimCheckError, shown
from funart.scene import ArticulatedObject, Joint, Part
from funart.sim_check.confidence import FusionModel, load_fusion
from funart.sim_check.verdict import CheckConfig, check_joint

log = logging.getLogger(__name__)

AS_PREDICTED = "as_predicted"
NOT_REPAIRED_LABELS = ("knob", "button", "switch")
"""parts labelled as functional elements turn or press in place: no front edge to hinge on"""
_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class RepairConfig:
    """Settings of the repair (angles rad, lengths m)."""

    revolute_span_rad: float = math.pi / 2
    """range of a revolute hypothesis when the predicted joint is not revolute"""
    drawer_travel_frac: float = 0.7
    """travel of a prismatic hypothesis (when the predicted joint is not prismatic): this
    fraction of the depth from the part's front to its parent's back"""
    upright_cos: float = 0.7
    """a front whose normal has |n . up| below this is upright (doors, flaps, drawers), else
    it faces up or down (lids)"""
    same_axis_deg: float = 15.0
    same_line_rel: float = 0.2
    """an edge hypothesis within ``same_axis_deg`` of the predicted axis and (revolute) whose
    line passes within this fraction of the part's largest extent of it is the predicted joint
    again and is not swept twice"""
    min_gain: float = 0.0
    """an alternative replaces the predicted joint only when its fused score is higher by more
    than this"""

    def __post_init__(self) -> None:
        for name in ("revolute_span_rad", "drawer_travel_frac", "same_axis_deg", "same_line_rel"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise SimCheckError(f"RepairConfig.{name}: expected a positive number, got {shown(v)}")
        if not 0.0 < self.upright_cos < 1.0:
            raise SimCheckError(f"RepairConfig.upright_cos: expected a cosine in (0, 1), got {self.upright_cos!r}")
        if not (isinstance(self.min_gain, (int, float)) and 0.0 <= self.min_gain < 1.0):
            raise SimCheckError(f"RepairConfig.min_gain: expected a score difference in [0, 1), got {self.min_gain!r}")


@dataclass(frozen=True)
class Hypothesis:
    """One joint a part could have: a name ("as_predicted", "door_edge_b0", "flap_edge_a0",
    "lid_edge_b1", "drawer_front", ...), the joint (object frame) and the label it implies."""

    name: str
    joint: Joint
    label: str

    def to_dict(self) -> dict[str, Any]:
        j = self.joint
        return {"name": self.name, "label": self.label, "type": j.type, "axis": [float(a) for a in j.axis],
                "origin": [float(o) for o in j.origin], "limits": None if j.limits is None else [float(v) for v in j.limits]}


@dataclass(frozen=True)
class Outcome:
    """How one hypothesis fared: its simulation confidence and flags, the predictor score it
    was fused with, the fused score, and the joint to keep if it wins (direction resolved)."""

    hypothesis: Hypothesis
    predictor: float
    confidence: float | None
    fused: float | None
    flags: tuple[str, ...] = ()
    resolved: Joint | None = None
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {**self.hypothesis.to_dict(), "predictor": self.predictor, "confidence": self.confidence, "fused": self.fused,
                "flags": list(self.flags), "error": self.error}


@dataclass
class RepairDecision:
    """The repair of one part: every outcome (the predicted joint first), the winner, and why."""

    object: str
    part: str
    outcomes: list[Outcome]
    chosen: Outcome
    why: str
    lost: dict[str, str] = field(default_factory=dict)
    """alternative name -> why it lost"""

    @property
    def repaired(self) -> bool:
        return self.chosen.hypothesis.name != AS_PREDICTED

    def to_dict(self) -> dict[str, Any]:
        return {"repaired": self.repaired, "chosen": self.chosen.hypothesis.name, "why": self.why, "lost": dict(self.lost),
                "hypotheses": [o.to_dict() for o in self.outcomes]}


# ------------------------------------------------------------------------------------------------
# hypotheses
# ------------------------------------------------------------------------------------------------
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def front_frame(normal: np.ndarray, upright_cos: float) -> tuple[np.ndarray, np.ndarray, bool]:
    """(a, b, upright): two unit in-plane directions of the front with outward ``normal``; on an
    upright front a is up and b horizontal, else a / b are the object frame's x / y made
    perpendicular to the normal."""
    n = _unit(np.asarray(normal, dtype=np.float64))
    upright = abs(float(n @ _UP)) < upright_cos
    if upright:
        a = _unit(_UP - (_UP @ n) * n)
    else:
        x = np.array([1.0, 0.0, 0.0])
        a = _unit(x - (x @ n) * n)
    return a, np.cross(n, a), upright


def front_normal(normals, joint: Joint, cos_tol: float = 0.7) -> np.ndarray:
    """The part's front among its exposure normals (best first): a face the predicted joint
    opens (the one a prismatic axis runs along, else one a revolute axis lies in), else the
    best. The front carries the hypotheses, so a side seen past a protruding neighbour does not."""
    axis = joint.axis_array
    for n in normals:
        c = abs(float(np.asarray(n) @ axis))
        if (joint.type == "prismatic" and c >= cos_tol) or (joint.type == "revolute" and c <= 1.0 - cos_tol):
            return np.asarray(n, dtype=np.float64)
    return np.asarray(normals[0], dtype=np.float64)


def _same_joint(h: Joint, p: Joint, extent: float, cfg: RepairConfig) -> bool:
    if h.kind != p.kind:
        return False
    cos = abs(float(h.axis_array @ p.axis_array))
    if cos < math.cos(math.radians(cfg.same_axis_deg)):
        return False
    if h.type == "prismatic":
        return True
    d = p.origin_array - h.origin_array
    off = d - (d @ h.axis_array) * h.axis_array
    return float(np.linalg.norm(off)) < cfg.same_line_rel * extent


def hypotheses(part: Part, cells: np.ndarray, parent: np.ndarray, normal: np.ndarray, h: float,
               config: RepairConfig = RepairConfig()) -> list[Hypothesis]:
    """The predicted joint and its alternatives (module docstring) from the part's cell centres
    (``cells``, (N, 3), object frame), its parent's (``parent``), its front ``normal`` and the
    cell size ``h``. Hinge lines lie on the boundary of the part's cells (half a cell outside
    the outermost centres) half a cell behind its front; alternatives equal to the predicted
    joint are left out."""
    pred = part.joint
    n = _unit(np.asarray(normal, dtype=np.float64))
    a, b, upright = front_frame(n, config.upright_cos)
    ca, cb, cn = cells @ a, cells @ b, cells @ n
    lo_a, hi_a, lo_b, hi_b = ca.min() - h / 2, ca.max() + h / 2, cb.min() - h / 2, cb.max() + h / 2
    front = cn.max()
    mid_a, mid_b = (lo_a + hi_a) / 2, (lo_b + hi_b) / 2
    extent = float(np.ptp(cells, axis=0).max()) + h
    span = (pred.upper - pred.lower) if pred.type == "revolute" and pred.limits is not None else config.revolute_span_rad
    out = [Hypothesis(AS_PREDICTED, pred, part.label)]

    def point(ka: float, kb: float, kn: float) -> tuple[float, float, float]:
        return tuple(float(v) for v in ka * a + kb * b + kn * n)

    hinge_n = front  # the front layer's centres: half a cell behind the front surface
    edges = [  # (name, axis, origin)
        ("edge_b0", a, point(mid_a, lo_b, hinge_n)),
        ("edge_b1", a, point(mid_a, hi_b, hinge_n)),
        ("edge_a0", b, point(lo_a, mid_b, hinge_n)),
        ("edge_a1", b, point(hi_a, mid_b, hinge_n)),
    ]
    for name, axis, origin in edges:
        label = ("door" if name.startswith("edge_b") else "flap") if upright else "lid"
        joint = Joint("revolute", tuple(float(v) for v in axis), origin, 0.0, float(span), pred.parent)
        if not _same_joint(joint, pred, extent, config):
            out.append(Hypothesis(f"{label}_{name}", joint, label))
    if upright:
        if pred.type == "prismatic" and pred.limits is not None:
            travel = pred.upper - pred.lower
        else:
            back = float((parent @ n).min()) if len(parent) else float(cn.min())
            travel = config.drawer_travel_frac * max(front + h / 2 - back, h)
        joint = Joint("prismatic", tuple(float(v) for v in n), point(mid_a, mid_b, front), 0.0, float(travel), pred.parent)
        if not _same_joint(joint, pred, extent, config):
            out.append(Hypothesis("drawer_front", joint, "drawer"))
    return out


# ------------------------------------------------------------------------------------------------
# the decision
# ------------------------------------------------------------------------------------------------
def judge(world, obj: ArticulatedObject, part: Part, hyps: list[Hypothesis], check: CheckConfig, fusion: FusionModel,
          geometry, prior) -> list[Outcome]:
    """Sweep every hypothesis of ``part`` on ``world`` (a ``cells.CellWorld``) and fuse its
    simulation confidence with its predictor score (module docstring)."""
    p = float(part.scores.predictor) if part.scores is not None and part.scores.predictor is not None else 0.5
    n_alt = max(len(hyps) - 1, 1)
    p_alt = min(p, (1.0 - p) / n_alt)
    check = dataclasses.replace(check, resolve_direction=True)
    outcomes = []
    for hyp in hyps:
        predictor = p if hyp.name == AS_PREDICTED else p_alt
        view_part = dataclasses.replace(part, label=hyp.label, joint=hyp.joint)
        try:
            js = check_joint(world, obj, view_part, check, joint=hyp.joint, geometry=geometry, prior=prior)
        except SimCheckError as exc:
            outcomes.append(Outcome(hyp, predictor, None, None, error=str(exc)))
            continue
        resolved = hyp.joint
        d = js.notes.get("direction")
        if d is not None:
            resolved = Joint(hyp.joint.type, tuple(d["axis"]), hyp.joint.origin, d["lower"], d["upper"], hyp.joint.parent)
        outcomes.append(Outcome(hyp, predictor, js.confidence, fusion.fuse(predictor, js.confidence), js.flags, resolved))
    return outcomes


def decide(obj_name: str, part_name: str, outcomes: list[Outcome], config: RepairConfig = RepairConfig()) -> RepairDecision:
    """The outcome with the highest fused score wins (the predicted joint unless an alternative
    beats it by more than ``config.min_gain``); each loser gets its reason."""
    base = outcomes[0]
    if base.hypothesis.name != AS_PREDICTED:
        raise SimCheckError(f"{obj_name}/{part_name}: the first outcome must be the predicted joint, got {base.hypothesis.name!r}")
    scored = [o for o in outcomes if o.fused is not None]
    if base.fused is None:
        return RepairDecision(obj_name, part_name, outcomes, base, f"the predicted joint could not be swept ({base.error}): kept",
                              {o.hypothesis.name: "not decided: the predicted joint could not be swept" for o in outcomes[1:]})
    label, kind = base.hypothesis.label, base.hypothesis.joint.kind
    # equal fused scores: the simulation cannot tell them apart, so the smallest change wins
    # (the predicted label kept, then its kind of motion, then the order of ``hypotheses``)
    best = max(scored, key=lambda o: (o.fused, o.hypothesis.label == label, o.hypothesis.joint.kind == kind))
    chosen = best if best is not base and best.fused > base.fused + config.min_gain else base
    lost: dict[str, str] = {}
    for o in outcomes:
        if o is chosen:
            continue
        if o.fused is None:
            lost[o.hypothesis.name] = f"could not be swept: {o.error}"
            continue
        lost[o.hypothesis.name] = (f"fused {o.fused:.3f} <= {chosen.fused:.3f} of {chosen.hypothesis.name}"
                                   f"{'' if o.fused <= chosen.fused else f' + min gain {config.min_gain:g}'} "
                                   f"(confidence {o.confidence:.3f}, predictor {o.predictor:.3f}"
                                   f"{', flags ' + ', '.join(o.flags) if o.flags else ''})")
    if chosen is base:
        why = f"the predicted joint has the highest fused score ({base.fused:.3f}, confidence {base.confidence:.3f})"
    else:
        why = (f"{chosen.hypothesis.name} fused {chosen.fused:.3f} (confidence {chosen.confidence:.3f}) beats the predicted joint's "
               f"{base.fused:.3f} (confidence {base.confidence:.3f}{', flags ' + ', '.join(base.flags) if base.flags else ''})")
    return RepairDecision(obj_name, part_name, outcomes, chosen, why, lost)


def repair_object(world, obj: ArticulatedObject, check: CheckConfig = CheckConfig(), fusion: FusionModel | None = None,
                  config: RepairConfig = RepairConfig()) -> list[RepairDecision]:
    """Repair every predicted (scored) revolute / prismatic part of ``obj`` in place on ``world``
    (a ``cells.CellWorld`` holding ``obj``): the winning joint and its label are written into the
    part, ``part.extras["repair"]`` records the decision. Returns one decision per judged part."""
    from funart.sim_check.cells import CellWorld
    from funart.sim_check.plausibility import PartGeometry
    from funart.sim_check.priors import load_prior

    if not isinstance(world, CellWorld) or obj.name not in world.objects:
        raise SimCheckError(f"{obj.name}: repair sweeps the object's O-Voxel cells; build a CellWorld holding it")
    fusion = fusion or load_fusion()
    prior = load_prior()
    co = world.objects[obj.name]
    points: dict = {}
    decisions = []
    for part in obj.parts:
        if (part.scores is None or part.joint.type not in ("revolute", "prismatic") or part.label in NOT_REPAIRED_LABELS
                or part.name not in co.bodies):
            continue
        geometry = PartGeometry.of(obj, part.name, co, points)
        if geometry is None:
            continue
        hyps = hypotheses(part, co.points([part.name]), co.points([part.joint.parent]), front_normal(geometry.normals, part.joint), co.h, config)
        decision = decide(obj.name, part.name, judge(world, obj, part, hyps, check, fusion, geometry, prior), config)
        if decision.repaired:
            part.joint = decision.chosen.resolved or decision.chosen.hypothesis.joint
            part.label = decision.chosen.hypothesis.label
            log.info("%s/%s: repaired: %s", obj.name, part.name, decision.why)
        part.extras = {**part.extras, "repair": decision.to_dict()}
        decisions.append(decision)
    return decisions


__all__ = ["AS_PREDICTED", "NOT_REPAIRED_LABELS", "Hypothesis", "Outcome", "RepairConfig", "RepairDecision", "decide", "front_frame", "front_normal", "hypotheses", "judge",
           "repair_object"]
