"""A training-free geometric baseline: planar front panels + rules -> doors, drawers, flaps, lids.

Input: one object's O-Voxel (GT-mesh route, object frame; or reconstructed, world frame).
Output: a predicted ``ArticulatedObject`` with the model's conventions (part / FIE
``Grounding`` masks over the O-Voxel rows, mask_domain "ovoxel"; ``Scores.predictor`` = the rule
confidence; joints in the object frame, m / rad), so the same converter and evaluator score it.

Steps (all on face maps, :mod:`funart.baselines.facemap`; grid units, 1 = one cell):

1. For every candidate front (the horizontal axis directions; objects stand upright and are
   axis-aligned in their frame, and reconstructed ones are world-aligned), build the face map and
   run steps 2-5; the face whose rules score highest is the front.
2. Planar segments: columns of the face image that are neither on an in-plane edge crossing
   (gaps, grooves, silhouette) nor behind a depth step, split into 4-connected components;
   a component at least ``min_panel_m`` on each side that fills ``min_fill`` of its box
   (holes filled) is a panel, at the median depth of its columns.
3. Handles / knobs (FIEs): enclosed holes of a panel no larger than ``max_handle_*`` that
   protrude in front of it (protrusions), or that do not (recessed grips).
4. Rules per panel (``rule_for_panel``): handle near a vertical edge -> door hinged on the
   opposite edge (revolute about z); wide panel (width / height >= ``drawer_aspect``) with a
   centred handle -> drawer (prismatic along the front normal); centred handle near the top /
   bottom edge of a non-wide panel -> flap hinged at the bottom / top; two side-by-side panels at
   different depths with handles at their outer edges -> sliding doors (prismatic along u);
   panels without a handle: drawer when wide, else a door hinged on the side away from the
   object's centre line, both with a low score.
5. Lid: a boundary line across the front's width near the top that continues round a side
   face: everything above it is a lid hinged at the back edge (revolute about the front's u).

Masks: a door / flap / sliding panel is the cells of its (grown) box within its thickness
behind its front (``panel_thickness``); a drawer also takes the cells behind it down to 1.5
cells before the object's back, within the box that dense planes bound (``cavity_box``);
handles their protruding (or recessed) cells; higher-scored parts claim cells first. Opening directions are resolved (doors and flaps swing outwards,
drawers pull out, lids lift): ``part.extras["range_direction"] = "rule"``.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from funart.baselines.facemap import FACES, FaceMap, denoised, face_map
from funart.errors import ConfigError
from funart.geometry import transform_points
from funart.scene import ArticulatedObject, FunctionalElement, Grounding, Joint, Part, Scores

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GeometricConfig:
    """Rules and thresholds (m, rad; ``*_vox`` in O-Voxel cells)."""

    faces: tuple[str, ...] = ("-y", "+y", "-x", "+x")
    """candidate fronts (ties go to the first)."""
    band_vox: float = 1.0
    step_vox: float = 0.6
    surface: str = "auto"
    """"mesh" (O-Voxel of a mesh: flags mark real edges), "fused" (TSDF route: flags are noise)
    or "auto" (``is_noisy``: by the share of columns with in-plane flags)."""
    max_inplane_frac: float = 0.45
    """auto: faces with in-plane flags on more columns than this are fused surfaces (mesh
    fronts of the 19 procedural categories reach 0.44, fused ones about 0.5)."""
    noisy_step_vox: float = 0.8
    noisy_protrude_vox: float = 1.0
    recessed_handles: bool = True
    """flat holes inside a panel count as recessed grips (off on fused surfaces: noise)."""
    min_handle_cells: int = 1
    lids: bool = True
    """look for lids (off on fused surfaces, whose boundary rows are noise)."""
    min_panel_m: float = 0.08
    min_fill: float = 0.6
    protrude_vox: float = 0.45
    max_handle_long_m: float = 0.9
    max_handle_short_m: float = 0.12
    panel_band_m: float = 0.035
    max_protrude_m: float = 0.08
    edge_frac: float = 0.3
    min_door_m: float = 0.15
    """narrower panels (control strips, stiles) are not doors."""
    lid_max_strip_m: float = 0.15
    max_panel_thickness_m: float = 0.1
    """appliance doors (fridges, dishwashers) are thick: their back face is searched this deep."""
    min_door_height_m: float = 0.2
    """a lid's front strip (above its line) is at most this tall."""
    drawer_aspect: float = 1.6
    door_span_rad: float = 1.75
    flap_span_rad: float = 1.5
    lid_span_rad: float = 1.5
    drawer_travel_frac: float = 0.7
    lid_line_frac: float = 0.7
    lid_side_frac: float = 0.6
    lid_top_frac: float = 0.3
    scores: tuple[tuple[str, float], ...] = (
        ("door", 0.85), ("drawer", 0.8), ("flap", 0.6), ("sliding", 0.6), ("lid", 0.55),
        ("door_nohandle", 0.3), ("drawer_nohandle", 0.3), ("handle", 0.8), ("recess", 0.6),
    )

    def __post_init__(self) -> None:
        bad = [f for f in self.faces if f not in FACES or f == "+z"]
        if bad or not self.faces:
            raise ConfigError(f"GeometricConfig.faces: {list(self.faces)}, expected a non-empty subset of {[f for f in FACES if f != '+z']}")
        for name in ("min_panel_m", "panel_band_m", "max_handle_long_m", "max_handle_short_m", "step_vox", "band_vox"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"GeometricConfig.{name}: expected > 0, got {getattr(self, name)!r}")
        if self.surface not in ("auto", "mesh", "fused"):
            raise ConfigError(f"GeometricConfig.surface: {self.surface!r}, expected auto, mesh or fused")

    def score(self, rule: str) -> float:
        return dict(self.scores)[rule]


