"""Validation metrics on the sampled tokens (canonical frame), from matched and decoded queries.

matched_*: over the final stage's Hungarian matches (how well the queries fit the instances);
det_recall50 / det_precision50: after inference filtering (``decode_queries``), a GT instance is
found when a kept query of the same class overlaps it with token IoU >= 0.5 (greedy, one query
per instance).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from funart.model.config import PRISMATIC, ROTATIONAL
from funart.model.decoding import InferenceConfig, StageArrays, decode_queries
from funart.model.losses import mask_iou, point_to_line_loss
from funart.model.matcher import Match
from funart.model.outputs import StageOutput
from funart.model.targets import ObjectTargets


@dataclass
class MetricAccumulator:
    ious: list[float] = field(default_factory=list)
    class_correct: list[bool] = field(default_factory=list)
    axis_err_deg: list[float] = field(default_factory=list)
    origin_dist: list[float] = field(default_factory=list)
    span_err: list[float] = field(default_factory=list)
    gt_total: int = 0
    gt_found: int = 0
    pred_total: int = 0
    pred_correct: int = 0

    def add(self, stage: StageOutput, targets: list[ObjectTargets], matches: list[Match], inference: InferenceConfig) -> None:
        stage = stage.detach().float()
        for b, (tgt, m) in enumerate(zip(targets, matches)):
            q = torch.as_tensor(m.query, dtype=torch.long)
            t = torch.as_tensor(m.target, dtype=torch.long)
            if len(q):
                tm = tgt.masks[t].float().cpu()
                self.ious += mask_iou(stage.mask_logits[b, q].cpu(), tm).tolist()
                self.class_correct += (stage.class_logits[b, q].argmax(-1).cpu() == tgt.classes[t].cpu()).tolist()
                cls = tgt.classes[t].cpu()
                mov = (cls == ROTATIONAL) | (cls == PRISMATIC)
                if mov.any():
                    cos = (stage.axis[b, q][mov].cpu() * tgt.axis[t][mov].cpu()).sum(-1).abs().clamp(max=1.0)
                    self.axis_err_deg += torch.rad2deg(torch.arccos(cos)).tolist()
                rot = cls == ROTATIONAL
                if rot.any():
                    self.origin_dist += point_to_line_loss(stage.origin[b, q][rot].cpu(), tgt.origin[t][rot].cpu(), tgt.axis[t][rot].cpu()).tolist()
                hr = tgt.has_range[t].cpu()
                if hr.any():
                    self.span_err += (2 * (stage.range_half_width[b, q][hr].cpu() - tgt.range_half_width[t][hr].cpu())).abs().tolist()
            self._add_detections(StageArrays.from_stage(stage, b), tgt, inference)

    def _add_detections(self, arrays: StageArrays, tgt: ObjectTargets, inference: InferenceConfig) -> None:
        preds = decode_queries(arrays, inference)
        gt = tgt.masks.cpu().numpy() > 0.5
        gt_cls = tgt.classes.cpu().numpy()
        self.gt_total += len(gt)
        self.pred_total += len(preds)
        taken: set[int] = set()
        for p in preds:
            best, best_iou = None, 0.5
            for g in range(len(gt)):
                if g in taken or gt_cls[g] != p.class_index:
                    continue
                inter = np.logical_and(p.token_mask, gt[g]).sum()
                union = np.logical_or(p.token_mask, gt[g]).sum()
                iou = inter / union if union else 0.0
                if iou >= best_iou:
                    best, best_iou = g, iou
            if best is not None:
                taken.add(best)
                self.pred_correct += 1
        self.gt_found += len(taken)

    def summary(self) -> dict[str, float]:
        med = lambda v: float(np.median(v)) if v else float("nan")  # noqa: E731
        return {
            "matched_miou": float(np.mean(self.ious)) if self.ious else float("nan"),
            "matched_class_acc": float(np.mean(self.class_correct)) if self.class_correct else float("nan"),
            "axis_err_deg_median": med(self.axis_err_deg),
            "origin_line_dist_median": med(self.origin_dist),
            "span_err_median": med(self.span_err),
            "det_recall50": self.gt_found / self.gt_total if self.gt_total else float("nan"),
            "det_precision50": self.pred_correct / self.pred_total if self.pred_total else float("nan"),
        }
