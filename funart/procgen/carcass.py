"""Carcass furniture: a hollow box of real panels, a grid of bays, and fronts filling the bays.

The front area inside the side panels is split into rows (bottom to top, separated by rails of
panel thickness) and each row into bays (separated by mullions). Each bay is a cavity cut into
the solid carcass (so rails, mullions, sides, top, bottom and back remain as real panels) and
gets a front: a drawer, one door, a door pair sharing the cavity, a lift-up or drop-down flap, or
nothing (an open shelf). Fronts are inset (inside the opening, flush with the carcass front) or
overlay (in front of it, covering the panel edges), always with ``gap_m`` to the frame and to
each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from dataclasses import replace as dc_replace
from typing import Literal

import numpy as np

from funart.errors import ConfigError, listed
from funart.procgen.builder import ObjectBuilder, translate_part
from funart.procgen.components import HandleParams, drawer, free_edge_gap, hinged_front
from funart.procgen.csg import Solid, box, subtract_all

BayKind = Literal["drawer", "door", "door_pair", "flap_up", "flap_down", "open"]
BAY_KINDS: tuple[str, ...] = ("drawer", "door", "door_pair", "flap_up", "flap_down", "open")


@dataclass(frozen=True)
class Bay:
    """One opening of a row. hinge: "left"/"right" for a single door (else ignored)."""

    kind: BayKind
    width_frac: float = 1.0
    hinge: str = "left"
    shelf: bool = False
    handle_frac: float | None = None  # handle height on a door, fraction of its height (None: spec default)


@dataclass(frozen=True)
class Row:
    height_frac: float
    bays: tuple[Bay, ...]


@dataclass(frozen=True)
class CarcassSpec:
    """A carcass cabinet (m, rad). Object frame: x in [-w/2, w/2], front at y = -d/2, z in [0, h].

    plinth_m: height of the base under the bottom panel; legs: the base is four legs of that
    height instead of a closed plinth; toe_kick_m: depth of the recess cut into the plinth's front
    (0 = none). front_top_clear_m: clearance of overlay fronts below the carcass top. front_m: door/drawer front thickness. bumper_m: gap
    between overlay fronts and the carcass front. door_max_rad / flap_max_rad: opening ranges.
    drawer_travel_frac: drawer range as a fraction of its box depth. door_handle_frac: handle
    height on doors as a fraction of the door height (bays may override it);
    handle_edge_inset_m: distance from a door's free edge to its handle.
    """

    width_m: float
    depth_m: float
    height_m: float
    rows: tuple[Row, ...]
    panel_m: float = 0.018
    back_m: float = 0.008
    plinth_m: float = 0.0
    toe_kick_m: float = 0.0
    legs: bool = False
    leg_m: float = 0.035
    front_top_clear_m: float = 0.0005
    front_m: float = 0.019
    mount: Literal["inset", "overlay"] = "overlay"
    gap_m: float = 0.003
    bumper_m: float = 0.002
    door_max_rad: float = 1.75
    flap_max_rad: float = 1.5
    drawer_travel_frac: float = 0.75
    handle: HandleParams = field(default_factory=lambda: HandleParams("bar"))
    drawer_handle: HandleParams | None = None
    door_handle_frac: float = 0.85
    handle_edge_inset_m: float = 0.045
    drawer_handle_frac: float = 0.5
    shelf_setback_m: float = 0.03

    def __post_init__(self) -> None:
        if not self.rows or any(not r.bays for r in self.rows):
            raise ConfigError("CarcassSpec.rows: need at least one row with at least one bay")
        for r in self.rows:
            for b in r.bays:
                if b.kind not in BAY_KINDS:
                    raise ConfigError(f"CarcassSpec: unknown bay kind {b.kind!r}, expected one of {listed(BAY_KINDS)}")
        if self.mount not in ("inset", "overlay"):
            raise ConfigError(f"CarcassSpec.mount: {self.mount!r}, expected 'inset' or 'overlay'")


@dataclass(frozen=True)
class BayGeom:
    """Where a bay is: its cavity box and its front rectangle (x0, x1, z0, z1)."""

    row: int
    index: int
    bay: Bay
    cavity_lo: np.ndarray
    cavity_hi: np.ndarray
    front: tuple[float, float, float, float]


def _split(lo: float, hi: float, fracs: list[float], divider: float) -> list[tuple[float, float]]:
    avail = (hi - lo) - divider * (len(fracs) - 1)
    if avail <= 0:
        raise ConfigError(f"carcass: no room for {len(fracs)} bays between {lo:.3f} and {hi:.3f}")
    total = sum(fracs)
    out, x = [], lo
    for f in fracs:
        w = avail * f / total
        out.append((x, x + w))
        x += w + divider
    return out


def bay_layout(spec: CarcassSpec) -> list[BayGeom]:
    """Cavities and front rectangles of every bay (object frame)."""
    w, d, h, t = spec.width_m, spec.depth_m, spec.height_m, spec.panel_m
    yf, yb = -d / 2, d / 2 - spec.back_m
    z_bot, z_top = spec.plinth_m + t, h - t
    rows = _split(z_bot, z_top, [r.height_frac for r in spec.rows], t)
    out: list[BayGeom] = []
    for ri, (row, (z0, z1)) in enumerate(zip(spec.rows, rows)):
        bays = _split(-w / 2 + t, w / 2 - t, [b.width_frac for b in row.bays], t)
        for bi, (bay, (x0, x1)) in enumerate(zip(row.bays, bays)):
            g = spec.gap_m
            if spec.mount == "inset":
                front = (x0 + g, x1 - g, z0 + g, z1 - g)
            else:
                fx0 = -w / 2 + 0.0005 if bi == 0 else x0 - t / 2 + g / 2
                fx1 = w / 2 - 0.0005 if bi == len(row.bays) - 1 else x1 + t / 2 - g / 2
                fz0 = z_bot - t + 0.0005 if ri == 0 else z0 - t / 2 + g / 2
                fz1 = h - spec.front_top_clear_m if ri == len(spec.rows) - 1 else z1 + t / 2 - g / 2
                front = (fx0, fx1, fz0, fz1)
            out.append(BayGeom(ri, bi, bay, np.array([x0, yf - 0.02, z0]), np.array([x1, yb, z1]), front))
    return out


def carcass_solid(spec: CarcassSpec, layout: list[BayGeom]) -> Solid:
    """The hollow carcass: outer box minus bay cavities, plus shelves, minus the toe kick."""
    w, d, h, t = spec.width_m, spec.depth_m, spec.height_m, spec.panel_m
    z0 = spec.plinth_m if spec.legs else 0.0
    body = subtract_all(box((-w / 2, -d / 2, z0), (w / 2, d / 2, h)), [box(g.cavity_lo, g.cavity_hi) for g in layout])
    if spec.legs:
        a, inset = spec.leg_m, 0.015
        for sx in (-1, 1):
            for sy in (-1, 1):
                cx, cy = sx * (w / 2 - inset - a / 2), sy * (d / 2 - inset - a / 2)
                body = body + box((cx - a / 2, cy - a / 2, 0.0), (cx + a / 2, cy + a / 2, z0 + 0.002))
    for g in layout:
        if g.bay.shelf and g.cavity_hi[2] - g.cavity_lo[2] > 0.35:
            zm = (g.cavity_lo[2] + g.cavity_hi[2]) / 2
            y0 = -d / 2 + spec.front_m + spec.shelf_setback_m
            body = body + box((g.cavity_lo[0] - 0.001, y0, zm - t / 2), (g.cavity_hi[0] + 0.001, g.cavity_hi[1] + 0.001, zm + t / 2))
    if spec.toe_kick_m > 0 and spec.plinth_m > 0 and not spec.legs:
        body = body - box((-w / 2 - 0.01, -d / 2 - 0.01, -0.01), (w / 2 + 0.01, -d / 2 + spec.toe_kick_m, spec.plinth_m))
    return body


def _front_box(spec: CarcassSpec, rect: tuple[float, float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    x0, x1, z0, z1 = rect
    yf = -spec.depth_m / 2
    if spec.mount == "inset":
        y0, y1 = yf, yf + spec.front_m
    else:
        y0, y1 = yf - spec.bumper_m - spec.front_m, yf - spec.bumper_m
    return np.array([x0, y0, z0]), np.array([x1, y1, z1])


def required_gap(spec: CarcassSpec, layout: list[BayGeom]) -> float:
    """Smallest front gap that lets every hinged front clear its neighbour while it opens.

    A panel of thickness t and width w hinged on its front face swings its back free-edge
    corner sideways by up to t^2 / (2 w) before it leaves the neighbour's plane.
    """
    need = 0.0
    for g in layout:
        x0, x1, z0, z1 = g.front
        if g.bay.kind in ("door", "door_pair"):
            width = (x1 - x0) / (2 if g.bay.kind == "door_pair" else 1)
            need = max(need, free_edge_gap(spec.front_m, width))
        elif g.bay.kind in ("flap_up", "flap_down"):
            need = max(need, free_edge_gap(spec.front_m, z1 - z0))
    return need


def with_required_gap(spec: CarcassSpec) -> CarcassSpec:
    """``spec`` with its gap raised (if needed) to what its hinged fronts need (+0.1 mm)."""
    for _ in range(4):  # a wider gap narrows the fronts a little, which needs a little more gap
        need = required_gap(spec, bay_layout(spec))
        if spec.gap_m >= need:
            break
        spec = dc_replace(spec, gap_m=need + 0.0001)
    return spec


def build_carcass(b: ObjectBuilder, spec: CarcassSpec, offset=(0.0, 0.0, 0.0)) -> list[BayGeom]:
    """Add the carcass (to the base) and all fronts (as parts) of ``spec`` to ``b``, shifted by
    ``offset`` (m, object frame; e.g. a desk pedestal)."""
    layout = bay_layout(spec)
    if spec.gap_m < required_gap(spec, layout):
        raise ConfigError(f"carcass: gap {spec.gap_m:.4f} m below the {required_gap(spec, layout):.4f} m the fronts need")
    offset = np.asarray(offset, dtype=np.float64)
    b.add_base(carcass_solid(spec, layout).translate(offset))
    n_before = len(b.parts)
    _add_fronts(b, spec, layout)
    for i in range(n_before, len(b.parts)):
        b.parts[i] = translate_part(b.parts[i], offset)
    return layout


def _add_fronts(b: ObjectBuilder, spec: CarcassSpec, layout: list[BayGeom]) -> None:
    dh = spec.drawer_handle or spec.handle
    for g in layout:
        kind = g.bay.kind
        if kind == "open":
            continue
        lo, hi = _front_box(spec, g.front)
        hf = spec.door_handle_frac if g.bay.handle_frac is None else g.bay.handle_frac
        if kind == "drawer":
            clear = max(0.006, spec.gap_m + 0.003)
            b.add_part(drawer(f"drawer{b.count('drawer')}", lo, hi, g.cavity_lo, g.cavity_hi, dh,
                              spec.drawer_travel_frac, side_clear_m=clear, bottom_clear_m=clear,
                              top_clear_m=clear + 0.004, handle_along_frac=spec.drawer_handle_frac))
        elif kind == "door":
            b.add_part(hinged_front(f"door{b.count('door')}", "door", lo, hi, g.bay.hinge, spec.door_max_rad,
                                    spec.handle, hf, spec.handle_edge_inset_m))
        elif kind == "door_pair":
            xm = (lo[0] + hi[0]) / 2
            g2 = spec.gap_m / 2
            b.add_part(hinged_front(f"door{b.count('door')}", "door", lo, [xm - g2, hi[1], hi[2]], "left",
                                    spec.door_max_rad, spec.handle, hf, spec.handle_edge_inset_m))
            b.add_part(hinged_front(f"door{b.count('door')}", "door", [xm + g2, lo[1], lo[2]], hi, "right",
                                    spec.door_max_rad, spec.handle, hf, spec.handle_edge_inset_m))
        elif kind in ("flap_up", "flap_down"):
            hinge = "top" if kind == "flap_up" else "bottom"
            b.add_part(hinged_front(f"flap{b.count('flap')}", "flap", lo, hi, hinge, spec.flap_max_rad, spec.handle,
                                    edge_inset_m=spec.handle_edge_inset_m))
    return layout
