"""What each panel is: the rules that turn panels and their handles into doors, drawers, flaps,
sliding doors and lids.

Per panel (``rule_for_panel``): a handle near a vertical edge -> a door hinged on the opposite
edge (revolute about z); a wide panel (width / height >= ``drawer_aspect``) with a centred handle
-> a drawer (prismatic along the front normal); a centred handle near the top / bottom edge of a
non-wide panel -> a flap hinged at the bottom / top (on fused surfaces only when the panel is
not much taller than wide: else a door); two side-by-side panels at different depths
with handles at their outer edges -> sliding doors (``sliding_pairs``, prismatic along u);
panels without a handle: a drawer when wide, else a door hinged on the side away from the
object's centre line, both with a low score. ``face_rules`` adds the lid (``find_lid``) and, on
fused (TSDF) surfaces, first denoises the face maps and relaxes the handle tests, cuts
panels holding several handles into one piece per handle (``partition_by_handles``), offers a
panel's pieces between two flat depth levels as alternatives (``step_alternatives``), and makes
a door whose panel carries a horizontal bar near its top or bottom a flap (``bar_flap``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from funart.model.rules.bars import bar_flap_hinge, panel_bars
from funart.model.rules.config import GeometricConfig
from funart.model.rules.facemap import FaceMap, denoised
from funart.model.rules.handles import Handle
from funart.model.rules.insets import inset_pieces, panel_insets
from funart.model.rules.lids import find_lid
from funart.model.rules.panels import Panel, find_panels
from funart.model.rules.partition import partition_by_handles
from funart.model.rules.steps import step_pieces


@dataclass
class Rule:
    """One predicted part: what the rules decided about a panel (or the lid)."""

    kind: str  # door | drawer | flap | sliding | lid
    rule: str
    score: float
    panel: Panel | None
    hinge: str = ""  # door: u0 / u1; flap: v0 (bottom) / v1 (top); sliding: +u / -u
    handles: list[Handle] = field(default_factory=list)
    lid_z: float = 0.0
    alternative: bool = False
    """another reading of a panel some other rule already took (``split_alternatives``): its
    cells are not claimed from or by the other parts."""


def rule_for_panel(panel: Panel, cfg: GeometricConfig, centre_u: float, voxel_m: float) -> Rule | None:
    """The rule for one panel (sliding pairs are decided in ``sliding_pairs``); None for narrow
    upright strips (stiles, control panels), which are neither doors nor drawers."""
    aspect = panel.width / panel.height
    if aspect < cfg.drawer_aspect and (panel.width * voxel_m < cfg.min_door_m or panel.height * voxel_m < cfg.min_door_height_m):
        return None
    if len(panel.handles) >= 3:
        return None  # a row of knobs / buttons: a control panel
    q = min(1.0, panel.fill)
    handle = panel.main_handle
    if handle is None:
        if aspect >= cfg.drawer_aspect:
            return Rule("drawer", "drawer_nohandle", cfg.score("drawer_nohandle") * q, panel)
        mid = (panel.u0 + panel.u1 + 1) / 2
        return Rule("door", "door_nohandle", cfg.score("door_nohandle") * q, panel, "u0" if mid < centre_u else "u1")
    hu, hv = panel.relative(handle.centre)
    if min(hu, 1 - hu) < cfg.edge_frac:
        return Rule("door", "door", cfg.score("door") * q, panel, "u1" if hu < 0.5 else "u0", [handle])
    if aspect >= cfg.drawer_aspect:
        return Rule("drawer", "drawer", cfg.score("drawer") * q, panel, handles=[handle])
    tall = cfg.flap_max_height_ratio is not None and panel.height > cfg.flap_max_height_ratio * panel.width
    if hv > 1 - cfg.edge_frac and not tall:
        return Rule("flap", "flap", cfg.score("flap") * q, panel, "v0", [handle])
    if hv < cfg.edge_frac and not tall:
        return Rule("flap", "flap", cfg.score("flap") * q, panel, "v1", [handle])
    if aspect >= 1.0:
        return Rule("drawer", "drawer", cfg.score("drawer") * q * 0.7, panel, handles=[handle])
    mid = (panel.u0 + panel.u1 + 1) / 2
    return Rule("door", "door", cfg.score("door") * q * 0.5, panel, "u0" if mid < centre_u else "u1", [handle])


def sliding_pairs(panels: list[Panel], cfg: GeometricConfig) -> dict[int, Rule]:
    """Two side-by-side panels of about the same height at different depths whose handles sit at
    their outer edges: sliding doors, each moving towards the other."""
    out: dict[int, Rule] = {}
    for i, a in enumerate(panels):
        for j, b in enumerate(panels):
            if j <= i or i in out or j in out:
                continue
            left, right = (a, b) if a.u0 < b.u0 else (b, a)
            li, ri = (i, j) if a.u0 < b.u0 else (j, i)
            overlap_v = min(left.v1, right.v1) - max(left.v0, right.v0) + 1
            if right.u0 - left.u1 > 3 or overlap_v < 0.8 * max(left.height, right.height):
                continue
            if abs(left.depth - right.depth) < 0.15 or left.main_handle is None or right.main_handle is None:
                continue
            hl, hr = left.relative(left.main_handle.centre)[0], right.relative(right.main_handle.centre)[0]
            if hl < cfg.edge_frac and hr > 1 - cfg.edge_frac:
                s = cfg.score("sliding") * min(left.fill, right.fill)
                out[li] = Rule("sliding", "sliding", s, left, "+u", [left.main_handle])
                out[ri] = Rule("sliding", "sliding", s, right, "-u", [right.main_handle])
    return out


def split_alternatives(rules: list[Rule], cfg: GeometricConfig, centre_u: float, voxel_m: float) -> list[Rule]:
    """Fused surfaces hide the 2 mm gaps between doors, so one panel often spans a double door
    or a door stack: for every door / drawer / flap panel wide (tall) enough for two doors, its
    two halves side by side (hinged on their outer edges) and stacked (hinged on the side away
    from the centre line), scored ``score("split")`` times the panel's fill, and when it is both,
    its quarters (two rows of double doors) at 0.8 times that."""
    out: list[Rule] = []
    for r in rules:
        p = r.panel
        if p is None or r.kind not in ("door", "drawer", "flap") or r.alternative:
            continue
        s = cfg.score("split") * min(1.0, p.fill)
        if p.width * voxel_m >= 2 * cfg.min_door_m:
            mid = (p.u0 + p.u1) // 2
            out.append(Rule("door", "split", s, replace(p, u1=mid, handles=[]), "u0", alternative=True))
            out.append(Rule("door", "split", s, replace(p, u0=mid + 1, handles=[]), "u1", alternative=True))
        if p.height * voxel_m >= 2 * cfg.min_door_height_m:
            mid = (p.v0 + p.v1) // 2
            hinge = "u0" if (p.u0 + p.u1 + 1) / 2 < centre_u else "u1"
            out.append(Rule("door", "split", s, replace(p, v1=mid, handles=[]), hinge, alternative=True))
            out.append(Rule("door", "split", s, replace(p, v0=mid + 1, handles=[]), hinge, alternative=True))
            if p.width * voxel_m >= 2 * cfg.min_door_m:  # two rows of double doors
                um = (p.u0 + p.u1) // 2
                for v0, v1 in ((p.v0, mid), (mid + 1, p.v1)):
                    out.append(Rule("door", "split", s * 0.8, replace(p, u1=um, v0=v0, v1=v1, handles=[]), "u0", alternative=True))
                    out.append(Rule("door", "split", s * 0.8, replace(p, u0=um + 1, v0=v0, v1=v1, handles=[]), "u1", alternative=True))
    return out


def step_alternatives(rules: list[Rule], front: np.ndarray, cfg: GeometricConfig, centre_u: float, voxel_m: float) -> list[Rule]:
    """Every door / drawer / flap panel's pieces between two flat depth levels
    (``funart.model.rules.steps``), each decided on its own with the handles it holds, as
    alternatives scored ``score("split")`` times the piece's fill."""
    out: list[Rule] = []
    for r in rules:
        if r.panel is None or r.kind not in ("door", "drawer", "flap") or r.alternative:
            continue
        for q in step_pieces(front, r.panel, cfg, voxel_m):
            rule = rule_for_panel(q, cfg, centre_u, voxel_m)
            if rule is not None:
                out.append(replace(rule, rule="step", score=cfg.score("split") * min(1.0, q.fill), alternative=True))
    return out


