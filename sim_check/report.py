"""Reports of a scene check: JSON (every JointSweep field), a one-page Markdown summary, pictures.

Layout written by ``write_report(report, scene, out_dir)``::

    report.json              the whole SceneReport (schema "funart.sim_check.report")
    objects/<obj>.json       one object's report
    summary.md               one page: table of joints, flags, the worst sweep's picture
    pictures/<obj>__<part>.png   worst joint of each object: rest (blue) and first contact (red)

Pictures use ``funart.render`` when it is importable and works, else matplotlib (Agg).
"""

from __future__ import annotations

import io
import json
import logging
import math
from pathlib import Path

import numpy as np

from funart.fsio import atomic_write_bytes, atomic_write_text
from funart.scene import SceneGraph
from funart.sim_check.runner import ObjectReport, SceneReport
from funart.sim_check.sweep import JointSweep

log = logging.getLogger(__name__)


def _json(data) -> str:
    def default(v):
        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, np.ndarray):
            return v.tolist()
        raise TypeError(f"not JSON serialisable: {type(v).__name__}")

    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        return v

    return json.dumps(clean(data), indent=1, default=default, allow_nan=False) + "\n"


def picture_states(js: JointSweep) -> list[tuple[str, float]]:
    """(label, joint value) to draw next to rest: the first contact (else the deepest
    penetration) and the far limit on that side, or just the far limit when nothing collides."""
    contacts = [c for c in (js.first_contact_upper, js.first_contact_lower) if c is not None]
    out: list[tuple[str, float]] = []
    if contacts:
        c = min(contacts, key=lambda c: abs(c.value))
        out.append((f"first contact ({c.partner})", c.value))
        limit = js.upper if c.value >= 0 else js.lower
    elif js.max_penetration_m > 0:
        q = float(js.values[int(np.argmax(js.penetration))])
        out.append(("deepest penetration", q))
        limit = js.upper if q >= 0 else js.lower
    else:
        limit = js.upper if abs(js.upper) >= abs(js.lower) else js.lower
    if not out or abs(limit - out[-1][1]) > 1e-9:
        out.append(("limit", limit))
    return out


def _swept_joint(scene: SceneGraph, js: JointSweep):
    """The part's joint in the sweep's units (the direction-resolved one when the check resolved it)."""
    from funart.scene import Joint

    part = scene.object(js.object).part(js.part)
    d = js.notes.get("direction")
    if d is not None and d.get("changed") and tuple(d["original"]["axis"]) == tuple(part.joint.axis):
        j = part.joint
        return Joint(j.type, tuple(d["axis"]), j.origin, d["lower"], d["upper"], j.parent)
    return part.joint


def sweep_meshes(scene: SceneGraph, js: JointSweep, qs: list[float]):
    """(context mesh, part at rest, [part at q for q in qs]) in the world frame, or None without meshes."""
    import trimesh

    obj = scene.object(js.object)
    part = obj.part(js.part)
    if part.mesh is None:
        return None
    joint = _swept_joint(scene, js)
    T = obj.T_world_obj
    context = []
    if obj.base_mesh is not None:
        context.append(obj.base_mesh.copy().apply_transform(T))
    for p in obj.parts:
        if p.name != part.name and p.mesh is not None:
            context.append(p.mesh.copy().apply_transform(T @ obj.T_obj_part(p.name)))
    rest = part.mesh.copy().apply_transform(T @ obj.T_obj_part(part.name))
    T_parent = obj.T_obj_part(joint.parent) if joint.parent != "base" else np.eye(4)
    moved = [part.mesh.copy().apply_transform(T @ T_parent @ joint.motion(float(q))) for q in qs]
    ctx = trimesh.util.concatenate(context) if context else None
    return ctx, rest, moved


