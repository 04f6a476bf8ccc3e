"""Building fixtures: room doors, hinged and sliding windows, light switches.

All are mounted on a wall: the object's back (+Y) goes against the wall, the front (-Y) faces
the room, and everything opens into the room. z = 0 is the bottom of the frame / plate.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from funart.procgen.builder import ElementSpec, FIESpec, ObjectBuilder, PartSpec
from funart.procgen.components import FRONT, HandleParams, attach_handle, free_edge_gap, hinge_joint, sample_handle
from funart.procgen.csg import Solid, box, subtract_all, tagged
from funart.procgen.sampling import choice, deg, to_jsonable, uni
from funart.scene.joint import BASE, Joint


def _frame_with_stop(outer_lo, outer_hi, open_lo, open_hi, stop_m: float, y_stop: float, sill: bool) -> Solid:
    """A frame: ``outer`` minus the opening in front of ``y_stop`` and, behind it, the opening
    narrowed by ``stop_m`` (the rebate the door / sash closes against)."""
    outer_lo, outer_hi = np.asarray(outer_lo, float), np.asarray(outer_hi, float)
    open_lo, open_hi = np.asarray(open_lo, float), np.asarray(open_hi, float)
    front = box([open_lo[0], outer_lo[1] - 0.01, open_lo[2]], [open_hi[0], y_stop, open_hi[2]])
    z0 = open_lo[2] + stop_m if sill else open_lo[2]
    back = box([open_lo[0] + stop_m, y_stop - 0.001, z0], [open_hi[0] - stop_m, outer_hi[1] + 0.01, open_hi[2] - stop_m])
    return subtract_all(box(outer_lo, outer_hi), [front, back])


def room_door(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Interior door ~0.8 x 2.0 m in a frame with a door stop, lever or knob handle, opening
    into the room on a left or right hinge."""
    wo, ho = uni(rng, 0.7, 0.95), uni(rng, 1.95, 2.1)
    fw = uni(rng, 0.05, 0.09)  # frame (casing) width
    ts = uni(rng, 0.035, 0.045)  # slab thickness
    d = ts + uni(rng, 0.02, 0.07)  # frame depth off the wall
    g, undercut, stop = uni(rng, 0.002, 0.004), uni(rng, 0.008, 0.015), uni(rng, 0.012, 0.02)
    g = max(g, free_edge_gap(ts, wo))
    W, H = wo + 2 * (fw + g), undercut + ho + g + fw
    yf = -d / 2
    y_stop = yf + ts + 0.002
    b = ObjectBuilder("room_door")
    b.add_base(_frame_with_stop((-W / 2, yf, 0.0), (W / 2, d / 2, H), (-wo / 2 - g, 0, -0.01), (wo / 2 + g, 0, undercut + ho + g),
                                stop, y_stop, sill=False))
    hinge = choice(rng, ["left", "right"])
    style = choice(rng, ["lever", "knob"], [0.75, 0.25])
    hp = sample_handle(rng, "knob" if style == "knob" else "bar")
    hp = replace(hp, style=style, length_m=uni(rng, 0.1, 0.14), standoff_m=uni(rng, 0.05, 0.065),
                 knob_radius_m=uni(rng, 0.025, 0.03))
    lo, hi = np.array([-wo / 2, yf, undercut]), np.array([wo / 2, yf + ts, undercut + ho])
    handle_z = uni(rng, 0.9, 1.05)
    x = hi[0] - 0.065 if hinge == "left" else lo[0] + 0.065
    along = np.array([-1.0, 0.0, 0.0]) if hinge == "left" else np.array([1.0, 0.0, 0.0])  # lever points to the hinge
    solid, fies = attach_handle(box(lo, hi), hp, (x, yf, handle_z), along, FRONT, "door0_handle", ts)
    joint = hinge_joint(lo, hi, hinge, deg(rng, 90, 120))
    b.add_part(PartSpec("door0", "door", solid, joint, fies, {"hinge": hinge}))
    params = {"opening_m": [wo, ho], "frame_m": fw, "slab_m": ts, "depth_m": d, "gap_m": g, "undercut_m": undercut,
              "stop_m": stop, "hinge": hinge, "handle": hp, "handle_z_m": handle_z, "max_rad": joint.upper}
    return b, to_jsonable(params)