@dataclass
class Handle:
    columns: np.ndarray  # (H, W) bool
    kind: str  # "protrusion" | "recess"
    centre: tuple[float, float]  # (u, v) continuous column coordinates

    @property
    def size(self) -> int:
        return int(self.columns.sum())


@dataclass
class Panel:
    """A planar segment of the face: columns u0..u1, v0..v1 (inclusive), depth (grid units)."""

    u0: int
    u1: int
    v0: int
    v1: int
    depth: float
    fill: float
    handles: list[Handle] = field(default_factory=list)

    @property
    def width(self) -> int:
        return self.u1 - self.u0 + 1

    @property
    def height(self) -> int:
        return self.v1 - self.v0 + 1

    def relative(self, uv: tuple[float, float]) -> tuple[float, float]:
        return (uv[0] - self.u0) / self.width, (uv[1] - self.v0) / self.height

    @property
    def main_handle(self) -> Handle | None:
        if not self.handles:
            return None
        return max(self.handles, key=lambda h: (h.kind == "protrusion", h.size))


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


# ------------------------------------------------------------------------------------------------
# panels and handles
# ------------------------------------------------------------------------------------------------
def find_panels(fm: FaceMap, cfg: GeometricConfig, voxel_m: float) -> list[Panel]:
    """Step 2 + 3: panels of one face map and the handles inside them."""
    from scipy import ndimage

    free = fm.valid & ~fm.inplane & ~fm.behind
    lab, _ = ndimage.label(free)
    min_cols = cfg.min_panel_m / voxel_m
    panels = []
    for i, sl in enumerate(ndimage.find_objects(lab)):
        if sl is None:
            continue
        h, w = sl[0].stop - sl[0].start, sl[1].stop - sl[1].start
        if h < min_cols or w < min_cols:
            continue
        comp = lab[sl] == i + 1
        filled = ndimage.binary_fill_holes(comp)
        fill = float(filled.sum()) / (h * w)
        if fill < cfg.min_fill:
            continue
        depth = float(np.median(fm.front[sl][comp]))
        panel = Panel(sl[1].start, sl[1].stop - 1, sl[0].start, sl[0].stop - 1, depth, fill)
        panel.handles = _handles(fm, panel, comp, cfg, voxel_m)
        panels.append(panel)
    return panels


