"""Reusable furniture components: handles, hinged panels, drawers, knobs, buttons.

All geometry is in the object frame (m, Z up, front faces -Y). A "front" is a panel whose
front face is the plane y = ``front_y`` (its most negative y) with outward normal -Y.
Joint conventions: q = 0 is closed, positive q opens; ranges contain only the opening side.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from funart.errors import ConfigError, listed
from funart.geometry import frame_from_xz
from funart.procgen.builder import ElementSpec, FIESpec, PartSpec
from funart.procgen.csg import Solid, box, cylinder, tagged, union_all
from funart.scene.joint import BASE, Joint

HandleStyle = Literal["bar", "knob", "recessed", "none"]
HANDLE_STYLES: tuple[str, ...] = ("bar", "knob", "recessed", "none")
Hinge = Literal["left", "right", "top", "bottom"]

FRONT = np.array([0.0, -1.0, 0.0])
HINGE_OUTSET_M = 0.0005  # hinge axis sits this far in front of the panel's front face


@dataclass(frozen=True)
class HandleParams:
    """Dimensions of one handle style (m). length: bar / recess length; the rest per style."""

    style: str
    length_m: float = 0.15
    radius_m: float = 0.006
    standoff_m: float = 0.03
    knob_radius_m: float = 0.014
    recess_height_m: float = 0.03
    recess_depth_m: float = 0.01
    rose_radius_m: float = 0.026

    @property
    def half_width_m(self) -> float:
        """Half the handle's extent across its length direction (for edge clearances)."""
        if self.style == "knob":
            return self.knob_radius_m
        if self.style == "recessed":
            return self.recess_height_m / 2
        return self.radius_m


def sample_handle(rng: np.random.Generator, style: str | None = None, scale: float = 1.0,
                  styles: tuple[str, ...] = HANDLE_STYLES, p: tuple[float, ...] | None = None) -> HandleParams:
    """Random handle dimensions; ``scale`` stretches lengths (fridges, room doors)."""
    if style is None:
        style = str(rng.choice(styles, p=p))
    return HandleParams(
        style=style,
        length_m=float(rng.uniform(0.10, 0.22) * scale),
        radius_m=float(rng.uniform(0.005, 0.008)),
        standoff_m=float(rng.uniform(0.025, 0.038)),
        knob_radius_m=float(rng.uniform(0.011, 0.017)),
        recess_height_m=float(rng.uniform(0.022, 0.035)),
        recess_depth_m=float(rng.uniform(0.008, 0.012)),
    )


def handle_tool(hp: HandleParams, centre, along, normal, fie_name: str, panel_depth_m: float,
                label: str = "handle") -> tuple[Solid, bool, FIESpec]:
    """A handle solid tagged ``fie_name`` on the surface point ``centre`` (object frame).

    Returns (tool, is_cut, spec): union ``tool`` onto the panel, or subtract it when ``is_cut``
    (recessed grips: the FIE is the recess surface the tool leaves behind).
    """
    T = frame_from_xz(along, normal, centre)  # x = along, z = out of the surface
    L = hp.length_m
    if hp.style == "bar":
        overhang = min(0.2 * L, 0.03)
        pr = 0.75 * hp.radius_m
        posts = [cylinder((s, 0, -0.001), (s, 0, hp.standoff_m), pr, 16) for s in (-L / 2 + overhang, L / 2 - overhang)]
        bar = cylinder((-L / 2, 0, hp.standoff_m), (L / 2, 0, hp.standoff_m), hp.radius_m, 16)
        local, cut = union_all([*posts, bar]), False
    elif hp.style == "knob":
        h = hp.standoff_m * 0.8
        stem = cylinder((0, 0, -0.001), (0, 0, h - 0.004), 0.45 * hp.knob_radius_m, 20)
        cap = cylinder((0, 0, h - 0.009), (0, 0, h), hp.knob_radius_m, 24)
        local, cut = stem + cap, False
    elif hp.style == "recessed":
        depth = min(hp.recess_depth_m, panel_depth_m - 0.005)
        if depth < 0.003:
            raise ConfigError(f"handle_tool: panel {panel_depth_m:.4f} m too thin for a recessed grip")
        hh = hp.recess_height_m / 2
        local, cut = box((-L / 2, -hh, -depth), (L / 2, hh, 0.004)), True
    elif hp.style == "lever":
        rose = cylinder((0, 0, -0.001), (0, 0, 0.01), hp.rose_radius_m, 24)
        shaft = cylinder((0, 0, 0.005), (0, 0, hp.standoff_m + 0.012), 0.009, 16)
        lever = cylinder((0, 0, hp.standoff_m), (L, 0, hp.standoff_m), hp.radius_m + 0.002, 16)
        local, cut = union_all([rose, shaft, lever]), False
    else:
        raise ConfigError(f"handle_tool: unknown handle style {hp.style!r}, expected one of {listed([*HANDLE_STYLES, 'lever'])}")
    tool = tagged(local.transform(T), fie_name)
    b = tool.bounds
    spec = FIESpec(fie_name, label, tuple(float(v) for v in np.asarray(normal, float) / np.linalg.norm(normal)),
                   (tuple(b[0].tolist()), tuple(b[1].tolist())), hp.style)
    return tool, cut, spec


