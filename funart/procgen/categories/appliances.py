"""Kitchen and laundry appliances: fridge, microwave, oven, dishwasher, washing machine."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from funart.procgen.builder import ObjectBuilder, PartSpec
from funart.procgen.carcass import Bay, CarcassSpec, Row, build_carcass, with_required_gap
from funart.procgen.components import (
    FRONT,
    attach_handle,
    drawer,
    handle_spot,
    hinge_joint,
    hinged_front,
    push_button,
    rotary_knob,
    sample_handle,
)
from funart.procgen.csg import Solid, box, cylinder, sphere, subtract_all, union_all
from funart.procgen.sampling import choice, deg, to_jsonable, uni


def _feet(w: float, d: float, h: float, inset: float = 0.04, r: float = 0.018) -> list[Solid]:
    """Four round feet under a body whose bottom is at z = h (they reach 2 mm into it)."""
    return [cylinder((sx * (w / 2 - inset), sy * (d / 2 - inset), 0.0), (sx * (w / 2 - inset), sy * (d / 2 - inset), h + 0.002), r, 20)
            for sx in (-1, 1) for sy in (-1, 1)]


def fridge(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Refrigerator ~0.55-0.9 x 0.7 x 1.5-1.9 m: one door, fridge over freezer doors, or
    door(s) over a freezer drawer (French doors when wide); thick insulated overlay fronts."""
    w, h = uni(rng, 0.55, 0.9), uni(rng, 1.5, 1.9)
    layout = choice(rng, ["single", "top_freezer", "bottom_drawer", "french"], [0.3, 0.25, 0.25, 0.2 if w > 0.7 else 0.0])
    hinge = choice(rng, ["left", "right"])
    if layout == "single":
        rows = (Row(1.0, (Bay("door", 1.0, hinge, True, 0.55),)),)
    elif layout == "top_freezer":
        rows = (Row(uni(rng, 2.2, 3.0), (Bay("door", 1.0, hinge, True, 0.85),)), Row(1.0, (Bay("door", 1.0, hinge, False, 0.15),)))
    elif layout == "bottom_drawer":
        rows = (Row(1.0, (Bay("drawer"),)), Row(uni(rng, 2.0, 2.8), (Bay("door", 1.0, hinge, True, 0.3),)))
    else:
        rows = (Row(1.0, (Bay("drawer"),)), Row(uni(rng, 2.0, 2.8), (Bay("door_pair", 1.0, shelf=True, handle_frac=0.3),)))
    hp = sample_handle(rng, p=(0.7, 0.0, 0.3, 0.0), scale=2.5)
    spec = CarcassSpec(
        width_m=w, depth_m=uni(rng, 0.6, 0.75), height_m=h, rows=rows, panel_m=uni(rng, 0.035, 0.05),
        back_m=uni(rng, 0.04, 0.06), plinth_m=uni(rng, 0.02, 0.05), front_m=uni(rng, 0.045, 0.07), mount="overlay",
        gap_m=uni(rng, 0.003, 0.005), bumper_m=uni(rng, 0.002, 0.004), door_max_rad=deg(rng, 95, 125),
        drawer_travel_frac=uni(rng, 0.6, 0.85), handle=hp,
        drawer_handle=replace(hp, length_m=min(hp.length_m, 0.6 * w)), shelf_setback_m=0.05,
    )
    spec = with_required_gap(spec)
    b = ObjectBuilder("fridge")
    build_carcass(b, spec)
    return b, {"layout": layout, "carcass": to_jsonable(spec)}


def _controls(b: ObjectBuilder, rng: np.random.Generator, x0: float, x1: float, z0: float, z1: float, y: float,
              kind: str, parent: str = "base") -> tuple[list[Solid], dict]:
    """Knobs or push buttons in the rectangle [x0, x1] x [z0, z1] of a front face at y.

    Returns the holes / pockets to cut into the parent and the sampled control params.
    """
    tools: list[Solid] = []
    w, h = x1 - x0, z1 - z0
    if kind == "knobs":
        r = min(uni(rng, 0.014, 0.024), 0.4 * h, 0.4 * w)
        n = max(1, min(int(rng.integers(1, 6)), int(w / (2.6 * r))))
        vertical = h > w
        for i in range(n):
            t = (i + 0.5) / n
            c = (x0 + w / 2, y, z1 - t * h) if vertical else (x0 + t * w, y, z0 + h / 2)
            element, hole = rotary_knob(f"knob{b.count('knob')}", c, FRONT, r, uni(rng, 0.015, 0.025), parent=parent)
            b.add_element(element)
            tools.append(hole)
        return tools, {"kind": kind, "count": n, "radius_m": r}
    size = min(uni(rng, 0.012, 0.02), 0.35 * h, 0.35 * w)
    cols = max(1, min(int(rng.integers(1, 4)), int(w / (2.2 * size))))
    rows = max(1, min(int(rng.integers(1, 4)), int(h / (2.2 * size))))
    round_ = bool(rng.uniform() < 0.5)
    travel = uni(rng, 0.002, 0.004)
    for r_ in range(rows):
        for c_ in range(cols):
            c = (x0 + (c_ + 0.5) * w / cols, y, z1 - (r_ + 0.5) * h / rows)
            element, pocket = push_button(f"button{b.count('button')}", c, FRONT, (size, size), travel, round_, parent=parent)
            b.add_element(element)
            tools.append(pocket)
    return tools, {"kind": kind, "rows": rows, "cols": cols, "size_m": size, "travel_m": travel, "round": round_}


