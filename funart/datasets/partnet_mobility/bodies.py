"""Rigid bodies of a PartNet-Mobility object: visual meshes placed in the URDF root frame at rest.

The URDF root ("base") and every link fixed to it form the base body; every revolute /
prismatic / continuous joint starts a body holding its link plus the links fixed to it. URDF
visuals are the geometry. Primitive visuals (the boxes SAPIEN added as ``handle_link`` on two
fridges) are not dataset geometry and are skipped; an OBJ file that a link repeats from one of
its ancestors (fridge 12249 copies its whole door into a ``handle`` link) is dropped from the
copy, which then falls back to its own collision meshes when those are distinct files. Both
cases become notes of the import report.

Each placed mesh is a ``Piece`` that remembers its result.json node (``node_of``): the node
whose ``objs`` list the OBJ stem (the deepest such node), else the node named by the visual
name ``<node name>-<node id>`` when that node's name agrees with the visual name. A visual name's
number alone is never trusted: redistributed copies number visuals on their own (a microwave
whose ``glass-5`` is not node 5, a fridge whose two handles share one visual name).
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from funart.datasets.partnet_mobility.annotations import PartTree
from funart.datasets.partnet_mobility.urdf import URDF_FILE, Geometry, Urdf
from funart.errors import InputError
from funart.scene import BASE

log = logging.getLogger(__name__)

_OBJ_SUFFIX_RE = re.compile(r"-(fixed|new|sharp|left|right|top|bottom|back|front)$")


@dataclass
class Piece:
    """One visual mesh placed in a body: its face range in the body mesh and its provenance."""

    link: str
    visual: str
    stem: str
    node_id: int | None
    start: int = 0
    stop: int = 0

    @property
    def faces(self) -> np.ndarray:
        return np.arange(self.start, self.stop)


@dataclass
class Body:
    """A rigid body: the base or one movable link plus the links fixed to it.

    Vertices are in the URDF root frame at rest (source units) until ``transform`` maps them.
    """

    key: str  # BASE or the movable link's name
    links: list[str]
    vertices: list[np.ndarray] = field(default_factory=list)
    faces: list[np.ndarray] = field(default_factory=list)
    pieces: list[Piece] = field(default_factory=list)
    n_vertices: int = 0
    n_faces: int = 0

    def add(self, vertices: np.ndarray, faces: np.ndarray, piece: Piece) -> None:
        """Append a mesh (vertices (V, 3) in this body's frame, faces (F, 3))."""
        piece.start, piece.stop = self.n_faces, self.n_faces + len(faces)
        self.vertices.append(np.asarray(vertices, dtype=np.float64))
        self.faces.append(np.asarray(faces, dtype=np.int64) + self.n_vertices)
        self.pieces.append(piece)
        self.n_vertices += len(vertices)
        self.n_faces += len(faces)

    def add_mesh(self, mesh: trimesh.Trimesh, T: np.ndarray, piece: Piece) -> None:
        """Append ``mesh`` placed by the affine ``T`` (4, 4)."""
        v = np.asarray(mesh.vertices, dtype=np.float64) @ T[:3, :3].T + T[:3, 3]
        f = np.asarray(mesh.faces, dtype=np.int64)
        if np.linalg.det(T[:3, :3]) < 0:  # a mirroring mesh scale flips the winding
            f = f[:, ::-1]
        self.add(v, f, piece)

    def absorb(self, other: "Body") -> list[Piece]:
        """Append every piece of ``other`` (same frame); returns its pieces as placed here."""
        v, f = other.arrays()
        offset = self.n_faces
        self.vertices.append(v)
        self.faces.append(f + self.n_vertices)
        self.n_vertices += len(v)
        self.n_faces += len(f)
        placed = [Piece(p.link, p.visual, p.stem, p.node_id, offset + p.start, offset + p.stop) for p in other.pieces]
        self.pieces.extend(placed)
        self.links.extend(other.links)
        return placed

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.faces:
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
        return np.concatenate(self.vertices), np.concatenate(self.faces)

    def transform(self, fn) -> None:
        """Map every vertex block through ``fn`` ((V, 3) -> (V, 3))."""
        self.vertices = [fn(v) if len(v) else v for v in self.vertices]


def load_obj(path: Path, cache: dict[Path, trimesh.Trimesh | None]) -> trimesh.Trimesh | None:
    """One OBJ (cached per import); None (with a warning) when it has no triangles."""
    if path in cache:
        return cache[path]
    if not path.is_file():
        raise InputError(f"{path}: missing (referenced by {URDF_FILE})")
    try:
        mesh = trimesh.load(path, file_type=path.suffix.lstrip(".").lower() or None, force="mesh", process=False, skip_materials=True)
    except Exception as exc:  # trimesh raises many types on corrupt files
        raise InputError(f"{path}: cannot read mesh: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        log.warning("%s: no triangles, skipped", path)
        mesh = None
    elif not np.all(np.isfinite(mesh.vertices)):
        raise InputError(f"{path}: mesh has non-finite vertex coordinates")
    cache[path] = mesh
    return mesh


def link_geometry(urdf: Urdf, notes: list[str]) -> dict[str, list[Geometry]]:
    """The mesh geometry each link contributes (see the module docstring for the rules)."""
    visual_files = {g.filename for link in urdf.links.values() for g in link.visuals if g.filename}
    out: dict[str, list[Geometry]] = {}
    for name in urdf.order:
        link = urdf.links[name]
        prims = [g for g in link.visuals if g.filename is None]
        if prims:
            notes.append(f"link {name}: skipped primitive visual(s) {[g.primitive for g in prims]} (not dataset geometry)")
        ancestor_files = {g.filename for a in urdf.ancestors(name) for g in urdf.links[a].visuals if g.filename}
        meshes = [g for g in link.visuals if g.filename and g.filename not in ancestor_files]
        dropped = [g.filename for g in link.visuals if g.filename and g.filename in ancestor_files]
        if dropped:
            notes.append(f"link {name}: dropped visual(s) {dropped} repeated from an ancestor link")
            if not meshes:
                fallback = [g for g in link.collisions if g.filename and g.filename not in visual_files]
                if fallback:
                    notes.append(f"link {name}: used its collision mesh(es) {[g.filename for g in fallback]} instead")
                    meshes = fallback
        out[name] = meshes
    return out


def node_of(geom: Geometry, stem: str, tree: PartTree, stem_to_node: dict[str, int]) -> int | None:
    """The result.json node of one visual (see the module docstring), or None."""
    for candidate in (stem, _OBJ_SUFFIX_RE.sub("", stem)):
        if candidate in stem_to_node:
            return stem_to_node[candidate]
    head, sep, tail = geom.name.rpartition("-")
    if sep and tail.isdigit():
        node = tree.get(int(tail))
        if node is not None and node.name == head:
            return node.id
    return None


def assemble_bodies(folder: Path, urdf: Urdf, tree: PartTree, notes: list[str]) -> dict[str, Body]:
    """Every rigid body of the URDF with its placed pieces (URDF root frame, source units)."""
    T_rest = urdf.rest_transforms()
    stem_to_node = tree.stem_index()
    geometry = link_geometry(urdf, notes)
    bodies: dict[str, Body] = {BASE: Body(BASE, [])}
    for name in urdf.order:
        key = urdf.body_key(name)
        bodies.setdefault(key, Body(key, []))
    cache: dict[Path, trimesh.Trimesh | None] = {}
    for name in urdf.order:
        body = bodies[urdf.body_key(name)]
        body.links.append(name)
        for geom in geometry[name]:
            path = (folder / geom.filename).resolve() if geom.filename else None
            if path is not None and Path(folder).resolve() not in path.parents:
                raise InputError(f"{folder}: link {name}: mesh {geom.filename} is outside the object folder; a URDF names only files inside it")
            mesh = load_obj(path, cache) if path else None
            if mesh is None:
                continue
            T = T_rest[name] @ geom.T_link_geom @ np.diag([*geom.scale, 1.0])
            stem = Path(geom.filename).stem  # type: ignore[arg-type]
            body.add_mesh(mesh, T, Piece(name, geom.name, stem, node_of(geom, stem, tree, stem_to_node)))
    return bodies


__all__ = ["Body", "Piece", "assemble_bodies", "link_geometry", "load_obj", "node_of"]
