"""Collision geometry: CoACD convex decomposition per body, run in a subprocess, cached on disk.

Every body of an object (its base and each part) gets a list of convex hulls in the object frame
at rest (the frame of ``Part.mesh``), which the exporters write as one OBJ and one collider per
hull (MuJoCo merges a multi-object OBJ into one hull).

Tuned for furniture (``../shared/reference/export-and-simulation.md``): CoACD with
``real_metric`` (the concavity threshold is in metres), threshold 8 mm, no hull-count cap (a cap
fills drawer cavities), a fixed seed and at most 64 vertices per hull. CoACD runs in a child
process with a timeout (self-intersecting meshes can segfault or take a minute); when it times
out, crashes or returns nothing the body falls back to convex hulls of nearly convex connected
components and greedy voxel boxes for the rest, with a warning. Planar or needle hulls (Qhull
fails on them in MuJoCo) are thickened to ``min_thickness_m`` or dropped, with a warning.

Results are cached in ``cache_dir`` (see ``cache_key`` and ``decompose_mesh``): the key is a
SHA-256 of the mesh (vertices at float32 precision, so a ``save_scene``/``load_scene`` round trip
through PLY keeps it), the config without ``timeout_s`` and the CoACD version. A CoACD timeout
is cached too, with the timeout it was hit at: a request with a timeout no larger reuses it, a
larger one retries CoACD.

Parts without a mesh but with an O-Voxel mask (predictions) are decomposed exactly into boxes of
their cells when the object's cells are given (``voxels=``, see ``funart.export.voxels``).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh

from funart.errors import ConfigError, ExportError
from funart.export.voxels import ObjectVoxels, boxes_from_voxels, mesh_from_voxels
from funart.fsio import atomic_write_bytes, npz_bytes
from funart.scene import BASE, ArticulatedObject, SceneGraph

log = logging.getLogger(__name__)

CACHE_FORMAT = 1
"""Part of every cache key; bumping it orphans every existing entry, so it stays 1."""
ENTRY_FORMAT = 2
"""Format of an entry's ``meta``: 1 (no ``format`` field) = method/warnings/seconds only, written
before timeouts were cached (never a timeout); 2 adds ``coacd_failure`` and ``coacd_timeout_s``."""
Method = Literal["coacd", "fallback_hull", "fallback_voxel", "voxel_boxes", "source", "none"]
"""How a body's pieces were made; "source": a user's own collision geometry, unchanged (funart.twins)."""
# The worker command, a module-level hook so tests can point it at a crashing process.
WORKER_COMMAND: tuple[str, ...] = (sys.executable, "-m", "funart.export._coacd_worker")


@dataclass(frozen=True)
class CollisionConfig:
    """CoACD and post-processing settings (lengths in metres, times in seconds)."""

    threshold: float = 0.008
    """concavity threshold; metres when ``real_metric`` (CoACD's own default 0.05 is normalised)"""
    real_metric: bool = True
    """interpret ``threshold`` as an error in metres (input must be metric)"""
    max_convex_hull: int = -1
    """cap on hulls per body, -1 = none (a cap of 8 fills a cabinet's cavity)"""
    preprocess: Literal["auto", "on", "off"] = "auto"
    """manifold remeshing: auto = off for watertight volumes (keeps detail), on otherwise
    ("off" on a self-intersecting soup can segfault CoACD)"""
    preprocess_resolution: int = 50
    resolution: int = 2000
    mcts_nodes: int = 20
    mcts_iterations: int = 150
    mcts_max_depth: int = 3
    merge: bool = True
    max_hull_vertices: int = 64
    """CoACD decimates every hull to at most this many vertices (also MuJoCo's maxhullvert)"""
    seed: int = 0
    timeout_s: float = 120.0
    """wall-clock limit of one CoACD run; past it the body falls back"""
    min_thickness_m: float = 0.001
    """hulls thinner than this along their thinnest principal direction are thickened to it"""
    fallback_voxel_m: float = 0.01
    """cell size of the voxel-box fallback (grown so a body spans at most 96 cells per axis)"""
    fallback_convexity: float = 0.85
    """a component whose volume / hull volume reaches this is taken as its convex hull"""

    def __post_init__(self) -> None:
        for name in ("threshold", "timeout_s", "min_thickness_m", "fallback_voxel_m"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
                raise ConfigError(f"CollisionConfig.{name}: expected a positive number, got {value!r}")
        if self.max_convex_hull != -1 and self.max_convex_hull < 1:
            raise ConfigError(f"CollisionConfig.max_convex_hull: expected -1 or >= 1, got {self.max_convex_hull!r}")
        if self.max_hull_vertices < 4:
            raise ConfigError(f"CollisionConfig.max_hull_vertices: expected >= 4, got {self.max_hull_vertices!r}")
        if self.preprocess not in ("auto", "on", "off"):
            raise ConfigError(f"CollisionConfig.preprocess: expected auto/on/off, got {self.preprocess!r}")
        if not 0.0 < self.fallback_convexity <= 1.0:
            raise ConfigError(f"CollisionConfig.fallback_convexity: expected a value in (0, 1], got {self.fallback_convexity!r}")

    def coacd_params(self, mesh: trimesh.Trimesh) -> dict:
        """Keyword arguments of ``coacd.run_coacd`` for ``mesh``."""
        pre = self.preprocess
        if pre == "auto":
            pre = "off" if (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0) else "on"
        return {
            "threshold": float(self.threshold),
            "max_convex_hull": int(self.max_convex_hull),
            "preprocess_mode": pre,
            "preprocess_resolution": int(self.preprocess_resolution),
            "resolution": int(self.resolution),
            "mcts_nodes": int(self.mcts_nodes),
            "mcts_iterations": int(self.mcts_iterations),
            "mcts_max_depth": int(self.mcts_max_depth),
            "merge": bool(self.merge),
            "decimate": True,
            "max_ch_vertex": int(self.max_hull_vertices),
            "seed": int(self.seed),
            "real_metric": bool(self.real_metric),
        }

    def cache_fields(self) -> dict:
        """The fields that change the result (not the timeout)."""
        d = asdict(self)
        d.pop("timeout_s")
        return d


FAST_CONFIG = CollisionConfig(threshold=0.01, mcts_iterations=60, mcts_nodes=12, resolution=1000, timeout_s=60.0)
"""Faster settings for tests and previews: a coarser search, still no hull cap (a cap fills cavities)."""


@dataclass(frozen=True)
class CollisionResult:
    """The convex collision pieces of one body.

    hulls: convex, watertight meshes in the same frame as the input (object frame at rest, m).
    method: how they were made. warnings: what went wrong or was repaired, for the report.
    seconds: wall time of the decomposition (of the original run when ``cached``).
    cached: read from the collision cache (CoACD did not run).
    coacd_failure: why CoACD gave no hulls ("timeout", "crash", "empty"), None when it succeeded
    or was not used (voxel boxes) or the result comes from a cache entry that predates the field.
    coacd_timeout_s: the timeout (s) CoACD was hit at when ``coacd_failure == "timeout"``.
    """

    hulls: list[trimesh.Trimesh]
    method: Method
    warnings: list[str] = field(default_factory=list)
    seconds: float = 0.0
    cached: bool = False
    coacd_failure: str | None = None
    coacd_timeout_s: float | None = None

    @property
    def volume(self) -> float:
        """Sum of hull volumes, m^3 (overlaps counted twice)."""
        return float(sum(h.volume for h in self.hulls))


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
            raise KeyError(f"no collision result for {key!r}. Available: {sorted(self.results)}") from None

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


# ------------------------------------------------------------------------------------------------
# hull clean-up
# ------------------------------------------------------------------------------------------------
def principal_extents(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extents (3,) of (N, 3) points along their principal directions (rows of (3, 3)), ascending."""
    p = np.asarray(points, dtype=np.float64)
    c = p - p.mean(0)
    _, _, vt = np.linalg.svd(c, full_matrices=True)
    proj = c @ vt.T
    ext = proj.max(0) - proj.min(0)
    order = np.argsort(ext)
    return ext[order], vt[order]


def clean_hull(points: np.ndarray, min_thickness_m: float) -> tuple[trimesh.Trimesh | None, str | None]:
    """Convex hull of (N, 3) points, thickened when planar; None when it is a needle or a point.

    Returns (hull or None, warning or None). A hull thinner than ``min_thickness_m`` along its
    thinnest principal direction is grown symmetrically to that thickness (Qhull and MuJoCo fail
    on planar hulls); one with two extents below it cannot be repaired and is dropped.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    points = points[np.all(np.isfinite(points), axis=1)]
    if len(points) < 3:
        return None, f"dropped a hull with {len(points)} points"
    ext, dirs = principal_extents(points)
    if ext[1] < min_thickness_m:
        return None, f"dropped a degenerate hull (extents {np.round(ext, 6).tolist()} m)"
    warning = None
    if ext[0] < min_thickness_m:
        delta = 0.5 * (min_thickness_m - ext[0]) * dirs[0]
        points = np.concatenate([points + delta, points - delta])
        warning = f"thickened a planar hull from {ext[0]:.2e} m to {min_thickness_m:g} m"
    hull, error = None, "no volume"
    for options in ("QbB Pp Qt", "QbB Pp QJ"):  # trimesh's default, then joggled input
        try:
            candidate = trimesh.convex.convex_hull(points, qhull_options=options)
        except Exception as exc:  # Qhull errors come as several types
            error = f"{type(exc).__name__}: {exc}"
            continue
        if len(candidate.faces) >= 4 and candidate.is_watertight and candidate.volume > 0:
            hull = candidate
            break
    if hull is None:
        return None, f"dropped a hull Qhull could not close ({error})"
    return hull, warning


def clean_hulls(pieces: list[np.ndarray], min_thickness_m: float) -> tuple[list[trimesh.Trimesh], list[str]]:
    """``clean_hull`` over vertex arrays; returns the kept hulls and the warnings."""
    hulls, warnings = [], []
    for points in pieces:
        hull, warning = clean_hull(points, min_thickness_m)
        if warning:
            warnings.append(warning)
        if hull is not None:
            hulls.append(hull)
    return hulls, warnings


# ------------------------------------------------------------------------------------------------
# CoACD in a subprocess
# ------------------------------------------------------------------------------------------------
class CoacdFailure(Exception):
    """CoACD timed out, crashed or returned nothing; ``reason`` is timeout / crash / empty."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"CoACD {reason}: {detail}")
        self.reason = reason


def run_coacd_subprocess(mesh: trimesh.Trimesh, params: dict, timeout_s: float) -> list[np.ndarray]:
    """Run CoACD on ``mesh`` in a child process; returns one (V_i, 3) vertex array per hull.

    Raises CoacdFailure on timeout, a non-zero exit (e.g. -11 = segfault) or an empty result.
    """
    with tempfile.TemporaryDirectory(prefix="funart_coacd_") as tmp:
        src, dst = Path(tmp) / "in.npz", Path(tmp) / "out.npz"
        np.savez(
            src,
            vertices=np.asarray(mesh.vertices, dtype=np.float64),
            faces=np.asarray(mesh.faces, dtype=np.int32),
            params=np.array(json.dumps(params)),
        )
        env = dict(os.environ, OMP_NUM_THREADS=os.environ.get("OMP_NUM_THREADS", "1"))
        try:
            proc = subprocess.run([*WORKER_COMMAND, str(src), str(dst)], capture_output=True, timeout=timeout_s, env=env)
        except subprocess.TimeoutExpired:
            raise CoacdFailure("timeout", f"no result within {timeout_s:g} s") from None
        if proc.returncode != 0:
            tail = proc.stderr.decode(errors="replace").strip().splitlines()[-1:] or [""]
            raise CoacdFailure("crash", f"worker exited with code {proc.returncode} {tail[0][:200]}".strip())
        if not dst.is_file():
            raise CoacdFailure("crash", "worker wrote no result")
        with np.load(dst, allow_pickle=False) as out:
            vertices, counts = out["vertices"], out["vertex_counts"]
    if len(counts) == 0:
        raise CoacdFailure("empty", "no hulls returned")
    return np.split(vertices, np.cumsum(counts)[:-1])


# ------------------------------------------------------------------------------------------------
# fallback
# ------------------------------------------------------------------------------------------------
def fallback_pieces(mesh: trimesh.Trimesh, config: CollisionConfig) -> tuple[list[np.ndarray], Method]:
    """Convex pieces without CoACD: hulls of nearly convex components, voxel boxes for the rest.

    A connected component that is a watertight volume with volume / hull volume >=
    ``fallback_convexity`` becomes its convex hull; any other becomes greedy boxes of its filled
    voxelisation (cell ``fallback_voxel_m``, grown so at most 96 cells per axis). Returns the
    pieces' vertices and "fallback_hull" or "fallback_voxel".
    """
    pieces: list[np.ndarray] = []
    method: Method = "fallback_hull"
    for comp in mesh.split(only_watertight=False):
        if len(comp.faces) < 4:
            continue
        hull = comp.convex_hull
        if comp.is_watertight and comp.is_winding_consistent and hull.volume > 0 and comp.volume / hull.volume >= config.fallback_convexity:
            pieces.append(np.asarray(hull.vertices))
            continue
        pitch = max(config.fallback_voxel_m, float(comp.extents.max()) / 96.0)
        vox = comp.voxelized(pitch).fill()
        centres = vox.points
        if len(centres) == 0:
            pieces.append(np.asarray(hull.vertices))
            continue
        method = "fallback_voxel"
        pieces.extend(np.asarray(b.vertices) for b in boxes_from_voxels(centres, pitch))
    return pieces, method


# ------------------------------------------------------------------------------------------------
# cache
# ------------------------------------------------------------------------------------------------
def _coacd_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("coacd")
    except PackageNotFoundError:
        return "unknown"


def key_vertices(mesh: trimesh.Trimesh) -> np.ndarray:
    """(V, 3) float64 vertices rounded to float32 precision, in the mesh's order (the key's view).

    Scene folders store meshes as binary PLY with float32 coordinates (``funart.scene.io``), so
    ``load_scene`` returns every vertex rounded to the nearest float32 (up to ~3e-8 m off at 0.5 m)
    while faces and vertex order come back unchanged (``process=False``). Hashing the rounded
    values keeps the key of a mesh across that round trip; meshes that differ by more than
    float32 resolution (~1e-7 relative) still get different keys. Values already exact in
    float32 (manifold3d booleans, anything read from PLY) are unchanged, so their keys are the
    ones the float64 key of earlier versions gave and old cache entries stay reachable.
    """
    return np.asarray(mesh.vertices, dtype=np.float64).astype(np.float32).astype(np.float64)


def cache_key(mesh: trimesh.Trimesh, config: CollisionConfig) -> str:
    """SHA-256 hex of (cache format, CoACD version, config fields but ``timeout_s``, mesh).

    The mesh enters as ``key_vertices`` (float32 precision, stable across save/load) and the
    faces as int64, both in the mesh's order. ``timeout_s`` is left out on purpose: a successful
    decomposition does not depend on it, and a cached timeout records the timeout it was hit at
    (``decompose_mesh`` compares it with the request's).
    """
    h = hashlib.sha256()
    h.update(json.dumps({"format": CACHE_FORMAT, "coacd": _coacd_version(), "config": config.cache_fields()}, sort_keys=True).encode())
    h.update(np.ascontiguousarray(key_vertices(mesh)).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def _cache_load(path: Path) -> CollisionResult | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"].reshape(-1)[0]))
            vertices, faces = data["vertices"], data["faces"]
            vcounts, fcounts = data["vertex_counts"], data["face_counts"]
    except Exception as exc:  # a corrupt or foreign file is a cache miss, never an error
        log.warning("ignoring unreadable collision cache entry %s (%s)", path, exc)
        return None
    hulls = []
    for v, f in zip(np.split(vertices, np.cumsum(vcounts)[:-1]), np.split(faces, np.cumsum(fcounts)[:-1])):
        hulls.append(trimesh.Trimesh(v, f, process=False))
    failure = meta.get("coacd_failure")  # absent in format-1 entries, which are never timeouts
    timeout = meta.get("coacd_timeout_s")
    if failure == "timeout" and not (isinstance(timeout, (int, float)) and timeout > 0):
        log.warning("ignoring collision cache entry %s: a timeout without a valid coacd_timeout_s (%r)", path, timeout)
        return None
    return CollisionResult(
        hulls, meta["method"], list(meta["warnings"]), float(meta["seconds"]), cached=True,
        coacd_failure=failure, coacd_timeout_s=float(timeout) if failure == "timeout" else None,
    )


def _cache_store(path: Path, result: CollisionResult) -> None:
    hulls = result.hulls
    arrays = {
        "vertices": np.concatenate([h.vertices for h in hulls]) if hulls else np.zeros((0, 3)),
        "faces": np.concatenate([h.faces for h in hulls]) if hulls else np.zeros((0, 3), np.int64),
        "vertex_counts": np.array([len(h.vertices) for h in hulls], dtype=np.int64),
        "face_counts": np.array([len(h.faces) for h in hulls], dtype=np.int64),
        "meta": np.array(json.dumps({
            "format": ENTRY_FORMAT,
            "method": result.method,
            "warnings": result.warnings,
            "seconds": result.seconds,
            "coacd_failure": result.coacd_failure,
            "coacd_timeout_s": result.coacd_timeout_s,
        })),
    }
    atomic_write_bytes(path, npz_bytes(arrays))


# ------------------------------------------------------------------------------------------------
# public API
# ------------------------------------------------------------------------------------------------
def _cached_result(path: Path, config: CollisionConfig) -> CollisionResult | None:
    """The usable cache entry at ``path`` for a request with ``config.timeout_s``, else None.

    A success (or a crash / empty result) is used whatever the timeout; a timeout only when the
    request's ``timeout_s`` is no larger than the one it was hit at (more time may succeed).
    """
    if not path.is_file():
        return None
    hit = _cache_load(path)
    if hit is None:
        return None
    if hit.coacd_failure != "timeout":
        log.debug("collision cache hit %s", path.name)
        return hit
    recorded = hit.coacd_timeout_s
    if config.timeout_s > recorded:
        log.info("collision cache %s: CoACD timed out at %g s before; retrying with timeout_s=%g s", path.name, recorded, config.timeout_s)
        return None
    note = f"reused the cached CoACD timeout at {recorded:g} s (timeout_s={config.timeout_s:g} s is not larger, CoACD not rerun)"
    log.warning("collision cache %s: %s", path.name, note)
    return replace(hit, warnings=[*hit.warnings, note])


def decompose_mesh(mesh: trimesh.Trimesh, config: CollisionConfig = CollisionConfig(), cache_dir: Path | None = None) -> CollisionResult:
    """Convex decomposition of one body mesh (any frame; hulls come back in the same frame).

    Runs CoACD in a subprocess (``config.timeout_s``), falls back on failure (``fallback_pieces``),
    repairs degenerate hulls (``clean_hull``) and caches the result under ``cache_dir`` as
    ``<cache_key>.npz``. Cache rules:

    - the key leaves out ``timeout_s``: a success is reused whatever the requested timeout (it
      does not depend on it), and so is a crash or an empty result;
    - a timeout is cached as its fallback pieces plus the timeout it was hit at
      (``coacd_timeout_s``). A request with ``timeout_s`` <= that reuses it at once (same hulls,
      same warnings, plus one saying it came from the cache; ``cached`` True); a request with a
      larger ``timeout_s`` reruns CoACD, and its outcome (a success, or a timeout at the larger
      value) replaces the entry;
    - the mesh enters the key at float32 precision (``key_vertices``), so a mesh read back by
      ``load_scene`` hits the entry of the mesh that was saved.
    """
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ExportError(f"decompose_mesh: expected a non-empty trimesh.Trimesh, got {mesh!r}")
    if not np.all(np.isfinite(mesh.vertices)):
        raise ExportError("decompose_mesh: the mesh has non-finite vertices")
    path = None
    if cache_dir is not None:
        path = Path(cache_dir) / f"{cache_key(mesh, config)}.npz"
        hit = _cached_result(path, config)
        if hit is not None:
            return hit
    t0 = time.perf_counter()
    warnings: list[str] = []
    failure, timed_out_at = None, None
    if not mesh.is_watertight:
        warnings.append("mesh is not watertight; CoACD remeshes it (preprocess on)")
    try:
        pieces = run_coacd_subprocess(mesh, config.coacd_params(mesh), config.timeout_s)
        method: Method = "coacd"
    except CoacdFailure as exc:
        log.warning("%s; using the fallback decomposition", exc)
        warnings.append(f"{exc}; used the fallback decomposition")
        failure = exc.reason
        timed_out_at = float(config.timeout_s) if exc.reason == "timeout" else None
        pieces, method = fallback_pieces(mesh, config)
    hulls, fixes = clean_hulls(pieces, config.min_thickness_m)
    warnings.extend(fixes)
    if not hulls:
        warnings.append("no usable collision hull: the body has no collision geometry")
    result = CollisionResult(hulls, method if hulls else "none", warnings, time.perf_counter() - t0,
                             coacd_failure=failure, coacd_timeout_s=timed_out_at)
    if path is not None:
        _cache_store(path, result)
    return result


def decompose_voxels(voxels: ObjectVoxels, mask: np.ndarray, config: CollisionConfig = CollisionConfig(), where: str = "mask") -> CollisionResult:
    """Exact box decomposition of the O-Voxel cells ``mask`` ((M,) int) of an object."""
    t0 = time.perf_counter()
    centres = voxels.select(mask, where)
    if len(centres) == 0:
        return CollisionResult([], "none", [f"{where}: empty voxel mask, no collision geometry"], 0.0)
    hulls, warnings = clean_hulls([b.vertices for b in boxes_from_voxels(centres, voxels.voxel_size_m)], config.min_thickness_m)
    return CollisionResult(hulls, "voxel_boxes", warnings, time.perf_counter() - t0)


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
    """Decompose every body of every object of ``scene`` (object frame at rest).

    voxels: object name -> its O-Voxel cells, used for bodies that have only a mask.
    progress: a progress bar over bodies (quiet when stderr is not a terminal).
    on_body: called after each body (for callers with their own progress display).
    """
    from funart.progress import progress_bar

    voxels = voxels or {}
    jobs = [job for obj in scene.objects for job in body_jobs(obj, voxels.get(obj.name))]
    out = SceneCollision()
    with progress_bar(len(jobs), "CoACD", enabled=progress) as advance:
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
    return out
