"""Solid modelling on manifold3d with face provenance (which triangles came from which tool).

A ``Solid`` is a manifold3d ``Manifold`` plus a map from manifold original-mesh ids to string
tags. ``tagged(solid, tag)`` marks a solid as an original mesh (a fresh id); after any number of
unions, differences and rigid transforms, ``to_trimesh`` returns the triangles whose provenance
run carries that id, so a handle unioned onto a door, or the recess a tool cut into a panel, is
known exactly. Everything is in metres; transforms are (4, 4) homogeneous matrices.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import trimesh
from manifold3d import Manifold, OpType

from funart.errors import ConfigError, listed
from funart.geometry import rotation_between

DEFAULT_SEGMENTS = 32


@dataclass(frozen=True)
class Solid:
    """A closed solid and the tags of the original meshes it was built from.

    manifold: the manifold3d solid (metres, the frame of whoever built it).
    tags: original mesh id -> tag (e.g. the FIE name); untagged ids are plain material.
    """

    manifold: Manifold
    tags: Mapping[int, str] = field(default_factory=dict)

    def __add__(self, other: "Solid") -> "Solid":
        return Solid(self.manifold + other.manifold, {**self.tags, **other.tags})

    def __sub__(self, other: "Solid") -> "Solid":
        return Solid(self.manifold - other.manifold, {**self.tags, **other.tags})

    def __and__(self, other: "Solid") -> "Solid":
        return Solid(self.manifold ^ other.manifold, {**self.tags, **other.tags})

    def transform(self, T: np.ndarray) -> "Solid":
        """Apply a (4, 4) affine transform (provenance ids are kept)."""
        T = np.asarray(T, dtype=np.float64)
        return Solid(self.manifold.transform(T[:3, :4].tolist()), dict(self.tags))

    def translate(self, offset: Sequence[float]) -> "Solid":
        return Solid(self.manifold.translate(tuple(float(v) for v in offset)), dict(self.tags))

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) float64 axis-aligned bounds."""
        b = self.manifold.bounding_box()
        return np.array([b[:3], b[3:]], dtype=np.float64)

    @property
    def volume(self) -> float:
        return float(self.manifold.volume())

    @property
    def is_empty(self) -> bool:
        return bool(self.manifold.is_empty())

    def n_components(self) -> int:
        return len(self.manifold.decompose())


def tagged(solid: Solid, tag: str) -> Solid:
    """Make ``solid`` an original mesh with a fresh provenance id carrying ``tag``.

    Only plain (untagged) solids can be tagged: re-marking would erase the tags inside.
    """
    if solid.tags:
        raise ConfigError(f"tagged: solid already carries tags {listed(sorted(set(solid.tags.values())))}, cannot re-tag as {tag!r}")
    m = solid.manifold.as_original()
    return Solid(m, {int(m.original_id()): tag})


def union_all(solids: Iterable[Solid]) -> Solid:
    solids = list(solids)
    if not solids:
        raise ConfigError("union_all: no solids")
    if len(solids) == 1:
        return solids[0]
    tags: dict[int, str] = {}
    for s in solids:
        tags.update(s.tags)
    return Solid(Manifold.batch_boolean([s.manifold for s in solids], OpType.Add), tags)


def subtract_all(head: Solid, tools: Iterable[Solid]) -> Solid:
    tools = list(tools)
    if not tools:
        return head
    tags = dict(head.tags)
    for s in tools:
        tags.update(s.tags)
    return Solid(Manifold.batch_boolean([head.manifold, *(s.manifold for s in tools)], OpType.Subtract), tags)


# ------------------------------------------------------------------------------------------------
# primitives
# ------------------------------------------------------------------------------------------------
def box(lo: Sequence[float], hi: Sequence[float]) -> Solid:
    """Axis-aligned box [lo, hi] (metres)."""
    lo_a, hi_a = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    size = hi_a - lo_a
    if np.any(size <= 0):
        raise ConfigError(f"box: empty box lo={lo_a.tolist()} hi={hi_a.tolist()}")
    return Solid(Manifold.cube(tuple(size.tolist())).translate(tuple(lo_a.tolist())))


