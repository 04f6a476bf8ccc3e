"""Collision geometry: every body as convex pieces, deterministic and bounded by the body's size.

Every body of an object (its base and each part) gets a list of convex hulls in the object frame
at rest (the frame of ``Part.mesh``), which the exporters write as one OBJ and one collider per
hull (MuJoCo merges a multi-object OBJ into one hull). ``decompose_mesh`` never returns an empty
result for a mesh with area: when nothing else works the body still gets pieces that follow its
surface.

How a body mesh becomes pieces (``plan_pieces``; ``funart.export.meshprep``):

1. clean it: weld duplicate vertices (triangle soups), drop degenerate and back-to-back faces;
2. split it into connected components;
3. a component whose convex hull stays within ``convex_tol_m`` of its surface (a closed box, a
   flat panel, a knob) is that hull;
4. a closed (watertight) concave component that is mostly curved (less than
   ``box_aligned_min`` of its area faces along an axis) goes to CoACD, decimated to at most
   ``coacd_max_faces`` faces, with a search sized to it (``coacd_params``); CoACD's own
   manifold preprocessing stays off because the component is already closed (it rebuilds the
   surface as a signed-distance isosurface 0.55 cells outside it, inflating thin walls, and
   multiplies the face count: 988 -> 97 k faces on a microwave body);
5. every other concave component (open, or closed and mostly axis-aligned) becomes pieces that
   follow its surface (``funart.export.surface_pieces``: per facing direction, the grid cells
   its triangles touch merged into boxes, each piece the hull of the triangles clipped to its
   box; the inside of a closed one as whole cells; for a closed solid with every face along an
   axis, the exact boxes of its vertex grid). Exact for panels in any orientation: an open
   drawer stays open, a carcass stays hollow. Cells are ``box_pitch_m``, grown so that a
   component spans at most ``box_max_cells``, and coarsened until the body has about
   ``surface_pieces_per_m2`` pieces per m^2 (at most ``surface_max_pieces``, shared among its
   components by area, at least 8 each); a component still over its share when its cells are a
   quarter of it wide has its pieces merged down to it (``funart.export.piece_budget``).

CoACD's work is bounded by its input (a closed component of at most ``coacd_max_faces`` faces,
search parameters chosen from its size, one OpenMP thread, a fixed seed), not by a clock: the
same input gives the same hulls on a loaded or an idle machine. ``timeout_s`` is only a safety net; when it fires
(or CoACD crashes or returns nothing) that component falls back to surface pieces, the result is
marked ``fallback`` with the reason, and it is not cached. Planar hulls (Qhull fails on them in
MuJoCo) are thickened to ``min_thickness_m``.

``decompose_scene`` then trims what authored bodies overlap at rest (``funart.export.collision_trim``:
of two overlapping pieces of two bodies, the one losing less is cut out of the other), so an
export starts without interpenetration; predicted parts are left as they are.

Results are cached in ``cache_dir`` (``funart.export.collision_cache``). Parts without a mesh
but with an O-Voxel mask (predictions) are decomposed exactly into boxes of their cells when the
object's cells are given (``voxels=``, see ``funart.export.voxels``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh

from funart.errors import ConfigError, ExportError, listed, shown
from funart.export.coacd_runner import CoacdFailure, run_coacd_batch
from funart.export.collision_cache import cache_key, load_entry, store_entry
from funart.export.collision_trim import trim_rest_overlaps
from funart.export.hulls import clean_hull, clean_hulls, principal_extents  # noqa: F401 (public here too)
from funart.export.meshprep import aligned_fraction, clean_mesh, decimate, hull_gap_m, is_solid, split_components
from funart.export.piece_budget import merge_pieces
from funart.export.surface_pieces import solid_boxes, surface_pieces
from funart.export.voxels import ObjectVoxels, boxes_from_voxels, mesh_from_voxels
from funart.scene import BASE, ArticulatedObject, SceneGraph

log = logging.getLogger(__name__)

Method = Literal["convex", "coacd", "surface", "fallback", "voxel_boxes", "source", "none"]
"""How a body's hulls were made, the most telling kind first: ``fallback`` (CoACD failed on a
component, which became surface pieces), ``coacd`` (some component went through CoACD),
``surface`` (some component became pieces following its surface), ``convex`` (every component
is its own hull), ``voxel_boxes`` (a mask-only body: boxes of its O-Voxel cells), ``source`` (a
user's own collision geometry, unchanged: ``funart.twins``), ``none`` (no geometry: the export
is not ok)."""
PieceKind = Literal["hull", "coacd", "surface"]


SMALL_EXTENT = 10.0
"""A closed component at most this many CoACD thresholds across gets a lighter search."""

COARSEN_GAIN = 0.75
"""Cells are doubled again only while that leaves at most this share of the pieces (a grille's
many separate sheets stay many pieces at any cell size)."""

MIN_SURFACE_PIECES = 64
"""The fewest surface pieces a body's budget gives (with fewer, a small part's cells grow
across its holes: a ring's pieces fill its middle)."""


