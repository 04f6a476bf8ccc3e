"""Vectorised joint sweeps on O-Voxel cell geometry (mask-only predicted parts).

A predicted part that carries only a mask over its object's O-Voxel cells is a set of cubes of
side h on the object's lattice. Exported, those cubes become hundreds to thousands of MuJoCo
boxes; sweeping them in MuJoCo costs seconds per joint. Here the same geometry is swept with
array operations: at each joint value the moving cells' centres are moved by the joint and
looked up in an occupancy grid of everything that does not move (at most ``max_points`` moving
cells, a fixed random sample of larger parts).

Contact rule (the seam model): cells of different bodies are disjoint and touch at rest, so
contact at rest is expected and never counts. A moving cell *overlaps* a static cell when its
centre lies within ``overlap`` cells (L-infinity) of the static cell's centre, i.e. it has moved
at least ``1 - overlap`` of a cell into it; sliding along a neighbour (drawer runners, a door
edge past its frame) keeps the centres a cell apart and never overlaps. A sample *collides* when
at least ``max(min_cells, min_fraction * M)`` of the M moving cells overlap: predicted masks are
ragged by a cell or two along the seam, and a few stray cells of the parent in the part's path
are mask noise, not an obstacle. Cells within the hinge zone of a revolute axis are left out
(the hinge line touches its parent), and so is the seam: cells of other bodies inside the
part's rest box that touch it (interface cells labelled either body). Penetration of a colliding sample is the depth reached by
that many cells (at most one cell, ``h``).

Observed vs unobserved space: O-Voxels only hold surfaces that were seen. With an ``unknown``
grid (cells of space a scan never observed, ``CellObject.unknown``; ``unobserved_grid`` builds it
from the map's TSDF), a moving cell that enters
unobserved space is counted separately (``JointSweep.notes["unknown_fraction"]``): the check
cannot say that space is free, nor that it is blocked; and a gap between a part and its parent
made of unobserved cells does not make the part ``detached`` (``CellObject.unknown_near``).

Partners: the part's parent body ("parent"), the object's other bodies ("sibling"), the cells
of other objects ("object"), the room box of the scene graph ("room", analytic: outside the
interior by more than ``overlap`` cells).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from funart.errors import SimCheckError, listed
from funart.geometry import point_line_distance
from funart.scene import BASE, ArticulatedObject, SceneGraph
from funart.sim_check.sweep import Contact, SweepConfig, _Sample

_PARENT, _SIBLING, _OBJECT, _ROOM = 0, 1, 2, 3
_CLASS_NAMES = ("parent", "sibling", "object", "room")
_EMPTY = _Sample(np.inf, np.inf, 0.0, False, -1, -1)


@dataclass(frozen=True)
class CellConfig:
    """Contact rule of cell sweeps (module docstring); lengths in cells or m."""

    overlap: float = 0.5
    """a moving cell overlaps a static one when its centre is within this many cells (L-inf)"""
    min_cells: int = 3
    """a sample collides when at least max(min_cells, min_fraction * moving cells) overlap"""
    min_fraction: float = 0.02
    step_cells: float = 0.75
    """largest travel of the farthest moving cell per sample, in cells (< 1: no tunnelling)"""
    max_step_m: float = 0.02
    batch_points: int = 400_000
    """moving points evaluated per array operation"""
    max_points: int = 4000
    """moving cells swept per joint at most (a fixed random sample of larger parts)"""
    seam: bool = True
    """leave the seam out of the obstacles: other bodies' cells inside the part's rest box that
    touch it, and moving siblings' cells touching it within one cell of that box
    (``CellProbe._clear_seam``)"""
    hinge_zone_cells: float = 2.0
    """cells nearer than this many cells to a revolute axis are no obstacle probe (at least the
    sweep's ``hinge_zone_m``; at most ``hinge_zone_rel`` of the reach): a cell lattice puts the
    hinge line anywhere within a cell of where it is, so the part's hinge-side column swings
    into its frame's cells on the first degrees"""

    def __post_init__(self) -> None:
        if not 0.0 < self.overlap <= 0.5:
            raise SimCheckError(f"CellConfig.overlap: expected a fraction of a cell in (0, 0.5], got {self.overlap!r}")
        if not 0.0 < self.step_cells < 1.0:
            raise SimCheckError(f"CellConfig.step_cells: expected (0, 1) cells so that no cell is skipped, got {self.step_cells!r}")
        if self.min_cells < 1 or not 0.0 <= self.min_fraction < 1.0 or self.max_step_m <= 0 or self.batch_points < 1 or self.max_points < 1:
            raise SimCheckError("CellConfig: need min_cells >= 1, 0 <= min_fraction < 1, max_step_m > 0, batch_points >= 1, max_points >= 1")


class CellObject:
    """One object's cells on its lattice (object frame, m) with the body that owns each.

    centres: (N, 3) float64 cell centres; h: cell size; bodies: body name ("base" or a part) ->
    (K,) int indices into centres (a cell claimed by two predicted parts belongs to both);
    grid: (X, Y, Z) int32 code of the body owning each lattice cell (-1 empty), codes index
    ``body_names``; unknown: optional (X, Y, Z) bool grid of space never observed.
    """

    def __init__(self, obj: ArticulatedObject, centres: np.ndarray, h: float, bodies: Mapping[str, np.ndarray],
                 unknown: np.ndarray | None = None, unknown_origin: np.ndarray | None = None):
        self.obj, self.name, self.h = obj, obj.name, float(h)
        self.centres = np.asarray(centres, dtype=np.float64)
        if len(self.centres) == 0:
            raise SimCheckError(f"{obj.name}: no O-Voxel cells to sweep")
        self.origin = self.centres.min(0)
        ijk_f = (self.centres - self.origin) / self.h
        ijk = np.rint(ijk_f).astype(np.int64)
        if np.abs(ijk_f - ijk).max() > 0.05:
            raise SimCheckError(f"{obj.name}: the O-Voxel cells are not on a lattice aligned with the object frame (cell size {self.h:.4g} m)")
        self.ijk = ijk
        self.shape = tuple(int(s) for s in ijk.max(0) + 1)
        self.body_names = [BASE] + [p.name for p in obj.parts]
        self.code = {n: i for i, n in enumerate(self.body_names)}
        self.bodies = {b: np.asarray(idx, dtype=np.int64) for b, idx in bodies.items()}
        unknown_names = set(self.bodies) - set(self.code)
        if unknown_names:
            raise SimCheckError(f"{obj.name}: cells given for unknown bodies {listed(sorted(unknown_names))}; bodies: {listed(self.body_names)}")
        self.grid = self.owner_grid(())
        self.unknown = unknown
        self.unknown_origin = self.origin if unknown_origin is None else np.asarray(unknown_origin, dtype=np.float64)

    @classmethod
    def from_voxels(cls, obj: ArticulatedObject, voxels, unknown: np.ndarray | None = None) -> "CellObject":
        """The cells of ``voxels`` (``funart.export.voxels.ObjectVoxels``) split into the object's
        bodies as export does: each part its O-Voxel mask (``grounding``, domain "ovoxel"), the
        base every cell no part claims. A mesh attached to such a body for pictures
        (``funart.pipeline.verification.attach_meshes``) is the surface of the same cells."""
        bodies: dict[str, np.ndarray] = {}
        for part in obj.parts:
            g = part.grounding
            if g is None or g.mask is None or g.mask_domain != "ovoxel":
                if part.mesh is not None:
                    raise SimCheckError(f"{obj.name}/{part.name}: has a mesh and no O-Voxel mask; cell sweeps need mask bodies (use the MuJoCo sweep)")
                continue
            if len(g.mask):
                voxels.select(g.mask, f"{obj.name}/{part.name}.mask")  # index check with a named error
                bodies[part.name] = np.asarray(g.mask, dtype=np.int64)
        claimed = np.concatenate(list(bodies.values())) if bodies else np.zeros(0, np.int64)
        rest = np.setdiff1d(np.arange(len(voxels.centres)), claimed)
        if len(rest):
            bodies[BASE] = rest
        return cls(obj, voxels.centres, voxels.voxel_size_m, bodies, unknown)

    def owner_grid(self, exclude: tuple[str, ...]) -> np.ndarray:
        """(X, Y, Z) int32 owner codes of every body not in ``exclude`` (-1 empty)."""
        grid = np.full(self.shape, -1, dtype=np.int32)
        flat = grid.reshape(-1)
        for body, idx in self.bodies.items():
            if body in exclude:
                continue
            i = self.ijk[idx]
            flat[np.ravel_multi_index((i[:, 0], i[:, 1], i[:, 2]), self.shape)] = self.code[body]
        return grid

    def subtree(self, part: str) -> tuple[str, ...]:
        """``part`` and every part below it."""
        out, stack = [], [part]
        while stack:
            p = stack.pop()
            out.append(p)
            stack.extend(q.name for q in self.obj.parts if q.joint.parent == p)
        return tuple(out)

    def points(self, bodies) -> np.ndarray:
        """(K, 3) centres of the cells of the given bodies (object frame, rest)."""
        idx = [self.bodies[b] for b in bodies if b in self.bodies]
        return self.centres[np.unique(np.concatenate(idx))] if idx else np.zeros((0, 3))

    def lookup(self, points: np.ndarray, grid: np.ndarray, overlap: float) -> tuple[np.ndarray, np.ndarray]:
        """(codes (P,) int32, -1 where no overlap; depth (P,) float m) of object-frame points."""
        dtype = points.dtype if points.dtype in (np.float32, np.float64) else np.float64
        f = (points - self.origin.astype(dtype)) * dtype.type(1.0 / self.h)  # float32 points stay float32 (sweeps)
        r = np.rint(f)
        d = np.abs(f - r)
        frac = np.maximum(np.maximum(d[:, 0], d[:, 1]), d[:, 2])  # column by column: reductions over a length-3 axis are slow
        ijk = r.astype(np.int64)
        i, j, k = ijk[:, 0], ijk[:, 1], ijk[:, 2]
        X, Y, Z = self.shape
        inside = (frac <= overlap) & (i >= 0) & (i < X) & (j >= 0) & (j < Y) & (k >= 0) & (k < Z)
        codes = np.full(len(points), -1, dtype=np.int32)
        if inside.any():
            codes[inside] = grid.reshape(-1)[(i[inside] * Y + j[inside]) * Z + k[inside]]
        return codes, self.h * (1.0 - frac)

    def in_unknown(self, points: np.ndarray) -> np.ndarray:
        """(P,) bool: points in space the capture never observed (False without an unknown grid)."""
        if self.unknown is None:
            return np.zeros(len(points), dtype=bool)
        ijk = np.rint((points - self.unknown_origin) / self.h).astype(np.int64)
        inside = np.all((ijk >= 0) & (ijk < np.asarray(self.unknown.shape)), axis=-1)
        out = np.zeros(len(points), dtype=bool)
        i = ijk[inside]
        out[inside] = self.unknown[i[:, 0], i[:, 1], i[:, 2]]
        return out

    def framed_fraction(self, part: str, normal: np.ndarray) -> float | None:
        """Share of the part's front outline that other bodies' material lies beside, in the
        part's own plane: the cells next to its exposed front cells (no cell in front of them
        along the lattice axis nearest ``normal``), across its outline, that hold another body's
        cell. A front set into its parent (a door in its frame, a drawer among its neighbours)
        is framed; a mask whose outline is the object's silhouette (a whole top or side face)
        is not. None when the part has no exposed front cell with an outline, and on a scan
        (an ``unknown`` grid): a fused surface misses material beside many real fronts (the
        frame seen edge-on, holes along the seam), so there the share is no evidence."""
        if self.unknown is not None:
            return None
        own_ijk = self.ijk[self.bodies[part]]
        own = np.zeros(self.shape, dtype=bool)
        own[tuple(own_ijk.T)] = True
        other = (self.grid >= 0) & ~own
        axis = int(np.argmax(np.abs(normal)))
        step = np.eye(3, dtype=np.int64)
        front = own_ijk[~self._at(own_ijk + int(np.sign(normal[axis])) * step[axis], self.grid >= 0)]
        framed = outline = 0
        for b in {0, 1, 2} - {axis}:
            for sign in (-1, 1):
                q = front + sign * step[b]
                out = ~self._at(q, own)
                outline += int(out.sum())
                framed += int((out & self._at(q, other)).sum())
        return framed / outline if outline else None

    def _at(self, ijk: np.ndarray, grid: np.ndarray) -> np.ndarray:
        """(P,) bool: ``grid`` at lattice indices ``ijk`` (False outside the lattice)."""
        inside = np.all((ijk >= 0) & (ijk < np.asarray(self.shape)), axis=1)
        out = np.zeros(len(ijk), dtype=bool)
        out[inside] = grid[tuple(ijk[inside].T)]
        return out

    def unknown_near(self, points: np.ndarray, margin_m: float) -> np.ndarray:
        """(U, 3) centres of the unobserved cells within ``margin_m`` of the box of ``points``
        (object frame; none without an unknown grid)."""
        if self.unknown is None or len(points) == 0:
            return np.zeros((0, 3))
        shape = np.asarray(self.unknown.shape)
        lo = np.clip(np.floor((points.min(0) - margin_m - self.unknown_origin) / self.h), 0, shape).astype(np.int64)
        hi = np.clip(np.ceil((points.max(0) + margin_m - self.unknown_origin) / self.h) + 1, 0, shape).astype(np.int64)
        sub = self.unknown[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
        return self.unknown_origin + (np.argwhere(sub) + lo) * self.h


def unobserved_grid(obj: ArticulatedObject, voxels, observed: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """(X, Y, Z) bool on the lattice of ``voxels`` (``ObjectVoxels``, object frame; the lattice
    of ``CellObject.from_voxels``: the box of its cells, origin at their lowest centre): True
    where the capture never observed the space and no cell is. ``observed``: world points (P, 3)
    -> (P,) bool, e.g. ``lambda p: tsdf.sample(p)[1]`` of the map the object came from.

    Only the object's own box is judged: inside it, space the TSDF holds no observation of is
    what no camera saw (a cabinet's interior behind its closed doors); outside it the map keeps
    no free-space record (blocks exist only near surfaces) although the cameras looked through
    it, so it is not called unobserved."""
    centres = np.asarray(voxels.centres, dtype=np.float64)
    h = float(voxels.voxel_size_m)
    origin = centres.min(0)
    ijk = np.rint((centres - origin) / h).astype(np.int64)
    shape = tuple(int(x) for x in ijk.max(0) + 1)
    grid = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), axis=-1).reshape(-1, 3)
    T = obj.T_world_obj
    world = (grid * h + origin) @ T[:3, :3].T + T[:3, 3]
    seen = np.asarray(observed(world), dtype=bool).reshape(shape)
    occupied = np.zeros(shape, dtype=bool)
    occupied[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = True
    return ~seen & ~occupied


class CellWorld:
    """The cell objects of a scene (object name -> CellObject) and its room, for cell sweeps."""

    def __init__(self, scene: SceneGraph, objects: Mapping[str, CellObject], config: CellConfig = CellConfig()):
        self.scene, self.objects, self.config = scene, dict(objects), config
        self.room = scene.room
        self._boxes = {n: _world_box(o) for n, o in self.objects.items()}

    @classmethod
    def build(cls, scene: SceneGraph, voxels: Mapping, config: CellConfig = CellConfig(), unknown: Mapping | None = None) -> "CellWorld":
        """Cell objects of every object of ``scene`` from its ``ObjectVoxels`` (``voxels[name]``)."""
        missing = [o.name for o in scene.objects if o.name not in voxels]
        if missing:
            raise SimCheckError(f"cell sweeps need the O-Voxel cells of every object; missing for {listed(missing)}")
        unknown = unknown or {}
        return cls(scene, {o.name: CellObject.from_voxels(o, voxels[o.name], unknown.get(o.name)) for o in scene.objects}, config)

    def probe(self, obj: str, part: str, sweep: SweepConfig = SweepConfig(), joint=None) -> "CellProbe":
        """A probe of ``obj/part`` moving by ``joint`` (default the part's own joint)."""
        if obj not in self.objects:
            raise SimCheckError(f"no cells for object {obj!r}. Available: {listed(sorted(self.objects))}")
        return CellProbe(self, self.objects[obj], part, sweep, joint)


def _world_box(co: CellObject) -> np.ndarray:
    lo, hi = co.origin - co.h, co.origin + (np.asarray(co.shape) + 1) * co.h
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    w = corners @ co.obj.T_world_obj[:3, :3].T + co.obj.T_world_obj[:3, 3]
    return np.stack([w.min(0), w.max(0)])


class CellProbe:
    """Evaluates one part's joint on cell geometry at joint values q (scene units: the scene
    graph's own joint; everything else at rest). Same interface as ``sweep.JointProbe``."""

    def __init__(self, world: CellWorld, co: CellObject, part: str, sweep: SweepConfig, joint=None):
        self.world, self.co, self.config, self.cells = world, co, sweep, world.config
        self.obj, self.part = co.name, part
        p = co.obj.part(part)
        joint = p.joint if joint is None else joint
        if joint.type == "fixed":
            raise SimCheckError(f"{co.name}/{part}: a fixed joint has nothing to sweep")
        self.joint = joint
        self.kind = "slide" if joint.type == "prismatic" else "hinge"
        self.start_value = 0.0
        moving = co.subtree(part)
        self.moving_points = co.points(moving)
        if len(self.moving_points) == 0:
            raise SimCheckError(f"{co.name}/{part}: the part has no O-Voxel cells (nothing to sweep)")
        self.static = co.owner_grid(moving)
        # cells claimed by the part and by another body at rest (overlapping predicted masks)
        codes, _ = co.lookup(self.moving_points, self.static, 0.01)
        self.rest_overlap = {co.body_names[c]: int(n) for c, n in zip(*np.unique(codes[codes >= 0], return_counts=True))}
        if self.rest_overlap:  # shared cells are what the part is made of: not an obstacle
            self.static = self.static.copy()
            f = np.rint((self.moving_points - co.origin) / co.h).astype(np.int64)
            self.static[f[:, 0], f[:, 1], f[:, 2]] = -1
        self.seam_cells = self._clear_seam() if world.config.seam else 0
        parent = joint.parent
        self.partner_class = np.array([_PARENT if b == parent else _SIBLING for b in co.body_names], dtype=np.int64)
        self.axis = joint.axis_array / np.linalg.norm(joint.axis_array)
        self.anchor = joint.origin_array
        keep = np.ones(len(self.moving_points), dtype=bool)
        if self.kind == "hinge" and sweep.hinge_zone_m > 0 and sweep.hinge_zone_rel > 0:
            r = point_line_distance(self.moving_points, self.anchor, self.axis)
            keep = r > min(max(sweep.hinge_zone_m, self.cells.hinge_zone_cells * co.h), sweep.hinge_zone_rel * self.reach())
        self.points = self.moving_points[keep]
        if len(self.points) > self.cells.max_points:  # a fixed sample: the overlap fraction, not the count, decides
            pick = np.random.default_rng(0).choice(len(self.points), self.cells.max_points, replace=False)
            self.points = self.points[np.sort(pick)]
        self._rel32 = None
        self.needed = max(self.cells.min_cells, int(math.ceil(self.cells.min_fraction * max(len(self.points), 1))))
        T_world_obj = co.obj.T_world_obj
        self._others = []  # (CellObject, T_other_obj) of objects whose box can meet this part's sweep
        for name, other in world.objects.items():
            if name != co.name:
                self._others.append((other, np.linalg.inv(other.obj.T_world_obj) @ T_world_obj))
        self._labels = [f"{co.name}__{b}" for b in co.body_names]
        self._classes = list(self.partner_class)
        self._offsets = {}
        for other, _ in self._others:
            self._offsets[other.name] = len(self._labels)
            self._labels += [f"{other.name}__{b}" for b in other.body_names]
            self._classes += [_OBJECT] * len(other.body_names)
        self._room_code = len(self._labels)
        self._labels.append("room")
        self._classes.append(_ROOM)

    def _clear_seam(self) -> int:
        """Drop the seam from the obstacles: cells of other bodies inside the moving part's rest
        box that touch its cells (26-neighbours), and cells of other moving parts touching it
        within one cell of that box. Along the interface a cell holds surface of both bodies
        and is labelled one of them at random (a door's top row given to the panel above it);
        two neighbouring doors' edges share a lattice column, one door's cell standing a cell
        in front of the other's edge. Such cells are in the part's own path from the first
        step. The parent's cells outside the part's box (the frame around a door, the carcass
        behind a drawer) stay obstacles."""
        from scipy import ndimage

        co = self.co
        ijk = np.rint((self.moving_points - co.origin) / co.h).astype(np.int64)
        lo, hi = np.maximum(ijk.min(0) - 1, 0), np.minimum(ijk.max(0) + 2, np.asarray(co.shape))
        box = tuple(slice(int(a), int(b)) for a, b in zip(lo, hi))
        own = np.zeros(tuple(int(x) for x in hi - lo), dtype=bool)
        own[tuple((ijk - lo).T)] = True
        inner = np.zeros_like(own)
        inner[tuple(slice(int(a), int(b)) for a, b in zip(ijk.min(0) - lo, ijk.max(0) + 1 - lo))] = True
        touching = ndimage.binary_dilation(own, structure=np.ones((3, 3, 3), dtype=bool)) & ~own
        sub = self.static[box]
        siblings = [co.code[p.name] for p in co.obj.parts if p.name != self.joint.parent and p.joint.type != "fixed" and p.name in co.code]
        seam = touching & (sub >= 0) & (inner | np.isin(sub, siblings))
        if not seam.any():
            return 0
        self.static = self.static.copy()
        self.static[box][seam] = -1
        return int(seam.sum())

    # -- the JointProbe interface ------------------------------------------------------------
    def reach(self) -> float:
        """Largest distance (m) of the moving cells from the axis (1.0 for slides)."""
        if self.kind == "slide":
            return 1.0
        return float(max(point_line_distance(self.moving_points, self.anchor, self.axis).max() + 0.5 * self.co.h, 1e-6))

    def step(self) -> float:
        step_m = float(np.clip(self.cells.step_cells * self.co.h, self.config.min_step_m, self.cells.max_step_m))
        step_m = min(step_m, self.cells.step_cells * self.co.h)
        if self.kind == "slide":
            return step_m
        return min(step_m / self.reach(), self.config.max_step_rad)

    def evaluate(self, value: float) -> _Sample:
        return self.evaluate_many(np.array([value]))[0]

    def evaluate_many(self, values: np.ndarray) -> list[_Sample]:
        """Samples at every joint value (array operations in batches of ``batch_points``)."""
        values = np.asarray(values, dtype=np.float64)
        out: list[_Sample] = []
        per = max(1, self.cells.batch_points // max(len(self.points), 1))
        for s in range(0, len(values), per):
            out.extend(self._batch(values[s : s + per]))
        return out

    def contact(self, value: float, s: _Sample) -> Contact:
        return Contact(float(value), self._labels[s.partner], _CLASS_NAMES[self._classes[s.partner]], float(s.penetration), f"{self.obj}__{self.part}__cells")

    def partner_info(self, s: _Sample) -> tuple[str, str]:
        return self._labels[s.partner], _CLASS_NAMES[self._classes[s.partner]]

    def restore(self) -> None:
        pass

    def penetrations(self) -> tuple:
        """No per-pair records on cells (``JointSweep.partner`` names the body hit at each sample)."""
        return ()

    # -- evaluation ----------------------------------------------------------------------------
    def moved(self, values: np.ndarray, points: np.ndarray | None = None) -> np.ndarray:
        """(S, P, 3) object-frame points at each joint value."""
        pts = self.points if points is None else points
        values = np.asarray(values, dtype=np.float64)
        if self.kind == "slide":
            return pts[None] + values[:, None, None] * self.axis
        R = _rotations(self.axis, values)  # (S, 3, 3)
        rel = pts - self.anchor
        return np.einsum("sij,pj->spi", R, rel) + self.anchor

    def _moved32(self, values: np.ndarray) -> np.ndarray:
        """``moved`` of the swept points in float32 (cm-scale objects: well below a micrometre off)."""
        if self._rel32 is None:
            self._rel32 = (self.points - self.anchor).astype(np.float32)
        values = np.asarray(values, dtype=np.float64)
        if self.kind == "slide":
            return (self._rel32 + self.anchor.astype(np.float32))[None] + (values[:, None, None] * self.axis).astype(np.float32)
        R = _rotations(self.axis, values).astype(np.float32)
        return np.einsum("sij,pj->spi", R, self._rel32) + self.anchor.astype(np.float32)

    def _batch(self, values: np.ndarray) -> list[_Sample]:
        S, P = len(values), len(self.points)
        pts = self._moved32(values).reshape(-1, 3)
        overlap = self.cells.overlap
        codes, depth = self.co.lookup(pts, self.static, overlap)
        partner = np.where(codes >= 0, codes, -1).astype(np.int64)
        for other, T in self._others:
            local = pts @ T[:3, :3].T + T[:3, 3]
            c, d = other.lookup(local, other.grid, overlap)
            hit = (c >= 0) & (partner < 0)
            partner[hit] = c[hit] + self._offsets[other.name]
            depth = np.where(hit, d, depth)
        if self.world.room is not None:
            room = self.world.room
            T = self.co.obj.T_world_obj
            w = pts @ T[:3, :3].T + T[:3, 3]
            lo = np.asarray(room.origin_m)
            hi = lo + np.array([room.size_x_m, room.size_y_m, room.height_m if room.has_ceiling else np.inf])
            tol = (0.5 - overlap) * self.co.h  # a cell centre this far past a wall overlaps it by half a cell
            out = np.maximum(lo - w, w - hi).max(-1)
            hit = (out > tol) & (partner < 0)
            partner[hit] = self._room_code
            depth = np.where(hit, np.minimum(out + 0.5 * self.co.h, self.co.h), depth)
        unknown = self.co.in_unknown(pts)
        partner = partner.reshape(S, P)
        depth = np.where(partner >= 0, depth.reshape(S, P), 0.0)
        unknown = unknown.reshape(S, P)
        samples = []
        k = min(self.needed, P) - 1
        for s in range(S):
            hit = partner[s] >= 0
            n = int(hit.sum())
            if n == 0:
                samples.append(_EMPTY if not unknown[s].any() else _Sample(np.inf, np.inf, 0.0, False, -1, -1, float(unknown[s].mean())))
                continue
            d = depth[s][hit]
            pen = float(np.partition(d, len(d) - 1 - min(k, len(d) - 1))[len(d) - 1 - min(k, len(d) - 1)]) if n >= self.needed else float(d.max())
            collided = n >= self.needed
            # the partner most hit names the contact
            codes_s, counts = np.unique(partner[s][hit], return_counts=True)
            who = int(codes_s[np.argmax(counts)])
            pen_reported = pen if collided else 0.0
            samples.append(_Sample(-pen_reported, np.inf, pen_reported, collided, who, -1, float(unknown[s].mean()), n))
        return samples


def _rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(S, 3, 3) rotations about the unit ``axis`` by each angle (Rodrigues)."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3)[None] + s * K[None] + (1.0 - c) * (K @ K)[None]
