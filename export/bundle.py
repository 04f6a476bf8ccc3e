"""Export a scene to several formats at once, validate each file and check cross-format agreement.

``export_scene`` writes ``<out>/<format>/...`` for each requested format and
``<out>/export_report.json``, all inside one atomic output folder: an exception leaves ``out``
as it was. Failed validators, disagreements and bodies without collision geometry do not
raise: they are recorded in the report (``ok`` false, ``collision_missing`` naming the bodies)
next to the files, which is what a user needs to debug them.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from funart.export import get_format
from funart.export.agreement import AgreementReport, check_agreement
from funart.export.collision import SceneCollision
from funart.export.validate import ValidationReport
from funart.fsio import atomic_output_dir, atomic_write_text
from funart.progress import progress_bar
from funart.scene import SceneGraph

log = logging.getLogger(__name__)

REPORT_FILE = "export_report.json"
REPORT_SCHEMA = "funart.export_report"
REPORT_VERSION = 1


@dataclass
class ExportReport:
    """What ``export_scene`` wrote and found. Paths are relative to the output folder."""

    scene: str
    out_dir: Path
    main_files: dict[str, str] = field(default_factory=dict)
    files: dict[str, list[str]] = field(default_factory=dict)
    warnings: dict[str, list[str]] = field(default_factory=dict)
    validation: dict[str, ValidationReport] = field(default_factory=dict)
    agreement: AgreementReport | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    collision: dict[str, dict] = field(default_factory=dict)
    collision_missing: list[str] = field(default_factory=list)
    """"obj/body" of every body the decomposition left without collision geometry"""

    @property
    def ok(self) -> bool:
        return (not self.collision_missing and all(v.ok for v in self.validation.values())
                and (self.agreement is None or self.agreement.ok))

    def to_dict(self) -> dict:
        def rel(v: ValidationReport) -> dict:
            d = v.to_dict()
            d["path"] = self.main_files.get(v.format, d["path"])
            return d

        return {
            "schema": REPORT_SCHEMA,
            "version": REPORT_VERSION,
            "scene": self.scene,
            "ok": self.ok,
            "formats": {
                fmt: {"main": self.main_files[fmt], "n_files": len(self.files[fmt]), "warnings": self.warnings.get(fmt, []),
                      "validation": rel(self.validation[fmt]) if fmt in self.validation else None,
                      "seconds": round(self.seconds.get(fmt, 0.0), 4)}
                for fmt in self.main_files
            },
            "agreement": None if self.agreement is None else self.agreement.to_dict(),
            "collision": self.collision,
            "collision_missing": self.collision_missing,
            "warnings": sorted({w for ws in self.warnings.values() for w in ws}),
        }


def _finite(value):
    """JSON-safe copy: non-finite floats (a NaN range read back from a bad file) become strings."""
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def collision_summary(collision: SceneCollision) -> dict[str, dict]:
    """Per body: method, hull count per kind, seconds, cache hit, notes, warnings (for the report)."""
    return {f"{o}/{b}": r.summary() for (o, b), r in collision.items()}


def export_scene(
    scene: SceneGraph,
    collision: SceneCollision,
    out_dir: str | Path,
    formats: tuple[str, ...] = ("urdf", "mjcf", "usd"),
    validate: bool = True,
    agreement: bool = True,
    atomic: bool = True,
    progress: bool = False,
) -> ExportReport:
    """Write ``scene`` in every format of ``formats`` under ``out_dir`` (atomically, as a whole).

    atomic=False writes into ``out_dir`` as it is, for a caller whose own output folder is
    atomic (``funart run``'s), instead of a second atomic folder moved up by hand. progress: a
    bar over the writes, validations and the agreement check (on a terminal only)."""
    if atomic:
        with atomic_output_dir(out_dir) as tmp:
            report = export_scene(scene, collision, tmp, formats, validate, agreement, atomic=False, progress=progress)
        report.out_dir = Path(out_dir)
        return report
    specs = [get_format(f) for f in dict.fromkeys(formats)]
    tmp = Path(out_dir)
    report = ExportReport(scene.name, tmp, collision=collision_summary(collision), collision_missing=collision.missing())
    report.warnings["collision"] = collision.warnings
    for body in report.collision_missing:
        log.warning("%s: no collision geometry; the export is not ok", body)
    written: dict[str, Path] = {}
    steps = len(specs) * (2 if validate else 1) + (1 if agreement and specs else 0)
    with progress_bar(steps, "export", enabled=progress) as advance:
        for spec in specs:
            t0 = time.perf_counter()
            result = spec.write(scene, collision, tmp / spec.folder)
            report.seconds[spec.name] = time.perf_counter() - t0
            advance(f"wrote {spec.name}")
            written[spec.name] = result.path
            report.main_files[spec.name] = str(result.path.relative_to(tmp))
            report.files[spec.name] = [f"{spec.folder}/{f}" for f in result.files]
            report.warnings[spec.name] = result.warnings
            if validate:
                t0 = time.perf_counter()
                report.validation[spec.name] = spec.validate(result.path)
                report.seconds[f"validate_{spec.name}"] = time.perf_counter() - t0
                advance(f"validated {spec.name}")
                for issue in report.validation[spec.name].issues:
                    log.warning("%s validation: %s %s: %s", spec.name, issue.check, issue.where, issue.message)
        if agreement and written:
            t0 = time.perf_counter()
            report.agreement = check_agreement(scene, written)
            report.seconds["agreement"] = time.perf_counter() - t0
            advance("agreement checked")
    atomic_write_text(tmp / REPORT_FILE, json.dumps(_finite(report.to_dict()), indent=1, default=str, allow_nan=False))
    return report
