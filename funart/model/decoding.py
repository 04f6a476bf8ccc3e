"""Decoding: the decoder's final-stage outputs -> the queries kept as predictions (canonical frame).

``decode_queries`` drops queries whose best class is "none" (``none_class="discard"``; with
"rank" each query takes its best part class instead), whose predictor score (p(class) x
estimated IoU) is below ``min_score``, or whose binarised mask (sigmoid > ``mask_threshold``)
has fewer than ``min_mask_tokens`` tokens; then a greedy same-group mask NMS
(``funart.model.masks.mask_nms``: movable parts among themselves, FIEs among themselves) drops a
query whose mask overlaps a better one by IoU > ``nms_iou`` (duplicate queries otherwise give two
copies of one door). The axis leaves here as a float64 unit vector: the head normalises it in
float32 for the loss, this is its one normalisation on the way out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from funart.errors import ConfigError, shown
from funart.model.config import CLASS_NAMES, FUNCTIONAL, NO_PART
from funart.model.masks import mask_nms
from funart.model.superpoints import SuperpointConfig


@dataclass(frozen=True)
class InferenceConfig:
    min_score: float = 0.25
    """queries with p(class) x IoU estimate below this are discarded; 0 keeps every query (the
    seed and the Articulate3D protocol rank predictions without a threshold)."""
    mask_threshold: float = 0.5
    """a token / voxel is in a mask when sigmoid(logit) > this."""
    min_mask_tokens: int = 3
    """queries whose binarised mask has fewer tokens are discarded (our rule, not the seed's);
    1 keeps every non-empty mask (an empty mask is never a prediction)."""
    nms_iou: float | None = 0.5
    """same-group mask IoU above which the lower-scored query is dropped (our rule, not the
    seed's); None disables."""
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
    mask_score: bool = False
    """multiply the score by the mean mask probability inside the binarised mask (the mask
    confidence of Mask2Former's / Mask3D's instance scores): confident masks rank first."""
    superpoints: SuperpointConfig | None = None
    """pool each query's cell probabilities over geometric superpoints before thresholding
    (``funart.model.superpoints``; SPFormer / Mask3D pool the same way); None keeps the
    nearest-token masks. A dict of SuperpointConfig fields is accepted. ``DecoderMethod.load``
    (``funart predict`` / ``funart run``) pools for the decoder alone, not when merging."""

    def __post_init__(self) -> None:
        number = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool)  # noqa: E731
        for name in ("min_score", "mask_threshold", "fie_part_overlap"):
            v = getattr(self, name)
            if not (number(v) and 0.0 <= v <= 1.0):
                raise ConfigError(f"InferenceConfig.{name}: expected a value in [0, 1], got {shown(v)}")
        m = self.min_mask_tokens
        if isinstance(m, bool) or not isinstance(m, int) or m < 1:
            raise ConfigError(f"InferenceConfig.min_mask_tokens: expected an integer >= 1, got {shown(m)}")
        if not isinstance(self.mask_score, bool):
            raise ConfigError(f"InferenceConfig.mask_score: expected true or false, got {shown(self.mask_score)}")
        if self.none_class not in ("discard", "rank"):
            raise ConfigError(f"InferenceConfig.none_class: expected discard or rank, got {shown(self.none_class)}")
        if self.nms_iou is not None and not (number(self.nms_iou) and 0.0 < self.nms_iou <= 1.0):
            raise ConfigError(f"InferenceConfig.nms_iou: expected a value in (0, 1] or None, got {shown(self.nms_iou)}")
        n = self.num_surface_tokens
        if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
            raise ConfigError(f"InferenceConfig.num_surface_tokens: expected a positive integer or None, got {shown(n)}")
        sp = self.superpoints
        if isinstance(sp, dict):
            try:
                object.__setattr__(self, "superpoints", SuperpointConfig(**sp))
            except TypeError as exc:
                raise ConfigError(f"InferenceConfig.superpoints: {exc}") from None
        elif sp is not None and not isinstance(sp, SuperpointConfig):
            raise ConfigError(f"InferenceConfig.superpoints: expected a SuperpointConfig, a dict of its fields or None, got {shown(sp)}")


UNFILTERED = InferenceConfig(min_score=0.0, min_mask_tokens=1, nms_iou=None, superpoints=None)
"""Inference without our four extras (score threshold, >= 3-token masks, mask NMS, superpoint
pooling): every query whose class is not "none" and whose mask is not empty, ranked by score, as
the seed."""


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
    """Kept queries, best score first (see the module docstring)."""
    probs = _softmax(stage.class_logits)  # [K, 4]
    iou = _sigmoid(stage.score_logits)
    mask_probs = _sigmoid(stage.mask_logits)
    masks = mask_probs > config.mask_threshold  # [K, N]
    labels = _softmax(stage.label_logits)
    out: list[QueryPrediction] = []
    for k in range(len(probs)):
        c = int(np.argmax(probs[k, :NO_PART] if config.none_class == "rank" else probs[k]))  # "none" is last
        score = float(probs[k, c] * iou[k])
        if config.mask_score and masks[k].any():
            score *= float(mask_probs[k, masks[k]].mean())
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


__all__ = ["UNFILTERED", "InferenceConfig", "QueryPrediction", "StageArrays", "decode_queries"]
