"""Assembly: kept queries -> a predicted ``ArticulatedObject`` in the object frame (m).

Masks go from the sampled tokens to every voxel by nearest token (``funart.model.masks``);
tau^-1 maps origins (``Canonicalization.inverse``) and prismatic spans (``inverse_length``) back
to metres; axes need no mapping; revolute spans stay in rad. The range is stored as [0, span]
along the predicted axis with ``part.extras["range_direction"] = "unresolved"`` (the seed
predicts a sign-free span; the simulation check resolves the direction). An FIE is attached to
the movable part holding at least ``fie_part_overlap`` of its voxels (the best such part), else
to the base; its grasp frame is ``funart.geometry.grasp_frame`` with z = ``outward_normal`` of its
voxels (away from the object's centre), the rule ground truth uses. Nodes are named
``<label><k>`` with k counting up per label across the object.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from funart.geometry import Canonicalization, as_transform, grasp_frame, outward_normal
from funart.model.config import ROTATIONAL
from funart.model.decoding import InferenceConfig, QueryPrediction
from funart.model.labelling import HeadLabeller, LabelFrame, Labeller, label_node
from funart.model.masks import assign_fies, propagate_masks
from funart.scene.joint import Joint
from funart.scene.objects import ArticulatedObject, FunctionalElement, Grounding, Part, Scores

log = logging.getLogger(__name__)


@dataclass
class _Names:
    """Unique node names ``<label><k>`` within one object."""

    used: set[str] = field(default_factory=set)

    def make(self, label: str) -> str:
        i = 0
        while f"{label}{i}" in self.used:
            i += 1
        self.used.add(f"{label}{i}")
        return f"{label}{i}"


def empty_object(name: str, category: str, reason: str, T_world_obj: np.ndarray | None = None, **info) -> ArticulatedObject:
    """A prediction with no parts whose extras say why (bad or degenerate input)."""
    log.warning("object %s: no prediction (%s)", name, reason)
    return ArticulatedObject(
        name, category, T_world_obj=as_transform(T_world_obj),
        scores=Scores(), extras={"prediction": {"status": "empty", "reason": reason, **info}},
    )


def assemble_object(
    preds: list[QueryPrediction],
    token_pos: np.ndarray,
    target_pos: np.ndarray,
    canon: Canonicalization | None,
    name: str,
    category: str,
    T_world_obj: np.ndarray | None = None,
    labeller: Labeller | None = None,
    frames: list[LabelFrame] | None = None,
    config: InferenceConfig = InferenceConfig(),
    info: dict | None = None,
    cell_masks: np.ndarray | None = None,
) -> ArticulatedObject:
    """An ArticulatedObject (object frame, m) from kept queries (see the module docstring).

    token_pos: (N, 3) canonical positions of the sampled tokens; target_pos: (V, 3) canonical
    voxel positions (masks are stored as indices into them, mask_domain "ovoxel"); canon: tau of
    the object (None = the canonical frame is the object frame); cell_masks: (K, V) bool per
    query index (``QueryPrediction.query``), e.g. superpoint-pooled, else the token masks are
    propagated to the voxels by nearest token.
    """
    labeller = labeller or HeadLabeller()
    T_world_obj = as_transform(T_world_obj)
    inv = (lambda p: np.asarray(p, dtype=np.float64)) if canon is None else canon.inverse
    inv_len = (lambda v: float(v)) if canon is None else (lambda v: float(canon.inverse_length(v)))
    voxels_obj = inv(target_pos)
    if cell_masks is not None:
        masks = np.asarray(cell_masks, dtype=bool)[[p.query for p in preds]].reshape(len(preds), len(target_pos))
    else:
        masks = propagate_masks(token_pos, np.stack([p.token_mask for p in preds]) if preds else np.zeros((0, len(token_pos)), bool), target_pos)
    keep = [i for i in range(len(preds)) if masks[i].any()]
    movable = [i for i in keep if not preds[i].is_fie]
    fies = [i for i in keep if preds[i].is_fie]
    names = _Names()
    centre = voxels_obj.mean(0)

    parts: list[Part] = []
    for i in movable:
        p = preds[i]
        pts = voxels_obj[masks[i]]
        label = label_node(p, pts, labeller, frames, T_world_obj)
        axis = np.asarray(p.axis, dtype=np.float64)  # unit (decode_queries)
        if p.class_index == ROTATIONAL:
            joint = Joint("revolute", tuple(axis), tuple(inv(p.origin[None])[0]), 0.0, p.span)
            span_unit = "rad"
        else:  # PRISMATIC (decode_queries keeps rotational, prismatic and functional only)
            joint = Joint("prismatic", tuple(axis), tuple(inv(p.origin[None])[0]), 0.0, inv_len(p.span))
            span_unit = "m"
        parts.append(
            Part(
                names.make(label), label, joint,
                grounding=Grounding.from_points(pts, mask=np.flatnonzero(masks[i]), mask_domain="ovoxel"),
                scores=Scores(predictor=float(np.clip(p.score, 0, 1)), class_probs=p.class_probs),
                extras={"range_direction": "unresolved", "range_span": float(joint.upper), "range_span_unit": span_unit, "query": p.query},
            )
        )

    base_fies: list[FunctionalElement] = []
    owners = assign_fies(masks[fies], masks[movable], config.fie_part_overlap) if fies else []
    for i, owner in zip(fies, owners):
        p = preds[i]
        pts = voxels_obj[masks[i]]
        label = label_node(p, pts, labeller, frames, T_world_obj)
        fie = FunctionalElement(
            names.make(label), label,
            T_obj_fie=grasp_frame(pts, outward_normal(pts, centre)),
            grounding=Grounding.from_points(pts, mask=np.flatnonzero(masks[i]), mask_domain="ovoxel"),
            scores=Scores(predictor=float(np.clip(p.score, 0, 1)), class_probs=p.class_probs),
            extras={"query": p.query},
        )
        if owner is None:
            base_fies.append(fie)
        else:
            parts[owner].fies.append(fie)

    return ArticulatedObject(
        name, category, parts=parts, base_fies=base_fies, T_world_obj=T_world_obj,
        grounding=Grounding.from_points(voxels_obj, mask=np.arange(len(voxels_obj)), mask_domain="ovoxel") if len(voxels_obj) else None,
        scores=Scores(),
        extras={"prediction": {"status": "ok", "num_parts": len(parts), "num_fies": len(fies), **(info or {})}},
    )


__all__ = ["assemble_object", "empty_object"]
