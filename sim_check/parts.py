"""One part as a sweep engine sees it: sweeps of a given joint in scene units, rest distances.

Two engines answer the same questions (``runner.check_joint`` does not care which):

- ``MujocoPart``: the scene built through funart.export and compiled (``model.SimModel``). The
  joint lives in the model, so only the scene graph's joint or its reverse (the same axis line,
  opposite sign, as direction resolution needs) can be swept; q_model = sign * q_scene
  (``checks.scene_joint_sign``).
- ``CellPart``: O-Voxel cell geometry (``cells.CellWorld``); any joint can be swept (repair
  hypotheses), with no model to rebuild.
"""

from __future__ import annotations

import numpy as np

from funart.errors import SimCheckError
from funart.scene import ArticulatedObject, Joint, Part
from funart.sim_check import checks
from funart.sim_check.sweep import JointSweep, SweepConfig, sweep_joint, sweep_probe


class MujocoPart:
    """A part of a ``SimModel`` (the exporter's naming contract)."""

    engine = "mujoco"

    def __init__(self, sim, obj: ArticulatedObject, part: Part, sweep: SweepConfig, ignore_geoms: tuple[int, ...] = ()):
        self.sim, self.obj, self.part, self.config = sim, obj, part, sweep
        self.ignore_geoms = tuple(int(g) for g in ignore_geoms)
        """geoms that are no obstacle of the sweep (the rest distance to the parent still counts them)"""
        self.jid = sim.joint_id(obj.name, part.name)
        self.mismatch, self.sign = checks.scene_joint_sign(sim, obj, part.name)
        body = int(sim.model.jnt_bodyid[self.jid])
        self.own = sim.body_geoms([body])
        self.parent = sim.body_geoms([int(sim.model.body_parentid[body])])

    def _sign_of(self, joint: Joint) -> float:
        """+-1: how ``joint`` relates to the model's joint (same line and type, either sign)."""
        model_axis = np.asarray(self.part.joint.axis, dtype=np.float64)
        axis = joint.axis_array
        same_line = np.allclose(joint.origin_array, self.part.joint.origin_array) or joint.type == "prismatic"
        if joint.type != self.part.joint.type or not same_line or abs(abs(float(axis @ model_axis)) - 1.0) > 1e-6:
            raise SimCheckError(f"{self.obj.name}/{self.part.name}: the MuJoCo model can only sweep the joint it was built with "
                                "(or its reverse); rebuild the model for another joint")
        return self.sign * (1.0 if float(axis @ model_axis) > 0 else -1.0)

    def sweep(self, joint: Joint, lower: float, upper: float) -> JointSweep:
        sign, cfg = self._sign_of(joint), self.config
        name, jt = self.obj.name, joint.type
        ignore = self.ignore_geoms
        if sign > 0:
            return sweep_joint(self.sim, name, self.part.name, lower, upper, cfg, jt, ignore_geoms=ignore)
        return sweep_joint(self.sim, name, self.part.name, -upper, -lower, cfg, jt, ignore_geoms=ignore).negated()

    def hidden_depth(self, joint: Joint) -> float:
        """Hulls hold no record of unobserved space: 0."""
        return 0.0

    def framed_fraction(self, normal: np.ndarray) -> float | None:
        """Not measured on hulls (``CellPart.framed_fraction``): None."""
        return None

    def rest_parent_distance(self, dmax: float) -> float | None:
        if not (len(self.parent) and len(self.own)):
            return None
        self.sim.reset()
        return float(self.sim.min_distance(self.own, self.parent, dmax)[0])


class CellPart:
    """A part of a ``cells.CellWorld``."""

    engine = "cells"
    mismatch = False

    def __init__(self, world, obj: ArticulatedObject, part: Part, sweep: SweepConfig):
        self.world, self.obj, self.part, self.config = world, obj, part, sweep

    def sweep(self, joint: Joint, lower: float, upper: float) -> JointSweep:
        from funart.sim_check.cells import CellProbe

        co = self.world.objects[self.obj.name]
        probe = CellProbe(self.world, co, self.part.name, self.config, joint=joint)
        js = sweep_probe(probe, lower, upper, self.config, joint.type)
        if probe.seam_cells:
            js.notes["seam_cells"] = probe.seam_cells
        if probe.rest_overlap:
            js.notes["rest_overlap_cells"] = dict(probe.rest_overlap)
            co, mine = self.world.objects[self.obj.name], len(probe.moving_points)
            ious = [n / max(mine + len(co.bodies.get(body, ())) - n, 1) for body, n in probe.rest_overlap.items() if self.outranked_by(body)]
            js.notes["duplicate_iou"] = max(ious, default=0.0)
        return js

    def hidden_depth(self, joint: Joint, cells: int = 3) -> float:
        """The share of the part's cells behind which (against the slide's opening direction,
        1 to ``cells`` cells deep) lies space the capture never observed: the part may run on
        into it (a scanned drawer's box behind its front); 0 without an unobserved grid."""
        co = self.world.objects[self.obj.name]
        if co.unknown is None:
            return 0.0
        lo, hi = joint.lower or 0.0, joint.upper or 0.0
        pts = co.points([self.part.name])
        if len(pts) == 0 or lo == hi == 0.0:
            return 0.0
        opening = joint.axis_array / np.linalg.norm(joint.axis_array) * (1.0 if abs(hi) >= abs(lo) else -1.0)
        behind = np.zeros(len(pts), dtype=bool)
        for k in range(1, cells + 1):
            behind |= co.in_unknown(pts - k * co.h * opening)
        return float(behind.mean())

    def framed_fraction(self, normal: np.ndarray) -> float | None:
        """Share of the part's front outline with other material beside it in its plane
        (``cells.CellObject.framed_fraction``; ``normal``: the part's exposure normal)."""
        return self.world.objects[self.obj.name].framed_fraction(self.part.name, normal)

    def outranked_by(self, other: str) -> bool:
        """Whether body ``other`` keeps the cells it and this part both claim: the more confident
        prediction does (equal scores: the earlier part); against ground truth or unscored
        parts the overlap always counts. Two predictions of one door: the duplicate penetrates,
        not the door."""
        mine = self.part.scores.predictor if self.part.scores is not None else None
        names = [p.name for p in self.obj.parts]
        if other not in names or mine is None:
            return True
        o = self.obj.part(other)
        theirs = o.scores.predictor if o.scores is not None else None
        if theirs is None or theirs != mine:
            return theirs is None or theirs > mine
        return names.index(other) < names.index(self.part.name)

    def rest_parent_distance(self, dmax: float) -> float | None:
        """Gap (m) between the part's cells and its parent's (0 when they touch). On a scan the
        cells of space the capture never observed count as the parent's: a gap nobody saw (a
        door's edge against a frame seen only from the front) is no evidence that the part
        floats; only observed free space between them is."""
        from scipy.spatial import cKDTree

        co = self.world.objects[self.obj.name]
        own, parent = co.points([self.part.name]), co.points([self.part.joint.parent])
        if not (len(own) and len(parent)):
            return None
        hidden = co.unknown_near(own, dmax + co.h)
        if len(hidden):
            parent = np.concatenate([parent, hidden])
        d, _ = cKDTree(parent).query(own, k=1, distance_upper_bound=dmax + co.h)
        return float(max(np.min(d) - co.h, 0.0)) if np.isfinite(d).any() else float("inf")
