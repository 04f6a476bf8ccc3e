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
run``. Each is also read against evidence the sweep does not see (``Evidence``):

- the handle: a handle sits opposite the hinge, so on a hinge hypothesis the part's handles
  (its ``handle`` FIEs) must lie in the far quarter of the front across the hinge line; a
  drawer's handle sits near the middle of its front's width. An alternative that changes the
  kind of motion (a drawer read as a door, a door as a drawer) needs a handle that fits it: a
  sweep on a mask-only front cannot see the box behind it (a scan sees a drawer's front only),
  so without a handle nothing tells a slide from a swing;
- the seam: a hinge runs along an edge the part shares with its parent, so the parent's cells
  must lie next to most of the hinge line.

The decision does not read the predictor's score or the fusion's weights (``decide``): the
predicted joint is replaced only when the simulation says it is wrong (confidence below
``RepairConfig.wrong_below``) and an alternative is verified (confidence at least
``verified_at``, no flag) and agrees with that evidence (handles, when the part has any, on
the right side, and a fitting handle for a change of the kind of motion; a hinge on a shared
edge). Among such alternatives the most confident wins,
then the one keeping the predicted label, then its kind of motion. Every alternative and why
it lost (its confidence, flags, evidence) is recorded in ``part.extras["repair"]``.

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
    wrong_below: float = 0.5
    """the simulation says the predicted joint is wrong when its confidence is below this (the
    confidence already prices in its flags; 0.5 is where it says nothing either way: a motion
    through space a scan never observed, or one below the sweep's resolution)"""
    verified_at: float = 0.7
    """an alternative is verified when its confidence is at least this and it carries no flag"""
    handle_far: float = 0.75
    """on a hinge hypothesis a handle must lie at least this fraction of the front's width
    across the hinge line away from it (a handle sits opposite the hinge, in the far quarter)"""
    drawer_handle_centre: float = 0.2
    """on a drawer hypothesis a handle must lie within this fraction of the front's width of
    its middle"""
    shared_edge: float = 0.5
    """a hinge hypothesis needs the parent's cells next to at least this share of its line"""

    def __post_init__(self) -> None:
        for name in ("revolute_span_rad", "drawer_travel_frac", "same_axis_deg", "same_line_rel"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise SimCheckError(f"RepairConfig.{name}: expected a positive number, got {shown(v)}")
        if not 0.0 < self.upright_cos < 1.0:
            raise SimCheckError(f"RepairConfig.upright_cos: expected a cosine in (0, 1), got {shown(self.upright_cos)}")
        for name in ("wrong_below", "verified_at", "handle_far", "drawer_handle_centre", "shared_edge"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise SimCheckError(f"RepairConfig.{name}: expected a number in [0, 1], got {shown(v)}")
        if self.verified_at < self.wrong_below:
            raise SimCheckError(f"RepairConfig: verified_at {self.verified_at:g} is below wrong_below {self.wrong_below:g}; "
                                "a joint judged wrong could then count as verified")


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
class Evidence:
    """What a hypothesis is read against besides the sweep: ``handle`` the handles' place on
    the front (hinge hypotheses: their distance across the front from the hinge line, as a
    fraction of the front's width; drawers: their distance from the front's middle, same
    units; None without handles), ``handle_ok`` whether that place fits the hypothesis (None
    without handles), ``shared_edge`` the share of a hinge line with the parent's cells next to
    it (None for slides)."""

    handle: float | None = None
    handle_ok: bool | None = None
    shared_edge: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"handle": self.handle, "handle_ok": self.handle_ok, "shared_edge": self.shared_edge}


@dataclass(frozen=True)
class Outcome:
    """How one hypothesis fared: its simulation confidence and flags, its evidence, and the
    joint to keep if it wins (direction resolved)."""

    hypothesis: Hypothesis
    confidence: float | None
    flags: tuple[str, ...] = ()
    evidence: Evidence = Evidence()
    resolved: Joint | None = None
    error: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {**self.hypothesis.to_dict(), "confidence": self.confidence, "flags": list(self.flags),
                "evidence": self.evidence.to_dict(), "error": self.error}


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
# evidence the sweep does not see
# ------------------------------------------------------------------------------------------------
def handle_points(part: Part) -> np.ndarray:
    """(K, 3) the places of the part's handles (object frame): each ``handle`` FIE's grasp
    frame origin, else the centre of its box; (0, 3) without handles."""
    out = []
    for fie in part.fies:
        if fie.label != "handle":
            continue
        if fie.T_obj_fie is not None:
            out.append(np.asarray(fie.T_obj_fie, dtype=np.float64)[:3, 3])
        elif fie.grounding is not None:
            out.append((np.asarray(fie.grounding.bbox_min) + np.asarray(fie.grounding.bbox_max)) / 2)
    return np.asarray(out, dtype=np.float64).reshape(-1, 3)


def evidence(joint: Joint, cells: np.ndarray, normal: np.ndarray, h: float, handles: np.ndarray, parent_tree,
             config: RepairConfig = RepairConfig()) -> Evidence:
    """The handle and seam evidence (``Evidence``) of ``joint`` on the part with cell centres
    ``cells`` (object frame), front ``normal``, cell size ``h``, handle places ``handles``
    ((K, 3)) and its parent's points as a k-d tree (``parent_tree``, None without a parent)."""
    n = _unit(np.asarray(normal, dtype=np.float64))
    if joint.type == "revolute":
        k = joint.axis_array
        across = np.cross(n, k)
        if np.linalg.norm(across) < 1e-6:  # an axis along the normal: no hinge edge on the front
            return Evidence()
        across = _unit(across)
        cu = cells @ across
        width = float(np.ptp(cu)) + h
        handle = None
        if len(handles):
            handle = float(np.median(np.abs(handles @ across - float(joint.origin_array @ across)))) / width
        shared = None
        if parent_tree is not None:
            ck = cells @ k
            lo, hi = float(ck.min()), float(ck.max())
            t = np.linspace(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo), 9)
            o = joint.origin_array
            line = o[None, :] + (t - float(o @ k))[:, None] * k[None, :]
            depth = float(np.ptp(cells @ n)) + h  # the part's thickness: an overlay door's seam is behind its front
            dist, _ = parent_tree.query(line)
            shared = float(np.mean(dist <= depth + 2.0 * h))
        return Evidence(handle, None if handle is None else handle >= config.handle_far, shared)
    if joint.type == "prismatic" and len(handles):
        _, b, _ = front_frame(n, config.upright_cos)
        cb = cells @ b
        width = float(np.ptp(cb)) + h
        handle = float(np.median(np.abs(handles @ b - float(cb.min() + cb.max()) / 2))) / width
        return Evidence(handle, handle <= config.drawer_handle_centre, None)
    return Evidence()


# ------------------------------------------------------------------------------------------------
# the decision
# ------------------------------------------------------------------------------------------------
def judge(world, obj: ArticulatedObject, part: Part, hyps: list[Hypothesis], check: CheckConfig, geometry, prior,
          normal: np.ndarray, config: RepairConfig = RepairConfig()) -> list[Outcome]:
    """Sweep every hypothesis of ``part`` on ``world`` (a ``cells.CellWorld``) and read it
    against the handle and seam evidence (module docstring)."""
    check = dataclasses.replace(check, resolve_direction=True)
    co = world.objects[obj.name]
    cells, handles = co.points([part.name]), handle_points(part)
    outcomes = []
    for hyp in hyps:
        view_part = dataclasses.replace(part, label=hyp.label, joint=hyp.joint)
        try:
            js = check_joint(world, obj, view_part, check, joint=hyp.joint, geometry=geometry, prior=prior)
        except SimCheckError as exc:
            outcomes.append(Outcome(hyp, None, error=str(exc)))
            continue
        resolved = hyp.joint
        d = js.notes.get("direction")
        if d is not None:
            resolved = Joint(hyp.joint.type, tuple(d["axis"]), hyp.joint.origin, d["lower"], d["upper"], hyp.joint.parent)
        ev = evidence(hyp.joint, cells, normal, co.h, handles, geometry.parent_tree, config)
        outcomes.append(Outcome(hyp, js.confidence, js.flags, ev, resolved))
    return outcomes


def why_not(o: Outcome, kind: str, config: RepairConfig = RepairConfig()) -> str | None:
    """Why the alternative ``o`` cannot replace a predicted joint of ``kind`` ("rotational" /
    "prismatic") the simulation judged wrong (None: it can): not swept, not verified, against the
    handle or seam evidence, or a change of the kind of motion no handle supports."""
    if o.confidence is None:
        return f"could not be swept: {o.error}"
    if o.flags:
        return f"not verified: flags {', '.join(o.flags)} (confidence {o.confidence:.3f})"
    if o.confidence < config.verified_at:
        return f"not verified: confidence {o.confidence:.3f} < {config.verified_at:g}"
    ev = o.evidence
    if ev.handle_ok is False:
        where = (f"{ev.handle:.2f} of the front's width from the hinge line, not beyond {config.handle_far:g}"
                 if o.hypothesis.joint.type == "revolute" else
                 f"{ev.handle:.2f} of the front's width off its middle, not within {config.drawer_handle_centre:g}")
        return f"against the handle: it sits {where}"
    if ev.shared_edge is not None and ev.shared_edge < config.shared_edge:
        return f"the hinge line is not on an edge shared with the parent ({ev.shared_edge:.2f} of it next to the parent's cells)"
    if o.hypothesis.joint.kind != kind and ev.handle_ok is not True:
        return f"changes the kind of motion ({kind} -> {o.hypothesis.joint.kind}) without a handle that fits it"
    return None


def decide(obj_name: str, part_name: str, outcomes: list[Outcome], config: RepairConfig = RepairConfig()) -> RepairDecision:
    """Keep the predicted joint unless the simulation judges it wrong and an alternative passes
    ``why_not``; the most confident such alternative wins (ties: the predicted label kept, then
    its kind of motion, then the order of ``hypotheses``). Each loser gets its reason."""
    base = outcomes[0]
    if base.hypothesis.name != AS_PREDICTED:
        raise SimCheckError(f"{obj_name}/{part_name}: the first outcome must be the predicted joint, got {base.hypothesis.name!r}")
    alts = outcomes[1:]
    label, kind = base.hypothesis.label, base.hypothesis.joint.kind
    if base.confidence is None:
        reason = f"the predicted joint could not be swept ({base.error}): kept"
        return RepairDecision(obj_name, part_name, outcomes, base, reason,
                              {o.hypothesis.name: "not decided: the predicted joint could not be swept" for o in alts})
    flags = f", flags {', '.join(base.flags)}" if base.flags else ""
    if base.confidence >= config.wrong_below:
        reason = (f"the simulation does not judge the predicted joint wrong (confidence {base.confidence:.3f} >= {config.wrong_below:g}"
                  f"{flags or ', no flags'}): kept")
        return RepairDecision(obj_name, part_name, outcomes, base, reason,
                              {o.hypothesis.name: "not needed: " + (why_not(o, kind, config) or f"verified (confidence {o.confidence:.3f})")
                               for o in alts})
    lost = {o.hypothesis.name: r for o in alts if (r := why_not(o, kind, config)) is not None}
    ok = [o for o in alts if o.hypothesis.name not in lost]
    if not ok:
        why = (f"the simulation judges the predicted joint wrong (confidence {base.confidence:.3f}{flags}) "
               "but no alternative is verified and fits the handle and seam: kept")
        return RepairDecision(obj_name, part_name, outcomes, base, why, lost)
    chosen = max(ok, key=lambda o: (o.confidence, o.hypothesis.label == label, o.hypothesis.joint.kind == kind))
    for o in ok:
        if o is not chosen:
            lost[o.hypothesis.name] = f"verified, but {chosen.hypothesis.name} is preferred (confidence {o.confidence:.3f} vs {chosen.confidence:.3f})"
    ev = chosen.evidence
    support = [f"handle {ev.handle:.2f}"] if ev.handle is not None else ["no handle"]
    if ev.shared_edge is not None:
        support.append(f"hinge line {ev.shared_edge:.2f} on the parent")
    why = (f"{chosen.hypothesis.name} is verified (confidence {chosen.confidence:.3f}; {', '.join(support)}) where the "
           f"simulation judges the predicted joint wrong (confidence {base.confidence:.3f}{flags})")
    return RepairDecision(obj_name, part_name, outcomes, chosen, why, lost)


def repair_object(world, obj: ArticulatedObject, check: CheckConfig = CheckConfig(),
                  config: RepairConfig = RepairConfig()) -> list[RepairDecision]:
    """Repair every predicted (scored) revolute / prismatic part of ``obj`` in place on ``world``
    (a ``cells.CellWorld`` holding ``obj``): the winning joint and its label are written into the
    part, ``part.extras["repair"]`` records the decision. Returns one decision per judged part."""
    from funart.sim_check.cells import CellWorld
    from funart.sim_check.plausibility import PartGeometry
    from funart.sim_check.priors import load_prior

    if not isinstance(world, CellWorld) or obj.name not in world.objects:
        raise SimCheckError(f"{obj.name}: repair sweeps the object's O-Voxel cells; build a CellWorld holding it")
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
        normal = front_normal(geometry.normals, part.joint)
        hyps = hypotheses(part, co.points([part.name]), co.points([part.joint.parent]), normal, co.h, config)
        decision = decide(obj.name, part.name, judge(world, obj, part, hyps, check, geometry, prior, normal, config), config)
        if decision.repaired:
            part.joint = decision.chosen.resolved or decision.chosen.hypothesis.joint
            part.label = decision.chosen.hypothesis.label
            log.info("%s/%s: repaired: %s", obj.name, part.name, decision.why)
        part.extras = {**part.extras, "repair": decision.to_dict()}
        decisions.append(decision)
    return decisions


__all__ = ["AS_PREDICTED", "NOT_REPAIRED_LABELS", "Evidence", "Hypothesis", "Outcome", "RepairConfig", "RepairDecision", "decide",
           "evidence", "front_frame", "front_normal", "handle_points", "hypotheses", "judge", "repair_object", "why_not"]