def upright(h: Handle) -> bool:
    """A handle at least twice as tall as wide (a vertical bar)."""
    rows, cols = np.flatnonzero(h.columns.any(1)), np.flatnonzero(h.columns.any(0))
    return len(rows) >= 2 * len(cols)


def bar_flap(rule: Rule, front: np.ndarray, cfg: GeometricConfig, voxel_m: float) -> Rule:
    """A door whose panel carries a horizontal bar near its top or bottom (``funart.model.rules.bars``;
    searched up to a frame's width beyond the panel) is a flap hinged at the other edge, unless
    the panel is too tall for a flap (``flap_max_height_ratio``) or the door was decided by an
    upright handle (a vertical bar: the hinge runs along it)."""
    p = rule.panel
    if rule.kind != "door" or p is None or any(upright(h) for h in rule.handles):
        return rule
    if cfg.flap_max_height_ratio is not None and p.height > cfg.flap_max_height_ratio * p.width:
        return rule
    hinge = bar_flap_hinge(panel_bars(front, p, cfg, voxel_m, int(round(cfg.inset_frame_m / voxel_m))), cfg.edge_frac)
    return replace(rule, kind="flap", hinge=hinge) if hinge else rule


def is_noisy(fm: FaceMap, cfg: GeometricConfig) -> bool:
    """In-plane flags on more than ``max_inplane_frac`` of the face's columns: a fused (TSDF)
    surface, whose flags mark noise rather than gaps."""
    if cfg.surface != "auto":
        return cfg.surface == "fused"
    n = int(fm.valid.sum())
    return n > 0 and float(fm.inplane.sum()) / n > cfg.max_inplane_frac