def _handles(fm: FaceMap, panel: Panel, comp: np.ndarray, cfg: GeometricConfig, voxel_m: float) -> list[Handle]:
    from scipy import ndimage

    h, w = comp.shape
    cand = ~comp & np.isfinite(fm.front[panel.v0 : panel.v1 + 1, panel.u0 : panel.u1 + 1])
    lab, _ = ndimage.label(cand)
    out = []
    for i, sl in enumerate(ndimage.find_objects(lab)):
        if sl is None:
            continue
        hh, ww = (sl[0].stop - sl[0].start) * voxel_m, (sl[1].stop - sl[1].start) * voxel_m
        # the hole includes a ring of cells behind a protrusion's step: allow a few cells
        if max(hh, ww) > max(cfg.max_handle_long_m, 6 * voxel_m) or min(hh, ww) > max(cfg.max_handle_short_m, 4.5 * voxel_m):
            continue
        local = lab == i + 1
        if local.sum() < cfg.min_handle_cells:
            continue
        cols = np.zeros_like(fm.valid)
        cols[panel.v0 : panel.v1 + 1, panel.u0 : panel.u1 + 1] = local
        kind = "protrusion" if np.nanmax(fm.front[cols]) > panel.depth + cfg.protrude_vox else "recess"
        if kind == "recess" and not cfg.recessed_handles:
            continue
        if kind == "recess" and (sl[0].start == 0 or sl[1].start == 0 or sl[0].stop == h or sl[1].stop == w):
            continue  # a flat hole on the border is the panel's outline, not a grip
        vv, uu = np.nonzero(cols)
        out.append(Handle(cols, kind, (float(uu.mean()) + 0.5, float(vv.mean()) + 0.5)))
    return out


# ------------------------------------------------------------------------------------------------
# rules
# ------------------------------------------------------------------------------------------------
def rule_for_panel(panel: Panel, cfg: GeometricConfig, centre_u: float, voxel_m: float) -> Rule | None:
    """Step 4 for one panel (sliding pairs are decided in ``sliding_pairs``); None for narrow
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
    if hv > 1 - cfg.edge_frac:
        return Rule("flap", "flap", cfg.score("flap") * q, panel, "v0", [handle])
    if hv < cfg.edge_frac:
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


def _boundary_rows(fm: FaceMap, frac: float) -> np.ndarray:
    boundary = fm.valid & (fm.inplane | fm.behind)
    width = fm.valid.sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(width > 0, boundary.sum(1) / np.maximum(width, 1), 0.0) >= frac


def find_lid(front: FaceMap, side: FaceMap, cfg: GeometricConfig) -> float | None:
    """Step 5: the height (v, continuous column units) of a lid's bottom line, or None."""
    rows = np.flatnonzero(front.valid.any(1))
    if len(rows) < 6:
        return None
    top, bottom = int(rows.max()), int(rows.min())
    lo = top - cfg.lid_top_frac * (top - bottom + 1)
    line_f = _boundary_rows(front, cfg.lid_line_frac)
    line_s = _boundary_rows(side, cfg.lid_side_frac)
    best = None
    for v in range(max(int(np.ceil(lo)), bottom + 2), top - 1):
        if line_f[v] and any(line_s[w] for w in (v - 1, v, v + 1) if 0 <= w < len(line_s)):
            best = v if best is None else best
    if best is None:
        return None
    v_hi = best
    while v_hi + 1 < top - 1 and line_f[v_hi + 1]:
        v_hi += 1
    return (best + v_hi + 1) / 2.0


def is_noisy(fm: FaceMap, cfg: GeometricConfig) -> bool:
    """In-plane flags on more than ``max_inplane_frac`` of the face's columns: a fused (TSDF)
    surface, whose flags mark noise rather than gaps."""
    if cfg.surface != "auto":
        return cfg.surface == "fused"
    n = int(fm.valid.sum())
    return n > 0 and float(fm.inplane.sum()) / n > cfg.max_inplane_frac


def face_rules(fm: FaceMap, side: FaceMap | None, cfg: GeometricConfig, voxel_m: float) -> list[Rule]:
    """Steps 2-5 on one face: every predicted part as a Rule, best score first."""
    if is_noisy(fm, cfg):
        from dataclasses import replace

        fm = denoised(fm, cfg.noisy_step_vox)
        side = denoised(side, cfg.noisy_step_vox) if side is not None else None
        cfg = replace(cfg, protrude_vox=cfg.noisy_protrude_vox, recessed_handles=False, min_handle_cells=3, lids=False)
    panels = find_panels(fm, cfg, voxel_m)
    rules: list[Rule] = []
    lid_v = find_lid(fm, side, cfg) if side is not None and cfg.lids else None
    if lid_v is not None and any(p.v0 >= lid_v - 1 and p.height * voxel_m > cfg.lid_max_strip_m for p in panels):
        lid_v = None  # a tall panel above the line: a door / drawer row, not a lid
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
        if rule is not None:
            rules.append(rule)
    rules.sort(key=lambda r: -r.score)
    return rules