def _sash(lo: np.ndarray, hi: np.ndarray, stile: float, glass: float) -> Solid:
    """A sash: a rectangular ring of stiles/rails with a glass pane held in its middle."""
    ring = box(lo, hi) - box([lo[0] + stile, lo[1] - 0.01, lo[2] + stile], [hi[0] - stile, hi[1] + 0.01, hi[2] - stile])
    yc = (lo[1] + hi[1]) / 2
    pane = box([lo[0] + stile - 0.01, yc - glass / 2, lo[2] + stile - 0.01], [hi[0] - stile + 0.01, yc + glass / 2, hi[2] - stile + 0.01])
    return ring + pane


def _window_handle(rng: np.random.Generator, stile_m: float) -> HandleParams:
    return HandleParams("lever", length_m=uni(rng, 0.08, 0.12), radius_m=uni(rng, 0.005, 0.007),
                        standoff_m=uni(rng, 0.035, 0.05), rose_radius_m=min(0.022, stile_m / 2 - 0.004))


def window_hinged(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Inward-opening window: one or two side-hung casements, or one top-hung / bottom-hung
    (tilt) sash, in a frame with a rebate; lever handles on the free stile / rail."""
    wo, ho = uni(rng, 0.5, 1.4), uni(rng, 0.6, 1.5)
    fw, ts = uni(rng, 0.05, 0.08), uni(rng, 0.045, 0.06)
    d = ts + uni(rng, 0.025, 0.05)
    g, stop, stile, glass = uni(rng, 0.002, 0.004), uni(rng, 0.012, 0.018), uni(rng, 0.045, 0.07), uni(rng, 0.006, 0.01)
    kind = choice(rng, ["side", "pair", "top", "bottom"], [0.35, 0.3 if wo > 0.8 else 0.0, 0.15, 0.2])
    g = max(g, free_edge_gap(ts, {"pair": wo / 2, "side": wo}.get(kind, ho)))
    W, H = wo + 2 * (fw + g), ho + 2 * (fw + g)
    yf = -d / 2
    y_stop = yf + ts + 0.002
    b = ObjectBuilder("window_hinged")
    b.add_base(_frame_with_stop((-W / 2, yf, 0.0), (W / 2, d / 2, H), (-wo / 2 - g, 0, fw), (wo / 2 + g, 0, fw + ho + 2 * g),
                                stop, y_stop, sill=True))
    z0, z1 = fw + g, fw + g + ho
    if kind == "pair":
        xm = 0.0
        sashes = [((-wo / 2, xm - g / 2), "left"), ((xm + g / 2, wo / 2), "right")]
    else:
        sashes = [((-wo / 2, wo / 2), {"side": choice(rng, ["left", "right"]), "top": "top", "bottom": "bottom"}[kind])]
    hp = _window_handle(rng, stile)
    max_rad = deg(rng, 8, 15) if kind == "bottom" else (deg(rng, 30, 60) if kind == "top" else deg(rng, 80, 120))
    for i, ((x0, x1), hinge) in enumerate(sashes):
        lo, hi = np.array([x0, yf, z0]), np.array([x1, yf + ts, z1])
        name = f"window{i}"
        hp_i = hp
        if hinge in ("left", "right"):
            along = np.array([0.0, 0.0, -1.0])  # lever hangs down
            hp_i = replace(hp, length_m=min(hp.length_m, 0.4 * (z1 - z0)))
            centre = np.array([x1 - stile / 2 if hinge == "left" else x0 + stile / 2, yf, (z0 + z1) / 2])
        else:
            along = np.array([1.0, 0.0, 0.0])
            hp_i = replace(hp, length_m=min(hp.length_m, 0.4 * (x1 - x0)))
            centre = np.array([(x0 + x1) / 2 - hp_i.length_m / 2, yf, z0 + stile / 2 if hinge == "top" else z1 - stile / 2])
        solid, fies = attach_handle(_sash(lo, hi, stile, glass), hp_i, centre, along, FRONT, f"{name}_handle", ts)
        b.add_part(PartSpec(name, "window", solid, hinge_joint(lo, hi, hinge, max_rad), fies, {"hinge": hinge}))
    params = {"kind": kind, "opening_m": [wo, ho], "frame_m": fw, "sash_m": ts, "depth_m": d, "gap_m": g, "stop_m": stop,
              "stile_m": stile, "glass_m": glass, "handle": hp, "max_rad": max_rad}
    return b, to_jsonable(params)


def window_sliding(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Horizontal sliding window: two sashes on two tracks (front sash left, back sash right);
    one or both slide, a fixed one is part of the frame."""
    wo, ho = uni(rng, 0.8, 1.8), uni(rng, 0.6, 1.4)
    fw, ts = uni(rng, 0.05, 0.08), uni(rng, 0.03, 0.045)
    track_gap = uni(rng, 0.004, 0.008)
    d = 2 * ts + track_gap + uni(rng, 0.015, 0.03)
    g, stile, glass = uni(rng, 0.002, 0.004), uni(rng, 0.04, 0.06), uni(rng, 0.005, 0.008)
    overlap = uni(rng, 0.03, 0.06)
    W, H = wo + 2 * fw, ho + 2 * fw
    yf = -d / 2
    frame = box((-W / 2, yf, 0.0), (W / 2, d / 2, H)) - box((-wo / 2, yf - 0.01, fw), (wo / 2, d / 2 + 0.01, fw + ho))
    ws = (wo - 2 * g + overlap) / 2
    travel = (wo - 2 * g) - ws
    y0 = yf + 0.006
    z0, z1 = fw + g, fw + ho - g
    front = (np.array([-wo / 2 + g, y0, z0]), np.array([-wo / 2 + g + ws, y0 + ts, z1]))
    back = (np.array([wo / 2 - g - ws, y0 + ts + track_gap, z0]), np.array([wo / 2 - g, y0 + 2 * ts + track_gap, z1]))
    moving = choice(rng, ["both", "front", "back"], [0.5, 0.25, 0.25])
    b = ObjectBuilder("window_sliding")
    fixed: list[Solid] = []
    front_hp = replace(_window_handle(rng, stile), style=choice(rng, ["bar", "recessed"]), length_m=uni(rng, 0.1, 0.2))
    back_hp = replace(sample_handle(rng, "recessed"), recess_depth_m=min(0.01, ts - 0.008), recess_height_m=min(0.025, stile - 0.015))
    front_hp = replace(front_hp, recess_depth_m=min(0.01, ts - 0.008), recess_height_m=min(0.025, stile - 0.015))
    for (lo, hi), sign, hp, track in ((front, 1.0, front_hp, "front"), (back, -1.0, back_hp, "back")):
        sash = _sash(lo, hi, stile, glass)
        if moving not in ("both", track):  # a fixed sash: grown 1 mm into the frame so it is one body with it
            fixed.append(_sash(lo - [g + 0.001, 0, g + 0.001], hi + [g + 0.001, 0, g + 0.001], stile + g + 0.001, glass))
            continue
        name = f"window{b.count('window')}"
        # the grip sits on the stile at the sash's outer edge (away from where it slides)
        x = lo[0] + stile / 2 if sign > 0 else hi[0] - stile / 2
        along = np.array([0.0, 0.0, 1.0])
        solid, fies = attach_handle(sash, hp, (x, lo[1], (z0 + z1) / 2), along, FRONT, f"{name}_handle", ts)
        joint = Joint("prismatic", (sign, 0.0, 0.0), tuple(((lo + hi) / 2).tolist()), 0.0, float(travel), BASE)
        b.add_part(PartSpec(name, "window", solid, joint, fies, {"track": track}))
    b.add_base(frame if not fixed else frame + fixed[0])
    params = {"opening_m": [wo, ho], "frame_m": fw, "sash_m": ts, "track_gap_m": track_gap, "depth_m": d, "gap_m": g,
              "overlap_m": overlap, "moving": moving, "front_handle": front_hp, "back_handle": back_hp}
    return b, to_jsonable(params)


def light_switch(rng: np.random.Generator) -> tuple[ObjectBuilder, dict]:
    """Wall plate with one or two rocker switches: each rocker is a switch FIE of the plate with
    its own revolute joint about a horizontal axis through its centre and a small range (from
    one tilt to the other), sitting in a pocket that stops it beyond that range; its finger pad
    carries the grasp frame."""
    n = int(choice(rng, [1, 2], [0.7, 0.3]))
    wr, hr, dr = uni(rng, 0.022, 0.032), uni(rng, 0.035, 0.05), uni(rng, 0.008, 0.012)
    t = uni(rng, 0.012, 0.02)
    pitch = wr + uni(rng, 0.012, 0.02)
    pw = max(uni(rng, 0.075, 0.09), n * pitch + 0.025)
    ph = max(uni(rng, 0.075, 0.09), hr + 0.03)
    tilt = deg(rng, 4, 8)
    protrude = uni(rng, 0.003, 0.005)
    clear = 0.0006
    yf = -t / 2
    plate = box((-pw / 2, yf, 0.0), (pw / 2, t / 2, ph))
    b = ObjectBuilder("light_switch")
    zc = ph / 2
    yc = yf - protrude + dr / 2 + 0.0008
    half_h = (hr / 2) * math.cos(tilt) + (dr / 2) * math.sin(tilt)  # vertical half-extent at the end tilts
    reach = (dr / 2) * math.cos(tilt) + (hr / 2) * math.sin(tilt)  # depth behind the pivot at the end tilts
    pockets = []
    for i in range(n):
        xc = (i - (n - 1) / 2) * pitch
        pockets.append(box((xc - wr / 2 - 0.001, yf - 0.005, zc - half_h - clear), (xc + wr / 2 + 0.001, yc + reach + clear, zc + half_h + clear)))
        R = np.eye(4)
        c, s = math.cos(-tilt), math.sin(-tilt)
        R[:3, :3] = [[1, 0, 0], [0, c, -s], [0, s, c]]
        R[:3, 3] = (xc, yc, zc)
        pad = 0.0008  # the finger pad: a slightly raised face, the switch's grip
        inset = min(0.002, wr / 8)
        face = tagged(box((-wr / 2 + inset, -dr / 2 - pad, -hr / 2 + inset), (wr / 2 - inset, -dr / 2 + 0.0005, hr / 2 - inset)).transform(R),
                      f"switch{i}")
        body = box((-wr / 2, -dr / 2, -hr / 2), (wr / 2, dr / 2, hr / 2)).transform(R)
        bb = face.bounds
        spec = FIESpec(f"switch{i}", "switch", (0.0, -1.0, 0.0), (tuple(bb[0].tolist()), tuple(bb[1].tolist())), "rocker")
        joint = Joint("revolute", (1.0, 0.0, 0.0), (xc, yc, zc), 0.0, 2 * tilt, BASE)
        b.add_element(ElementSpec(spec, face + body, joint, {"rest_tilt_rad": -tilt}))
    b.add_base(subtract_all(plate, pockets))
    params = {"rockers": n, "plate_m": [pw, t, ph], "rocker_m": [wr, dr, hr], "tilt_rad": tilt, "protrude_m": protrude}
    return b, to_jsonable(params)


GENERATORS = {
    "room_door": room_door,
    "window_hinged": window_hinged,
    "window_sliding": window_sliding,
    "light_switch": light_switch,
}