def face_rules(fm: FaceMap, side: FaceMap | None, cfg: GeometricConfig, voxel_m: float) -> list[Rule]:
    """Every part predicted on one face as a Rule, best score first (panels, lid, rules)."""
    noisy = is_noisy(fm, cfg)
    if noisy:
        fm = denoised(fm, cfg.noisy_step_vox, cfg.noisy_keep_protrusion_vox, cfg.noisy_keep_window)
        side = denoised(side, cfg.noisy_step_vox) if side is not None else None
        cfg = replace(cfg, protrude_vox=cfg.noisy_protrude_vox, recessed_handles=False, min_handle_cells=3, lids=False,
                      flap_max_height_ratio=cfg.noisy_flap_max_height_ratio, open_panels=cfg.fused_open_panels)
    panels = find_panels(fm, cfg, voxel_m)
    cut: set[int] = set()  # pieces of a partitioned panel: already one part each, not split again
    if noisy and cfg.fused_partition:
        pieces = [partition_by_handles(p, min_piece=cfg.min_panel_m / voxel_m) for p in panels]
        panels = [q for qs in pieces for q in qs]
        cut = {id(q) for qs in pieces if len(qs) > 1 for q in qs}
    inset: set[int] = set()  # pieces of a handle-less panel cut by its inset door fields
    lone: list[Panel] = []  # a panel's single inset field: another reading of that panel
    if noisy and cfg.fused_insets:
        kept = []
        for p in panels:
            pieces = inset_pieces(p, panel_insets(fm.front, p, cfg, voxel_m), cfg.inset_frame_m / voxel_m) if not p.handles else []
            if len(pieces) >= 2:
                kept += pieces
                inset |= {id(q) for q in pieces}
            else:
                kept.append(p)
                lone += pieces
        panels = kept
        cut |= inset
    rules: list[Rule] = []
    lid_v = find_lid(fm, side, cfg) if side is not None and cfg.lids else None
    if lid_v is not None and any(p.v0 >= lid_v - 1 and p.height * voxel_m > cfg.lid_max_strip_m for p in panels):
        lid_v = None  # a tall panel above the line: a door / drawer row, not a lid
    front_w = int(fm.valid.any(0).sum())
    if lid_v is not None and any(p.v0 >= lid_v - 1 and p.width < cfg.lid_min_width_frac * front_w for p in panels):
        lid_v = None  # a panel framed by the strip (a drawer in a table's apron): a lid's front spans the width
    if lid_v is not None:
        lid_panels = [p for p in panels if p.v0 >= lid_v - 1]
        handles = [h for p in lid_panels for h in p.handles]
        panels = [p for p in panels if p not in lid_panels]
        s = cfg.score("lid") + (0.15 if handles else 0.0)
        rules.append(Rule("lid", "lid", s, None, handles=handles, lid_z=lid_v))
    valid_u = np.flatnonzero(fm.valid.any(0))
    centre_u = (valid_u.min() + valid_u.max() + 1) / 2 if len(valid_u) else 0.0
    sliding = sliding_pairs(panels, cfg)
    for i, p in enumerate(panels):
        rule = sliding.get(i) or rule_for_panel(p, cfg, centre_u, voxel_m)
        if rule is not None and id(p) in inset:  # an inset field's door: more evidence than a bare panel
            rule = replace(rule, rule=rule.rule.replace("nohandle", "inset"), score=cfg.score("inset") * min(1.0, p.fill))
        if rule is not None:
            rules.append(rule)
    if noisy and cfg.fused_splits:
        rules += split_alternatives([r for r in rules if id(r.panel) not in cut], cfg, centre_u, voxel_m)
    if noisy and cfg.fused_steps:
        rules += step_alternatives([r for r in rules if id(r.panel) not in inset], fm.front, cfg, centre_u, voxel_m)
    for q in lone:
        rule = rule_for_panel(q, cfg, centre_u, voxel_m)
        if rule is not None:
            rules.append(replace(rule, rule=rule.rule.replace("nohandle", "inset"), score=cfg.score("split") * min(1.0, q.fill), alternative=True))
    if noisy and cfg.fused_bars:
        rules = [bar_flap(r, fm.front, cfg, voxel_m) for r in rules]
    rules.sort(key=lambda r: -r.score)
    return rules


__all__ = ["Rule", "bar_flap", "face_rules", "is_noisy", "rule_for_panel", "sliding_pairs", "split_alternatives", "step_alternatives"]