def microwave(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Countertop microwave ~0.45-0.6 x 0.38 x 0.3 m: side-hinged door over the cavity and a
    control panel with knobs or buttons on the right."""
    w, d, h = uni(rng, 0.45, 0.6), uni(rng, 0.33, 0.42), uni(rng, 0.26, 0.35)
    wall, foot = uni(rng, 0.015, 0.025), uni(rng, 0.008, 0.015)
    panel_w = uni(rng, 0.1, 0.15)
    td, gap, bumper = uni(rng, 0.025, 0.04), uni(rng, 0.002, 0.004), uni(rng, 0.0015, 0.003)
    xp = w / 2 - panel_w  # left edge of the control panel
    yf = -d / 2
    body = box((-w / 2, yf, foot), (w / 2, d / 2, h))
    cav_lo, cav_hi = (-w / 2 + wall, yf - 0.01, foot + wall), (xp - wall, d / 2 - wall, h - wall)
    b = ObjectBuilder("microwave")
    hp = sample_handle(rng, p=(0.5, 0.0, 0.3, 0.2), scale=1.3)
    door_lo = np.array([-w / 2 + 0.0005, yf - bumper - td, foot + 0.0005])
    door_hi = np.array([xp - gap, yf - bumper, h - 0.0005])
    door = hinged_front("door0", "door", door_lo, door_hi, "left", deg(rng, 95, 120), hp, 0.5, edge_inset_m=0.02)
    b.add_part(door)
    kind = choice(rng, ["knobs", "buttons"])
    tools, controls = _controls(b, rng, xp + 0.02, w / 2 - 0.02, foot + 0.04, h - 0.03, yf, kind)
    b.add_base(subtract_all(body, [box(cav_lo, cav_hi), *tools]) + union_all(_feet(w, d, foot, 0.05, 0.012)))
    params = {"width_m": w, "depth_m": d, "height_m": h, "wall_m": wall, "panel_m": panel_w, "door_m": td,
              "gap_m": gap, "handle": hp, "controls": controls, "door_max_rad": door.joint.upper}
    return b, to_jsonable(params)


def oven(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Freestanding range ~0.6 x 0.6 x 0.9 m: drop-down oven door with a bar handle, a control
    strip of continuous knobs above it, burners on top, optional storage drawer below."""
    w, d, h = uni(rng, 0.5, 0.76), uni(rng, 0.55, 0.65), uni(rng, 0.85, 0.95)
    wall, plinth = uni(rng, 0.02, 0.03), uni(rng, 0.01, 0.03)
    strip = uni(rng, 0.09, 0.13)
    has_drawer = bool(rng.uniform() < 0.5)
    drawer_h = uni(rng, 0.12, 0.17) if has_drawer else 0.0
    td, gap, bumper = uni(rng, 0.04, 0.06), uni(rng, 0.002, 0.004), uni(rng, 0.0015, 0.003)
    yf = -d / 2
    b = ObjectBuilder("oven")
    body = box((-w / 2, yf, 0.0), (w / 2, d / 2, h))
    z_oven0 = plinth + drawer_h + (wall if has_drawer else 0.0)
    z_oven1 = h - strip
    cav = box((-w / 2 + wall, yf - 0.01, z_oven0 + wall), (w / 2 - wall, d / 2 - wall, z_oven1 - wall))
    tools = [cav]
    hp = sample_handle(rng, p=(0.8, 0.0, 0.2, 0.0), scale=2.2)
    hp = replace(hp, standoff_m=uni(rng, 0.035, 0.05))
    door_lo = np.array([-w / 2 + 0.0005, yf - bumper - td, z_oven0 + gap])
    door_hi = np.array([w / 2 - 0.0005, yf - bumper, z_oven1 - gap])
    door = hinged_front("door0", "door", door_lo, door_hi, "bottom", deg(rng, 80, 92), hp, edge_inset_m=0.025)
    b.add_part(door)
    dparams = None
    if has_drawer:
        dcav_lo = np.array([-w / 2 + wall, yf - 0.01, plinth])
        dcav_hi = np.array([w / 2 - wall, d / 2 - wall, plinth + drawer_h])
        tools.append(box(dcav_lo, dcav_hi))
        flo = np.array([-w / 2 + 0.0005, yf - bumper - 0.02, plinth + gap])
        fhi = np.array([w / 2 - 0.0005, yf - bumper, z_oven0 - gap])
        dh = sample_handle(rng, p=(0.6, 0.0, 0.4, 0.0))
        frac = uni(rng, 0.6, 0.9)
        b.add_part(drawer("drawer0", flo, fhi, dcav_lo, dcav_hi, dh, frac, side_clear_m=0.008,
                          bottom_clear_m=0.004, top_clear_m=0.01))
        dparams = {"height_m": drawer_h, "handle": dh, "travel_frac": frac}
    knob_tools, controls = _controls(b, rng, -w / 2 + 0.04, w / 2 - 0.04, z_oven1 + 0.015, h - 0.015, yf, "knobs")
    burners = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            r = uni(rng, 0.05, 0.09)
            c = (sx * w / 4, sy * d / 4 - 0.02, h - 0.001)
            burners.append(cylinder(c, (c[0], c[1], h + 0.012), min(r, w / 4 - 0.02, d / 4 - 0.01), 32))
    b.add_base(subtract_all(body, [*tools, *knob_tools]) + union_all(burners))
    params = {"width_m": w, "depth_m": d, "height_m": h, "wall_m": wall, "strip_m": strip, "door_m": td, "gap_m": gap,
              "handle": hp, "door_max_rad": door.joint.upper, "drawer": dparams, "controls": controls}
    return b, to_jsonable(params)


def dishwasher(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Built-under dishwasher ~0.45-0.6 x 0.58 x 0.85 m: a full-height drop-down door with a
    handle and buttons (FIEs of the door) on its top strip, on a toe-kick plinth."""
    w, d, h = uni(rng, 0.45, 0.6), uni(rng, 0.55, 0.62), uni(rng, 0.82, 0.87)
    wall, plinth, kick = uni(rng, 0.02, 0.03), uni(rng, 0.08, 0.11), uni(rng, 0.04, 0.06)
    td, gap, bumper = uni(rng, 0.05, 0.07), uni(rng, 0.002, 0.004), uni(rng, 0.0015, 0.003)
    yf = -d / 2
    body = box((-w / 2, yf, 0.0), (w / 2, d / 2, h))
    cav = box((-w / 2 + wall, yf - 0.01, plinth + wall), (w / 2 - wall, d / 2 - wall, h - wall))
    kick_tool = box((-w / 2 - 0.01, yf - 0.01, -0.01), (w / 2 + 0.01, yf + kick, plinth))
    b = ObjectBuilder("dishwasher")
    b.add_base(subtract_all(body, [cav, kick_tool]))
    strip = uni(rng, 0.06, 0.09)
    door_lo = np.array([-w / 2 + 0.0005, yf - bumper - td, plinth + gap])
    door_hi = np.array([w / 2 - 0.0005, yf - bumper, h - 0.0005])
    hp = sample_handle(rng, p=(0.6, 0.0, 0.4, 0.0), scale=1.8)
    # handle just below the control strip
    door = hinged_front("door0", "door", door_lo, door_hi, "bottom", deg(rng, 80, 90), hp, edge_inset_m=strip + 0.01)
    kind = choice(rng, ["buttons", "knobs"], [0.7, 0.3])
    tools, controls = _controls(b, rng, door_lo[0] + 0.05, door_lo[0] + 0.05 + min(0.25, 0.45 * w),
                                door_hi[2] - strip + 0.008, door_hi[2] - 0.008, door_lo[1], kind, parent="door0")
    door = PartSpec(door.name, door.label, subtract_all(door.solid, tools), door.joint, door.fies, door.extras)
    b.parts.insert(0, door)
    params = {"width_m": w, "depth_m": d, "height_m": h, "wall_m": wall, "plinth_m": plinth, "door_m": td,
              "gap_m": gap, "handle": hp, "door_max_rad": door.joint.upper, "controls": controls}
    return b, to_jsonable(params)


def washing_machine(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Front loader ~0.6 x 0.6 x 0.85 m: a round porthole door (glass bulging into the drum
    opening) hinged on its side, a control strip with a program knob and buttons, and an
    optional detergent drawer."""
    w, d, h = uni(rng, 0.58, 0.62), uni(rng, 0.5, 0.65), uni(rng, 0.82, 0.87)
    foot = uni(rng, 0.01, 0.03)
    strip = uni(rng, 0.1, 0.14)
    yf = -d / 2
    r_open = uni(rng, 0.15, 0.19)
    ring = uni(rng, 0.04, 0.06)
    R = r_open + ring
    cz = min(foot + 0.03 + R + uni(rng, 0.0, 0.08), h - strip - R - 0.015)
    cx = 0.0
    td, bumper = uni(rng, 0.035, 0.05), uni(rng, 0.002, 0.004)
    bulge = uni(rng, 0.01, 0.03)
    body = box((-w / 2, yf, foot), (w / 2, d / 2, h))
    drum = cylinder((cx, yf - 0.01, cz), (cx, yf + min(0.4, d - 0.1), cz), r_open, 64)
    b = ObjectBuilder("washing_machine")
    # door: a disc whose glass bulges back into the opening (a sphere cap clipped to the disc)
    y_back = yf - bumper
    y_front = y_back - td
    r_g = r_open - 0.018
    disc = cylinder((cx, y_front, cz), (cx, y_back, cz), R, 64)
    cap_r = (r_g**2 + bulge**2) / (2 * bulge)  # sphere through the cap's rim and apex
    cap = sphere((cx, y_back + bulge - cap_r, cz), cap_r, 96) & box((cx - r_g, y_back - 0.001, cz - r_g), (cx + r_g, y_back + bulge, cz + r_g))
    hinge = choice(rng, ["left", "right"], [0.8, 0.2])
    hp = sample_handle(rng, p=(0.35, 0.0, 0.65, 0.0))
    chord = 2 * math.sqrt(max(R**2 - (R - 0.03) ** 2, 1e-6))
    hp = replace(hp, length_m=min(hp.length_m, 0.6 * chord), recess_depth_m=min(hp.recess_depth_m, td - 0.008))
    lo = np.array([cx - R, y_front, cz - R])
    hi = np.array([cx + R, y_back, cz + R])
    solid = disc + cap
    centre, along = handle_spot(lo, hi, hinge, hp, 0.012, 0.5)
    solid, fies = attach_handle(solid, hp, centre, along, FRONT, "door0_handle", td)
    joint = hinge_joint(lo, hi, hinge, deg(rng, 100, 175))
    b.add_part(PartSpec("door0", "door", solid, joint, fies, {"hinge": hinge}))
    tools = [drum]
    z_s0, z_s1 = h - strip, h
    knob_x = uni(rng, 0.0, 0.15)
    element, hole = rotary_knob("knob0", (knob_x, yf, (z_s0 + z_s1) / 2), FRONT, uni(rng, 0.022, 0.032), uni(rng, 0.02, 0.03))
    b.add_element(element)
    tools.append(hole)
    btools, controls = _controls(b, rng, knob_x + 0.06, w / 2 - 0.03, z_s0 + 0.02, z_s1 - 0.02, yf, "buttons")
    tools += btools
    dparams = None
    if rng.uniform() < 0.7:
        dw, dh_ = uni(rng, 0.15, 0.22), strip - 0.03
        x0 = -w / 2 + 0.03
        dcav_lo, dcav_hi = np.array([x0, yf - 0.01, z_s0 + 0.015]), np.array([x0 + dw, yf + uni(rng, 0.25, 0.35), z_s0 + 0.015 + dh_])
        tools.append(box(dcav_lo, dcav_hi))
        g = 0.002
        flo, fhi = dcav_lo + [g, 0.01, g], np.array([dcav_hi[0] - g, yf + 0.012, dcav_hi[2] - g])
        dhp = sample_handle(rng, "recessed")
        dhp = replace(dhp, length_m=min(dhp.length_m, 0.6 * dw), recess_depth_m=0.007, recess_height_m=min(dhp.recess_height_m, 0.5 * dh_))
        frac = uni(rng, 0.6, 0.85)
        b.add_part(drawer("drawer0", flo, fhi, dcav_lo, dcav_hi, dhp, frac, side_clear_m=0.004, bottom_clear_m=0.003,
                          top_clear_m=0.005, back_clear_m=0.01, wall_m=0.004, handle_along_frac=0.5))
        dparams = {"width_m": dw, "handle": dhp, "travel_frac": frac}
    b.add_base(subtract_all(body, tools) + union_all(_feet(w, d, foot, 0.06, 0.02)))
    params = {"width_m": w, "depth_m": d, "height_m": h, "opening_radius_m": r_open, "door_radius_m": R,
              "door_m": td, "bulge_m": bulge, "hinge": hinge, "handle": hp, "door_max_rad": joint.upper,
              "controls": controls, "drawer": dparams}
    return b, to_jsonable(params)


GENERATORS = {
    "fridge": fridge,
    "microwave": microwave,
    "oven": oven,
    "dishwasher": dishwasher,
    "washing_machine": washing_machine,
}
