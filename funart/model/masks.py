"""Mask operations of the decoder's predictions: NMS over token masks, token -> voxel propagation,
superpoint pooling, and which movable part an FIE belongs to by mask overlap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from funart.model.decoding import QueryPrediction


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


def cell_probabilities(token_pos: np.ndarray, mask_logits: np.ndarray, target_pos: np.ndarray) -> np.ndarray:
    """(N, 3) token positions, (Q, N) mask logits, (V, 3) targets -> (Q, V) sigmoid of the nearest token's logit."""
    from scipy.spatial import cKDTree

    logits = np.asarray(mask_logits, dtype=np.float64).reshape(-1, len(token_pos))
    if len(target_pos) == 0:
        return np.zeros((len(logits), 0))
    _, nearest = cKDTree(np.asarray(token_pos, dtype=np.float64)).query(np.asarray(target_pos, dtype=np.float64), k=1)
    return 1.0 / (1.0 + np.exp(-logits[:, nearest]))


def pooled_token_logits(cell_probs: np.ndarray, target_pos: np.ndarray, token_pos: np.ndarray) -> np.ndarray:
    """(Q, V) pooled cell probabilities -> (Q, N) logits of each token's nearest cell, so the
    token-level filters (mask size, NMS) see the pooled masks."""
    from scipy.spatial import cKDTree

    _, cell = cKDTree(np.asarray(target_pos, dtype=np.float64)).query(np.asarray(token_pos, dtype=np.float64), k=1)
    p = np.clip(cell_probs[:, cell], 1e-6, 1.0 - 1e-6)
    return np.log(p) - np.log1p(-p)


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


__all__ = ["assign_fies", "cell_probabilities", "mask_nms", "pooled_token_logits", "propagate_masks"]
