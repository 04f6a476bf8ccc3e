"""Rooms for the scanned PartNet-Mobility benchmarks: objects against walls and in corners.

A room is one ``SceneItem`` of source ``pm-room`` with ``Placement`` s: each puts one
PartNet-Mobility object with its back against a wall (front into the room), at a fraction of
the way along that wall (0 and 1 are the corners), turned by a small extra yaw, its bottom at a
height (0: on the floor; wall switches are mounted at switch height). ``pm_room_scene`` builds
the scene: the room grows in 0.1 m steps from 2.5 m until no two objects come closer than 0.3 m
(so the same placements fit any object sizes), every object its bottom on its height, its
rotated footprint 2 cm off its wall (flush for mounted objects).

``layout_rooms`` draws the placements of a benchmark once (numpy default_rng(seed)): each object
of a room on its own wall, at a corner or the centre, yaw offsets of a few degrees; the split
files store the result, so a scanned number is reproducible.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from funart.errors import ConfigError, listed

WALLS: tuple[str, ...] = ("north", "east", "south", "west")
# yaw turning an object's back (+Y of its frame) to face the wall
_WALL_YAW = {"north": 0.0, "east": -math.pi / 2, "south": math.pi, "west": math.pi / 2}
MOUNTED_CATEGORIES = {"switch": 1.05}
"""object category label -> bottom height (m) of objects that hang on a wall (switch plates)."""
GAP_M = 0.02
MIN_SEPARATION_M = 0.3
MIN_ROOM_M = 2.5
MAX_ROOM_M = 12.0


@dataclass(frozen=True)
class Placement:
    """One object in a room: ``pm_id`` against ``wall`` at ``along`` (0..1) of its length
    (north / south walls run along +x, east / west along +y), turned ``yaw_offset_deg`` more,
    its bottom at ``height_m``."""

    pm_id: str
    wall: str = "north"
    along: float = 0.5
    yaw_offset_deg: float = 0.0
    height_m: float = 0.0

    def __post_init__(self) -> None:
        if self.wall not in WALLS:
            raise ConfigError(f"Placement.wall: {self.wall!r}, expected one of {listed(WALLS)}")
        if not 0.0 <= self.along <= 1.0:
            raise ConfigError(f"Placement.along: {self.along!r}, expected a fraction in [0, 1]")
        if not (math.isfinite(self.yaw_offset_deg) and abs(self.yaw_offset_deg) <= 45.0):
            raise ConfigError(f"Placement.yaw_offset_deg: {self.yaw_offset_deg!r}, expected within +-45")
        if not (math.isfinite(self.height_m) and self.height_m >= 0.0):
            raise ConfigError(f"Placement.height_m: {self.height_m!r}, expected >= 0")


def _footprint(obj, yaw: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R (3, 3), lo (3,), hi (3,)) of the object's rest bounds turned by ``yaw`` about z."""
    from funart.geometry import rotation_about_axis

    lo, hi = obj.bounds()
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    R = rotation_about_axis([0, 0, 1], yaw)
    turned = corners @ R.T
    return R, turned.min(0), turned.max(0)


