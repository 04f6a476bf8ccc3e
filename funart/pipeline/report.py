"""The run report: ``report.json`` (schema ``funart.run_report``) and its HTML page, and the
per-object preview pictures ``funart run`` writes next to them."""

from __future__ import annotations

import html
import logging
from dataclasses import asdict
from pathlib import Path

import numpy as np

from funart.errors import FunArtError
from funart.scene import SceneGraph

log = logging.getLogger(__name__)


def _part_row(part) -> dict:
    j = part.joint
    sim = part.extras.get("sim_check", {})
    return {
        "name": part.name,
        "label": part.label,
        "kind": part.kind,
        "joint": {"type": j.type, "axis": list(j.axis), "origin": list(j.origin), "lower": j.lower, "upper": j.upper},
        "free_range": None if part.free_range is None else list(part.free_range),
        "scores": None if part.scores is None else asdict(part.scores),
        "fies": [{"name": f.name, "label": f.label, "position": None if f.T_obj_fie is None else np.asarray(f.T_obj_fie)[:3, 3].tolist()} for f in part.fies],
        "simulation": {k: sim.get(k) for k in ("confidence", "flags", "free_range", "direction") if k in sim},
    }


def build_report(seq_dir: Path, cfg, records: list, scene: SceneGraph | None, notes: list[str], error: str | None) -> dict:
    """The report.json content: status, config, stage records (``StageRecord``), objects and parts."""
    objects = []
    if scene is not None:
        for obj in scene.objects:
            objects.append(
                {
                    "name": obj.name,
                    "category": obj.category,
                    "prediction": obj.extras.get("prediction", {}),
                    "gt_name": obj.extras.get("gt_name"),
                    "frames_seen": obj.extras.get("frames_seen"),
                    "num_voxels": obj.extras.get("num_voxels"),
                    "parts": [_part_row(p) for p in obj.parts],
                    "base_fies": [{"name": f.name, "label": f.label} for f in obj.base_fies],
                    "preview": f"previews/{obj.name}.png",
                }
            )
    failed = [r for r in records if r.status == "failed"]
    return {
        "schema": "funart.run_report",
        "version": 1,
        "status": "failed" if error else "ok",
        "error": error,
        "failed_stage": failed[0].name if failed else None,
        "sequence": str(seq_dir),
        "config": asdict(cfg),
        "stages": [asdict(r) for r in records],
        "num_objects": len(objects),
        "num_movable_parts": sum(len(o["parts"]) for o in objects),
        "objects": objects,
        "notes": notes,
    }


def report_html(report: dict, sim_pictures: dict[str, str]) -> str:
    """The report as one self-contained HTML page (sim_pictures: \"obj/part\" -> sweep picture under sim/)."""
    esc = html.escape
    rows = []
    for st in report["stages"]:
        rows.append(f"<tr><td>{esc(st['name'])}</td><td class='{esc(st['status'])}'>{esc(st['status'])}</td><td>{st['seconds']:.2f}</td><td>{st['peak_rss_mb']:.0f}</td><td>{esc(st['detail'])}</td></tr>")
    status = report["status"]
    head = f"<p class='{status}'>Status: <b>{esc(status)}</b>" + (f" at stage <b>{esc(str(report['failed_stage']))}</b>: {esc(str(report['error']))}" if report["error"] else "") + "</p>"
    body = [head, f"<p>Sequence: <code>{esc(report['sequence'])}</code>. {report['num_objects']} objects, {report['num_movable_parts']} movable parts.</p>"]
    body.append("<h2>Stages</h2><table><tr><th>stage</th><th>status</th><th>s</th><th>peak RSS MB</th><th>detail</th></tr>" + "".join(rows) + "</table>")
    if report["notes"]:
        body.append("<h2>Notes</h2><ul>" + "".join(f"<li>{esc(n)}</li>" for n in report["notes"]) + "</ul>")
    for obj in report["objects"]:
        body.append(f"<h2>{esc(obj['name'])}</h2><p>{esc(str(obj.get('gt_name') or ''))} · {obj.get('num_voxels')} voxels · seen in {obj.get('frames_seen')} frames · prediction {esc(str(obj['prediction'].get('status', '')))}</p>")
        body.append(f"<img src='{esc(obj['preview'])}' alt='preview of {esc(obj['name'])}'>")
        if obj["parts"]:
            prow = []
            for p in obj["parts"]:
                j, s, sim = p["joint"], p["scores"] or {}, p["simulation"]
                unit = "m" if j["type"] == "prismatic" else "deg"
                conv = (lambda v: v) if unit == "m" else np.degrees
                rng = "-" if j["lower"] is None else f"{conv(j['lower']):.3g}..{conv(j['upper']):.3g} {unit}"
                free = "-" if not p["free_range"] else f"{conv(p['free_range'][0]):.3g}..{conv(p['free_range'][1]):.3g} {unit}"
                fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
                flags = ", ".join(sim.get("flags") or []) or "-"
                pic = sim_pictures.get(f"{obj['name']}/{p['name']}")
                prow.append(
                    f"<tr><td>{esc(p['name'])}</td><td>{esc(p['label'])}</td><td>{esc(p['kind'])}</td>"
                    f"<td>{', '.join(f'{a:.2f}' for a in j['axis'])}</td><td>{', '.join(f'{a:.2f}' for a in j['origin'])}</td>"
                    f"<td>{rng}</td><td>{free}</td><td>{fmt(s.get('predictor'))}</td><td>{fmt(s.get('simulation'))}</td><td>{fmt(s.get('fused'))}</td>"
                    f"<td>{esc(flags)}</td><td>{', '.join(esc(f['label']) for f in p['fies']) or '-'}</td>"
                    f"<td>{'<a href=%s>sweep</a>' % esc('sim/' + pic) if pic else '-'}</td></tr>"
                )
            body.append(
                "<table><tr><th>part</th><th>label</th><th>kind</th><th>axis</th><th>origin (m)</th><th>range</th><th>collision-free</th>"
                "<th>predictor</th><th>simulation</th><th>fused</th><th>sim flags</th><th>FIEs</th><th>picture</th></tr>" + "".join(prow) + "</table>"
            )
        else:
            body.append("<p>No movable parts predicted.</p>")
    style = (
        "body{font:14px system-ui,sans-serif;margin:24px;max-width:1200px}table{border-collapse:collapse;margin:8px 0}"
        "td,th{border:1px solid #ccc;padding:3px 6px;font-size:13px}.ok{color:#070}.failed{color:#b00}.skipped{color:#777}img{max-width:100%}"
    )
    return f"<!doctype html><html><head><meta charset='utf-8'><title>FunArt report</title><style>{style}</style></head><body><h1>FunArt report</h1>{''.join(body)}<p>Open it in 3D: <code>funart view &lt;this folder&gt;</code></p></body></html>"


def write_previews(scene: SceneGraph, out: Path) -> None:
    """One image per object: rest and open states with the predicted (or GT) axes drawn."""
    from funart.render import render_object_states, save_png

    for obj in scene.objects:
        if obj.base_mesh is None and not any(p.mesh is not None for p in obj.parts):
            continue
        try:
            save_png(out / "previews" / f"{obj.name}.png", render_object_states(obj, title=obj.name))
        except FunArtError as exc:
            log.warning("preview of %s failed: %s", obj.name, exc)
