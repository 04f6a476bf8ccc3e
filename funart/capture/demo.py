"""A tiny hand-built scene for tests and benchmarks: a room with a few box-shaped objects.

Objects follow the data-model conventions (object frame origin at the footprint centre on the
floor, front faces -Y). ``box_room_scene(n_objects)`` places up to four objects against the walls
and in the room; the procedural library (``funart.procgen``) makes richer ones.
"""

from __future__ import annotations

import numpy as np
import trimesh

from funart.geometry import make_transform, rotation_about_axis
from funart.scene import ArticulatedObject, FunctionalElement, Joint, Part, Room, SceneGraph


def _box(extents, centre) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(centre))


def _cabinet(name: str, T_world_obj: np.ndarray, w=0.6, d=0.45, h=0.8) -> ArticulatedObject:
    body = _box((w, d, h), (0, 0, h / 2))
    door = trimesh.util.concatenate([_box((w - 0.04, 0.02, h - 0.06), (0, -d / 2 - 0.01, h / 2)), _box((0.03, 0.03, 0.14), (w / 2 - 0.08, -d / 2 - 0.035, h / 2))])
    handle = FunctionalElement(f"{name}_handle", "handle", face_indices=np.arange(12, 24), T_obj_fie=make_transform(translation=(w / 2 - 0.08, -d / 2 - 0.05, h / 2)))
    part = Part("door0", "door", Joint("revolute", (0, 0, 1), (-w / 2 + 0.02, -d / 2 - 0.01, 0.0), -1.6, 0.0), mesh=door, fies=[handle])
    return ArticulatedObject(name, "cabinet", base_mesh=body, parts=[part], T_world_obj=T_world_obj)


def _table(name: str, T_world_obj: np.ndarray, w=0.9, d=0.6, h=0.72) -> ArticulatedObject:
    top = _box((w, d, 0.04), (0, 0, h - 0.02))
    legs = [_box((0.05, 0.05, h - 0.04), (sx * (w / 2 - 0.05), sy * (d / 2 - 0.05), (h - 0.04) / 2)) for sx in (-1, 1) for sy in (-1, 1)]
    return ArticulatedObject(name, "table", base_mesh=trimesh.util.concatenate([top, *legs]), T_world_obj=T_world_obj)


def _crate(name: str, T_world_obj: np.ndarray, size=(0.4, 0.35, 0.35)) -> ArticulatedObject:
    return ArticulatedObject(name, "box", base_mesh=_box(size, (0, 0, size[2] / 2)), T_world_obj=T_world_obj)


def _pose(x: float, y: float, yaw_rad: float = 0.0) -> np.ndarray:
    return make_transform(rotation_about_axis((0, 0, 1), yaw_rad), (x, y, 0.0))


def box_room_scene(n_objects: int = 3, size_x_m: float = 4.0, size_y_m: float = 3.2) -> SceneGraph:
    """A room ``size_x_m`` x ``size_y_m`` with ``n_objects`` (1..4) objects: cabinet, table, crate, cabinet.

    The cabinets stand against the north and east walls facing into the room, the table and crate
    stand free; nothing touches anything else except the floor (and a wall).
    """
    if not 1 <= n_objects <= 4:
        raise ValueError(f"box_room_scene: n_objects must be 1..4, got {n_objects}")
    sx, sy = size_x_m, size_y_m
    objects = [
        _cabinet("cabinet_0", _pose(sx * 0.35, sy - 0.25, 0.0)),  # north wall, front faces -y (south)
        _table("table_0", _pose(sx * 0.62, sy * 0.36, 0.1)),
        _crate("crate_0", _pose(sx * 0.22, sy * 0.3, 0.4)),
        _cabinet("cabinet_1", _pose(sx - 0.22, sy * 0.62, -np.pi / 2), w=0.5, d=0.4, h=1.1),  # east wall, faces -x
    ][:n_objects]
    return SceneGraph(f"box_room_{n_objects}", objects, room=Room(sx, sy, 2.6))


def _against_wall(obj: ArticulatedObject, wall: str, along_m: float, room: Room, gap_m: float = 0.02) -> np.ndarray:
    """T_world_obj putting ``obj`` with its back to ``wall`` (north/east/south/west), front into the room."""
    lo, hi = obj.bounds()
    back = hi[1] + gap_m  # object frame: front faces -y, so the back is at +y
    yaw, xy = {
        "north": (0.0, (along_m, room.size_y_m - back)),
        "east": (-np.pi / 2, (room.size_x_m - back, along_m)),
        "south": (np.pi, (along_m, back)),
        "west": (np.pi / 2, (back, along_m)),
    }[wall]
    return _pose(xy[0], xy[1], yaw)


def library_room_scene(seed: int = 0, categories: tuple[str, ...] = ("base_cabinet", "fridge", "nightstand", "drawer_chest")) -> SceneGraph:
    """A room with procedural-library objects (``funart.procgen.generate_object``) against the walls.

    Objects go round the walls (north, east, south, west) in order, centred on their wall; the
    room is sized to leave about 1.6 m of walking space between opposite objects.
    """
    from funart.procgen import generate_object

    objs = [generate_object(cat, seed + k, name=f"{cat}_{k}") for k, cat in enumerate(categories)]
    depths = [o.bounds()[1][1] - o.bounds()[0][1] for o in objs]
    widths = [o.bounds()[1][0] - o.bounds()[0][0] for o in objs]
    walls = ["north", "east", "south", "west"]
    d = {w: max([depths[k] for k in range(len(objs)) if walls[k % 4] == w], default=0.0) for w in walls}
    wid = {w: sum(widths[k] + 0.2 for k in range(len(objs)) if walls[k % 4] == w) for w in walls}
    sx = max(d["east"] + d["west"] + 1.8, wid["north"] + 0.6, wid["south"] + 0.6, 3.0)
    sy = max(d["north"] + d["south"] + 1.8, wid["east"] + 0.6, wid["west"] + 0.6, 3.0)
    room = Room(float(np.ceil(sx * 10) / 10), float(np.ceil(sy * 10) / 10), 2.6)
    placed = []
    cursor = {w: 0.0 for w in walls}
    for k, obj in enumerate(objs):
        w = walls[k % 4]
        length = room.size_x_m if w in ("north", "south") else room.size_y_m
        start = (length - wid[w]) / 2 + 0.1
        along = start + cursor[w] + widths[k] / 2
        cursor[w] += widths[k] + 0.2
        obj.T_world_obj = _against_wall(obj, w, along, room)
        placed.append(obj)
    return SceneGraph(f"library_room_{seed}", placed, room=room)