def _render_matplotlib(meshes, colors, title: str, size_px: int = 640) -> bytes:
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(size_px / 100, size_px / 100), dpi=100)
    ax = fig.add_subplot(111, projection="3d")
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    rng = np.random.default_rng(0)
    for mesh, color in zip(meshes, colors):
        tris = mesh.triangles
        if len(tris) > 6000:
            tris = tris[np.sort(rng.choice(len(tris), 6000, replace=False))]
        ax.add_collection3d(Poly3DCollection(tris, facecolor=color, edgecolor=(0, 0, 0, 0.08), linewidths=0.2))
        lo, hi = np.minimum(lo, mesh.bounds[0]), np.maximum(hi, mesh.bounds[1])
    c, r = (lo + hi) / 2, float((hi - lo).max()) / 2 or 1.0
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.view_init(elev=25, azim=-60)  # from the front-left, above (front faces -Y)
    ax.set_axis_off()
    ax.set_title(title, fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def _render_funart(ctx, rest, moved, labels: list[str], size_px: int = 400) -> bytes | None:
    """Panels with funart.render (ray-cast, opaque): part at rest (blue) | at each state (red).

    None when funart.render is missing or fails (the caller falls back to matplotlib).
    """
    try:
        from funart import render
    except Exception:
        return None
    try:
        from PIL import Image

        meshes_all = [m for m in (ctx, rest, *moved) if m is not None]
        bounds = np.array([np.min([m.bounds[0] for m in meshes_all], 0), np.max([m.bounds[1] for m in meshes_all], 0)])
        K = render.intrinsics(size_px, size_px)
        T = render.fit_camera(bounds, render.VIEW_DIRECTIONS["front_left"], K, size_px, size_px)
        panels = []
        for part_mesh, color, label in [(rest, (66, 110, 230), "rest"), *((m, (225, 50, 40), l) for m, l in zip(moved, labels))]:
            meshes = ([ctx] if ctx is not None else []) + [part_mesh]
            colors = ([(190, 190, 190)] if ctx is not None else []) + [color]
            img = render.render_meshes(meshes, colors, K, T, size_px, size_px)
            panels.append(render.label_image(img, label))
        image = render.tile_images(panels, cols=len(panels))
        buf = io.BytesIO()
        Image.fromarray(image).save(buf, format="PNG")
        return buf.getvalue()
    except Exception as exc:  # an API mismatch must not break the report
        log.info("funart.render failed (%s); drawing with matplotlib", exc)
        return None


def sweep_picture(scene: SceneGraph, js: JointSweep, size_px: int = 400) -> bytes | None:
    """PNG bytes: the object (grey) with the part at rest (blue) and at ``picture_states`` (red)."""
    states = picture_states(js)
    meshes = sweep_meshes(scene, js, [q for _, q in states])
    if meshes is None:
        return None
    ctx, rest, moved = meshes
    unit = "m" if js.joint_type == "prismatic" else "rad"
    labels = [f"{js.object}/{js.part} {name} q={q:.3g} {unit}" for name, q in states]
    png = _render_funart(ctx, rest, moved, labels, size_px)
    if png is None:
        items = [(ctx, (0.7, 0.7, 0.7, 0.35)), (rest, (0.2, 0.4, 0.9, 0.45)), *((m, (0.9, 0.2, 0.15, 0.6)) for m in moved)]
        items = [(m, c) for m, c in items if m is not None]
        png = _render_matplotlib([m for m, _ in items], [c for _, c in items], "; ".join(labels) + " (red), rest (blue)", size_px)
    return png


def _fmt(x, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}g}"


