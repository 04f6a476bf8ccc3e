"""Household objects: a storage chest with a hinged lid, and a toilet with seat / lid / flush button."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from funart.procgen.builder import ObjectBuilder, PartSpec
from funart.procgen.components import FRONT, attach_handle, handle_tool, push_button, sample_handle
from funart.procgen.csg import box, elliptic_cylinder, subtract_all, union_all
from funart.procgen.sampling import choice, deg, to_jsonable, uni
from funart.scene.joint import BASE, Joint

HINGE_OUTSET_M = 0.0005


def storage_box(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Chest ~0.4-1.0 x 0.3-0.6 x 0.25-0.6 m: an open box of real walls and a flat lid hinged on
    its top back edge; a handle on the lid front and optional recessed carrying grips on the
    sides (FIEs of the base)."""
    w, d, h = uni(rng, 0.4, 1.0), uni(rng, 0.3, 0.6), uni(rng, 0.25, 0.6)
    t, tb = uni(rng, 0.014, 0.02), uni(rng, 0.012, 0.02)
    tl, overhang, gap = uni(rng, 0.015, 0.03), uni(rng, 0.0, 0.012), uni(rng, 0.0015, 0.003)
    b = ObjectBuilder("storage_box")
    body = box((-w / 2, -d / 2, 0.0), (w / 2, d / 2, h)) - box((-w / 2 + t, -d / 2 + t, tb), (w / 2 - t, d / 2 - t, h + 0.01))
    grips = bool(rng.uniform() < 0.6)
    gp = replace(sample_handle(rng, "recessed"), length_m=min(uni(rng, 0.08, 0.14), 0.6 * d),
                 recess_depth_m=min(0.01, t - 0.005), recess_height_m=min(uni(rng, 0.025, 0.035), 0.3 * h))
    if grips:
        zg = h - max(0.05, 0.2 * h)
        for i, sx in enumerate((-1.0, 1.0)):
            tool, _, spec = handle_tool(gp, (sx * w / 2, 0.0, zg), (0.0, 1.0, 0.0), (sx, 0.0, 0.0), f"grip{i}", t)
            body = body - tool
            b.base_fies.append(spec)
    b.add_base(body)
    lo = np.array([-w / 2 - overhang, -d / 2 - overhang, h + gap])
    hi = np.array([w / 2 + overhang, d / 2 + overhang, h + gap + tl])
    hp = sample_handle(rng, p=(0.5, 0.3, 0.0, 0.2))
    hp = replace(hp, radius_m=min(hp.radius_m, 0.3 * tl), length_m=min(hp.length_m, 0.4 * w))
    lid, fies = attach_handle(box(lo, hi), hp, (0.0, lo[1], (lo[2] + hi[2]) / 2), (1.0, 0.0, 0.0), FRONT, "lid0_handle", d)
    joint = Joint("revolute", (-1.0, 0.0, 0.0), (0.0, hi[1] + HINGE_OUTSET_M, hi[2] + HINGE_OUTSET_M), 0.0, deg(rng, 80, 110), BASE)
    b.add_part(PartSpec("lid0", "lid", lid, joint, fies, {"hinge": "back"}))
    params = {"size_m": [w, d, h], "wall_m": t, "bottom_m": tb, "lid_m": tl, "overhang_m": overhang, "gap_m": gap,
              "handle": hp, "grips": gp if grips else None, "lid_max_rad": joint.upper}
    return b, to_jsonable(params)


def _max_tilt(length_m: float, above_m: float, clearance_m: float, hi_rad: float) -> float:
    """Largest angle <= hi_rad (past vertical) at which a flat body hinged at its back edge stays
    ``clearance_m`` in front of a wall behind the hinge: body points reach L|cos a| + above sin a
    behind the axis (L its length, ``above`` its height above the axis)."""
    a = math.pi / 2
    while a < hi_rad:
        nxt = a + 0.002
        if length_m * abs(math.cos(nxt)) + above_m * math.sin(nxt) > clearance_m:
            break
        a = nxt
    return a


