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


FLAG_LEGEND: dict[str, str] = {
    "detached": "the part does not touch its parent at rest",
    "rest_outside_range": "the rest state lies outside the joint's range",
    "leaves_parent": "the sliding part leaves its parent's extent within its range",
    "blocked_near_rest": "the part collides right after it leaves rest",
    "wrong_direction": "blocked near rest as predicted, free when mirrored: the opening direction is likely reversed",
    "wrong_range": "the range covers both sides of rest and one side is blocked near rest",
    "blocked_both_directions": "blocked near rest whichever way it moves: the axis or origin is likely wrong",
    "collides_in_range": "the part collides within its range (too little of the range is free)",
    "axis_far_from_part": "the hinge axis is far from every edge of the part",
    "opens_into_parent": "opening moves the part into its parent's body",
    "detaches_in_range": "over its range the part moves away from its parent (the hinge line is off the seam between them)",
    "does_not_clear_opening": "the motion never uncovers what the part closes (a door sliding along its hinge)",
    "against_prior": "parts with this label do not move this way (a drawer swinging, a door spinning in its plane)",
    "axis_off_centre": "a round part (a knob) turns about an axis away from its centre",
    "penetrating_at_rest": "the part already interpenetrates other geometry at rest",
    "axis_mismatch": "the simulated joint's axis differs from the scene graph's",
    "kind_label_mismatch": "the motion kind does not fit the part's label (e.g. a rotating drawer)",
    "small_motion": "the part barely moves over its range",
}
"""what each simulation flag (``funart.sim_check.FLAGS``) means, for the report's legend"""

VERDICT_LEGEND: dict[str, str] = {
    "verified": "swept in MuJoCo over its whole range with no flag",
    "flagged": "swept, and at least one flag was raised: do not trust this joint before looking",
    "not checked": "not swept (--no-sim, the check stage did not run, or the reason shown: e.g. a button's press below what the hulls resolve)",
}


def joint_verdict(row: dict) -> str:
    """verified / flagged / not checked for one ``_part_row``."""
    sim = row.get("simulation") or {}
    if "confidence" not in sim and "flags" not in sim:
        return "not checked"
    from funart.sim_check.checks import below_resolution

    if below_resolution(sim.get("flags") or ()):  # travel below what the sweep resolves: as for jointed FIEs
        return "not checked"
    return "flagged" if sim.get("flags") else "verified"


def verdict(report: dict) -> dict:
    """Whether the twin is verified, separate from whether the pipeline ran: ``status`` is failed
    (an error stopped the run), empty (no objects or no movable part; ``cause`` says the likely
    reason), flagged (any joint flagged), not checked (any joint not swept) or verified; with
    the joint counts (the movable parts' joints and the jointed FIEs'). ``funart.exit_codes.VERDICT_EXIT`` maps the status to the exit code."""
    rows = [p for o in report["objects"] for p in [*o["parts"], *o.get("fie_joints", [])]]
    counts = {v: sum(joint_verdict(p) == v for p in rows) for v in VERDICT_LEGEND}
    cause = None
    if report.get("error"):
        status = "failed"
        cause = f"stage {report.get('failed_stage')}: {report['error']}"
    elif not report["objects"]:
        status = "empty"
        cause = ("no objects were found in the map: the scene is empty, nothing was seen in enough frames (--min-frames), "
                 "or the depth units or poses are wrong (--depth-scale, the layout's pose convention)")
    elif not rows:
        status = "empty"
        cause = f"{len(report['objects'])} objects were found but no movable part was predicted on any of them"
    elif counts["flagged"]:
        status = "flagged"
    elif counts["not checked"]:
        status = "not checked"
    else:
        status = "verified"
    return {"status": status, "joints": len(rows), **{k.replace(" ", "_"): n for k, n in counts.items()}, "cause": cause}


