"""Carcass furniture: base / wall / tall cabinets, drawer chests, wardrobes, nightstands."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from funart.procgen.builder import ObjectBuilder, PartSpec
from funart.procgen.carcass import Bay, CarcassSpec, Row, bay_layout, build_carcass, carcass_solid, with_required_gap
from funart.procgen.components import FRONT, attach_handle, fit_handle, handle_spot, sample_handle
from funart.procgen.csg import box
from funart.scene.joint import BASE, Joint
from funart.procgen.sampling import choice, deg, to_jsonable, uni

HANDLE_P = (0.45, 0.2, 0.2, 0.15)  # bar, knob, recessed, none


def _door_bays(rng: np.random.Generator, width_m: float, n_doors: int | None = None, shelf: bool = True) -> tuple[Bay, ...]:
    """Bays for a row of doors: pairs share a cavity, single doors hinge on the outer side."""
    if n_doors is None:
        n_doors = 1 if width_m < 0.55 else (2 if width_m < 1.1 else choice(rng, [2, 3, 4], [0.3, 0.4, 0.3]))
    if n_doors == 1:
        return (Bay("door", 1.0, choice(rng, ["left", "right"]), shelf),)
    if n_doors == 2:
        if rng.uniform() < 0.75:
            return (Bay("door_pair", 1.0, shelf=shelf),)
        return (Bay("door", 1.0, "left", shelf), Bay("door", 1.0, "right", shelf))
    if n_doors == 3:
        if rng.uniform() < 0.5:
            return (Bay("door_pair", 2.0, shelf=shelf), Bay("door", 1.0, "right", shelf))
        return (Bay("door", 1.0, "left", shelf), Bay("door_pair", 2.0, shelf=shelf))
    return (Bay("door_pair", 1.0, shelf=shelf), Bay("door_pair", 1.0, shelf=shelf))


def _drawer_row(rng: np.random.Generator, width_m: float, frac: float, max_cols: int = 2) -> Row:
    cols = 1 if width_m < 0.7 or max_cols == 1 else int(rng.integers(1, max_cols + 1))
    return Row(frac, tuple(Bay("drawer") for _ in range(cols)))


def _common(rng: np.random.Generator, **overrides) -> dict:
    mount = choice(rng, ["inset", "overlay"], [0.35, 0.65])
    handle = sample_handle(rng, p=HANDLE_P)
    drawer_handle = handle if rng.uniform() < 0.7 else sample_handle(rng, p=HANDLE_P)
    params = dict(
        panel_m=uni(rng, 0.016, 0.019),
        back_m=uni(rng, 0.006, 0.010),
        front_m=uni(rng, 0.016, 0.022),
        mount=mount,
        gap_m=uni(rng, 0.0015, 0.004),
        bumper_m=uni(rng, 0.0015, 0.003),
        door_max_rad=deg(rng, 90, 120),
        flap_max_rad=deg(rng, 80, 105),
        drawer_travel_frac=uni(rng, 0.6, 0.9),
        handle=handle,
        drawer_handle=replace(drawer_handle, length_m=min(drawer_handle.length_m, 0.25)),
        handle_edge_inset_m=uni(rng, 0.035, 0.07),
        drawer_handle_frac=0.5 if rng.uniform() < 0.6 else uni(rng, 0.6, 0.8),
    )
    params.update(overrides)
    return params


def _finish(category: str, spec: CarcassSpec, layout_name: str) -> tuple[ObjectBuilder, dict]:
    spec = with_required_gap(spec)
    b = ObjectBuilder(category)
    build_carcass(b, spec)
    return b, {"layout": layout_name, "carcass": to_jsonable(spec)}


def base_cabinet(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Kitchen base cabinet ~0.3-1.2 x 0.58 x 0.86 m on a plinth with a toe kick."""
    w = uni(rng, 0.3, 1.2)
    layout = choice(rng, ["doors", "drawer_over_doors", "drawers", "grid"], [0.35, 0.35, 0.15, 0.15])
    if layout == "doors":
        rows = (Row(1.0, _door_bays(rng, w)),)
    elif layout == "drawer_over_doors":
        rows = (Row(uni(rng, 2.5, 3.5), _door_bays(rng, w, shelf=rng.uniform() < 0.7)), _drawer_row(rng, w, 1.0))
    elif layout == "drawers":
        n = int(rng.integers(2, 5))
        rows = tuple(Row(1.6 if i == 0 and n > 2 else 1.0, (Bay("drawer"),)) for i in range(n))
    else:
        cols = 2 if w >= 0.6 else 1
        doors = (Bay("door", 1.0, "left", False), Bay("door", 1.0, "right", False)) if cols == 2 else _door_bays(rng, w, 1, False)
        rows = (Row(uni(rng, 2.0, 3.0), doors), Row(1.0, tuple(Bay("drawer") for _ in range(cols))))
    plinth = uni(rng, 0.08, 0.12)
    spec = CarcassSpec(
        width_m=w, depth_m=uni(rng, 0.55, 0.62), height_m=uni(rng, 0.82, 0.9), rows=rows,
        plinth_m=plinth, toe_kick_m=uni(rng, 0.045, 0.07) if rng.uniform() < 0.8 else 0.0,
        door_handle_frac=uni(rng, 0.8, 0.92), **_common(rng),
    )
    return _finish("base_cabinet", spec, layout)