def toilet(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Toilet: a bowl on a pedestal with a tank behind; a seat (ring) and/or a lid hinged at the
    back of the bowl (the lid is the seat's child when both exist, as on a real hinge), and one
    or two flush buttons on the tank (FIEs with a prismatic joint, a few mm of travel)."""
    a, bb = uni(rng, 0.17, 0.2), uni(rng, 0.22, 0.27)  # bowl semi-axes (x, y)
    z_rim = uni(rng, 0.38, 0.43)
    rim = uni(rng, 0.035, 0.05)
    gap, ts, tl = 0.002, uni(rng, 0.015, 0.025), uni(rng, 0.015, 0.025)
    variant = choice(rng, ["seat_and_lid", "seat", "lid"], [0.6, 0.2, 0.2])
    yb = 0.0  # bowl centre
    y_h = yb + bb + 0.01  # hinge line: just behind the rim
    above = {"seat_and_lid": gap + tl, "seat": 0.0, "lid": 0.0}[variant] + HINGE_OUTSET_M
    d_t = uni(rng, 0.05, 0.09)  # hinge line to tank front
    y_tank0 = y_h + d_t
    tank_d, tank_w = uni(rng, 0.15, 0.22), uni(rng, 0.36, 0.46)
    z_tank1 = z_rim + uni(rng, 0.3, 0.42)
    bowl = elliptic_cylinder((0.0, yb), a, bb, z_rim - 0.22, z_rim, 64)
    foot = elliptic_cylinder((0.0, yb + 0.04), 0.7 * a, 0.6 * bb, 0.0, z_rim - 0.21, 48)
    deck = box((-0.75 * a, yb, z_rim - 0.22), (0.75 * a, y_tank0 + 0.01, z_rim))
    tank = box((-tank_w / 2, y_tank0, z_rim - 0.08), (tank_w / 2, y_tank0 + tank_d, z_tank1))
    base = union_all([bowl, foot, deck, tank]) - elliptic_cylinder((0.0, yb), a - rim, bb - rim, z_rim - 0.2, z_rim + 0.01, 64)
    b = ObjectBuilder("toilet")
    # flush buttons on the tank top
    n_btn = int(choice(rng, [1, 2], [0.5, 0.5]))
    btn_r = uni(rng, 0.015, 0.025)
    travel = uni(rng, 0.005, 0.01)
    tools = []
    for i in range(n_btn):
        x = (i - (n_btn - 1) / 2) * (2 * btn_r + 0.015)
        element, pocket = push_button(f"button{i}", (x, y_tank0 + tank_d / 2, z_tank1), (0.0, 0.0, 1.0), (2 * btn_r, 2 * btn_r),
                                      travel, True, protrude_m=uni(rng, 0.003, 0.006))
        b.add_element(element)
        tools.append(pocket)
    b.add_base(subtract_all(base, tools))
    hi_rad = deg(rng, 95, 110)
    parts = {}
    z_seat0 = z_rim + gap
    if variant in ("seat_and_lid", "seat"):
        L = bb - 0.005
        outer = elliptic_cylinder((0.0, y_h - L), a - 0.004, L, z_seat0, z_seat0 + ts, 64)
        inner = elliptic_cylinder((0.0, y_h - L + 0.01), a - rim - 0.01, bb - rim - 0.02, z_seat0 - 0.01, z_seat0 + ts + 0.01, 64)
        upper = _max_tilt(2 * L, above, d_t - 0.008, hi_rad)
        joint = Joint("revolute", (-1.0, 0.0, 0.0), (0.0, y_h + HINGE_OUTSET_M, z_seat0 + ts + HINGE_OUTSET_M), 0.0, upper, BASE)
        b.add_part(PartSpec("seat0", "seat", outer - inner, joint, [], {"hinge": "back"}))
        parts["seat0"] = upper
    if variant in ("seat_and_lid", "lid"):
        z0 = z_seat0 + ts + gap if variant == "seat_and_lid" else z_seat0
        L = bb + 0.005
        lid = elliptic_cylinder((0.0, y_h - L), a + 0.005, L, z0, z0 + tl, 64)
        upper = _max_tilt(2 * L, HINGE_OUTSET_M, d_t - 0.008, hi_rad)
        parent = "seat0" if variant == "seat_and_lid" else BASE
        joint = Joint("revolute", (-1.0, 0.0, 0.0), (0.0, y_h + HINGE_OUTSET_M, z0 + tl + HINGE_OUTSET_M), 0.0, upper, parent)
        b.add_part(PartSpec("lid0", "lid", lid, joint, [], {"hinge": "back"}))
        parts["lid0"] = upper
    b.recentre()
    params = {"variant": variant, "bowl_m": [a, bb], "rim_height_m": z_rim, "rim_m": rim, "seat_m": ts, "lid_m": tl,
              "hinge_to_tank_m": d_t, "tank_m": [tank_w, tank_d, z_tank1], "buttons": n_btn, "button_radius_m": btn_r,
              "travel_m": travel, "ranges_rad": parts}
    return b, to_jsonable(params)


GENERATORS = {
    "storage_box": storage_box,
    "toilet": toilet,
}