def attach_handle(panel: Solid, hp: HandleParams, centre, along, normal, fie_name: str,
                  panel_depth_m: float) -> tuple[Solid, list[FIESpec]]:
    """Union (or cut) a handle onto ``panel``; returns the new solid and its FIE specs."""
    if hp.style == "none":
        return panel, []
    tool, cut, spec = handle_tool(hp, centre, along, normal, fie_name, panel_depth_m)
    return (panel - tool if cut else panel + tool), [spec]


# ------------------------------------------------------------------------------------------------
# hinged panels (doors, flaps, lids facing the front)
# ------------------------------------------------------------------------------------------------
def free_edge_gap(thickness_m: float, extent_m: float) -> float:
    """Smallest gap beside the free edge of a panel hinged on its front face: its back corner
    swings sideways by up to thickness^2 / (2 extent) before it leaves the frame (+0.8 mm)."""
    return thickness_m**2 / (2.0 * extent_m) + 0.0008


def hinge_joint(lo: np.ndarray, hi: np.ndarray, hinge: Hinge, max_rad: float, parent: str = BASE,
                front_y: float | None = None) -> Joint:
    """Revolute joint of a front panel [lo, hi] hinged on one edge, opening toward -Y.

    The axis runs along the hinged edge on the panel's front face (``front_y``, default lo[1]),
    ``HINGE_OUTSET_M`` in front of it, so the panel clears the frame it sits in or on.
    """
    y = (lo[1] if front_y is None else front_y) - HINGE_OUTSET_M
    xc, zc = (lo[0] + hi[0]) / 2, (lo[2] + hi[2]) / 2
    axis, origin = {
        "left": ((0.0, 0.0, -1.0), (lo[0], y, zc)),
        "right": ((0.0, 0.0, 1.0), (hi[0], y, zc)),
        "top": ((-1.0, 0.0, 0.0), (xc, y, hi[2])),
        "bottom": ((1.0, 0.0, 0.0), (xc, y, lo[2])),
    }[hinge]
    return Joint("revolute", axis, tuple(float(v) for v in origin), 0.0, float(max_rad), parent)


def handle_spot(lo: np.ndarray, hi: np.ndarray, hinge: Hinge | None, hp: HandleParams, edge_inset_m: float,
                along_frac: float) -> tuple[np.ndarray, np.ndarray]:
    """Handle centre on a front panel's face and its length direction.

    Side-hinged: vertical, ``edge_inset_m`` from the free edge, at ``along_frac`` of the height.
    Top/bottom-hinged: horizontal near the free edge. hinge None (drawers): horizontal at
    ``along_frac`` of the height, centred.
    """
    y = lo[1]
    xc = (lo[0] + hi[0]) / 2
    off = edge_inset_m + hp.half_width_m
    if hinge in ("left", "right"):
        x = hi[0] - off if hinge == "left" else lo[0] + off
        half = hp.length_m / 2 if hp.style in ("bar", "recessed") else hp.half_width_m
        z = np.clip(lo[2] + along_frac * (hi[2] - lo[2]), lo[2] + half + 0.02, hi[2] - half - 0.02)
        return np.array([x, y, z]), np.array([0.0, 0.0, 1.0])
    if hinge in ("top", "bottom"):
        z = lo[2] + off if hinge == "top" else hi[2] - off
        return np.array([xc, y, z]), np.array([1.0, 0.0, 0.0])
    z = lo[2] + along_frac * (hi[2] - lo[2])
    return np.array([xc, y, z]), np.array([1.0, 0.0, 0.0])