def wall_cabinet(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Wall-hung cabinet ~0.3-1.0 x 0.33 x 0.35-0.9 m (origin at its bottom; mounted by the scene)."""
    w, h = uni(rng, 0.3, 1.0), uni(rng, 0.35, 0.9)
    layout = choice(rng, ["doors", "flap", "flap_over_doors", "doors_over_open"], [0.45, 0.2, 0.2, 0.15])
    if h < 0.55 and layout in ("flap_over_doors", "doors_over_open"):
        layout = "flap"
    low = uni(rng, 0.08, 0.2)  # handles near the bottom edge of wall-hung doors
    if layout == "doors":
        rows = (Row(1.0, tuple(replace(b, handle_frac=low) for b in _door_bays(rng, w))),)
    elif layout == "flap":
        rows = (Row(1.0, (Bay("flap_up", shelf=h > 0.5),)),)
    elif layout == "flap_over_doors":
        rows = (Row(uni(rng, 1.5, 2.5), tuple(replace(b, handle_frac=low) for b in _door_bays(rng, w))), Row(1.0, (Bay("flap_up"),)))
    else:
        rows = (Row(uni(rng, 0.4, 0.6), (Bay("open"),)), Row(1.0, tuple(replace(b, handle_frac=low) for b in _door_bays(rng, w))))
    spec = CarcassSpec(width_m=w, depth_m=uni(rng, 0.3, 0.37), height_m=h, rows=rows, **_common(rng))
    return _finish("wall_cabinet", spec, layout)


def tall_cabinet(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Pantry / tall kitchen cabinet ~0.4-0.9 x 0.58 x 1.9-2.2 m: stacks of doors and drawers."""
    w, h = uni(rng, 0.4, 0.9), uni(rng, 1.9, 2.2)
    layout = choice(rng, ["doors_over_doors", "drawers_under_doors", "three_sections"], [0.4, 0.35, 0.25])
    up = lambda bays, f: tuple(replace(b, handle_frac=f) for b in bays)  # noqa: E731
    if layout == "doors_over_doors":
        rows = (Row(uni(rng, 1.5, 2.5), up(_door_bays(rng, w), 0.9)), Row(1.0, up(_door_bays(rng, w), 0.1)))
    elif layout == "drawers_under_doors":
        n = int(rng.integers(1, 4))
        rows = (*(_drawer_row(rng, w, 0.35) for _ in range(n)), Row(2.0, up(_door_bays(rng, w), 0.2)))
    else:
        rows = (Row(1.2, up(_door_bays(rng, w), 0.9)), _drawer_row(rng, w, 0.3), Row(1.0, up(_door_bays(rng, w), 0.1)))
    spec = CarcassSpec(width_m=w, depth_m=uni(rng, 0.55, 0.62), height_m=h, rows=rows, plinth_m=uni(rng, 0.08, 0.12),
                       toe_kick_m=uni(rng, 0.045, 0.07) if rng.uniform() < 0.6 else 0.0, **_common(rng))
    return _finish("tall_cabinet", spec, layout)


def drawer_chest(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Chest of 3-6 drawer rows (top rows may split into columns), on a plinth or legs."""
    w, h = uni(rng, 0.5, 1.2), uni(rng, 0.7, 1.3)
    n = int(rng.integers(3, 7))
    n = min(n, int(h / 0.16))
    rows = []
    for i in range(n):
        frac = 1.0 + 0.3 * (n - 1 - i) / max(n - 1, 1)  # deeper drawers at the bottom
        cols = 1 if i < n - 1 or w < 0.75 else int(rng.integers(1, 4))
        rows.append(Row(frac, tuple(Bay("drawer") for _ in range(cols))))
    legs = bool(rng.uniform() < 0.4)
    spec = CarcassSpec(width_m=w, depth_m=uni(rng, 0.4, 0.55), height_m=h, rows=tuple(rows),
                       plinth_m=uni(rng, 0.12, 0.2) if legs else uni(rng, 0.04, 0.1), legs=legs,
                       **_common(rng, drawer_handle=sample_handle(rng, p=HANDLE_P)))
    return _finish("drawer_chest", spec, f"{n}_rows")


def wardrobe(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Wardrobe ~0.8-2.0 x 0.6 x 1.8-2.3 m: 1-4 full-height doors, optional drawers below."""
    w, h = uni(rng, 0.8, 2.0), uni(rng, 1.8, 2.3)
    n_drawer_rows = int(choice(rng, [0, 1, 2], [0.5, 0.3, 0.2]))
    doors = Row(6.0, tuple(replace(b, shelf=False, handle_frac=0.5) for b in _door_bays(rng, w, None if w > 1.0 else 2)))
    rows = (*(_drawer_row(rng, w, 1.0, 3) for _ in range(n_drawer_rows)), doors)
    hp = sample_handle(rng, p=HANDLE_P, scale=1.8)
    spec = CarcassSpec(width_m=w, depth_m=uni(rng, 0.55, 0.65), height_m=h, rows=rows, plinth_m=uni(rng, 0.05, 0.1),
                       **_common(rng, handle=hp))
    return _finish("wardrobe", spec, f"{len(doors.bays)}_door_bays_{n_drawer_rows}_drawer_rows")


def nightstand(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Bedside table ~0.4-0.6 x 0.4 x 0.45-0.7 m: drawers over a door or an open shelf."""
    w, h = uni(rng, 0.4, 0.6), uni(rng, 0.45, 0.7)
    layout = choice(rng, ["drawers", "drawer_over_door", "drawer_over_open"], [0.4, 0.3, 0.3])
    if layout == "drawers":
        rows = tuple(Row(1.0, (Bay("drawer"),)) for _ in range(int(rng.integers(1, 4))))
    elif layout == "drawer_over_door":
        rows = (Row(2.0, (Bay("door", 1.0, choice(rng, ["left", "right"]), handle_frac=0.85),)), Row(1.0, (Bay("drawer"),)))
    else:
        rows = (Row(1.5, (Bay("open"),)), Row(1.0, (Bay("drawer"),)))
    legs = bool(rng.uniform() < 0.5)
    spec = CarcassSpec(width_m=w, depth_m=uni(rng, 0.35, 0.45), height_m=h, rows=rows,
                       plinth_m=uni(rng, 0.1, 0.18) if legs else uni(rng, 0.02, 0.06), legs=legs, **_common(rng))
    return _finish("nightstand", spec, layout)


def desk(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Desk ~1.0-1.6 x 0.6-0.75 x 0.74 m: a top on one or two drawer pedestals (the other end on
    a side panel), optionally a shallow centre drawer hung under the top."""
    w, d, h = uni(rng, 1.0, 1.6), uni(rng, 0.6, 0.75), uni(rng, 0.72, 0.77)
    top_t, overhang = uni(rng, 0.022, 0.035), uni(rng, 0.0, 0.03)
    n_ped = int(choice(rng, [1, 2], [0.6, 0.4]))
    ped_w, ped_d = uni(rng, 0.35, 0.45), d - overhang - uni(rng, 0.0, 0.03)
    common = _common(rng, drawer_handle=sample_handle(rng, p=HANDLE_P))
    common["handle"] = common["drawer_handle"]
    gap = common["gap_m"]
    n_rows = int(rng.integers(2, 5))
    ped_h = h - top_t + 0.001
    y_ped = d / 2 - ped_d / 2  # pedestal backs flush with the top's back edge
    b = ObjectBuilder("desk")
    b.add_base(box((-w / 2, -d / 2, h - top_t), (w / 2, d / 2, h)))
    sides = [-1, 1] if n_ped == 2 else [int(choice(rng, [-1, 1]))]
    margin, panel_t = 0.005, common["panel_m"]
    supports: dict[int, tuple[float, float]] = {}  # side -> x range of what stands there
    peds = []
    for sx in sides:
        rows = tuple(Row(1.4 if i == 0 else 1.0, (Bay("drawer"),)) for i in range(n_rows))
        spec = CarcassSpec(width_m=ped_w, depth_m=ped_d, height_m=ped_h, rows=rows, plinth_m=uni(rng, 0.04, 0.08),
                           front_top_clear_m=0.001 + gap, **common)
        spec = with_required_gap(spec)
        x = sx * (w / 2 - margin - ped_w / 2)
        build_carcass(b, spec, (x, y_ped, 0.0))
        supports[sx] = (x - ped_w / 2, x + ped_w / 2)
        peds.append(to_jsonable(spec))
    if n_ped == 1:  # the other end stands on a side panel
        sx = -sides[0]
        x0 = w / 2 - margin - panel_t if sx > 0 else -w / 2 + margin
        b.add_base(box((x0, d / 2 - ped_d, 0.0), (x0 + panel_t, d / 2 - 0.01, h - top_t + 0.001)))
        supports[sx] = (x0, x0 + panel_t)
    centre = None
    span_lo, span_hi = supports[-1][1], supports[1][0]
    cw = min(span_hi - span_lo - 0.04, uni(rng, 0.45, 0.7))
    if rng.uniform() < 0.5 and cw > 0.3:
        ch = uni(rng, 0.09, 0.12)
        spec = CarcassSpec(width_m=cw, depth_m=ped_d - 0.04, height_m=ch + 0.001, rows=(Row(1.0, (Bay("drawer"),)),),
                           front_top_clear_m=0.001 + gap, **{**common, "mount": "inset"})
        spec = with_required_gap(spec)
        build_carcass(b, spec, ((span_lo + span_hi) / 2, d / 2 - (ped_d - 0.04) / 2, h - top_t - ch))
        centre = to_jsonable(spec)
    params = {"width_m": w, "depth_m": d, "height_m": h, "top_m": top_t, "pedestals": peds, "centre_drawer": centre}
    return b, to_jsonable(params)


def sliding_door_cabinet(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Cabinet with pairs of sliding doors on two tracks (front door slides right over the back one)."""
    w, h = uni(rng, 0.8, 1.8), uni(rng, 0.5, 2.0)
    d = uni(rng, 0.35, 0.6)
    n_bays = 1 if w < 1.3 else int(rng.integers(1, 3))
    common = _common(rng)
    td, g = common["front_m"], common["gap_m"]
    track_gap = uni(rng, 0.003, 0.006)
    rows = (Row(1.0, tuple(Bay("open", shelf=h > 0.7) for _ in range(n_bays))),)
    spec = CarcassSpec(width_m=w, depth_m=d, height_m=h, rows=rows, plinth_m=uni(rng, 0.03, 0.1),
                       shelf_setback_m=0.01, **{**common, "front_m": 2 * td + track_gap + 0.004})
    layout = bay_layout(spec)
    b = ObjectBuilder("sliding_door_cabinet")
    b.add_base(carcass_solid(spec, layout))
    overlap = uni(rng, 0.02, 0.05)
    front_hp = sample_handle(rng, p=(0.4, 0.2, 0.4, 0.0))
    back_hp = replace(sample_handle(rng, "recessed"), recess_depth_m=min(0.01, td - 0.006))
    yf = -d / 2
    for g_ in layout:
        (x0, _, z0), (x1, _, z1) = g_.cavity_lo, g_.cavity_hi
        wd = (x1 - x0 - 2 * g + overlap) / 2
        travel = (x1 - x0 - 2 * g) - wd
        front = (np.array([x0 + g, yf + 0.002, z0 + g]), np.array([x0 + g + wd, yf + 0.002 + td, z1 - g]))
        back = (np.array([x1 - g - wd, yf + 0.002 + td + track_gap, z0 + g]), np.array([x1 - g, yf + 0.002 + 2 * td + track_gap, z1 - g]))
        for (lo, hi), sign, hp in ((front, 1.0, front_hp), (back, -1.0, back_hp)):
            name = f"sliding_door{b.count('sliding_door')}"
            hp = fit_handle(hp, lo, hi, "left")
            # handle near the door's outer edge (the edge away from the direction it slides)
            centre, along = handle_spot(lo, hi, "right" if sign > 0 else "left", hp, 0.04, 0.5)
            solid, fies = attach_handle(box(lo, hi), hp, centre, along, FRONT, f"{name}_handle", float(td))
            joint = Joint("prismatic", (sign, 0.0, 0.0), tuple(((lo + hi) / 2).tolist()), 0.0, float(travel), BASE)
            b.add_part(PartSpec(name, "sliding_door", solid, joint, fies, {"track": "front" if sign > 0 else "back"}))
    params = {"carcass": to_jsonable(spec), "door_m": td, "track_gap_m": track_gap, "overlap_m": overlap,
              "front_handle": to_jsonable(front_hp), "back_handle": to_jsonable(back_hp)}
    return b, params


GENERATORS = {
    "base_cabinet": base_cabinet,
    "wall_cabinet": wall_cabinet,
    "tall_cabinet": tall_cabinet,
    "drawer_chest": drawer_chest,
    "wardrobe": wardrobe,
    "nightstand": nightstand,
    "desk": desk,
    "sliding_door_cabinet": sliding_door_cabinet,
}
