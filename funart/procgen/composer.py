"""Scene composer: procedural objects placed in a room, with each part's true free range.

Objects stand with their backs against a wall (``wall_gap_m`` from it), facing into the room,
often right next to each other; wall cabinets and light switches hang at height, windows sit at
sill height and room doors stand on the floor, all flush against a wall; a microwave may stand
on a counter (a base cabinet, chest, nightstand or desk). Objects never overlap each other or
the walls at rest (their rest bounding boxes are kept ``min_separation_m`` apart; every object
is axis-aligned, so this is exact). Then every limited joint is swept against the walls, floor,
ceiling and every other body at rest (exact FCL mesh collision): the collision-free interval is
stored in ``part.free_range`` while the joint keeps its nominal range.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from trimesh.collision import CollisionManager

from funart.errors import ConfigError, listed
from funart.procgen.collision import SweepConfig, Sweeper, add_object, body_name, descendants, rest_contacts
from funart.procgen.generate import CATEGORIES, GENERATOR_NAME, generate_object
from funart.procgen.sampling import to_jsonable
from funart.scene.graph import Room, SceneGraph
from funart.scene.objects import ArticulatedObject

log = logging.getLogger(__name__)

SCENE_VERSION = 1
WALLS: tuple[str, ...] = ("north", "south", "west", "east")
_YAW_DEG = {"north": 0.0, "south": 180.0, "west": 90.0, "east": -90.0}

# how each category is mounted
WALL_HIGH = {"wall_cabinet"}
WINDOWS = {"window_hinged", "window_sliding"}
SWITCHES = {"light_switch"}
COUNTERTOP = {"microwave"}
SUPPORTS = {"base_cabinet", "drawer_chest", "nightstand", "desk"}

DEFAULT_WEIGHTS: dict[str, float] = {
    "base_cabinet": 3.0, "wall_cabinet": 2.0, "tall_cabinet": 1.0, "drawer_chest": 1.5, "wardrobe": 1.0,
    "nightstand": 1.5, "desk": 1.0, "sliding_door_cabinet": 1.0, "fridge": 1.0, "microwave": 1.0, "oven": 1.0,
    "dishwasher": 1.0, "washing_machine": 1.0, "storage_box": 1.0, "room_door": 1.0, "window_hinged": 1.0,
    "window_sliding": 1.0, "toilet": 1.0, "light_switch": 1.5,
}


@dataclass(frozen=True)
class ComposerConfig:
    """Placement rules (m). neighbour_gap_m: range of gaps to a neighbour on the same wall;
    p_adjacent: chance to try next-to-a-neighbour positions first."""

    wall_gap_m: float = 0.002
    min_separation_m: float = 0.002
    neighbour_gap_m: tuple[float, float] = (0.005, 0.03)
    p_adjacent: float = 0.75
    wall_cabinet_bottom_m: tuple[float, float] = (1.35, 1.55)
    window_sill_m: tuple[float, float] = (0.8, 1.0)
    switch_centre_m: tuple[float, float] = (1.0, 1.2)
    room_size_m: tuple[tuple[float, float], tuple[float, float]] = ((3.0, 5.5), (2.8, 5.0))
    room_height_m: tuple[float, float] = (2.4, 2.8)
    n_objects: tuple[int, int] = (4, 9)
    tries_per_wall: int = 12
    sweep: SweepConfig = SweepConfig()


@dataclass(frozen=True)
class Placement:
    """Where an object went: wall, position along it (u, m), height of its bottom (z, m)."""

    wall: str
    u_m: float
    z_m: float
    mount: str
    supported_by: str | None = None


def _rot_z(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    c, s = round(c, 12), round(s, 12)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def wall_length(room: Room, wall: str) -> float:
    return room.size_x_m if wall in ("north", "south") else room.size_y_m


def wall_transform(room: Room, local_bounds: np.ndarray, wall: str, u_m: float, z_m: float, gap_m: float) -> np.ndarray:
    """(4, 4) T_world_obj putting an object's back (local +Y side of ``local_bounds``) ``gap_m``
    from ``wall`` with its local x-centre at ``u_m`` along the wall, bottom at ``z_m``, facing
    into the room."""
    if wall not in WALLS:
        raise ConfigError(f"wall_transform: unknown wall {wall!r}, expected one of {listed(WALLS)}")
    lo, hi = np.asarray(local_bounds, float)
    R = _rot_z(_YAW_DEG[wall])
    sx, sy = room.size_x_m, room.size_y_m
    target = {
        "north": (u_m, sy - gap_m),
        "south": (u_m, gap_m),
        "west": (gap_m, u_m),
        "east": (sx - gap_m, u_m),
    }[wall]
    anchor = np.array([(lo[0] + hi[0]) / 2, hi[1], lo[2]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.array([target[0], target[1], z_m]) - R @ anchor
    return T


def world_aabb(T: np.ndarray, local_bounds: np.ndarray) -> np.ndarray:
    """(2, 3) world bounds of a local box under a rigid T."""
    lo, hi = np.asarray(local_bounds, float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    w = corners @ T[:3, :3].T + T[:3, 3]
    return np.array([w.min(0), w.max(0)])


def _separated(a: np.ndarray, b: np.ndarray, sep: float) -> bool:
    return bool(np.max(np.maximum(b[0] - a[1], a[0] - b[1])) >= sep)


def _inside(room: Room, box_: np.ndarray, margin: float) -> bool:
    hi = np.array([room.size_x_m, room.size_y_m, room.height_m])
    return bool(np.all(box_[0] >= -1e-9) and np.all(box_[1] <= hi - margin))


def _u_interval(room: Room, wall: str, aabb: np.ndarray) -> tuple[float, float]:
    k = 0 if wall in ("north", "south") else 1
    return float(aabb[0][k]), float(aabb[1][k])


class _Placer:
    def __init__(self, room: Room, rng: np.random.Generator, config: ComposerConfig):
        self.room, self.rng, self.cfg = room, rng, config
        self.placed: list[tuple[ArticulatedObject, np.ndarray, Placement]] = []  # (obj, world aabb, placement)

    def _fits(self, aabb: np.ndarray) -> bool:
        return _inside(self.room, aabb, self.cfg.min_separation_m) and all(
            _separated(aabb, other, self.cfg.min_separation_m) for _, other, _ in self.placed)

    def _height(self, obj: ArticulatedObject, lb: np.ndarray) -> tuple[float, str]:
        h_obj, H = float(lb[1][2] - lb[0][2]), self.room.height_m
        cat, rng = obj.category, self.rng
        if cat in WALL_HIGH:
            z = rng.uniform(*self.cfg.wall_cabinet_bottom_m)
            return float(min(z, H - h_obj - 0.05)), "wall"
        if cat in WINDOWS:
            z = rng.uniform(*self.cfg.window_sill_m)
            return float(max(0.3, min(z, H - h_obj - 0.1))), "wall"
        if cat in SWITCHES:
            return float(rng.uniform(*self.cfg.switch_centre_m) - h_obj / 2), "wall"
        return 0.0, "floor"

    def _candidates(self, wall: str, width: float, z: float, h: float) -> list[float]:
        rng, L = self.rng, wall_length(self.room, wall)
        adjacent, above = [], []
        for obj, aabb, pl in self.placed:
            if pl.wall != wall:
                continue
            u0, u1 = _u_interval(self.room, wall, aabb)
            gap = rng.uniform(*self.cfg.neighbour_gap_m)
            adjacent += [u1 + gap + width / 2, u0 - gap - width / 2]
            if z > aabb[1][2] or z + h < aabb[0][2]:  # above / below it: line up with it
                above.append((u0 + u1) / 2)
        corners = [self.cfg.min_separation_m + 0.001 + width / 2, L - self.cfg.min_separation_m - 0.001 - width / 2]
        rand = list(rng.uniform(width / 2, max(width / 2, L - width / 2), size=self.cfg.tries_per_wall))
        first = above + adjacent + corners if rng.uniform() < self.cfg.p_adjacent else []
        return first + rand + corners + adjacent

    def place(self, obj: ArticulatedObject) -> tuple[np.ndarray, Placement] | None:
        lb = obj.bounds()
        width, h = float(lb[1][0] - lb[0][0]), float(lb[1][2] - lb[0][2])
        if obj.category in COUNTERTOP:
            found = self._on_counter(obj, lb)
            if found is not None:
                return found
        z, mount = self._height(obj, lb)
        walls = list(WALLS)
        self.rng.shuffle(walls)
        for wall in walls:
            for u in self._candidates(wall, width, z, h):
                T = wall_transform(self.room, lb, wall, float(u), z, self.cfg.wall_gap_m)
                aabb = world_aabb(T, lb)
                if self._fits(aabb):
                    pl = Placement(wall, float(u), z, mount)
                    self.placed.append((obj, aabb, pl))
                    return T, pl
        return None

    def _on_counter(self, obj: ArticulatedObject, lb: np.ndarray) -> tuple[np.ndarray, Placement] | None:
        width = float(lb[1][0] - lb[0][0])
        supports = [(o, a, p) for o, a, p in self.placed if o.category in SUPPORTS and p.mount == "floor"]
        self.rng.shuffle(supports)
        for sup, aabb, pl in supports:
            u0, u1 = _u_interval(self.room, pl.wall, aabb)
            if u1 - u0 < width:
                continue
            u = float(self.rng.uniform(u0 + width / 2, u1 - width / 2))
            z = float(aabb[1][2] + self.cfg.min_separation_m + 0.0005)
            T = wall_transform(self.room, lb, pl.wall, u, z, self.cfg.wall_gap_m)
            box_ = world_aabb(T, lb)
            if self._fits(box_):
                placement = Placement(pl.wall, u, z, "counter", sup.name)
                self.placed.append((obj, box_, placement))
                return T, placement
        return None


# ------------------------------------------------------------------------------------------------
# free ranges
# ------------------------------------------------------------------------------------------------
def world_manager(scene: SceneGraph) -> CollisionManager:
    """Room surfaces (named ``room/<surface>``) and every object's bodies at rest."""
    manager = CollisionManager()
    if scene.room is not None:
        for name, mesh in scene.room.static_meshes().items():
            manager.add_object(f"room/{name}", mesh)
    for obj in scene.objects:
        add_object(manager, obj)
    return manager