def hinged_front(name: str, label: str, lo, hi, hinge: Hinge, max_rad: float, hp: HandleParams,
                 handle_along_frac: float = 0.5, edge_inset_m: float = 0.045, parent: str = BASE,
                 extra: Solid | None = None) -> PartSpec:
    """A front panel box [lo, hi] hinged on one edge, with a handle near the free edge."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    panel = box(lo, hi) if extra is None else box(lo, hi) + extra
    fies: list[FIESpec] = []
    if hp.style != "none":
        hp = fit_handle(hp, lo, hi, hinge)
        centre, along = handle_spot(lo, hi, hinge, hp, edge_inset_m, handle_along_frac)
        panel, fies = attach_handle(panel, hp, centre, along, FRONT, f"{name}_handle", float(hi[1] - lo[1]))
    joint = hinge_joint(lo, hi, hinge, max_rad, parent)
    return PartSpec(name, label, panel, joint, fies, {"hinge": hinge})


def fit_handle(hp: HandleParams, lo: np.ndarray, hi: np.ndarray, hinge: Hinge | None) -> HandleParams:
    """Shorten a bar / recess so it fits the panel edge it runs along (70% of it at most)."""
    from dataclasses import replace

    span = (hi[2] - lo[2]) if hinge in ("left", "right") else (hi[0] - lo[0])
    if hp.style in ("bar", "recessed", "lever") and hp.length_m > 0.7 * span:
        return replace(hp, length_m=float(0.7 * span))
    return hp


# ------------------------------------------------------------------------------------------------
# drawers
# ------------------------------------------------------------------------------------------------
def drawer(name: str, front_lo, front_hi, cavity_lo, cavity_hi, hp: HandleParams, travel_frac: float,
           side_clear_m: float = 0.008, bottom_clear_m: float = 0.006, top_clear_m: float = 0.012,
           back_clear_m: float = 0.015, wall_m: float = 0.012, handle_along_frac: float = 0.5,
           parent: str = BASE) -> PartSpec:
    """A drawer: a front panel [front_lo, front_hi] and an open-top box behind it.

    The box fits the carcass cavity [cavity_lo, cavity_hi] with the given clearances on all sides;
    it starts 1 mm inside the front panel so both unite into one solid. Prismatic along -Y with
    range [0, travel_frac * box depth].
    """
    flo, fhi = np.asarray(front_lo, float), np.asarray(front_hi, float)
    clo, chi = np.asarray(cavity_lo, float), np.asarray(cavity_hi, float)
    blo = np.array([clo[0] + side_clear_m, fhi[1] - 0.001, clo[2] + bottom_clear_m])
    bhi = np.array([chi[0] - side_clear_m, chi[1] - back_clear_m, chi[2] - top_clear_m])
    if np.any(bhi - blo < 3 * wall_m):
        raise ConfigError(f"drawer {name}: cavity {clo.tolist()}..{chi.tolist()} too small for a drawer box")
    inner = box(blo + [wall_m, wall_m, wall_m], [bhi[0] - wall_m, bhi[1] - wall_m, bhi[2] + 0.01])
    body = box(flo, fhi) + (box(blo, bhi) - inner)
    fies: list[FIESpec] = []
    if hp.style != "none":
        hp = fit_handle(hp, flo, fhi, None)
        centre, along = handle_spot(flo, fhi, None, hp, 0.0, handle_along_frac)
        body, fies = attach_handle(body, hp, centre, along, FRONT, f"{name}_handle", float(fhi[1] - flo[1]))
    depth = float(bhi[1] - blo[1])
    centre = (np.minimum(flo, blo) + np.maximum(fhi, bhi)) / 2
    joint = Joint("prismatic", (0.0, -1.0, 0.0), tuple(centre.tolist()), 0.0, float(travel_frac * depth), parent)
    return PartSpec(name, "drawer", body, joint, fies, {"box_depth_m": depth})


# ------------------------------------------------------------------------------------------------
# rotary knobs and push buttons (elements: FIEs with a joint, sitting in holes of their owner)
# ------------------------------------------------------------------------------------------------
def rotary_knob(name: str, centre, normal, radius_m: float, height_m: float, gap_m: float = 0.0015,
                shaft_depth_m: float = 0.012, parent: str = BASE) -> tuple[ElementSpec, Solid]:
    """A continuous control knob on a surface: cap + grip ridge (the grip) and a shaft into a hole.

    centre: point on the mounting surface; normal: out of the surface. Returns the element (an
    FIE of ``parent`` with a continuous joint about the normal) and the hole tool to subtract
    from the parent (shaft radius + 0.6 mm clearance).
    """
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    up = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    T = frame_from_xz(up, n, centre)
    r_shaft = 0.3 * radius_m
    cap = cylinder((0, 0, gap_m), (0, 0, gap_m + height_m), radius_m, 32)
    ridge = box((-0.8 * radius_m, -0.18 * radius_m, gap_m + 0.5 * height_m), (0.8 * radius_m, 0.18 * radius_m, gap_m + height_m + 0.004))
    grip = tagged((cap + ridge).transform(T), name)
    shaft = cylinder((0, 0, -shaft_depth_m), (0, 0, gap_m + 0.001), r_shaft, 16).transform(T)
    hole = cylinder((0, 0, -shaft_depth_m - 0.004), (0, 0, 0.002), r_shaft + 0.0006, 16).transform(T)
    b = grip.bounds
    spec = FIESpec(name, "knob", tuple(n.tolist()), (tuple(b[0].tolist()), tuple(b[1].tolist())), "rotary")
    joint = Joint("continuous", tuple(n.tolist()), tuple(np.asarray(centre, float).tolist()), None, None, parent)
    return ElementSpec(spec, grip + shaft, joint), hole


def push_button(name: str, centre, normal, size_xy: tuple[float, float], travel_m: float, round_: bool = True,
                protrude_m: float = 0.004, parent: str = BASE) -> tuple[ElementSpec, Solid]:
    """A push button in a pocket: a cap protruding from the surface (the grip) on a plunger.

    An FIE of ``parent``, prismatic along -normal (pressing), range [0, travel_m]. Returns the
    element and the pocket tool (1 mm clearance around the plunger, deep enough for the full
    travel plus 3 mm).
    """
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    up = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    T = frame_from_xz(up, n, centre)
    plunge = 0.008
    sx, sy = size_xy
    if round_:
        r = sx / 2
        cap = cylinder((0, 0, 0.0), (0, 0, protrude_m), r + 0.0004, 32)
        stem = cylinder((0, 0, -plunge), (0, 0, 0.0005), r, 32)
        pocket = cylinder((0, 0, -plunge - travel_m - 0.003), (0, 0, 0.003), r + 0.001, 32)
    else:
        cap = box((-sx / 2 - 0.0004, -sy / 2 - 0.0004, 0.0), (sx / 2 + 0.0004, sy / 2 + 0.0004, protrude_m))
        stem = box((-sx / 2, -sy / 2, -plunge), (sx / 2, sy / 2, 0.0005))
        pocket = box((-sx / 2 - 0.001, -sy / 2 - 0.001, -plunge - travel_m - 0.003), (sx / 2 + 0.001, sy / 2 + 0.001, 0.003))
    top = tagged(cap.transform(T), name)
    b = top.bounds
    spec = FIESpec(name, "button", tuple(n.tolist()), (tuple(b[0].tolist()), tuple(b[1].tolist())), "push")
    joint = Joint("prismatic", tuple((-n).tolist()), tuple(np.asarray(centre, float).tolist()), 0.0, float(travel_m), parent)
    return ElementSpec(spec, top + stem.transform(T), joint), pocket.transform(T)
