"""The Articulate3D evaluation protocol (USDNet's evaluator), the seed's motion-range metrics and the failure anatomy."""

from funart.eval.anatomy import AnatomyTable, anatomy_table
from funart.eval.data import CLASS_NAMES, ROTATION, TRANSLATION, EvalScene, GTInstance
from funart.eval.metrics import (
    AP_THRESHOLDS,
    articulation_table,
    interactable_table,
    motion_range_metrics,
    segmentation_table,
)
from funart.eval.protocol import MatchLists, average_precision, match_scene
from funart.eval.report import EvalReport, evaluate, write_report

__all__ = [
    "AP_THRESHOLDS",
    "CLASS_NAMES",
    "ROTATION",
    "TRANSLATION",
    "AnatomyTable",
    "EvalReport",
    "EvalScene",
    "GTInstance",
    "MatchLists",
    "anatomy_table",
    "articulation_table",
    "average_precision",
    "evaluate",
    "interactable_table",
    "match_scene",
    "motion_range_metrics",
    "segmentation_table",
    "write_report",
]