def cylinder(p0: Sequence[float], p1: Sequence[float], radius: float, segments: int = DEFAULT_SEGMENTS,
             radius_end: float | None = None) -> Solid:
    """Cylinder (or truncated cone to ``radius_end``) from point ``p0`` to ``p1``."""
    p0_a, p1_a = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
    d = p1_a - p0_a
    length = float(np.linalg.norm(d))
    if length <= 0 or radius <= 0:
        raise ConfigError(f"cylinder: need positive length and radius, got {length}, {radius}")
    r1 = radius if radius_end is None else radius_end
    m = Manifold.cylinder(length, float(radius), float(r1), int(segments))
    T = np.eye(4)
    T[:3, :3] = rotation_between(np.array([0.0, 0.0, 1.0]), d / length)
    T[:3, 3] = p0_a
    return Solid(m).transform(T)


def elliptic_cylinder(centre_xy: Sequence[float], rx: float, ry: float, z0: float, z1: float,
                      segments: int = 48) -> Solid:
    """Vertical cylinder with an elliptic cross-section (semi-axes rx, ry) from z0 to z1."""
    if rx <= 0 or ry <= 0 or z1 <= z0:
        raise ConfigError(f"elliptic_cylinder: bad size rx={rx} ry={ry} z=[{z0}, {z1}]")
    m = Manifold.cylinder(float(z1 - z0), 1.0, 1.0, int(segments)).scale((float(rx), float(ry), 1.0))
    return Solid(m.translate((float(centre_xy[0]), float(centre_xy[1]), float(z0))))


def sphere(centre: Sequence[float], radius: float, segments: int = DEFAULT_SEGMENTS) -> Solid:
    return Solid(Manifold.sphere(float(radius), int(segments)).translate(tuple(float(v) for v in centre)))


# ------------------------------------------------------------------------------------------------
# output
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class TaggedMesh:
    """A watertight triangle mesh and the tag of every face ("" for untagged material).

    mesh: trimesh.Trimesh (float64 vertices, m) in the builder's frame, faces in manifold order.
    face_tags: (F,) object array of str.
    """

    mesh: trimesh.Trimesh
    face_tags: np.ndarray

    def faces_of(self, tag: str) -> np.ndarray:
        """(M,) int64 indices of the faces carrying ``tag``."""
        return np.flatnonzero(self.face_tags == tag).astype(np.int64)


def to_trimesh(solid: Solid) -> TaggedMesh:
    """Convert to a trimesh (face order = manifold's) with a tag per face from provenance."""
    if solid.is_empty:
        raise ConfigError("to_trimesh: the solid is empty")
    gl = solid.manifold.to_mesh64()
    props = np.asarray(gl.vert_properties, dtype=np.float64)
    faces = np.asarray(gl.tri_verts, dtype=np.int64).reshape(-1, 3)
    merge_from = np.asarray(gl.merge_from_vert, dtype=np.int64)
    if merge_from.size:  # vertices split only for properties: weld them back
        remap = np.arange(len(props))
        remap[merge_from] = np.asarray(gl.merge_to_vert, dtype=np.int64)
        faces = remap[faces]
    run_index = np.asarray(gl.run_index, dtype=np.int64) // 3
    run_ids = np.asarray(gl.run_original_id, dtype=np.int64)
    face_tags = np.full(len(faces), "", dtype=object)
    for i, oid in enumerate(run_ids.tolist()):
        tag = solid.tags.get(int(oid))
        if tag:
            face_tags[run_index[i]:run_index[i + 1]] = tag
    mesh = trimesh.Trimesh(props[:, :3].copy(), faces, process=False)
    mesh.remove_unreferenced_vertices()
    return TaggedMesh(mesh, face_tags)


def manifold_from_trimesh(mesh: trimesh.Trimesh) -> Manifold:
    """A trimesh (closed, oriented) as a manifold3d solid, for exact intersection volumes."""
    from manifold3d import Mesh64

    m = Manifold(Mesh64(vert_properties=np.asarray(mesh.vertices, dtype=np.float64),
                        tri_verts=np.asarray(mesh.faces, dtype=np.uint32)))
    return m


def intersection_volume(a: trimesh.Trimesh, b: trimesh.Trimesh) -> float:
    """Volume (m^3) of the intersection of two closed meshes (exact, via manifold3d)."""
    return float((manifold_from_trimesh(a) ^ manifold_from_trimesh(b)).volume())
