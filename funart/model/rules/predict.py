"""The rules' prediction for one object: pick the front, decide each panel, cut the masks, build
the ``ArticulatedObject`` (see the package docstring)."""

from __future__ import annotations

import numpy as np

from funart.geometry import as_transform, grasp_frame, grid_to_canonical, invert_transform, transform_directions, transform_points, unit
from funart.model.rules.config import GeometricConfig
from funart.model.rules.decide import Rule, face_rules, is_noisy
from funart.model.rules.facemap import FaceMap, face_map
from funart.model.rules.frame import RulesFrame, fit_frame
from funart.model.rules.joints import rule_joint
from funart.model.rules.masks import handle_cells, rule_cells
from funart.scene import ArticulatedObject, FunctionalElement, Grounding, Joint, Part, Scores


def rules_frame(ovoxel, cfg: GeometricConfig = GeometricConfig()) -> RulesFrame:
    """The grid the rules look at: the O-Voxel's own for mesh surfaces, else upright and
    front-facing with the unobserved sides' faces dropped (``funart.model.rules.frame``)."""
    if cfg.surface == "mesh" or not cfg.scan_frame:
        return RulesFrame(faces=cfg.faces)
    return fit_frame(ovoxel.positions_grid(), cfg.faces, cfg.yaw_step_deg, cfg.front_band_vox, cfg.front_margin)


def analyse(ovoxel, cfg: GeometricConfig = GeometricConfig(), frame: RulesFrame | None = None) -> tuple[str, list[Rule], dict[str, FaceMap]]:
    """The best front and its rules (see the package docstring); also every face map built.
    Face maps are of the cells in ``frame``'s grid (default ``rules_frame``)."""
    frame = frame or rules_frame(ovoxel, cfg)
    grid = frame.to_rules(ovoxel.positions_grid())
    coords = np.floor(grid).astype(np.int64) if frame.yaw else ovoxel.coords
    flags = ovoxel.flags
    R, vs = ovoxel.resolution, ovoxel.voxel_size_m
    maps = {f: face_map(coords, grid, flags, R, f, cfg.band_vox, cfg.step_vox) for f in frame.faces}
    side_of = {"-y": "+x", "+y": "-x", "-x": "-y", "+x": "+y"}
    # a lid is seen from every face alike: the front is the face whose panels score highest, the
    # lid only breaks ties
    best = (frame.faces[0], [], (-1.0, -1.0))
    for f in frame.faces:
        side = maps.get(side_of[f]) or face_map(coords, grid, flags, R, side_of[f], cfg.band_vox, cfg.step_vox)
        rules = face_rules(maps[f], side, cfg, vs)
        total = (sum(r.score * (0.25 if r.rule.endswith("nohandle") else 1.0) for r in rules if not r.alternative and r.kind != "lid"),
                 sum(r.score for r in rules if r.kind == "lid"))
        if total > best[2]:
            best = (f, rules, total)
    return best[0], best[1], maps


def predict_geometric(
    ovoxel,
    name: str = "object0",
    category: str = "object",
    T_world_obj: np.ndarray | None = None,
    T_frame_obj: np.ndarray | None = None,
    config: GeometricConfig = GeometricConfig(),
) -> ArticulatedObject:
    """The rules' prediction for one object (see the package docstring).

    ovoxel: the object's O-Voxel; its metric frame is the object frame (GT-mesh route) or the
    world (TSDF route). T_frame_obj: object frame -> that metric frame (identity when None; for
    a map instance ``translation(t)`` with ``T_world_obj = translation(t)``).
    """
    T_world_obj = as_transform(T_world_obj)
    T_obj_frame = invert_transform(as_transform(T_frame_obj))
    n = len(ovoxel)
    if n < 32:
        return ArticulatedObject(name, category, T_world_obj=T_world_obj, scores=Scores(),
                                 extras={"prediction": {"status": "empty", "reason": f"too few voxels: {n}", "method": "geometric"}})
    vs, R = ovoxel.voxel_size_m, ovoxel.resolution
    frame = rules_frame(ovoxel, config)
    face, rules, maps = analyse(ovoxel, config, frame)
    fm = maps[face]
    f_vec, _, _ = fm.vectors()
    normal_obj = transform_directions(T_obj_frame, frame.direction_from_rules(f_vec))
    grid_z = ovoxel.positions_grid()[:, 2]
    back = float(fm.cell_depth.min())
    pts_obj = transform_points(T_obj_frame, ovoxel.positions_metric())
    to_metric = lambda g: transform_points(T_obj_frame, ovoxel.canonical.inverse(grid_to_canonical(frame.from_rules(np.asarray(g)[None]), R)))[0]  # noqa: E731

    fused = is_noisy(fm, config)
    claimed = np.zeros(n, dtype=bool)
    counters: dict[str, int] = {}
    parts = []
    for r in rules:
        cells = rule_cells(r, fm, config, vs, back, grid_z, fused) & (True if r.alternative else ~claimed)
        if cells.sum() < 4:
            continue
        jtype, axis, origin_grid, span, label = rule_joint(r, fm, config, back, vs)
        axis = unit(transform_directions(T_obj_frame, frame.direction_from_rules(axis)), "rule axis")
        joint = Joint(jtype, tuple(axis), tuple(to_metric(origin_grid)), 0.0, float(span))
        pname = f"{label}{counters.get(label, 0)}"
        counters[label] = counters.get(label, 0) + 1
        fies = []
        base_depth = r.panel.depth if r.panel is not None else None
        for k, h in enumerate(r.handles):
            if base_depth is None:  # lid handles: measured against their own strip's surroundings
                base_depth = float(np.nanmedian(fm.front[h.columns])) - 1.0
            hc = handle_cells(h, base_depth, fm, config, vs) & ~claimed
            if hc.sum() == 0:
                continue
            cells |= hc
            fies.append(FunctionalElement(
                f"{pname}_handle{k}", "handle", T_obj_fie=grasp_frame(pts_obj[hc], normal_obj),
                grounding=Grounding.from_points(pts_obj[hc], mask=np.flatnonzero(hc), mask_domain="ovoxel"),
                scores=Scores(predictor=config.score("handle" if h.kind == "protrusion" else "recess")),
                extras={"rule": h.kind},
            ))
        if not r.alternative:
            claimed |= cells
        kind = "rotational" if joint.type == "revolute" else "prismatic"
        parts.append(Part(
            pname, label, joint, fies=fies,
            grounding=Grounding.from_points(pts_obj[cells], mask=np.flatnonzero(cells), mask_domain="ovoxel"),
            scores=Scores(predictor=float(np.clip(r.score, 0.0, 1.0)), class_probs={kind: float(np.clip(r.score, 0.0, 1.0))}),
            extras={"rule": r.rule, "range_direction": "rule", "range_span": float(joint.upper - joint.lower),
                    "range_span_unit": "rad" if kind == "rotational" else "m"},
        ))
    return ArticulatedObject(
        name, category, parts=parts, T_world_obj=T_world_obj,
        grounding=Grounding.from_points(pts_obj, mask=np.arange(n), mask_domain="ovoxel"), scores=Scores(),
        extras={"prediction": {"status": "ok", "method": "geometric", "front": face, "yaw_deg": round(float(np.degrees(frame.yaw)), 2), "surface": "fused" if fused else "mesh",
                               "voxel_size_m": float(vs), "num_parts": len(parts),
                               "num_fies": sum(len(p.fies) for p in parts)}},
    )


__all__ = ["analyse", "predict_geometric"]
