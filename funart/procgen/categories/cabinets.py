"""Carcass furniture: base / wall / tall cabinets, drawer chests, wardrobes, nightstands."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from funart.procgen.builder import ObjectBuilder
from funart.procgen.carcass import Bay, CarcassSpec, Row, build_carcass, bay_layout, required_gap
from funart.procgen.components import sample_handle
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
    )
    params.update(overrides)
    return params


def _finish(category: str, spec: CarcassSpec, layout_name: str) -> tuple[ObjectBuilder, dict]:
    spec = replace(spec, gap_m=max(spec.gap_m, required_gap(spec, bay_layout(spec))))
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
        door_handle_frac=0.88, **_common(rng),
    )
    return _finish("base_cabinet", spec, layout)


GENERATORS = {
    "base_cabinet": base_cabinet,
}