def unexpected_rest_contacts(scene: SceneGraph, manager: CollisionManager | None = None) -> set[tuple[str, str]]:
    """Touching / overlapping pairs at rest, except object bases standing on the floor."""
    contacts = rest_contacts(manager or world_manager(scene))
    def allowed(pair: tuple[str, str]) -> bool:
        if all(n.startswith("room/") for n in pair):
            return True
        return "room/floor" in pair and any(n.endswith("/base") for n in pair)

    return {p for p in contacts if not allowed(p)}


def compute_free_ranges(scene: SceneGraph, config: SweepConfig = SweepConfig()) -> list[dict]:
    """Set ``part.free_range`` of every revolute / prismatic part (other joints at rest) by
    sweeping it against the room and all other bodies; returns a record per truncated range."""
    manager = world_manager(scene)
    records = []
    for oi, obj in enumerate(scene.objects):
        new_parts = list(obj.parts)
        for pi, part in enumerate(obj.parts):
            if part.joint.limits is None:
                continue
            moving = [n for n in descendants(obj, part.name) if obj.part(n).mesh is not None]
            for n in moving:
                manager.remove_object(body_name(obj, n))
            sweeper = Sweeper(obj, part.name, manager, obj.T_world_obj, config)
            lo, hi = sweeper.free_range()
            nominal = part.joint.limits
            if (lo, hi) != nominal:
                step = 0.002 / (sweeper.reach if part.joint.type == "revolute" else 1.0)  # 2 mm past the limit
                q_hit = hi + step if hi < nominal[1] else lo - step
                records.append({"object": obj.name, "part": part.name, "nominal": list(nominal), "free": [lo, hi],
                                "blocked_by": sweeper.contacts(q_hit)})
            for n in moving:
                manager.add_object(body_name(obj, n), obj.part(n).mesh, transform=obj.T_world_obj)
            new_parts[pi] = dataclasses.replace(part, free_range=(lo, hi))
        scene.objects[oi] = dataclasses.replace(obj, parts=new_parts)
    return records