# ------------------------------------------------------------------------------------------------
# output
# ------------------------------------------------------------------------------------------------
def _grow(p: Panel, fm: FaceMap) -> tuple[int, int, int, int]:
    H, W = fm.front.shape
    return max(p.u0 - 1, 0), min(p.u1 + 1, W - 1), max(p.v0 - 1, 0), min(p.v1 + 1, H - 1)


def _in_box(fm: FaceMap, box: tuple[int, int, int, int]) -> np.ndarray:
    u0, u1, v0, v1 = box
    return (fm.cell_u >= u0) & (fm.cell_u <= u1) & (fm.cell_v >= v0) & (fm.cell_v <= v1)


def rule_cells(r: Rule, fm: FaceMap, cfg: GeometricConfig, voxel_m: float, back: float, grid_z: np.ndarray) -> np.ndarray:
    """(N,) bool cells of a rule's part (see the module docstring)."""
    max_front = cfg.max_protrude_m / voxel_m
    d = fm.cell_depth
    if r.kind == "lid":
        return grid_z >= r.lid_z + fm.v_offset
    p = r.panel
    box = _grow(p, fm)
    near = _in_box(fm, box) & (d <= p.depth + max_front)
    band = near & (d >= p.depth - panel_thickness(p, fm, cfg, voxel_m))
    if r.kind != "drawer":
        return band
    deep = (d >= back + 1.5) & (d <= p.depth + max_front)
    return band | (_in_box(fm, cavity_box(p, fm, back, deep & (d < p.depth - 1.0))) & deep)


def _run(ks: list[int], k: int, step: int) -> list[int]:
    """The run of consecutive values of ``ks`` through ``k`` going in direction ``step``."""
    out = [k]
    while out[-1] + step in ks:
        out.append(out[-1] + step)
    return out


def cavity_box(p: Panel, fm: FaceMap, back: float, deep: np.ndarray) -> tuple[int, int, int, int]:
    """The columns behind a drawer front that its box occupies (u0, u1, v0, v1 inclusive).

    Behind the front's box (grown by one cell) the dense rows / columns (planes: carcass boards,
    the box's own bottom and sides, often sharing cells at this resolution) bound the box: the
    inner-most dense run below the middle is the box bottom (on a carcass board when the run is
    three or more cells thick: its first cell is the board's), a dense row above the middle is
    the board above (drawers have no top), dense columns at the sides are the box's side walls
    (with the carcass side in the outer cell of a thick run). Measured on 74 procedural drawers
    this keeps mean IoU 0.67 against 0.61 for the plain front box."""
    u0, u1 = max(p.u0 - 1, 0), p.u1 + 1
    v0, v1 = max(p.v0 - 1, 0), p.v1 + 1
    extent = max(p.depth - 1.0 - (back + 1.5), 1.0)
    sel = _in_box(fm, (u0, u1, v0, v1)) & deep
    out = {}
    for name, idx, lo, hi, span in (("v", fm.cell_v, v0, v1, u1 - u0 + 1), ("u", fm.cell_u, u0, u1, v1 - v0 + 1)):
        counts = np.bincount(idx[sel] - lo, minlength=hi - lo + 1)[: hi - lo + 1]
        dense = np.flatnonzero(counts >= 0.4 * span * extent).tolist()
        mid = (hi - lo) / 2
        low, high = [k for k in dense if k < mid], [k for k in dense if k > mid]
        if low:
            run = _run(low, max(low), -1)
            new_lo = run[-1] + 1 if len(run) >= 3 else run[-1]
        else:
            new_lo = 1
        if high and name == "v":
            new_hi = min(high) - 1
        elif high:
            run = _run(high, min(high), +1)
            new_hi = run[-1] - 1 if len(run) >= 3 else run[-1]
        else:
            new_hi = hi - lo - 1
        out[name] = (lo + new_lo, lo + max(new_hi, new_lo))
    return out["u"][0], out["u"][1], out["v"][0], out["v"][1]