def _place(obj, p: Placement, sx: float, sy: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T_world_obj, world lo, world hi) of one placement in a room of sx x sy."""
    from funart.geometry import make_transform

    R, lo, hi = _footprint(obj, _WALL_YAW[p.wall] + math.radians(p.yaw_offset_deg))
    gap = 0.0 if p.height_m > 0 else GAP_M
    t = np.zeros(3)
    if p.wall in ("north", "south"):
        t[0] = -lo[0] + gap + p.along * max(0.0, sx - (hi[0] - lo[0]) - 2 * gap)
        t[1] = sy - hi[1] - gap if p.wall == "north" else -lo[1] + gap
    else:
        t[1] = -lo[1] + gap + p.along * max(0.0, sy - (hi[1] - lo[1]) - 2 * gap)
        t[0] = sx - hi[0] - gap if p.wall == "east" else -lo[0] + gap
    t[2] = p.height_m - lo[2]
    return make_transform(R, t), lo + t, hi + t


def _overlap(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray], margin: float) -> bool:
    return bool(np.all(a[0] - margin < b[1]) and np.all(b[0] - margin < a[1]))


def pm_room_scene(objects: Sequence, placements: Sequence[Placement], name: str):
    """The scene of one room: ``objects[i]`` placed by ``placements[i]`` (see the module docstring)."""
    from funart.scene import Room, SceneGraph

    if len(objects) != len(placements) or not objects:
        raise ConfigError(f"pm room {name}: {len(objects)} objects for {len(placements)} placements")
    height = max(2.6, math.ceil((max(float(o.bounds()[1][2] - o.bounds()[0][2]) + p.height_m for o, p in zip(objects, placements)) + 0.6) * 10) / 10)
    size = MIN_ROOM_M
    while True:
        boxes = [_place(o, p, size, size) for o, p in zip(objects, placements)]
        fits = all(np.all(b[2][:2] <= size + 1e-6) and np.all(b[1][:2] >= -1e-6) for b in boxes)
        apart = all(not _overlap(boxes[i][1:], boxes[j][1:], MIN_SEPARATION_M) for i in range(len(boxes)) for j in range(i))
        if fits and apart:
            break
        size = round(size + 0.1, 1)
        if size > MAX_ROOM_M:
            raise ConfigError(f"pm room {name}: placements {listed([(p.pm_id, p.wall, p.along) for p in placements])} do not fit a {MAX_ROOM_M} m room")
    for obj, (T, _, _) in zip(objects, boxes):
        obj.T_world_obj = T
    source = {"split_scene": "pm-room", "objects": [o.name for o in objects],
              "placements": [{"object": o.name, "wall": p.wall, "along": p.along, "yaw_offset_deg": p.yaw_offset_deg, "height_m": p.height_m}
                             for o, p in zip(objects, placements)]}
    return SceneGraph(name, list(objects), room=Room(size, size, height), source=source)


def layout_rooms(rooms: Sequence[Sequence[tuple[str, str]]], seed: int) -> list[list[Placement]]:
    """Placements of every object once: ``rooms`` lists each room's (pm_id, category label); each
    object on its own wall, at a corner (along 0 or 1, never a corner twice) or the centre, yaw
    offsets uniform in [-10, 10] deg, wall-mounted categories at their height; one
    ``default_rng(seed)`` draws them all, room after room."""
    rng = np.random.default_rng(seed)
    out = []
    for items in rooms:
        if not 1 <= len(items) <= len(WALLS):
            raise ConfigError(f"layout_rooms: a room of {len(items)} objects, expected 1..{len(WALLS)} (one a wall)")
        walls = rng.permutation(len(WALLS))
        room, corners = [], set()
        for k, (pm_id, category) in enumerate(items):
            wall = WALLS[int(walls[k])]
            choices = [a for a in (0.0, 0.5, 1.0) if a == 0.5 or _CORNER[wall, a] not in corners]
            along = float(rng.choice(choices))
            corners.add(_CORNER.get((wall, along)))
            yaw = round(float(rng.uniform(-10.0, 10.0)), 1)
            room.append(Placement(pm_id, wall, along, yaw, MOUNTED_CATEGORIES.get(category, 0.0)))
        out.append(room)
    return out


# (wall, along) -> the corner it reaches (north / south run along +x, east / west along +y)
_CORNER = {("north", 0.0): "nw", ("north", 1.0): "ne", ("east", 0.0): "se", ("east", 1.0): "ne",
           ("south", 0.0): "sw", ("south", 1.0): "se", ("west", 0.0): "sw", ("west", 1.0): "nw"}


__all__ = ["MOUNTED_CATEGORIES", "WALLS", "Placement", "layout_rooms", "pm_room_scene"]
