"""Where the decoder's masks lose IoU: per ground-truth movable part of stored training examples.

For each movable GT part of an example (``funart.train.store``, GT labels on every O-Voxel cell)
three IoUs at the cell level, as the evaluator scores masks:

- ``oracle``: the GT labels of the sampled surface tokens propagated back to the cells by the
  decoder's own rule (nearest token, ``funart.model.masks.propagate_masks``): the best any
  prediction on these tokens can reach;
- ``best_query``: the best of the model's K final-stage masks (sigmoid > threshold), before any
  filtering, propagated the same way (``best_query_tokens``: the same, scored on the tokens);
- ``best_kept``: the best mask among the queries that ``decode_queries`` keeps at the given
  ``InferenceConfig`` (class not "none", score, >= ``min_mask_tokens``, mask NMS);
- ``superpoint_oracle``: the best a superpoint-pooled mask can reach: the union of the
  superpoints (``funart.model.superpoints``) that lie mostly inside the part. The superpoints are
  the ``InferenceConfig``'s (then ``best_query`` / ``best_kept`` are pooled masks too), else the
  default ``SuperpointConfig`` (the masks stay the nearest-token ones).

The gaps oracle -> best_query (the mask head), best_query -> best_kept (the filters) and
training objects vs held-out objects (memorising vs not learning) say which part of the decoder
to work on. No accuracy claim lives here: ``benchmarks/decoder_masks.py`` prints the table.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from funart.model.config import MOVABLE_CLASSES


@dataclass(frozen=True)
class PartMaskQuality:
    """One GT movable part: its size and the four IoUs (cell level unless named tokens)."""

    example: str
    instance: int
    cells: int
    tokens: int
    oracle: float
    best_query: float
    best_query_tokens: float
    best_kept: float
    superpoint_oracle: float
    precision: float
    """of the best query's cell mask (share of it on the part)."""
    recall: float
    """share of the part's cells that the best query's mask covers."""


def _iou(masks: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """(K, V) bool, (V,) bool -> (K,) IoU (0 where both are empty)."""
    inter = (masks & gt[None]).sum(1)
    return inter / np.maximum((masks | gt[None]).sum(1), 1)


def example_mask_quality(predictor, example, num_surface: int | None = None) -> list[PartMaskQuality]:
    """The ``PartMaskQuality`` of every movable GT part of one ``TrainingExample``.

    predictor: a ``funart.model.inference.PartPredictor`` (its model, InferenceConfig and token
    counts are used as at inference; ``num_surface`` overrides N)."""
    from dataclasses import replace

    from funart.model.decoding import decode_queries
    from funart.model.masks import propagate_masks
    from funart.model.superpoints import SuperpointConfig, superpoints

    config = predictor.config
    if num_surface:
        predictor = type(predictor)(predictor.model, predictor.device, replace(config, num_surface_tokens=num_surface), predictor.labeller)
    tokens = example.tokens
    qm = predictor.query_masks(tokens)
    sel, stage = qm.selection, qm.stage
    token_masks = 1.0 / (1.0 + np.exp(-stage.mask_logits)) > config.mask_threshold  # [K, N]
    cell_masks = qm.cell_probs > config.mask_threshold  # [K, V]
    kept = [p.query for p in decode_queries(stage, config)]
    labels = qm.superpoints if qm.superpoints is not None else superpoints(tokens.target_pos, SuperpointConfig())
    sizes = np.bincount(labels)
    rows = []
    for g in np.flatnonzero(np.isin(example.instances.classes, MOVABLE_CLASSES)):
        gt = np.asarray(example.part_instance) == g
        gt_tokens = gt[sel.surface_index]
        oracle = propagate_masks(sel.f0_pos, gt_tokens[None], tokens.target_pos)[0]
        iou = _iou(cell_masks, gt)
        k = int(np.argmax(iou))
        inter = float((cell_masks[k] & gt).sum())
        inside = (np.bincount(labels, weights=gt, minlength=len(sizes)) / sizes > 0.5)[labels]
        rows.append(PartMaskQuality(
            example.name, int(g), int(gt.sum()), int(gt_tokens.sum()),
            oracle=float(_iou(oracle[None], gt)[0]), best_query=float(iou[k]),
            best_query_tokens=float(_iou(token_masks, gt_tokens).max()),
            best_kept=float(max((iou[q] for q in kept), default=0.0)),
            superpoint_oracle=float(_iou(inside[None], gt)[0]),
            precision=inter / max(int(cell_masks[k].sum()), 1), recall=inter / max(int(gt.sum()), 1),
        ))
    return rows


@dataclass(frozen=True)
class MaskQualitySummary:
    """Means over parts, and how many parts each IoU puts above 0.5 (and 0.25)."""

    parts: int
    mean: dict
    above_50: dict
    above_25: dict


FIELDS = ("oracle", "superpoint_oracle", "best_query", "best_query_tokens", "best_kept", "precision", "recall")


def summarise(rows: list[PartMaskQuality]) -> MaskQualitySummary:
    if not rows:
        return MaskQualitySummary(0, {f: float("nan") for f in FIELDS}, {}, {})
    values = {f: np.array([getattr(r, f) for r in rows]) for f in FIELDS}
    iou_fields = FIELDS[:5]
    return MaskQualitySummary(
        len(rows), {f: float(v.mean()) for f, v in values.items()},
        {f: int((values[f] > 0.5).sum()) for f in iou_fields}, {f: int((values[f] > 0.25).sum()) for f in iou_fields},
    )


def rows_as_dicts(rows: list[PartMaskQuality]) -> list[dict]:
    return [asdict(r) for r in rows]


__all__ = ["MaskQualitySummary", "PartMaskQuality", "example_mask_quality", "rows_as_dicts", "summarise"]