def summary_markdown(report: SceneReport, pictures: dict[str, str]) -> str:
    """One page: totals, a table of every joint (jointed FIEs' marked "FIE"), the FIE joints not
    checked and why, placement flags and the worst sweep's picture."""
    joints = report.joints
    fie_skipped = [(o.name, n, why) for o in report.objects for n, why in o.fie_skipped.items()]
    lines = [f"# Simulation check: {report.scene}", ""]
    from funart.sim_check.checks import below_resolution

    n_small = sum(1 for j in joints if below_resolution(j.flags))
    n_flag = sum(1 for j in joints if j.flags) - n_small
    confs = [j.confidence for j in joints if j.confidence is not None]
    lines.append(
        f"{len(report.objects)} objects, {len(joints)} joints swept, {n_flag} flagged"
        + (f", {n_small} not checked (travel below the resolution)" if n_small else "") + "; "
        f"mean confidence {_fmt(float(np.mean(confs)) if confs else None)}; "
        f"sweep time {_fmt(report.timings.get('sweep_s'))} s; "
        + (f"swept on {report.model.get('cells', '?')} O-Voxel cells." if report.model.get("engine") == "cells"
           else f"model {report.model.get('collision_geoms', '?')} collision geoms.")
    )
    if report.fie_joints or fie_skipped:
        lines.append(f"Jointed FIEs: {len(report.fie_joints)} joints swept, {sum(1 for j in report.fie_joints if j.flags)} flagged, "
                     f"{len(fie_skipped)} not checked.")
    lines += ["", "| joint | type | range | free range | free | first contact (up / down) | max pen. (mm) | flags | confidence |",
              "|---|---|---|---|---|---|---|---|---|"]
    fie_keys = {(j.object, j.part) for j in report.fie_joints}
    for j in sorted([*joints, *report.fie_joints], key=lambda j: (j.confidence if j.confidence is not None else 1.0)):
        def fc(c):
            return "-" if c is None else f"{c.value:.3g} ({c.partner})"

        lines.append(
            f"| {j.object}/{j.part}{' (FIE)' if (j.object, j.part) in fie_keys else ''} | {j.joint_type} | [{j.lower:.3g}, {j.upper:.3g}] | [{j.free_range[0]:.3g}, {j.free_range[1]:.3g}] | "
            f"{j.free_fraction:.2f} | {fc(j.first_contact_upper)} / {fc(j.first_contact_lower)} | {1000 * j.max_penetration_m:.1f} | "
            f"{', '.join(j.flags) or '-'} | {_fmt(j.confidence)} |"
        )
    if fie_skipped:
        lines += ["", "Jointed FIEs not checked:", *(f"- {o}/{n}: {why}" for o, n, why in fie_skipped)]
    placement = [(o.name, o.placement.get("flags", [])) for o in report.objects if o.placement.get("flags")]
    if placement:
        lines += ["", "Placement: " + "; ".join(f"{n}: {', '.join(f)}" for n, f in placement)]
    if report.warnings:
        lines += ["", f"{len(report.warnings)} collision warnings (see report.json)."]
    worst = report.worst()
    if worst is not None:
        key = f"{worst.object}/{worst.part}"
        lines += ["", f"## Worst sweep: {key} (confidence {_fmt(worst.confidence)})", ""]
        if key in pictures:
            lines.append(f"![{key}]({pictures[key]})")
    lines.append("")
    return "\n".join(lines)


def write_report(report: SceneReport, scene: SceneGraph | None, out_dir: str | Path, pictures: bool = True, max_pictures: int = 20,
                 extra_markdown: str = "") -> dict[str, Path]:
    """Write report.json, objects/*.json, summary.md and pictures into ``out_dir`` (atomic files);
    ``extra_markdown`` is appended to summary.md (e.g. the section about a user's twin)."""
    out = Path(out_dir)
    written: dict[str, Path] = {}
    atomic_write_text(out / "report.json", _json(report.to_dict()))
    written["report"] = out / "report.json"
    for o in report.objects:
        atomic_write_text(out / "objects" / f"{o.name}.json", _json(o.to_dict()))
    pics: dict[str, str] = {}
    if pictures and scene is not None:
        worst_per_object = [min(o.joints, key=lambda j: j.confidence if j.confidence is not None else 1.0) for o in report.objects if o.joints]
        worst_per_object.sort(key=lambda j: j.confidence if j.confidence is not None else 1.0)
        for js in worst_per_object[:max_pictures]:
            try:
                png = sweep_picture(scene, js)
            except Exception as exc:  # a picture must never sink the report
                log.warning("picture of %s/%s failed: %s", js.object, js.part, exc)
                png = None
            if png is not None:
                rel = f"pictures/{js.object}__{js.part}.png"
                atomic_write_bytes(out / rel, png)
                pics[f"{js.object}/{js.part}"] = rel
    atomic_write_text(out / "summary.md", summary_markdown(report, pics) + extra_markdown)
    written["summary"] = out / "summary.md"
    return written


def object_summary(o: ObjectReport) -> str:
    """One line per joint of an object, for logs."""
    return "\n".join(f"{o.name}/{j.part}: conf {_fmt(j.confidence)} free {j.free_fraction:.2f} flags {list(j.flags)}" for j in o.joints)