def headline(v: dict) -> str:
    """One line for the CLI summary and the report's top."""
    n = v["joints"]
    if v["status"] == "failed":
        return f"FAILED: the run stopped at {v['cause']}"
    if v["status"] == "empty":
        return f"EMPTY RESULT: {v['cause']}"
    counts = f"{v['verified']} of {n} joints verified, {v['flagged']} flagged, {v['not_checked']} not checked"
    return {"verified": "VERIFIED: ", "flagged": "NOT VERIFIED: ", "not checked": "NOT CHECKED: "}[v["status"]] + counts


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


def _fie_row(owner: str, fie) -> dict:
    """A jointed FIE's row: its joint and its sweep (``simulation``; ``not_checked``: why not)."""
    j = fie.joint
    sim = fie.extras.get("sim_check", {})
    return {
        "name": fie.name,
        "label": fie.label,
        "owner": owner,
        "joint": {"type": j.type, "axis": list(j.axis), "origin": list(j.origin), "lower": j.lower, "upper": j.upper},
        "scores": None if fie.scores is None else asdict(fie.scores),
        "simulation": {k: sim.get(k) for k in ("confidence", "flags", "free_range", "not_checked") if k in sim},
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
                    "repair": obj.extras.get("repair"),
                    "parts": [_part_row(p) for p in obj.parts],
                    "base_fies": [{"name": f.name, "label": f.label} for f in obj.base_fies],
                    "fie_joints": [_fie_row(p.name if p is not None else "base", f) for p, f in obj.jointed_fies],
                    "preview": f"previews/{obj.name}.png",
                }
            )
    failed = [r for r in records if r.status == "failed"]
    report = {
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
        "repair": {"enabled": bool(getattr(cfg, "repair", False)),
                   "judged": sum((o["repair"] or {}).get("judged", 0) for o in objects),
                   "repaired": sum((o["repair"] or {}).get("repaired", 0) for o in objects)},
    }
    for obj in objects:
        for row in [*obj["parts"], *obj["fie_joints"]]:
            row["verdict"] = joint_verdict(row)
    report["verdict"] = verdict(report)
    return report


def report_html(report: dict, sim_pictures: dict[str, str]) -> str:
    """The report as one self-contained HTML page (sim_pictures: \"obj/part\" -> sweep picture under sim/)."""
    esc = html.escape
    rows = []
    for st in report["stages"]:
        rows.append(f"<tr><td>{esc(st['name'])}</td><td class='{esc(st['status'])}'>{esc(st['status'])}</td><td>{st['seconds']:.2f}</td><td>{st['peak_rss_mb']:.0f}</td><td>{esc(st['detail'])}</td></tr>")
    v = report.get("verdict") or verdict(report)
    head = f"<p class='headline {v['status'].replace(' ', '_')}'><b>{esc(headline(v))}</b></p>"
    ran = "the pipeline stopped with an error" if report["error"] else "the pipeline ran every stage"
    body = [head, f"<p>Sequence: <code>{esc(report['sequence'])}</code>: {ran}. {report['num_objects']} objects, {report['num_movable_parts']} movable parts.</p>"]
    if report.get("scorecard"):
        body.append(_scorecard_html(report["scorecard"]))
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
                    f"<td class='{joint_verdict(p).replace(' ', '_')}'>{joint_verdict(p)}</td>"
                    f"<td>{esc(flags)}</td><td>{', '.join(esc(f['label']) for f in p['fies']) or '-'}</td>"
                    f"<td>{'<a href=%s>sweep</a>' % esc('sim/' + pic) if pic else '-'}</td></tr>"
                )
            body.append(
                "<table><tr><th>part</th><th>label</th><th>kind</th><th>axis</th><th>origin (m)</th><th>range</th><th>collision-free</th>"
                "<th>predictor</th><th>simulation</th><th>fused</th><th>verdict</th><th>sim flags</th><th>FIEs</th><th>picture</th></tr>" + "".join(prow) + "</table>"
            )
        else:
            body.append("<p>No movable parts predicted.</p>")
        if obj.get("fie_joints"):
            body.append(_fie_table(obj["fie_joints"]))
    body.append(_legend(report))
    style = (
        "body{font:14px system-ui,sans-serif;margin:24px;max-width:1200px}table{border-collapse:collapse;margin:8px 0}"
        "td,th{border:1px solid #ccc;padding:3px 6px;font-size:13px}.ok,.verified{color:#070}.failed,.flagged{color:#b00}"
        ".skipped,.not_checked{color:#777}.empty{color:#a60}.headline{font-size:18px}img{max-width:100%}"
    )
    return f"<!doctype html><html><head><meta charset='utf-8'><title>FunArt report</title><style>{style}</style></head><body><h1>FunArt report</h1>{''.join(body)}<p>Open it in 3D: <code>funart view &lt;this folder&gt;</code></p></body></html>"