def panel_thickness(p: Panel, fm: FaceMap, cfg: GeometricConfig, voxel_m: float) -> float:
    """Depth band (grid units) of a hinged panel behind its front: the median over its columns
    of the distance to the nearest surface behind the front layer when that lies within
    ``max_panel_thickness_m`` (thick appliance doors), else ``panel_band_m`` (at least 1.2 cells:
    a cabinet door's two faces often share a cell)."""
    default = max(cfg.panel_band_m / voxel_m, 1.2)
    inside = _in_box(fm, (p.u0, p.u1, p.v0, p.v1))
    d = fm.cell_depth
    behind = inside & (d < p.depth - 0.8) & (d >= p.depth - cfg.max_panel_thickness_m / voxel_m)
    if not behind.any():
        return default
    key = fm.cell_v[behind] * fm.front.shape[1] + fm.cell_u[behind]
    nearest = np.full(fm.front.size, -np.inf)
    np.maximum.at(nearest, key, d[behind])
    found = nearest[np.isfinite(nearest)]
    # columns without a surface that close count as thin
    n_cols = int(inside.any() and (p.width * p.height))
    if len(found) < 0.5 * n_cols:
        return default
    return max(default, float(p.depth - np.median(found)) + 0.7)


def handle_cells(h: Handle, base_depth: float, fm: FaceMap, cfg: GeometricConfig, voxel_m: float) -> np.ndarray:
    in_cols = h.columns[fm.cell_v, fm.cell_u]
    d = fm.cell_depth
    top = base_depth + cfg.max_protrude_m / voxel_m
    if h.kind == "protrusion":
        cells = in_cols & (d > base_depth + 0.3) & (d <= top)
        if cells.any():
            return cells
    return in_cols & (d >= base_depth - 1.5) & (d <= top)


def rule_joint(r: Rule, fm: FaceMap, cfg: GeometricConfig, back: float, voxel_m: float) -> tuple[str, np.ndarray, np.ndarray, float, str]:
    """(joint type, unit axis (metric frame), origin (GRID units), range span, part label).

    Edges sit mid-gap (half a cell outside the panel's columns); hinge lines lie half a cell
    behind the front; directions open outwards (right-hand rule: a door hinged on its u0 edge
    turns about -z, a flap hinged at its bottom about +u, a lid hinged at the back about -u)."""
    f, u, z = fm.vectors()
    if r.kind == "lid":
        valid_u = np.flatnonzero(fm.valid.any(0))
        uc = (valid_u.min() + valid_u.max() + 1) / 2
        return "revolute", -u, fm.grid_point(uc, r.lid_z, back + 0.5), cfg.lid_span_rad, "lid"
    p = r.panel
    u0, u1, v0, v1 = p.u0 - 0.5, p.u1 + 1.5, p.v0 - 0.5, p.v1 + 1.5
    uc, vc, depth = (u0 + u1) / 2, (v0 + v1) / 2, p.depth - 0.5
    if r.kind == "door":
        hinge_u = u0 if r.hinge == "u0" else u1
        return "revolute", (-z if r.hinge == "u0" else z), fm.grid_point(hinge_u, vc, depth), cfg.door_span_rad, "door"
    if r.kind == "flap":
        hinge_v = v0 if r.hinge == "v0" else v1
        return "revolute", (u if r.hinge == "v0" else -u), fm.grid_point(uc, hinge_v, depth), cfg.flap_span_rad, "flap"
    origin = fm.grid_point(uc, vc, p.depth)
    if r.kind == "drawer":
        return "prismatic", f, origin, float(cfg.drawer_travel_frac * max(p.depth - back, 1.0) * voxel_m), "drawer"
    return "prismatic", (u if r.hinge == "+u" else -u), origin, float(0.9 * p.width * voxel_m), "sliding_door"


