"""Exact mesh collision (python-fcl through trimesh) for joint sweeps and rest-state overlaps.

``part_free_range`` sweeps one joint from rest toward each end of its range, carrying the
part's descendants along, in steps that move the part's farthest point by at most
``travel_step_m`` (so nothing tunnels through a panel), and bisects the first contact. Obstacles
are a ``trimesh.collision.CollisionManager`` of everything else at rest.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import trimesh
from trimesh.collision import CollisionManager

from funart.geometry import point_line_distance
from funart.scene.joint import BASE
from funart.scene.objects import ArticulatedObject

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SweepConfig:
    """travel_step_m: largest motion of any point of the moving part between samples (m).
    tol_m: bisection tolerance on the contact, as motion of the farthest point (m)."""

    travel_step_m: float = 0.005
    tol_m: float = 0.0002


def descendants(obj: ArticulatedObject, name: str) -> list[str]:
    """Names of ``name`` and every part below it in the kinematic tree (pre-order)."""
    out = [name]
    for p in obj.parts:
        if p.joint.parent == name:
            out.extend(descendants(obj, p.name))
    return out


def body_name(obj: ArticulatedObject, part: str | None) -> str:
    return f"{obj.name}/{part or BASE}"


def add_object(manager: CollisionManager, obj: ArticulatedObject, skip: Iterable[str] = (),
               T_world_obj: np.ndarray | None = None) -> None:
    """Add the base and every part (at rest) of ``obj`` except ``skip`` to ``manager``."""
    T = obj.T_world_obj if T_world_obj is None else T_world_obj
    skip = set(skip)
    if obj.base_mesh is not None:
        manager.add_object(body_name(obj, None), obj.base_mesh, transform=T)
    for p in obj.parts:
        if p.name not in skip and p.mesh is not None:
            manager.add_object(body_name(obj, p.name), p.mesh, transform=T)


def reach_m(obj: ArticulatedObject, part_name: str) -> float:
    """Largest distance (m) of the moving set's vertices from the part's joint axis."""
    part = obj.part(part_name)
    verts = np.concatenate([obj.part(n).mesh.vertices for n in descendants(obj, part_name) if obj.part(n).mesh is not None])
    if part.joint.type in ("revolute", "continuous"):
        return float(point_line_distance(verts, part.joint.origin_array, part.joint.axis_array).max())
    return 1.0


def _last_free(is_free: Callable[[float], bool], q_end: float, step: float, tol: float) -> float:
    """Largest |q| toward ``q_end`` with every sample of [0, q] free; exact q_end if all free."""
    if q_end == 0.0:
        return 0.0
    sign = 1.0 if q_end > 0 else -1.0
    n = max(1, int(np.ceil(abs(q_end) / step)))
    prev = 0.0
    for i in range(1, n + 1):
        q = q_end * i / n
        if not is_free(q):
            lo, hi = prev, q  # lo free, hi in contact
            while abs(hi - lo) > tol:
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if is_free(mid) else (lo, mid)
            return lo
        prev = q
    return sign * abs(q_end)


class Sweeper:
    """Moves one part (with its descendants) of ``obj`` against a static obstacle manager."""

    def __init__(self, obj: ArticulatedObject, part_name: str, obstacles: CollisionManager,
                 T_world_obj: np.ndarray | None = None, config: SweepConfig = SweepConfig()):
        self.obj, self.part_name, self.obstacles, self.config = obj, part_name, obstacles, config
        self.T = obj.T_world_obj if T_world_obj is None else np.asarray(T_world_obj, float)
        self.moving = [n for n in descendants(obj, part_name) if obj.part(n).mesh is not None]
        self.manager = CollisionManager()
        for n in self.moving:
            self.manager.add_object(n, obj.part(n).mesh, transform=self.T)
        self.reach = reach_m(obj, part_name)
        self.n_queries = 0

    def is_free(self, q: float) -> bool:
        for n in self.moving:
            self.manager.set_transform(n, self.T @ self.obj.T_obj_part(n, {self.part_name: q}))
        self.n_queries += 1
        return not self.manager.in_collision_other(self.obstacles)

    def contacts(self, q: float) -> list[str]:
        """Names of the obstacles touched at joint value q."""
        for n in self.moving:
            self.manager.set_transform(n, self.T @ self.obj.T_obj_part(n, {self.part_name: q}))
        hit, names = self.manager.in_collision_other(self.obstacles, return_names=True)
        return sorted({b for _, b in names}) if hit else []

    def free_to(self, q_end: float) -> float:
        """Largest collision-free travel from rest toward ``q_end`` (joint units)."""
        joint = self.obj.part(self.part_name).joint
        scale = self.reach if joint.type in ("revolute", "continuous") else 1.0
        step = self.config.travel_step_m / max(scale, 1e-6)
        tol = self.config.tol_m / max(scale, 1e-6)
        return _last_free(self.is_free, q_end, step, tol)

    def free_range(self) -> tuple[float, float]:
        """(lo, hi): the collision-free sub-interval of the joint range containing rest."""
        joint = self.obj.part(self.part_name).joint
        if joint.limits is None:
            raise ValueError(f"part {self.part_name!r}: a {joint.type} joint has no range to sweep")
        if not self.is_free(0.0):
            log.warning("%s/%s collides at rest: free range is [0, 0]", self.obj.name, self.part_name)
            return (0.0, 0.0)
        lo, hi = joint.limits
        return (self.free_to(lo) if lo < 0 else 0.0, self.free_to(hi) if hi > 0 else 0.0)


def object_obstacles(obj: ArticulatedObject, moving_part: str, T_world_obj: np.ndarray | None = None) -> CollisionManager:
    """Everything of ``obj`` except ``moving_part`` and its descendants, at rest."""
    manager = CollisionManager()
    add_object(manager, obj, descendants(obj, moving_part), T_world_obj)
    return manager


def self_free_range(obj: ArticulatedObject, part_name: str, config: SweepConfig = SweepConfig()) -> tuple[float, float]:
    """Free range of a part against its own object only (base and other parts at rest)."""
    T = np.eye(4)
    return Sweeper(obj, part_name, object_obstacles(obj, part_name, T), T, config).free_range()


def rest_contacts(manager: CollisionManager) -> set[tuple[str, str]]:
    """Pairs of bodies in ``manager`` whose meshes touch or intersect."""
    hit, names = manager.in_collision_internal(return_names=True)
    return {tuple(sorted(p)) for p in names} if hit else set()


def mesh_in_world(obj: ArticulatedObject, part: str | None, q: dict[str, float] | None = None) -> trimesh.Trimesh:
    """A part's (or the base's) mesh in the world frame at joint values ``q``."""
    if part is None:
        return obj.base_mesh.copy().apply_transform(obj.T_world_obj)
    return obj.part(part).mesh.copy().apply_transform(obj.T_world_obj @ obj.T_obj_part(part, q))