# ------------------------------------------------------------------------------------------------
# the scene
# ------------------------------------------------------------------------------------------------
def _sample_categories(rng: np.random.Generator, n: int, categories: Sequence[str] | None) -> list[str]:
    pool = list(categories) if categories is not None else list(CATEGORIES)
    unknown = sorted(set(pool) - set(CATEGORIES))
    if unknown:
        raise ConfigError(f"generate_scene: unknown categories {listed(unknown)}. Available categories: {listed(CATEGORIES)}")
    if not pool:
        raise ConfigError(f"generate_scene: categories is empty. Available categories: {listed(CATEGORIES)}")
    w = np.array([DEFAULT_WEIGHTS.get(c, 1.0) for c in pool])
    return [pool[i] for i in rng.choice(len(pool), size=n, p=w / w.sum())]


def _order(obj: ArticulatedObject) -> tuple[int, float]:
    """Placement order: floor objects (widest first), then wall-mounted, then countertop."""
    c = obj.category
    rank = 2 if c in COUNTERTOP else (1 if c in WALL_HIGH | WINDOWS | SWITCHES else 0)
    lb = obj.bounds()
    return rank, -float(lb[1][0] - lb[0][0])


def generate_scene(seed: int, n_objects: int | None = None, categories: Sequence[str] | None = None,
                   room_size_m: tuple[float, float] | None = None, config: ComposerConfig = ComposerConfig()) -> SceneGraph:
    """A room with ``n_objects`` procedural objects placed against its walls (world frame: room
    interior [0, sx] x [0, sy] x [0, h], m) and every part's collision-free range computed.

    Objects that find no free spot are skipped (listed in ``scene.source["skipped"]``).
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"generate_scene: seed must be a non-negative int, got {seed!r}")
    rng = np.random.default_rng([int(seed), SCENE_VERSION, 7])
    if room_size_m is None:
        room_size_m = (float(rng.uniform(*config.room_size_m[0])), float(rng.uniform(*config.room_size_m[1])))
    sx, sy = (float(v) for v in room_size_m)
    if sx < 1.0 or sy < 1.0:
        raise ConfigError(f"generate_scene: room_size_m {room_size_m!r} too small (expected at least 1 x 1 m)")
    room = Room(sx, sy, float(rng.uniform(*config.room_height_m)))
    n = int(rng.integers(*config.n_objects)) if n_objects is None else int(n_objects)
    if n < 0:
        raise ConfigError(f"generate_scene: n_objects must be >= 0, got {n_objects!r}")
    cats = _sample_categories(rng, n, categories)
    objs = [generate_object(c, int(rng.integers(0, 2**31 - 1)), name=f"{c}{i}") for i, c in enumerate(cats)]
    placer = _Placer(room, rng, config)
    placed, placements, skipped = [], [], []
    for obj in sorted(objs, key=_order):
        found = placer.place(obj)
        if found is None:
            log.info("scene %d: no room for %s, skipped", seed, obj.name)
            skipped.append(obj.name)
            continue
        T, pl = found
        placed.append(dataclasses.replace(obj, T_world_obj=T))
        placements.append({"object": obj.name, "category": obj.category, "object_seed": obj.source["seed"],
                           **to_jsonable(dataclasses.asdict(pl)), "yaw_deg": _YAW_DEG[pl.wall]})
    order = {o.name: i for i, o in enumerate(objs)}
    placed.sort(key=lambda o: order[o.name])
    scene = SceneGraph(f"procgen_scene_{int(seed)}", placed, room=room)
    contacts = unexpected_rest_contacts(scene)
    if contacts:  # the placement rules exclude this; a hit here is a generator bug
        raise ConfigError(f"generate_scene {seed}: bodies touch at rest: {listed(sorted(contacts))}")
    truncations = compute_free_ranges(scene, config.sweep)
    scene.source = {
        "generator": f"{GENERATOR_NAME}.composer", "version": SCENE_VERSION, "seed": int(seed),
        "n_objects": n, "categories": list(categories) if categories is not None else None,
        "room_size_m": [sx, sy], "config": to_jsonable(config), "placements": placements, "skipped": skipped,
        "truncations": to_jsonable(truncations),
    }
    return scene
