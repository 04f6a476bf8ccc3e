"""The functional scene graph of the seed: scene -> objects -> movable parts -> FIEs.

Layers are nested dataclasses (objects hold parts, parts hold FIEs); ``SceneGraph.nodes`` and
``SceneGraph.edges`` give the explicit graph view with stable ids such as ``"cab0/door1/handle0"``.
Edges are "part_of" (node -> its container) and "articulates" (part -> joint parent part).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import trimesh

from funart.errors import SceneFormatError, listed, shown
from funart.scene.joint import BASE
from funart.scene.objects import ArticulatedObject, FunctionalElement, Part, check_name, find_named

NodeLayer = Literal["scene", "object", "part", "fie"]


@dataclass(frozen=True)
class Room:
    """An axis-aligned room: interior origin + [0, size_x] x [0, size_y] x [0, height] (world, m).

    Floor top at z = origin z (0 for generated scenes, whose world frame is the room's), walls of
    ``wall_thickness_m`` outside the interior, optional ceiling. ``origin_m`` is the world position
    of the interior's min corner (rooms fitted to reconstructions are not at the world origin).
    """

    size_x_m: float
    size_y_m: float
    height_m: float = 2.6
    wall_thickness_m: float = 0.1
    has_ceiling: bool = True
    origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("size_x_m", "size_y_m", "height_m", "wall_thickness_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
                raise SceneFormatError(f"room.{name}: expected a positive finite number of metres, got {shown(value)}")
        origin = np.asarray(self.origin_m, dtype=np.float64)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise SceneFormatError(f"room.origin_m: expected a finite 3-vector of metres, got {self.origin_m!r}")
        object.__setattr__(self, "origin_m", tuple(float(v) for v in origin))

    def static_meshes(self) -> dict[str, trimesh.Trimesh]:
        """Floor, walls (and ceiling) as watertight boxes in the world frame."""
        sx, sy, h, t = self.size_x_m, self.size_y_m, self.height_m, self.wall_thickness_m
        o = np.asarray(self.origin_m)

        def box(lo, hi):
            lo, hi = np.asarray(lo, float), np.asarray(hi, float)
            return trimesh.creation.box(extents=hi - lo, transform=trimesh.transformations.translation_matrix(o + (lo + hi) / 2))

        meshes = {
            "floor": box((-t, -t, -t), (sx + t, sy + t, 0.0)),
            "wall_south": box((-t, -t, 0.0), (sx + t, 0.0, h)),  # y = 0
            "wall_north": box((-t, sy, 0.0), (sx + t, sy + t, h)),  # y = size_y
            "wall_west": box((-t, 0.0, 0.0), (0.0, sy, h)),  # x = 0
            "wall_east": box((sx, 0.0, 0.0), (sx + t, sy, h)),  # x = size_x
        }
        if self.has_ceiling:
            meshes["ceiling"] = box((-t, -t, h), (sx + t, sy + t, h + t))
        return meshes


@dataclass(frozen=True)
class Node:
    id: str
    layer: NodeLayer
    ref: Any  # the SceneGraph, ArticulatedObject, Part or FunctionalElement


@dataclass(frozen=True)
class Edge:
    child: str
    parent: str
    kind: Literal["part_of", "articulates"]


@dataclass
class SceneGraph:
    """A scene: objects placed in the world (``T_world_obj``), an optional room, provenance."""

    name: str
    objects: list[ArticulatedObject] = field(default_factory=list)
    room: Room | None = None
    source: dict[str, Any] = field(default_factory=dict)
    extras: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_name(self.name, "scene.name")
        names = [o.name for o in self.objects]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise SceneFormatError(f"scene[{self.name}]: duplicate object names {listed(dupes)}")

    def object(self, name: str) -> ArticulatedObject:
        return find_named(self.objects, name, f"scene {self.name!r}", "object")

    @property
    def is_prediction(self) -> bool:
        """True when any node carries scores (predictions add scores; ground truth has none)."""
        return any(node.ref.scores is not None for node in self.nodes() if node.layer != "scene")

    def nodes(self) -> list[Node]:
        out = [Node(self.name, "scene", self)]
        for obj in self.objects:
            out.append(Node(obj.name, "object", obj))
            for fie in obj.base_fies:
                out.append(Node(f"{obj.name}/{fie.name}", "fie", fie))
            for part in obj.parts:
                out.append(Node(f"{obj.name}/{part.name}", "part", part))
                for fie in part.fies:
                    out.append(Node(f"{obj.name}/{part.name}/{fie.name}", "fie", fie))
        return out

    def edges(self) -> list[Edge]:
        out: list[Edge] = []
        for obj in self.objects:
            out.append(Edge(obj.name, self.name, "part_of"))
            for fie in obj.base_fies:
                out.append(Edge(f"{obj.name}/{fie.name}", obj.name, "part_of"))
            for part in obj.parts:
                pid = f"{obj.name}/{part.name}"
                out.append(Edge(pid, obj.name, "part_of"))
                if part.joint.parent != BASE:
                    out.append(Edge(pid, f"{obj.name}/{part.joint.parent}", "articulates"))
                for fie in part.fies:
                    out.append(Edge(f"{pid}/{fie.name}", pid, "part_of"))
        return out

    def node(self, node_id: str) -> Node:
        for node in self.nodes():
            if node.id == node_id:
                return node
        raise KeyError(f"scene {self.name!r} has no node {node_id!r}")


def single_object_scene(obj: ArticulatedObject, name: str | None = None) -> SceneGraph:
    """Wrap one object as a scene (the on-disk format of a single object)."""
    return SceneGraph(name=name or obj.name, objects=[obj])


__all__ = ["Edge", "Node", "Room", "SceneGraph", "single_object_scene", "Part", "FunctionalElement"]
