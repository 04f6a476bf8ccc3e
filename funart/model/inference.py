"""Inference: decoder output -> filtered part / FIE predictions -> a functional scene graph object.

Steps for one object (canonical frame until step 3):
1. ``decode_queries``: drop queries whose best class is "none" (``none_class="discard"``; with
   "rank" each query takes its best part class instead), whose predictor score (p(class) x
   estimated IoU) is below ``min_score``, or whose binarised mask (sigmoid > ``mask_threshold``) has
   fewer than ``min_mask_tokens`` tokens; then a greedy same-group mask NMS (movable parts among
   themselves, FIEs among themselves) drops a query whose mask overlaps a better one by IoU >
   ``nms_iou`` (duplicate queries otherwise give two copies of one door).
2. ``propagate_masks``: masks from the sampled tokens to every voxel by nearest token (cKDTree).
3. ``assemble_object``: tau^-1 maps origins (``Canonicalization.inverse``) and prismatic spans
   (``inverse_length``) back to metres; axes need no mapping; revolute spans stay in rad. The
   range is stored as [0, span] along the predicted axis, with
   ``part.extras["range_direction"] = "unresolved"`` (the seed predicts a sign-free span; the
   simulation check resolves the direction). An FIE is attached to the movable part holding at
   least ``fie_part_overlap`` of its voxels (the best such part), else to the base.

Bad input: an object with fewer than ``min_voxels`` voxels or a flat sheet (smallest principal
standard deviation of its canonical positions below ``min_thickness``) gives an empty object
whose ``extras["prediction"]`` says why; a feature width the model was not built for raises
ModelError.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, field

import numpy as np

from funart.errors import ConfigError, ModelError
from funart.geometry import Canonicalization
from funart.model.config import CLASS_NAMES, FIE_LABEL_OFFSET, FINE_LABELS, FUNCTIONAL, NO_PART, PART_LABEL_OFFSET, ROTATIONAL
from funart.geometry import transform_points
from funart.model.labelling import HeadLabeller, LabelFrame, Labeller, LabelRequest, best_frame
from funart.scene.joint import Joint
from funart.scene.objects import FIE_LABELS, PART_LABELS, ArticulatedObject, FunctionalElement, Grounding, Part, Scores

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class InferenceConfig:
    min_score: float = 0.25
    """queries with p(class) x IoU estimate below this are discarded."""
    mask_threshold: float = 0.5
    """a token / voxel is in a mask when sigmoid(logit) > this."""
    min_mask_tokens: int = 3
    nms_iou: float | None = 0.5
    """same-group mask IoU above which the lower-scored query is dropped; None disables."""
    fie_part_overlap: float = 0.5
    """an FIE belongs to a movable part when at least this fraction of its voxels lies in it."""
    min_voxels: int = 32
    min_thickness: float = 1e-3
    """canonical units (object's largest side = 1)."""
    none_class: str = "discard"
    """"discard": drop queries whose most likely class is "none" (the seed). "rank": close to
    Mask2Former's instance inference (one class per query here, not its top-k query-class pairs):
    every query takes its most likely part class (rotational, prismatic, functional), scored
    p(that class) x IoU estimate, and the "none" probability no longer vetoes it (``min_score``,
    ``min_mask_tokens`` and NMS still filter); this keeps parts whose class head hedges towards
    "none" (a class head that overfits does)."""
    num_surface_tokens: int | None = None
    """surface tokens sampled at inference; None = the preset's N. The model has no fixed token
    count (attention and the mask head are per token), so a larger N than it was trained with
    gives small FIEs more tokens at the cost of a denser input than training saw."""

    def __post_init__(self) -> None:
        for name in ("min_score", "mask_threshold", "fie_part_overlap"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"InferenceConfig.{name}: expected a value in [0, 1], got {v!r}")
        if self.none_class not in ("discard", "rank"):
            raise ConfigError(f"InferenceConfig.none_class: expected 'discard' or 'rank', got {self.none_class!r}")
        if self.nms_iou is not None and not 0.0 < self.nms_iou <= 1.0:
            raise ConfigError(f"InferenceConfig.nms_iou: expected a value in (0, 1] or None, got {self.nms_iou!r}")
        n = self.num_surface_tokens
        if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
            raise ConfigError(f"InferenceConfig.num_surface_tokens: expected a positive integer or None, got {n!r}")


@dataclass(frozen=True)
class QueryPrediction:
    """One kept query (numpy, canonical frame).

    token_mask: (N,) bool over the sampled surface tokens. axis: (3,) unit; origin: (3,)
    canonical; span: 2 x half-width, rad (rotational) or canonical length (prismatic).
    label_probs: (len(FINE_LABELS),) softmax of the fine-label head.
    """

    query: int
    class_index: int
    class_probs: dict[str, float]
    iou_estimate: float
    score: float
    token_mask: np.ndarray
    axis: np.ndarray
    origin: np.ndarray
    span: float
    label_probs: np.ndarray

    @property
    def kind(self) -> str:
        return CLASS_NAMES[self.class_index]

    @property
    def is_fie(self) -> bool:
        return self.class_index == FUNCTIONAL


def _softmax(x: np.ndarray) -> np.ndarray:
    e = np.exp(x - x.max(-1, keepdims=True))
    return e / e.sum(-1, keepdims=True)


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


@dataclass(frozen=True)
class StageArrays:
    """One object's final-stage outputs as numpy (see StageOutput for shapes without B)."""

    class_logits: np.ndarray
    mask_logits: np.ndarray
    axis: np.ndarray
    origin: np.ndarray
    range_centre: np.ndarray
    range_half_width: np.ndarray
    score_logits: np.ndarray
    label_logits: np.ndarray

    @classmethod
    def from_stage(cls, stage, b: int = 0) -> "StageArrays":
        """Element ``b`` of a StageOutput (tensors) as float64 numpy."""
        get = lambda t: t[b].detach().float().cpu().numpy().astype(np.float64)  # noqa: E731
        return cls(
            get(stage.class_logits), get(stage.mask_logits), get(stage.axis), get(stage.origin),
            get(stage.range_centre), get(stage.range_half_width), get(stage.score_logits), get(stage.label_logits),
        )


def decode_queries(stage: StageArrays, config: InferenceConfig = InferenceConfig()) -> list[QueryPrediction]:
    """Kept queries, best score first (step 1 of the module docstring)."""
    probs = _softmax(stage.class_logits)  # [K, 4]
    iou = _sigmoid(stage.score_logits)
    masks = _sigmoid(stage.mask_logits) > config.mask_threshold  # [K, N]
    labels = _softmax(stage.label_logits)
    out: list[QueryPrediction] = []
    for k in range(len(probs)):
        c = int(np.argmax(probs[k, :NO_PART] if config.none_class == "rank" else probs[k]))  # "none" is last
        score = float(probs[k, c] * iou[k])
        if c == NO_PART or score < config.min_score or masks[k].sum() < config.min_mask_tokens:
            continue
        axis = stage.axis[k] / max(np.linalg.norm(stage.axis[k]), 1e-12)
        out.append(
            QueryPrediction(
                query=k,
                class_index=c,
                class_probs={name: float(p) for name, p in zip(CLASS_NAMES, probs[k])},
                iou_estimate=float(iou[k]),
                score=score,
                token_mask=masks[k].copy(),
                axis=axis,
                origin=stage.origin[k].copy(),
                span=float(2.0 * max(stage.range_half_width[k], 0.0)),
                label_probs=labels[k],
            )
        )
    out.sort(key=lambda q: (-q.score, q.query))
    return mask_nms(out, config.nms_iou) if config.nms_iou is not None else out


def mask_nms(preds: list[QueryPrediction], iou_threshold: float) -> list[QueryPrediction]:
    """Greedy NMS over score-sorted predictions, within the groups movable / FIE."""
    kept: list[QueryPrediction] = []
    for p in preds:
        duplicate = False
        for q in kept:
            if q.is_fie != p.is_fie:
                continue
            inter = np.logical_and(p.token_mask, q.token_mask).sum()
            union = np.logical_or(p.token_mask, q.token_mask).sum()
            if union and inter / union > iou_threshold:
                duplicate = True
                break
        if not duplicate:
            kept.append(p)
    return kept


def propagate_masks(token_pos: np.ndarray, token_masks: np.ndarray, target_pos: np.ndarray) -> np.ndarray:
    """(N, 3) token positions, (Q, N) bool masks, (V, 3) targets -> (Q, V) bool by nearest token."""
    from scipy.spatial import cKDTree

    token_masks = np.asarray(token_masks, dtype=bool).reshape(-1, len(token_pos))
    if len(target_pos) == 0 or len(token_masks) == 0:
        return np.zeros((len(token_masks), len(target_pos)), dtype=bool)
    _, nearest = cKDTree(np.asarray(token_pos, dtype=np.float64)).query(np.asarray(target_pos, dtype=np.float64), k=1)
    return token_masks[:, nearest]


def assign_fies(fie_masks: np.ndarray, part_masks: np.ndarray, threshold: float = 0.5) -> list[int | None]:
    """(F, V), (P, V) bool -> per FIE the index of the part holding >= ``threshold`` of it, else None."""
    out: list[int | None] = []
    for fie in np.asarray(fie_masks, dtype=bool):
        n = int(fie.sum())
        if n == 0 or len(part_masks) == 0:
            out.append(None)
            continue
        frac = np.logical_and(part_masks, fie[None]).sum(1) / n  # [P]
        best = int(np.argmax(frac))
        out.append(best if frac[best] >= threshold else None)
    return out


def degenerate_reason(positions: np.ndarray, num_latent: int, config: InferenceConfig = InferenceConfig()) -> str | None:
    """Why an object cannot be predicted (None if it can): too few voxels, no latents, a flat sheet."""
    n = len(positions)
    if n < config.min_voxels:
        return f"too few voxels: {n} < {config.min_voxels}"
    if num_latent == 0:
        return "no latent (Z) tokens"
    centred = np.asarray(positions, dtype=np.float64) - np.mean(positions, axis=0)
    sv = np.linalg.svd(centred, compute_uv=False) / np.sqrt(n)
    if sv[-1] < config.min_thickness:
        return f"flat sheet: smallest principal std {sv[-1]:.2e} < {config.min_thickness:g} canonical units"
    return None


def grasp_frame(points: np.ndarray, object_centre: np.ndarray) -> np.ndarray:
    """(4, 4) frame at the points' centroid: x along the longest extent, z along the least-spread
    direction pointing away from ``object_centre`` (out of the surface), y = z x x."""
    points = np.asarray(points, dtype=np.float64)
    T = np.eye(4)
    c = points.mean(0)
    T[:3, 3] = c
    if len(points) < 3:
        return T
    _, sv, vt = np.linalg.svd(points - c, full_matrices=False)
    if sv[1] < 1e-9:
        return T
    x, n = vt[0], vt[2]
    if np.dot(n, c - object_centre) < 0:
        n = -n
    y = np.cross(n, x)
    y /= np.linalg.norm(y)
    x = np.cross(y, n)
    T[:3, :3] = np.stack([x, y, n], axis=1)
    return T


def _vocab_block(pred: QueryPrediction) -> tuple[tuple[str, ...], np.ndarray]:
    """The labels allowed for the prediction's class and the head's renormalised probabilities."""
    if pred.is_fie:
        names, p = FIE_LABELS, pred.label_probs[FIE_LABEL_OFFSET : FIE_LABEL_OFFSET + len(FIE_LABELS)]
    else:
        names, p = PART_LABELS, pred.label_probs[PART_LABEL_OFFSET : PART_LABEL_OFFSET + len(PART_LABELS)]
    return names, p / max(p.sum(), 1e-12)


def _label_node(
    pred: QueryPrediction, points_obj: np.ndarray, labeller: Labeller, frames: list[LabelFrame] | None, T_world_obj: np.ndarray
) -> str:
    names, p = _vocab_block(pred)
    head_label = names[int(np.argmax(p))]
    frame = idx = bbox = None
    if frames:
        idx, _, bbox = best_frame(transform_points(T_world_obj, points_obj), frames)
        frame = frames[idx] if idx is not None else None
    request = LabelRequest(
        node_kind="fie" if pred.is_fie else "part",
        motion_class=pred.kind,
        head_label=head_label,
        label_probs={n: float(v) for n, v in zip(names, p)},
        points_obj=points_obj,
        frame=frame,
        frame_index=idx,
        pixel_bbox=bbox,
    )
    label = labeller(request)
    if label is None:
        return head_label
    if not isinstance(label, str) or not re.match(r"^[a-z][a-z0-9_]*$", label) or (pred.is_fie and label not in FIE_LABELS):
        allowed = f"one of {list(FIE_LABELS)}" if pred.is_fie else "a lowercase [a-z][a-z0-9_]* label"
        log.warning("labeller returned %r for a %s (expected %s); keeping the head's %r", label, request.node_kind, allowed, head_label)
        return head_label
    return label


@dataclass
class _Names:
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
        name, category, T_world_obj=np.eye(4) if T_world_obj is None else T_world_obj,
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
) -> ArticulatedObject:
    """Steps 2-3: an ArticulatedObject (object frame, m) from kept queries.

    token_pos: (N, 3) canonical positions of the sampled tokens; target_pos: (V, 3) canonical
    voxel positions (masks are stored as indices into them, mask_domain "ovoxel"); canon: tau of
    the object (None = the canonical frame is the object frame).
    """
    labeller = labeller or HeadLabeller()
    T_world_obj = np.eye(4) if T_world_obj is None else np.asarray(T_world_obj, dtype=np.float64)
    inv = (lambda p: np.asarray(p, dtype=np.float64)) if canon is None else canon.inverse
    inv_len = (lambda v: float(v)) if canon is None else (lambda v: float(canon.inverse_length(v)))
    voxels_obj = inv(target_pos)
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
        label = _label_node(p, pts, labeller, frames, T_world_obj)
        axis = np.asarray(p.axis, dtype=np.float64)
        axis = axis / np.linalg.norm(axis)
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
        label = _label_node(p, pts, labeller, frames, T_world_obj)
        fie = FunctionalElement(
            names.make(label), label,
            T_obj_fie=grasp_frame(pts, centre),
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


class PartPredictor:
    """A loaded model plus the inference settings: ObjectTokens -> predicted ArticulatedObject."""

    def __init__(self, model, device=None, config: InferenceConfig = InferenceConfig(), labeller: Labeller | None = None):
        import torch

        self.device = device if device is not None else next(model.parameters()).device
        self.model = model.to(self.device).eval()
        self.config = config
        self.labeller = labeller or HeadLabeller()
        self._autocast = dict(device_type="cuda", dtype=torch.bfloat16) if torch.device(self.device).type == "cuda" else None

    @classmethod
    def from_weights(cls, path, preset: str | None = None, device: str = "auto", **kwargs) -> "PartPredictor":
        from funart.model.checkpoint import load_weights
        from funart.model.config import resolve_device

        dev = resolve_device(device)
        return cls(load_weights(path, preset, dev), dev, **kwargs)

    @property
    def cfg(self):
        return self.model.cfg

    def predict(
        self,
        tokens,
        name: str = "object0",
        category: str = "object",
        T_world_obj: np.ndarray | None = None,
        frames: list[LabelFrame] | None = None,
    ) -> ArticulatedObject:
        """Predict one object's parts, joints and FIEs (object frame, m)."""
        import torch

        from funart.model.tokens import collate_tokens, select_tokens

        cfg = self.cfg
        if tokens.f0.shape[1] != cfg.f0_dim or tokens.z.shape[1] != cfg.z_dim:
            raise ModelError(
                f"object {name}: features have {tokens.f0.shape[1]} F0 / {tokens.z.shape[1]} Z channels, "
                f"model preset {cfg.name!r} expects {cfg.f0_dim} / {cfg.z_dim}"
            )
        reason = degenerate_reason(tokens.f0_pos, tokens.num_latent, self.config)
        if reason is not None:
            return empty_object(name, category, reason, T_world_obj, preset=cfg.name)
        sel = select_tokens(tokens, self.config.num_surface_tokens or cfg.num_surface_tokens, cfg.num_latent_tokens)
        batch = collate_tokens([sel], self.device)
        with torch.inference_mode():
            if self._autocast:
                with torch.autocast(**self._autocast):
                    out = self.model(batch)
            else:
                out = self.model(batch)
        preds = decode_queries(StageArrays.from_stage(out.final, 0), self.config)
        return assemble_object(
            preds, sel.f0_pos, tokens.target_pos, tokens.canon, name, category, T_world_obj, self.labeller, frames, self.config,
            info={"preset": cfg.name, "surface_tokens": int(len(sel.surface_index)), "queries_kept": [p.query for p in preds]},
        )


__all__ = [
    "FINE_LABELS",
    "InferenceConfig",
    "PartPredictor",
    "QueryPrediction",
    "StageArrays",
    "assemble_object",
    "assign_fies",
    "decode_queries",
    "degenerate_reason",
    "empty_object",
    "grasp_frame",
    "mask_nms",
    "propagate_masks",
]
