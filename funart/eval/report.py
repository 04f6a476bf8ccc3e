"""Run every table on a set of scenes and write JSON + Markdown."""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from funart.eval.data import EvalScene
from funart.eval.metrics import (
    MotionRangeResult,
    articulation_table,
    interactable_table,
    motion_range_metrics,
    segmentation_table,
)
from funart.fsio import atomic_write_text


@dataclass
class EvalReport:
    segmentation: dict
    articulation: dict
    interactable: dict | None
    motion_range: MotionRangeResult
    per_category: dict[str, dict]
    num_scenes: int
    setting: str = ""

    def to_dict(self) -> dict:
        d = asdict(self)
        return json.loads(json.dumps(d, default=float).replace("NaN", "null"))

    def markdown(self, title: str = "FunArt evaluation") -> str:
        lines = [f"## {title}" + (f" ({self.setting})" if self.setting else ""), "", f"{self.num_scenes} scenes.", ""]
        lines += _table("Movable-part segmentation", self.segmentation, ["AP", "AP50", "AP25"])
        lines += _rows_table("Articulation (AP50)", self.articulation)
        if self.interactable is not None:
            inter = {k: v for k, v in self.interactable.items() if k != "hierarchical AP50"}
            lines += _table("Interactable segmentation", inter, ["AP", "AP50", "AP25"])
            lines += _rows_table("Interactable, hierarchical", {"hierarchical AP50": self.interactable["hierarchical AP50"]})
        m = self.motion_range
        lines += [
            "### Motion range (span)",
            "",
            "| GT parts | matched | correct | all-part recall | matched accuracy | median err rot (deg) | median err trans (m) |",
            "|---|---|---|---|---|---|---|",
            f"| {m.num_gt} | {m.num_matched} | {m.num_correct} | {_f(m.all_part_recall)} | {_f(m.matched_accuracy)} | "
            f"{_num(m.median_error.get('rotation_deg'), 1)} | {_num(m.median_error.get('translation_m'), 3)} |",
            "",
        ]
        if len(self.per_category) > 1:
            lines += ["### Per category (movable-part segmentation)", "", "| category | scenes | AP | AP50 | AP25 |", "|---|---|---|---|---|"]
            for cat, row in sorted(self.per_category.items()):
                seg = row["segmentation"]["mean"]
                lines.append(f"| {cat} | {row['num_scenes']} | {_f(seg['AP'])} | {_f(seg['AP50'])} | {_f(seg['AP25'])} |")
            lines.append("")
        return "\n".join(lines)


def _f(v) -> str:
    """A fraction in [0, 1] as a percentage with one decimal; "-" for missing / NaN."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{100 * v:.1f}"


def _num(v, digits: int) -> str:
    """A plain number (degrees, metres); "-" for missing / NaN."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return f"{v:.{digits}f}"


def _table(title: str, table: dict, cols: list[str]) -> list[str]:
    lines = [f"### {title}", "", "| class | " + " | ".join(cols) + " |", "|---" * (len(cols) + 1) + "|"]
    for cls in ("rotation", "translation", "mean"):
        lines.append(f"| {cls} | " + " | ".join(_f(table[cls][c]) for c in cols) + " |")
    return lines + [""]


def _rows_table(title: str, table: dict) -> list[str]:
    lines = [f"### {title}", "", "| metric | rotation | translation | mean |", "|---|---|---|---|"]
    for name, row in table.items():
        lines.append(f"| {name} | {_f(row['rotation'])} | {_f(row['translation'])} | {_f(row['mean'])} |")
    return lines + [""]


def evaluate(scenes: Sequence[EvalScene], setting: str = "", per_category: bool = True) -> EvalReport:
    """All tables of the protocol on ``scenes`` (AP values in [0, 1]; Markdown shows percent)."""
    scenes = list(scenes)
    has_interact = bool(scenes) and all(s.gt_interact is not None and s.pred_interact_masks is not None for s in scenes)
    by_cat: dict[str, list[EvalScene]] = defaultdict(list)
    for s in scenes:
        by_cat[s.category].append(s)
    cats = {}
    if per_category:
        for cat, group in by_cat.items():
            cats[cat] = {"num_scenes": len(group), "segmentation": segmentation_table(group)}
    return EvalReport(
        segmentation=segmentation_table(scenes),
        articulation=articulation_table(scenes),
        interactable=interactable_table(scenes) if has_interact else None,
        motion_range=motion_range_metrics(scenes),
        per_category=cats,
        num_scenes=len(scenes),
        setting=setting,
    )


def write_report(report: EvalReport, out_stem: str | Path, title: str = "FunArt evaluation") -> tuple[Path, Path]:
    """Write ``<stem>.json`` and ``<stem>.md`` atomically."""
    stem = Path(out_stem)
    json_path, md_path = stem.with_suffix(".json"), stem.with_suffix(".md")
    atomic_write_text(json_path, json.dumps(report.to_dict(), indent=1))
    atomic_write_text(md_path, report.markdown(title))
    return json_path, md_path