def _fie_table(rows: list[dict]) -> str:
    """The jointed FIEs of one object: joint, simulation confidence, verdict and flags or why not checked."""
    esc = html.escape
    out = []
    for f in rows:
        j, sim = f["joint"], f["simulation"]
        conf = sim.get("confidence")
        detail = sim.get("not_checked") or ", ".join(sim.get("flags") or []) or "-"
        out.append(f"<tr><td>{esc(f['name'])}</td><td>{esc(f['label'])}</td><td>{esc(f['owner'])}</td><td>{esc(j['type'])}</td>"
                   f"<td>{'-' if conf is None else f'{conf:.2f}'}</td><td class='{joint_verdict(f).replace(' ', '_')}'>{joint_verdict(f)}</td>"
                   f"<td>{esc(detail)}</td></tr>")
    return ("<table><tr><th>jointed FIE</th><th>label</th><th>owner</th><th>joint</th><th>simulation</th><th>verdict</th>"
            "<th>sim flags / why not checked</th></tr>" + "".join(out) + "</table>")


def _scorecard_html(card: dict) -> str:
    """The run against its known ground truth (``funart.pipeline.scorecard``)."""
    esc = html.escape
    rows = "".join(f"<tr><td>{esc(r['object'])}</td><td>{esc(r['category'])}</td><td>{r['gt_parts']}</td><td>{r['found']}</td>"
                   f"<td>{r['axis_right']}</td><td>{r['verified']}</td><td>{r['spurious']}</td><td>{esc(', '.join(r['predicted_as']) or 'not found')}</td></tr>"
                   for r in card["per_object"])
    return (f"<h2>Scorecard against the ground truth</h2><p>{card['found']} of {card['gt_parts']} movable parts found, "
            f"{card['axis_right']} with the right axis (within {card['axis_tol_deg']:g}°, hinges within {100 * card['hinge_tol_m']:g} cm), "
            f"{card['verified']} verified; {card['spurious']} predicted parts match none.</p><table><tr><th>object</th><th>category</th>"
            f"<th>movable parts</th><th>found</th><th>axis right</th><th>verified</th><th>spurious</th><th>predicted as</th></tr>{rows}</table>")


def _legend(report: dict) -> str:
    """The meaning of each verdict and of every flag the report shows."""
    esc = html.escape
    seen = sorted({f for o in report["objects"] for p in [*o["parts"], *o.get("fie_joints", [])] for f in (p["simulation"].get("flags") or [])})
    rows = [f"<tr><td class='{k.replace(' ', '_')}'>{k}</td><td>{esc(t)}</td></tr>" for k, t in VERDICT_LEGEND.items()]
    rows += [f"<tr><td><code>{esc(f)}</code></td><td>{esc(FLAG_LEGEND.get(f, 'see funart.sim_check.checks'))}</td></tr>" for f in seen]
    return "<h2>Legend</h2><table>" + "".join(rows) + "</table>"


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
