"""Merging the learned decoder's parts with the training-free geometric rules' parts.

Why: the two find different parts: the rules (:mod:`funart.model.rules`) and the decoder are
right on different objects, and merged they beat either alone (numbers: ``benchmarks/RESULTS.md``).
On scanned PartNet-Mobility objects the rules are the stronger one, which the weights below respect.

How: every movable part of both predictions is a candidate, ranked by its weighted score. On
mesh surfaces (GT-mesh O-Voxels) the decoder's scores are multiplied by ``decoder_weight_mesh``
and the rules' confidences kept; on fused (TSDF) surfaces the decoder's are multiplied by
``decoder_weight_fused`` and the rules' by ``geometric_weight_fused``; all scores stay in
[0, 1], and a part's FIEs are weighted like it. The decoder's FIEs on the base keep its score:
no rule predicts base FIEs, so the weights (which rank one source's parts against the other's)
have nothing to rank them against. The surface is the one the rules were told or
detected (their ``extras["prediction"]["surface"]``). A greedy mask NMS keeps a candidate unless a kept part covers it at mask IoU >=
``iou_threshold``; when the part that suppresses it comes from the other source, the two agree
and the kept part's score becomes their noisy-or, 1 - (1 - a)(1 - b). Each kept part keeps its
own joint, mask and FIEs (a suppressed part's FIEs go with it); the decoder's FIEs on the base
are kept. Parts and FIEs whose final score is below ``min_score`` are dropped, so a caller's
threshold means the same with and without the merge. Both predictions must index the rows of the
same O-Voxel (mask_domain "ovoxel") in the same object frame. Parts of the two sources that
overlap by less than ``iou_threshold`` are both kept and may share cells (the decoder's own NMS
allows that too; stripping shared cells from the lower-ranked part scored worse on val).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from funart.errors import ConfigError, InputError, shown
from funart.scene import ArticulatedObject, FunctionalElement, Part, Scores

DECODER, GEOMETRIC = "decoder", "geometric"


@dataclass(frozen=True)
class MergeConfig:
    """How the two sources are weighed. The two decoder weights are fitted on real shapes (pm-val +
    pm-extra-val, GT objects and scans) by ``benchmarks/fit_merge.py``; the record of the fit that
    gave these defaults (command, commit, data, objective, every weight's scores, cross-validation)
    is ``benchmarks/merge_fit.json``, and a test keeps the two equal. On GT objects every weight up
    to 0.67 ties within the fit's tolerance (all beat the rules alone) and FunArt-Synth val breaks
    the tie; on scans the decoder ranks well below the rules and adds the parts they do not find."""

    decoder_weight_mesh: float = 0.67
    """mesh surfaces: multiplies the decoder's part scores before ranking"""
    geometric_weight_fused: float = 1.0
    """fused surfaces: multiplies the rules' part scores before ranking (not fitted)"""
    decoder_weight_fused: float = 0.1
    """fused surfaces: multiplies the decoder's part scores before ranking"""
    iou_threshold: float = 0.5
    """mask IoU at which two candidates are the same part"""

    def __post_init__(self) -> None:
        for name in ("decoder_weight_mesh", "geometric_weight_fused", "decoder_weight_fused"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (isinstance(v, (int, float)) and 0.0 < v <= 1.0):
                raise ConfigError(f"MergeConfig.{name}: expected a number in (0, 1], got {shown(v)}")
        if not (isinstance(self.iou_threshold, (int, float)) and 0.0 < self.iou_threshold <= 1.0):
            raise ConfigError(f"MergeConfig.iou_threshold: expected a number in (0, 1], got {self.iou_threshold!r}")


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two index masks (sorted unique int arrays)."""
    inter = np.intersect1d(a, b, assume_unique=True).size
    union = a.size + b.size - inter
    return inter / union if union else 0.0


def _mask(node, owner: str) -> np.ndarray:
    g = node.grounding
    if g is None or g.mask is None or g.mask_domain != "ovoxel":
        raise InputError(f"merge_predictions: {owner} {node.name!r} has no O-Voxel mask (grounding.mask_domain 'ovoxel' expected)")
    return np.unique(g.mask)


@dataclass
class _Candidate:
    source: str
    part: Part
    score: float
    mask: np.ndarray
    agreed: bool = False


def _score(node) -> float:
    return (node.scores.predictor if node.scores is not None else None) or 0.0


def merge_predictions(decoder: ArticulatedObject, geometric: ArticulatedObject, config: MergeConfig = MergeConfig(),
                      min_score: float = 0.0) -> ArticulatedObject:
    """One prediction from the decoder's and the rules' (see the module docstring).

    The result keeps the decoder object's name, frame, grounding and extras; every part records
    ``extras["source"]`` ("decoder" / "geometric") and ``extras["agreed"]`` (the other source
    found it too). Names that clash get a numeric suffix.
    """
    dec_info, geo_info = decoder.extras.get("prediction", {}), geometric.extras.get("prediction", {})
    if dec_info.get("status") == "empty" and geo_info.get("status") == "empty":
        return decoder
    surface = geo_info.get("surface", "mesh")
    w_dec, w_geo = (config.decoder_weight_mesh, 1.0) if surface == "mesh" else (config.decoder_weight_fused, config.geometric_weight_fused)
    weight = {DECODER: w_dec, GEOMETRIC: w_geo}
    cands = [_Candidate(DECODER, p, w_dec * _score(p), _mask(p, "decoder part")) for p in decoder.movable_parts]
    cands += [_Candidate(GEOMETRIC, p, w_geo * _score(p), _mask(p, "geometric part")) for p in geometric.movable_parts]
    cands.sort(key=lambda c: -c.score)  # stable: ties keep the decoder first
    kept: list[_Candidate] = []
    for c in cands:
        hit = next((k for k in kept if mask_iou(c.mask, k.mask) >= config.iou_threshold), None)
        if hit is None:
            kept.append(c)
        elif hit.source != c.source:
            hit.score = 1.0 - (1.0 - hit.score) * (1.0 - c.score)
            hit.agreed = True

    used: set[str] = set()

    def unique(name: str) -> str:
        out, i = name, 1
        while out in used:
            out, i = f"{name}_{i}", i + 1
        used.add(out)
        return out

    def copy_fies(fies: list[FunctionalElement], w: float) -> list[FunctionalElement]:
        out = []
        for f in fies:
            score = w * _score(f)
            if score >= min_score:
                scores = dataclasses.replace(f.scores or Scores(), predictor=float(np.clip(score, 0.0, 1.0)))
                out.append(dataclasses.replace(f, name=unique(f.name), scores=scores, extras={**f.extras}))
        return out

    parts = []
    for c in kept:
        if c.score < min_score:
            continue
        p = c.part
        parts.append(dataclasses.replace(
            p, name=unique(p.name), fies=copy_fies(p.fies, weight[c.source]),
            scores=dataclasses.replace(p.scores or Scores(), predictor=float(np.clip(c.score, 0.0, 1.0))),
            extras={**p.extras, "source": c.source, "agreed": c.agreed},
        ))
    base_fies = copy_fies(decoder.base_fies, 1.0)
    info = dict(dec_info) if dec_info.get("status") != "empty" else {}
    info.update(status="ok", method="decoder+geometric", num_parts=len(parts), num_fies=sum(len(p.fies) for p in parts) + len(base_fies),
                num_from_geometric=sum(p.extras["source"] == GEOMETRIC for p in parts), num_agreed=sum(p.extras["agreed"] for p in parts),
                geometric_front=geo_info.get("front"), surface=surface)
    grounding = decoder.grounding if decoder.grounding is not None else geometric.grounding
    return ArticulatedObject(decoder.name, decoder.category, parts=parts, base_fies=base_fies, T_world_obj=decoder.T_world_obj,
                             source=dict(decoder.source), grounding=grounding, scores=decoder.scores or Scores(),
                             extras={**decoder.extras, "prediction": info})


__all__ = ["MergeConfig", "mask_iou", "merge_predictions"]