def _grasp(points: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(4, 4) grasp frame: origin at the centroid, z = the face normal, x along the longest extent."""
    T = np.eye(4)
    c = points.mean(0)
    T[:3, 3] = c
    d = points - c
    d = d - np.outer(d @ normal, normal)
    x = np.linalg.svd(d, full_matrices=False)[2][0] if len(points) >= 2 and np.abs(d).sum() > 0 else np.cross(normal, [0, 0, 1.0])
    if np.linalg.norm(x) < 1e-9:
        x = np.array([1.0, 0, 0]) if abs(normal[0]) < 0.9 else np.array([0, 1.0, 0])
    x = x - np.dot(x, normal) * normal
    x /= np.linalg.norm(x)
    T[:3, :3] = np.stack([x, np.cross(normal, x), normal], axis=1)
    return T


def analyse(ovoxel, cfg: GeometricConfig = GeometricConfig()) -> tuple[str, list[Rule], dict[str, FaceMap]]:
    """Step 1: the best front and its rules; also every face map built."""
    coords, grid, flags = ovoxel.coords, ovoxel.positions_grid(), ovoxel.flags
    R, vs = ovoxel.resolution, ovoxel.voxel_size_m
    maps = {f: face_map(coords, grid, flags, R, f, cfg.band_vox, cfg.step_vox) for f in cfg.faces}
    side_of = {"-y": "+x", "+y": "-x", "-x": "-y", "+x": "+y"}
    best = (cfg.faces[0], [], -1.0)
    for f in cfg.faces:
        side = maps.get(side_of[f]) or face_map(coords, grid, flags, R, side_of[f], cfg.band_vox, cfg.step_vox)
        rules = face_rules(maps[f], side, cfg, vs)
        total = sum(r.score * (0.25 if r.rule.endswith("nohandle") else 1.0) for r in rules)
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
    """The baseline's prediction for one object (see the module docstring).

    ovoxel: the object's O-Voxel; its metric frame is the object frame (GT-mesh route) or the
    world (TSDF route). T_frame_obj: object frame -> that metric frame (identity when None; for
    a map instance ``translation(t)`` with ``T_world_obj = translation(t)``).
    """
    T_world_obj = np.eye(4) if T_world_obj is None else np.asarray(T_world_obj, dtype=np.float64)
    T_obj_frame = np.linalg.inv(np.eye(4) if T_frame_obj is None else np.asarray(T_frame_obj, dtype=np.float64))
    n = len(ovoxel)
    if n < 32:
        return ArticulatedObject(name, category, T_world_obj=T_world_obj, scores=Scores(),
                                 extras={"prediction": {"status": "empty", "reason": f"too few voxels: {n}", "method": "geometric"}})
    vs, R = ovoxel.voxel_size_m, ovoxel.resolution
    face, rules, maps = analyse(ovoxel, config)
    fm = maps[face]
    f_vec, _, _ = fm.vectors()
    normal_obj = T_obj_frame[:3, :3] @ f_vec
    grid_z = ovoxel.positions_grid()[:, 2]
    back = float(fm.cell_depth.min())
    pts_obj = transform_points(T_obj_frame, ovoxel.positions_metric())
    to_metric = lambda g: transform_points(T_obj_frame, ovoxel.canonical.inverse(np.asarray(g)[None] / R - 0.5))[0]  # noqa: E731

    claimed = np.zeros(n, dtype=bool)
    counters: dict[str, int] = {}
    parts = []
    for r in rules:
        cells = rule_cells(r, fm, config, vs, back, grid_z) & ~claimed
        if cells.sum() < 4:
            continue
        jtype, axis, origin_grid, span, label = rule_joint(r, fm, config, back, vs)
        axis = T_obj_frame[:3, :3] @ axis
        joint = Joint(jtype, tuple(axis / np.linalg.norm(axis)), tuple(to_metric(origin_grid)), 0.0, float(span))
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
                f"{pname}_handle{k}", "handle", T_obj_fie=_grasp(pts_obj[hc], normal_obj),
                grounding=Grounding.from_points(pts_obj[hc], mask=np.flatnonzero(hc), mask_domain="ovoxel"),
                scores=Scores(predictor=config.score("handle" if h.kind == "protrusion" else "recess")),
                extras={"rule": h.kind},
            ))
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
        extras={"prediction": {"status": "ok", "method": "geometric", "front": face, "surface": "fused" if is_noisy(fm, config) else "mesh",
                               "voxel_size_m": float(vs), "num_parts": len(parts),
                               "num_fies": sum(len(p.fies) for p in parts)}},
    )


__all__ = ["GeometricConfig", "Handle", "Panel", "Rule", "analyse", "face_rules", "find_lid", "find_panels",
           "panel_thickness", "predict_geometric", "rule_cells", "rule_for_panel", "rule_joint", "sliding_pairs"]
