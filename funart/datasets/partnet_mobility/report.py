"""The import report: what the importer found, decided and could not use, per object.

Stored as ``obj.extras["import_report"]`` (so it travels with the scene graph) and collected by
``funart assets import`` into ``OUT/import_report.json``. A missing annotation file, a dropped
mesh or a joint that disagrees with mobility_v2.json is a note here, never an error.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

REPORT_KEY = "import_report"

# What each missing annotation file costs, for the notes.
MISSING_FILE_EFFECT = {
    "result.json": "no FIEs from part-hierarchy names (handles, knobs, buttons, switches come only from links)",
    "semantics.txt": "link labels from mobility_v2.json names, visual names, the category and joint types",
    "mobility_v2.json": "no cross-check of URDF axes and limits",
    "meta.json": "no model id; the category comes from INDEX.tsv",
}


@dataclass
class LinkDecision:
    """What one movable URDF link became."""

    link: str
    joint: str
    joint_type: str
    role: str  # part | fie | void
    name: str  # the part or FIE name
    label: str
    source_label: str
    label_from: str  # semantics | mobility_v2 | visual_names | none
    rule: str
    owner: str | None = None  # FIEs: the body they sit on


@dataclass
class ImportReport:
    """Per-object report (JSON-able through ``to_dict``)."""

    object_id: str
    folder: str
    category: str
    subcategory: str | None
    missing_files: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    links: list[LinkDecision] = field(default_factory=list)

    def note_missing(self, names: tuple[str, ...]) -> None:
        for name in names:
            self.missing_files.append(name)
            self.notes.append(f"{name} missing: {MISSING_FILE_EFFECT.get(name, 'not used')}")

    def counts(self) -> dict[str, int]:
        roles = [d.role for d in self.links]
        return {"parts": roles.count("part"), "jointed_fies": roles.count("fie"), "void": roles.count("void"), "notes": len(self.notes)}

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "counts": self.counts()}


def summarise(reports: list[dict]) -> dict[str, Any]:
    """Totals over several objects' ``to_dict`` reports (for ``funart assets import``)."""
    missing: dict[str, int] = {}
    for r in reports:
        for name in r.get("missing_files", []):
            missing[name] = missing.get(name, 0) + 1
    totals = {k: sum(r.get("counts", {}).get(k, 0) for r in reports) for k in ("parts", "jointed_fies", "void", "notes")}
    return {"objects": len(reports), "missing_files": missing, **totals}


__all__ = ["MISSING_FILE_EFFECT", "REPORT_KEY", "ImportReport", "LinkDecision", "summarise"]