@dataclass(frozen=True)
class CollisionConfig:
    """Decomposition settings (lengths in metres, times in seconds); see the module docstring."""

    threshold: float = 0.008
    """CoACD concavity threshold in metres (CoACD's ``real_metric``)"""
    max_convex_hull: int = -1
    """CoACD's cap on hulls per component, -1 = none (a cap merges hulls across cavities)"""
    resolution: int = 2000
    mcts_nodes: int = 20
    mcts_iterations: int = 150
    mcts_max_depth: int = 3
    merge: bool = True
    max_hull_vertices: int = 64
    """CoACD decimates every hull to at most this many vertices (also MuJoCo's maxhullvert)"""
    seed: int = 0
    timeout_s: float = 600.0
    """safety net per CoACD component (wall clock); past it the component falls back"""
    min_thickness_m: float = 0.001
    """hulls thinner than this along their thinnest principal direction are thickened to it"""
    weld_m: float = 1e-5
    """vertices closer than about this are welded before the mesh is split into components"""
    convex_tol_m: float = 0.003
    """a component whose convex hull strays at most this far from its surface is that hull"""
    coacd_max_faces: int = 2000
    """closed curved components are decimated to at most this many faces for CoACD (0: never
    run CoACD, follow the surface)"""
    box_aligned_min: float = 0.5
    """closed components with at least this fraction of axis-aligned area follow their surface
    (exact for panels), not CoACD"""
    box_pitch_m: float = 0.005
    """cell size of surface pieces (grown so that a component spans at most box_max_cells)"""
    box_max_cells: int = 128
    surface_max_pieces: int = 512
    """surface pieces per body: ``surface_pieces_per_m2`` per m^2 of the surface they follow,
    ``MIN_SURFACE_PIECES`` to this many, shared among its components by area (at least 8
    each); a component's cells are doubled until it is within its share (or spans 4 cells; then
    its pieces are merged down to it, ``funart.export.piece_budget``)"""
    surface_pieces_per_m2: float = 512.0
    trim_rest_overlaps: bool = True
    """cut each authored part's pieces out of the bodies it overlaps at rest
    (``funart.export.collision_trim``; applied by ``decompose_scene``)"""
    rest_overlap_tol_m: float = 0.001
    """rest overlaps up to this deep are left (flat pieces thickened to min_thickness_m touch)"""

    def __post_init__(self) -> None:
        for name in ("threshold", "timeout_s", "min_thickness_m", "weld_m", "convex_tol_m", "box_pitch_m", "rest_overlap_tol_m"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
                raise ConfigError(f"CollisionConfig.{name}: expected a positive number, got {shown(value)}")
        if self.max_convex_hull != -1 and self.max_convex_hull < 1:
            raise ConfigError(f"CollisionConfig.max_convex_hull: expected -1 or >= 1, got {self.max_convex_hull!r}")
        if self.max_hull_vertices < 4:
            raise ConfigError(f"CollisionConfig.max_hull_vertices: expected >= 4, got {self.max_hull_vertices!r}")
        if self.coacd_max_faces != 0 and self.coacd_max_faces < 100:
            raise ConfigError(f"CollisionConfig.coacd_max_faces: expected 0 (no CoACD) or >= 100, got {self.coacd_max_faces!r}")
        if not 0.0 < self.box_aligned_min <= 1.0:
            raise ConfigError(f"CollisionConfig.box_aligned_min: expected a fraction in (0, 1], got {self.box_aligned_min!r}")
        if self.box_max_cells < 4:
            raise ConfigError(f"CollisionConfig.box_max_cells: expected >= 4, got {self.box_max_cells!r}")
        if self.surface_max_pieces < MIN_SURFACE_PIECES:
            raise ConfigError(f"CollisionConfig.surface_max_pieces: expected >= {MIN_SURFACE_PIECES}, got {self.surface_max_pieces!r}")
        if not self.surface_pieces_per_m2 > 0:
            raise ConfigError(f"CollisionConfig.surface_pieces_per_m2: expected a positive number, got {self.surface_pieces_per_m2!r}")

    def coacd_params(self, extent_m: float) -> dict:
        """Keyword arguments of ``coacd.run_coacd`` for a closed component ``extent_m`` across.

        The search is sized to the component: one at most ``SMALL_EXTENT`` thresholds across
        (a knob) needs few cuts, so it gets a quarter of the MCTS iterations and sample
        resolution (at least 30 and 500) and half the nodes (at least 10); larger components
        get the full search.
        """
        small = float(extent_m) <= SMALL_EXTENT * self.threshold
        return {
            "threshold": float(self.threshold),
            "max_convex_hull": int(self.max_convex_hull),
            "preprocess_mode": "off",
            "resolution": max(500, self.resolution // 4) if small else int(self.resolution),
            "mcts_nodes": max(10, self.mcts_nodes // 2) if small else int(self.mcts_nodes),
            "mcts_iterations": max(30, self.mcts_iterations // 4) if small else int(self.mcts_iterations),
            "mcts_max_depth": min(2, self.mcts_max_depth) if small else int(self.mcts_max_depth),
            "merge": bool(self.merge),
            "decimate": True,
            "max_ch_vertex": int(self.max_hull_vertices),
            "seed": int(self.seed),
            "real_metric": True,
        }

    def cache_fields(self) -> dict:
        """The fields that can change a cached result: all but the safety timeout (results where
        it fired are never cached) and the rest trimming (the cache holds each body's own
        decomposition; ``decompose_scene`` trims after reading it, so those fields change no
        entry)."""
        d = asdict(self)
        for name in ("timeout_s", "trim_rest_overlaps", "rest_overlap_tol_m"):
            d.pop(name)
        return d

    def box_pitch(self, extent_m: float) -> float:
        """Surface-box cell size (m) for a component whose largest extent is ``extent_m``."""
        return max(self.box_pitch_m, float(extent_m) / self.box_max_cells)



FAST_CONFIG = CollisionConfig(threshold=0.01, mcts_iterations=60, mcts_nodes=12, resolution=1000, timeout_s=120.0)
"""Faster CoACD settings for tests and previews (a coarser search on the curved components)."""


@dataclass(frozen=True)
class CollisionResult:
    """The convex collision pieces of one body.

    hulls: convex, watertight meshes in the same frame as the input (object frame at rest, m).
    method: how they were made (``Method``). pieces: number of hulls per kind ("hull" = a
    component's own hull, "coacd", "surface"). notes: how the body was made (cleaning, the choice
    per component), for the report. warnings: what went wrong or was repaired.
    seconds: wall time of the decomposition (of the original run when ``cached``).
    cached: read from the collision cache. coacd_failure: why CoACD gave no hulls for some
    component ("timeout", "crash", "empty"), None when it did not fail or did not run.
    rest_overlap_m: the authored rest overlap per partner body (``collision_trim``).
    """

    hulls: list[trimesh.Trimesh]
    method: Method
    warnings: list[str] = field(default_factory=list)
    seconds: float = 0.0
    cached: bool = False
    coacd_failure: str | None = None
    pieces: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    rest_overlap_m: dict[str, float] = field(default_factory=dict)
    """partner body -> how deep this body's authored pieces overlapped it at rest (m) before
    ``collision_trim`` cut the overlap away (empty when nothing overlapped)"""

    @property
    def volume(self) -> float:
        """Sum of hull volumes, m^3 (overlaps counted twice)."""
        return float(sum(h.volume for h in self.hulls))

    def summary(self) -> dict:
        """JSON-ready description (for reports and benchmarks)."""
        return {"method": self.method, "hulls": len(self.hulls), "pieces": dict(self.pieces), "seconds": round(self.seconds, 4),
                "cached": self.cached, "coacd_failure": self.coacd_failure, "notes": list(self.notes), "warnings": list(self.warnings)}


@dataclass
class SceneCollision:
    """Collision results of a scene: (object name, body) -> result, body = part name or "base"."""

    results: dict[tuple[str, str], CollisionResult] = field(default_factory=dict)
    voxel_meshes: dict[tuple[str, str], trimesh.Trimesh] = field(default_factory=dict)
    """surfaces of mask-only bodies built from their O-Voxel cells (visual meshes, inertia)"""

    def __getitem__(self, key: tuple[str, str]) -> CollisionResult:
        try:
            return self.results[key]
        except KeyError:
            raise KeyError(f"no collision result for {key!r}. Available: {listed(sorted(self.results))}") from None

    def __contains__(self, key: object) -> bool:
        return key in self.results

    def __iter__(self) -> Iterator[tuple[str, str]]:
        return iter(self.results)

    def __len__(self) -> int:
        return len(self.results)

    def items(self):
        return self.results.items()

    def body_mesh(self, obj: ArticulatedObject, body: str) -> trimesh.Trimesh | None:
        """The body's own mesh (object frame), else its voxel surface, else None."""
        mesh = obj.base_mesh if body == BASE else obj.part(body).mesh
        return mesh if mesh is not None else self.voxel_meshes.get((obj.name, body))

    def hulls(self, obj: str, body: str) -> list[trimesh.Trimesh]:
        """Hulls of one body, [] when the body has none or is unknown."""
        result = self.results.get((obj, body))
        return [] if result is None else result.hulls

    @property
    def warnings(self) -> list[str]:
        """Every warning, prefixed with its "obj/body"."""
        return [f"{o}/{b}: {w}" for (o, b), r in self.results.items() for w in r.warnings]

    @property
    def seconds(self) -> float:
        return float(sum(r.seconds for r in self.results.values()))

    @property
    def cache_hits(self) -> int:
        """Number of bodies whose result came from the collision cache (no CoACD run)."""
        return sum(r.cached for r in self.results.values())


    def missing(self) -> list[str]:
        """"obj/body" of every body without collision geometry (an export with any is not ok)."""
        return [f"{o}/{b}" for (o, b), r in self.results.items() if not r.hulls]


# ------------------------------------------------------------------------------------------------
# planning: which components become hulls, CoACD pieces or surface pieces
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Piece:
    """One connected component of a body and how it becomes convex pieces.

    mesh: the component (object frame; for CoACD, decimated when it had too many faces).
    hull: its convex hull when ``kind == "hull"``. why: the reason for ``kind``, for the report.
    """

    mesh: trimesh.Trimesh
    kind: PieceKind
    why: str
    hull: trimesh.Trimesh | None = None


def plan_piece(component: trimesh.Trimesh, config: CollisionConfig) -> Piece:
    """Choose how one component becomes convex pieces (module docstring, steps 3-5)."""
    hull, _ = clean_hull(component.vertices, config.min_thickness_m)
    if hull is None:
        return Piece(component, "surface", "degenerate")
    gap = hull_gap_m(component, hull, stop_above_m=config.convex_tol_m)
    if gap <= config.convex_tol_m:
        return Piece(component, "hull", "convex", hull)
    if not is_solid(component):
        return Piece(component, "surface", "open")
    aligned = aligned_fraction(component) >= config.box_aligned_min
    if aligned or config.coacd_max_faces == 0:
        return Piece(component, "surface", "closed, axis-aligned" if aligned else "closed, CoACD disabled")
    if len(component.faces) > config.coacd_max_faces:
        small = decimate(component, config.coacd_max_faces)
        if small is None:
            return Piece(component, "surface", f"closed, not decimable to {config.coacd_max_faces} faces")
        return Piece(small, "coacd", f"closed, curved, decimated from {len(component.faces)} faces")
    return Piece(component, "coacd", "closed, curved")


def plan_pieces(mesh: trimesh.Trimesh, config: CollisionConfig) -> tuple[list[Piece], list[str]]:
    """The pieces of a body mesh (module docstring, steps 1-5) and notes on the cleaning."""
    clean = clean_mesh(mesh, config.weld_m)
    return [plan_piece(c, config) for c in split_components(clean.mesh)], clean.notes()


def _surface_arrays(mesh: trimesh.Trimesh, config: CollisionConfig, max_pieces: int) -> list[np.ndarray]:
    """Point sets of the pieces of one component that follow its surface: for a closed solid
    whose faces all lie along the axes the exact boxes of its vertex-coordinate grid when they
    are few enough, else surface pieces (cells doubled until there are at most
    ``max_pieces``, starting where the slanted area would give about that many, one per cell;
    if even cells a quarter of the component wide give more, or doubling them left more than
    ``COARSEN_GAIN`` of the pieces, the pieces are merged, cheapest first, down to
    ``max_pieces``: ``funart.export.piece_budget``); a needle-thin piece is grown to
    ``min_thickness_m`` across."""
    extent = float(mesh.extents.max())
    solid = is_solid(mesh)
    aligned = aligned_fraction(mesh)
    if solid and aligned >= 1.0 - 1e-9:  # every face along an axis: exact boxes
        boxes = solid_boxes(mesh, config.weld_m)
        if boxes is not None and len(boxes) <= max_pieces:
            return boxes
    pitch = max(config.box_pitch(extent), float(np.sqrt((1.0 - aligned) * mesh.area / max_pieces)))
    previous = None
    while True:
        pieces = surface_pieces(mesh, pitch, solid=solid)
        if len(pieces) <= max_pieces or pitch * 4 > extent:
            break
        if previous is not None and len(pieces) > COARSEN_GAIN * previous:
            break  # its sheets, not its cells, make the pieces: coarser cells would not help
        previous = len(pieces)
        pitch *= 2.0
    if len(pieces) > max_pieces:  # too many sheets even at the coarsest cells (a small curved part)
        pieces = merge_pieces(pieces, max_pieces, config.min_thickness_m)
    out = []
    for pts in pieces:
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        thin = (hi - lo) < config.min_thickness_m
        if thin.sum() >= 2:  # a sliver of surface in a box corner: its thickened box
            grow = np.where(thin, (config.min_thickness_m - (hi - lo)) / 2.0, 0.0)
            pts = np.array(np.meshgrid(*zip(lo - grow, hi + grow), indexing="ij")).reshape(3, -1).T
        out.append(pts)
    return out


def _plan_summary(pieces: list[Piece]) -> str:
    counts: dict[str, int] = {}
    for p in pieces:
        label = "convex hull" if p.kind == "hull" else f"{p.kind} ({p.why})"
        counts[label] = counts.get(label, 0) + 1
    return f"{len(pieces)} component(s): " + ", ".join(f"{n} {label}" for label, n in counts.items())


def _method(pieces: dict[str, int], failure: str | None) -> Method:
    if failure is not None:
        return "fallback"
    for kind, method in (("coacd", "coacd"), ("surface", "surface"), ("hull", "convex")):
        if pieces.get(kind):
            return method  # type: ignore[return-value]
    return "none"


# ------------------------------------------------------------------------------------------------
# public API
# ------------------------------------------------------------------------------------------------
def decompose_mesh(mesh: trimesh.Trimesh, config: CollisionConfig = CollisionConfig(), cache_dir: Path | None = None) -> CollisionResult:
    """Convex decomposition of one body mesh (any frame; hulls come back in the same frame).

    Plans the components (``plan_pieces``), runs CoACD on the closed curved ones in one child
    process (``run_coacd_batch``), makes surface pieces of the rest and of any component CoACD failed on,
    repairs degenerate hulls (``clean_hull``) and caches a complete result under ``cache_dir``
    as ``<key>.npz`` (``funart.export.collision_cache``: never an empty result, never one with
    a CoACD failure). The result is never empty for a mesh with area.
    """
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ExportError(f"decompose_mesh: expected a non-empty trimesh.Trimesh, got {mesh!r}")
    if not np.all(np.isfinite(mesh.vertices)):
        raise ExportError("decompose_mesh: the mesh has non-finite vertices")
    path = None
    if cache_dir is not None:
        path = Path(cache_dir) / f"{cache_key(mesh, config.cache_fields())}.npz"
        entry = load_entry(path)
        if entry is not None:
            hulls, meta = entry
            log.debug("collision cache hit %s", path.name)
            return CollisionResult(hulls, meta["method"], list(meta.get("warnings", [])), float(meta.get("seconds", 0.0)), cached=True,
                                   pieces=dict(meta.get("pieces", {})), notes=list(meta.get("notes", [])))
    t0 = time.perf_counter()
    pieces, notes = plan_pieces(mesh, config)
    notes.append(_plan_summary(pieces))
    warnings: list[str] = []
    failure = None
    coacd_pieces = [p for p in pieces if p.kind == "coacd"]
    params = [config.coacd_params(float(p.mesh.extents.max())) for p in coacd_pieces]
    outcomes = run_coacd_batch([p.mesh for p in coacd_pieces], params, config.timeout_s) if coacd_pieces else []
    coacd_out = dict(zip(map(id, coacd_pieces), outcomes))
    arrays: dict[str, list[np.ndarray]] = {"hull": [], "coacd": [], "surface": []}
    area = {id(p): float(p.mesh.area) for p in pieces if p.kind != "hull"}
    total_area = sum(area.values()) or 1.0
    budget = int(np.clip(config.surface_pieces_per_m2 * total_area, MIN_SURFACE_PIECES, config.surface_max_pieces))
    for piece in pieces:
        if piece.kind == "hull":
            arrays["hull"].append(np.asarray(piece.hull.vertices))
            continue
        if piece.kind == "coacd":
            out = coacd_out[id(piece)]
            if not isinstance(out, CoacdFailure):
                arrays["coacd"].extend(out)
                continue
            failure = failure or out.reason
            warnings.append(f"{out} on a {len(piece.mesh.faces)}-face component; it fell back to surface pieces")
            log.warning("%s; the component falls back to surface pieces", out)
        share = max(8, int(budget * area[id(piece)] / total_area))
        arrays["surface"].extend(_surface_arrays(piece.mesh, config, share))
    hulls: list[trimesh.Trimesh] = []
    counts: dict[str, int] = {}
    for kind, pts in arrays.items():
        kept, fixes = clean_hulls(pts, config.min_thickness_m)
        warnings.extend(w for w in fixes if not w.startswith("thickened"))
        if sum(w.startswith("thickened") for w in fixes):
            notes.append(f"thickened {sum(w.startswith('thickened') for w in fixes)} flat {kind} piece(s) to {config.min_thickness_m:g} m")
        hulls.extend(kept)
        if kept:
            counts[kind] = len(kept)
    if not hulls:  # every piece was a needle or a point: the thickened bounding box is its shape
        lo, hi = mesh.bounds
        grow = np.maximum(config.min_thickness_m - (hi - lo), 0.0) / 2.0
        corners = np.array(np.meshgrid(*zip(lo - grow, hi + grow), indexing="ij")).reshape(3, -1).T
        box, _ = clean_hull(corners, config.min_thickness_m)
        if box is not None:
            hulls, counts = [box], {"surface": 1}
            warnings.append("every piece was degenerate; the body is its thickened bounding box")
    if not hulls:
        warnings.append("no usable collision hull: the body has no collision geometry")
    result = CollisionResult(hulls, _method(counts, failure), warnings, time.perf_counter() - t0, coacd_failure=failure,
                             pieces=counts, notes=notes)
    if path is not None and hulls and failure is None:
        store_entry(path, hulls, {"method": result.method, "warnings": warnings, "seconds": result.seconds, "pieces": counts, "notes": notes})
    return result


def decompose_voxels(voxels: ObjectVoxels, mask: np.ndarray, config: CollisionConfig = CollisionConfig(), where: str = "mask") -> CollisionResult:
    """Exact box decomposition of the O-Voxel cells ``mask`` ((M,) int) of an object."""
    t0 = time.perf_counter()
    centres = voxels.select(mask, where)
    if len(centres) == 0:
        return CollisionResult([], "none", [f"{where}: empty voxel mask, no collision geometry"], 0.0)
    hulls, warnings = clean_hulls([b.vertices for b in boxes_from_voxels(centres, voxels.voxel_size_m)], config.min_thickness_m)
    return CollisionResult(hulls, "voxel_boxes", warnings, time.perf_counter() - t0, pieces={"voxel_boxes": len(hulls)})


@dataclass(frozen=True)
class BodyJob:
    """One body to decompose: its mesh (object frame), or O-Voxel cell indices, or nothing."""

    obj: str
    body: str
    mesh: trimesh.Trimesh | None
    mask: np.ndarray | None = None


def body_jobs(obj: ArticulatedObject, voxels: ObjectVoxels | None = None) -> list[BodyJob]:
    """The bodies of ``obj`` (base first, then parts in order) with the geometry to decompose.

    A body without a mesh uses its O-Voxel mask when ``voxels`` is given: a part its
    ``grounding.mask`` (mask_domain "ovoxel"), the base every cell no part claims.
    """
    jobs = [BodyJob(obj.name, BASE, obj.base_mesh)]
    claimed: list[np.ndarray] = []
    for part in obj.parts:
        mask = None
        g = part.grounding
        if g is not None and g.mask is not None and g.mask_domain == "ovoxel":
            claimed.append(g.mask)
            mask = g.mask
        jobs.append(BodyJob(obj.name, part.name, part.mesh, mask if part.mesh is None else None))
    if obj.base_mesh is None and voxels is not None:
        rest = np.setdiff1d(np.arange(len(voxels.centres)), np.concatenate(claimed) if claimed else np.zeros(0, np.int64))
        jobs[0] = BodyJob(obj.name, BASE, None, rest)
    return jobs


def body_mesh(job: BodyJob, voxels: ObjectVoxels | None) -> trimesh.Trimesh | None:
    """The body's mesh, or a surface of its voxel cells, or None (object frame, m)."""
    if job.mesh is not None:
        return job.mesh
    if job.mask is not None and voxels is not None and len(job.mask):
        return mesh_from_voxels(voxels.select(job.mask, f"{job.obj}/{job.body}.mask"), voxels.voxel_size_m)
    return None


def decompose_scene(
    scene: SceneGraph,
    config: CollisionConfig = CollisionConfig(),
    cache_dir: Path | None = None,
    progress: bool = True,
    voxels: Mapping[str, ObjectVoxels] | None = None,
    on_body: Callable[[BodyJob, CollisionResult], None] | None = None,
) -> SceneCollision:
    """Decompose every body of every object of ``scene`` (object frame at rest), then (with
    ``config.trim_rest_overlaps``) cut each object's authored parts out of the bodies they
    overlap at rest (``funart.export.collision_trim``).

    voxels: object name -> its O-Voxel cells, used for bodies that have only a mask.
    progress: a progress bar over bodies (quiet when stderr is not a terminal).
    on_body: called after each body (for callers with their own progress display).
    """
    from funart.progress import progress_bar

    voxels = voxels or {}
    jobs = [job for obj in scene.objects for job in body_jobs(obj, voxels.get(obj.name))]
    out = SceneCollision()
    with progress_bar(len(jobs), "collision", enabled=progress) as advance:
        for job in jobs:
            where = f"{job.obj}/{job.body}"
            if job.mesh is not None:
                result = decompose_mesh(job.mesh, config, cache_dir)
            elif job.mask is not None and job.obj in voxels:
                result = decompose_voxels(voxels[job.obj], job.mask, config, f"{where}.grounding.mask")
            else:
                why = "an O-Voxel mask but no cells were given" if job.mask is not None else "no mesh and no O-Voxel mask"
                result = CollisionResult([], "none", [f"body has {why}: no collision geometry"], 0.0)
            if job.mesh is None:
                surface = body_mesh(job, voxels.get(job.obj))
                if surface is not None:
                    out.voxel_meshes[(job.obj, job.body)] = surface
            if result.warnings:
                log.info("%s: %s", where, "; ".join(result.warnings))
            out.results[(job.obj, job.body)] = result
            if on_body is not None:
                on_body(job, result)
            advance(where)
    if config.trim_rest_overlaps:
        for obj in scene.objects:
            own = {b: r for (o, b), r in out.results.items() if o == obj.name}
            trimmed = trim_rest_overlaps(obj, own, config.rest_overlap_tol_m, config.min_thickness_m)
            out.results.update({(obj.name, b): r for b, r in trimmed.items()})
    return out
