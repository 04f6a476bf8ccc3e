"""The O-Voxel geometry format (TRELLIS.2 "flexible dual grid"), compatible with its data toolkit.

An :class:`OVoxel` is a sparse set of N active cells of an R^3 grid over the canonical cube
[-0.5, 0.5]^3 (``funart.geometry.Canonicalization`` maps the metric frame into it):

- ``coords (N, 3) int32`` cell indices in [0, R).
- ``vertices (N, 3) float32`` in [0, 1]: the dual vertex as a local offset inside its cell;
  canonical position = (coords + vertices) / R - 0.5.
- ``flags (N, 3) bool``: flag a is set when the surface crosses the grid edge parallel to axis a
  that touches the cell's MAX corner in the two other axes (the edge from corner
  coords + e_b + e_c to coords + e_a + e_b + e_c, shared with the cells at +e_b, +e_c, +e_b+e_c).
  These are TRELLIS.2's ``intersected`` flags (its C++ sets flag a on the cell (g_b-1, g_c-1, .)
  of a hit on the a-line at lattice point (g_b, g_c)).
- ``outward_positive (N, 3) bool`` or None: FunArt's addition (not part of TRELLIS.2's O-Voxel,
  ignored by the SC-VAE). Where flag a is set, True when the surface's outward side at that edge
  faces +a (the edge runs inside -> outside along +a). Our converters know the sign (TSDF sign,
  mesh normals) and fill it in; :func:`funart.ovoxel.to_mesh.ovoxel_to_mesh` uses it to orient faces.

Row order (canonical, deterministic): rows sorted lexicographically by (x, y, z), no duplicates.
Constructing an :class:`OVoxel` checks this; :meth:`OVoxel.from_unsorted` sorts for you.

Quantisation: TRELLIS.2's data toolkit stores ``uint8(clamp(v, 0, 1) * 255)`` (truncation) and its
dataset reads ``v = q / 255``; flags as one uint8 ``x + 2 y + 4 z``. In memory and by default on
disk we keep float32 vertices (lossless); :meth:`OVoxel.quantized` and ``write_ovoxel(...,
quantize=True)`` give the toolkit's uint8 values exactly.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass

import numpy as np

from funart.errors import InputError, listed
from funart.fsio import read_npz, write_npz
from funart.geometry import Canonicalization, grid_to_canonical
from funart.ovoxel.grid import encode

log = logging.getLogger(__name__)

FORMAT_VERSION = 1
TRELLIS_MARGIN = 0.99999  # TRELLIS.2 scale = 0.99999 / largest bbox side

# Resolution presets: the paper's 512 and cheaper grids for CPU runs.
RESOLUTION_PRESETS: dict[str, int] = {"cpu64": 64, "cpu128": 128, "cpu256": 256, "paper": 512}


def quantize_vertices(vertices: np.ndarray) -> np.ndarray:
    """(N, 3) float local offsets -> (N, 3) uint8, ``uint8(clamp(v, 0, 1) * 255)`` (truncating, as the toolkit)."""
    v = np.clip(np.asarray(vertices, dtype=np.float32), 0.0, 1.0)
    return (v * np.float32(255.0)).astype(np.uint8)


def dequantize_vertices(q: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 -> (N, 3) float32 ``q / 255`` (as the TRELLIS.2 dataset reads them)."""
    return np.asarray(q, dtype=np.float32) / np.float32(255.0)


def pack_flags(flags: np.ndarray) -> np.ndarray:
    """(N, 3) bool -> (N,) uint8 ``x + 2 y + 4 z`` (the toolkit's ``intersected`` byte)."""
    f = np.asarray(flags, dtype=np.uint8)
    return (f[:, 0] | (f[:, 1] << 1) | (f[:, 2] << 2)).astype(np.uint8)


def unpack_flags(packed: np.ndarray) -> np.ndarray:
    """(N,) uint8 -> (N, 3) bool (inverse of :func:`pack_flags`)."""
    p = np.asarray(packed, dtype=np.uint8).reshape(-1)
    return np.stack([(p & 1) > 0, (p & 2) > 0, (p & 4) > 0], axis=1)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class OVoxel:
    """Sparse O-Voxel geometry of one object (see the module docstring for every convention).

    coords: (N, 3) int32 in [0, R), rows in ascending lexicographic (x, y, z) order, unique.
    vertices: (N, 3) float32 in [0, 1], local dual-vertex offsets.
    flags: (N, 3) bool, max-corner edge crossings.
    resolution: R.
    canonical: metric frame (object or world, m) -> canonical cube.
    outward_positive: (N, 3) bool or None, orientation of the crossing at each flagged edge.
    """

    coords: np.ndarray
    vertices: np.ndarray
    flags: np.ndarray
    resolution: int
    canonical: Canonicalization
    outward_positive: np.ndarray | None = None

    def __post_init__(self) -> None:
        R = self.resolution
        if isinstance(R, bool) or not isinstance(R, (int, np.integer)) or R < 2:
            raise InputError(f"OVoxel.resolution: expected an integer >= 2, got {R!r}")
        object.__setattr__(self, "resolution", int(R))
        if not isinstance(self.canonical, Canonicalization):
            raise InputError(f"OVoxel.canonical: expected a Canonicalization, got {type(self.canonical).__name__}")
        coords = np.asarray(self.coords)
        if coords.ndim != 2 or coords.shape[1] != 3 or not np.issubdtype(coords.dtype, np.integer):
            raise InputError(f"OVoxel.coords: expected (N, 3) integers, got {coords.dtype} {coords.shape}")
        n = len(coords)
        if n and (coords.min() < 0 or coords.max() >= R):
            raise InputError(f"OVoxel.coords: values must lie in [0, {R}), got [{coords.min()}, {coords.max()}]")
        keys = encode(coords, R)
        if n > 1 and not np.all(np.diff(keys) > 0):
            raise InputError(
                "OVoxel.coords: rows must be unique and sorted lexicographically by (x, y, z); "
                "use OVoxel.from_unsorted to sort them"
            )
        vertices = np.asarray(self.vertices, dtype=np.float32)
        if vertices.shape != (n, 3):
            raise InputError(f"OVoxel.vertices: expected shape ({n}, 3), got {vertices.shape}")
        if n and (not np.all(np.isfinite(vertices)) or vertices.min() < 0.0 or vertices.max() > 1.0):
            raise InputError("OVoxel.vertices: expected finite local offsets in [0, 1]")
        flags = np.asarray(self.flags)
        if flags.shape != (n, 3) or flags.dtype != np.bool_:
            raise InputError(f"OVoxel.flags: expected ({n}, 3) bool, got {flags.dtype} {flags.shape}")
        object.__setattr__(self, "coords", _frozen(coords.astype(np.int32)))
        object.__setattr__(self, "vertices", _frozen(vertices))
        object.__setattr__(self, "flags", _frozen(flags))
        if self.outward_positive is not None:
            op = np.asarray(self.outward_positive)
            if op.shape != (n, 3) or op.dtype != np.bool_:
                raise InputError(f"OVoxel.outward_positive: expected ({n}, 3) bool or None, got {op.dtype} {op.shape}")
            object.__setattr__(self, "outward_positive", _frozen(op))

    # -- construction ----------------------------------------------------------------------------
    @classmethod
    def from_unsorted(
        cls,
        coords: np.ndarray,
        vertices: np.ndarray,
        flags: np.ndarray,
        resolution: int,
        canonical: Canonicalization,
        outward_positive: np.ndarray | None = None,
    ) -> "OVoxel":
        """Build from rows in any order: sorts them into the canonical order (duplicates are an error)."""
        coords = np.asarray(coords)
        order = np.argsort(encode(coords, int(resolution)), kind="stable") if len(coords) else np.zeros(0, np.int64)
        op = None if outward_positive is None else np.asarray(outward_positive)[order]
        return cls(coords[order], np.asarray(vertices)[order], np.asarray(flags)[order], resolution, canonical, op)

    def __len__(self) -> int:
        return len(self.coords)

    @property
    def voxel_size_m(self) -> float:
        """Edge length of one cell in the metric frame (m)."""
        return 1.0 / (self.resolution * self.canonical.scale)

    # -- positions -------------------------------------------------------------------------------
    def positions_grid(self) -> np.ndarray:
        """(N, 3) float64 dual vertices in grid units (coords + vertices)."""
        return self.coords.astype(np.float64) + self.vertices.astype(np.float64)

    def positions_canonical(self) -> np.ndarray:
        """(N, 3) float64 dual vertices in the canonical cube: (coords + v) / R - 0.5."""
        return grid_to_canonical(self.positions_grid(), self.resolution)

    def positions_metric(self) -> np.ndarray:
        """(N, 3) float64 dual vertices in the metric frame (tau^-1 of the canonical positions), m."""
        return self.canonical.inverse(self.positions_canonical())

    # -- model-facing views ----------------------------------------------------------------------
    def quantized(self) -> "OVoxel":
        """A copy whose vertices are the toolkit's uint8 values read back (q / 255)."""
        return OVoxel(self.coords, dequantize_vertices(quantize_vertices(self.vertices)), self.flags,
                      self.resolution, self.canonical, self.outward_positive)

    def vae_input(self, quantize: bool = True) -> np.ndarray:
        """(N, 6) float32 SC-VAE encoder input [v - 0.5, flags - 0.5] (v toolkit-quantised by default)."""
        v = dequantize_vertices(quantize_vertices(self.vertices)) if quantize else self.vertices
        return np.concatenate([v - 0.5, self.flags.astype(np.float32) - 0.5], axis=1).astype(np.float32)

    def __repr__(self) -> str:
        return f"OVoxel(N={len(self)}, R={self.resolution}, canonical={self.canonical!r})"


# -- files -----------------------------------------------------------------------------------------
_REQUIRED = ("format_version", "coords", "vertices", "flags", "resolution", "canonical_centre", "canonical_scale")


def ovoxel_arrays(ov: OVoxel, quantize: bool = False) -> dict[str, np.ndarray]:
    """The arrays :func:`write_ovoxel` stores (vertices as toolkit uint8 when ``quantize``)."""
    arrays = {
        "format_version": np.array(FORMAT_VERSION, dtype=np.int64),
        "coords": ov.coords,
        "vertices": quantize_vertices(ov.vertices) if quantize else ov.vertices,
        "flags": ov.flags,
        "resolution": np.array(ov.resolution, dtype=np.int64),
        "canonical_centre": ov.canonical.centre.astype(np.float64),
        "canonical_scale": np.array(ov.canonical.scale, dtype=np.float64),
    }
    if ov.outward_positive is not None:
        arrays["outward_positive"] = ov.outward_positive
    return arrays


def write_ovoxel(path: str | os.PathLike, ov: OVoxel, quantize: bool = False) -> None:
    """Save atomically as a deterministic .npz (float32 vertices, or toolkit uint8 with ``quantize``)."""
    write_npz(path, ovoxel_arrays(ov, quantize))


def _scalar(data: dict[str, np.ndarray], key: str, path) -> float:
    # fsio stores 0-d arrays as shape (1,) (np.ascontiguousarray); accept either.
    a = data[key]
    if a.size != 1:
        raise InputError(f"{path}: '{key}' must be a single number, got shape {a.shape}")
    return a.reshape(-1)[0].item()


def read_ovoxel(path: str | os.PathLike) -> OVoxel:
    """Load and validate an O-Voxel .npz written by :func:`write_ovoxel`."""
    try:
        data = read_npz(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable O-Voxel .npz ({exc})") from exc
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise InputError(f"{path}: not an O-Voxel file, missing arrays {listed(missing)} (has {listed(sorted(data))})")
    version = int(_scalar(data, "format_version", path))
    if version != FORMAT_VERSION:
        raise InputError(f"{path}: O-Voxel format_version {version}, expected {FORMAT_VERSION}")
    vertices = data["vertices"]
    if vertices.dtype == np.uint8:
        vertices = dequantize_vertices(vertices)
    elif vertices.dtype != np.float32:
        raise InputError(f"{path}: 'vertices' must be float32 or uint8, got {vertices.dtype}")
    try:
        canonical = Canonicalization(data["canonical_centre"], float(_scalar(data, "canonical_scale", path)))
        return OVoxel(
            data["coords"],
            vertices,
            data["flags"],
            int(_scalar(data, "resolution", path)),
            canonical,
            data.get("outward_positive"),
        )
    except (InputError, ValueError) as exc:
        raise InputError(f"{path}: invalid O-Voxel: {exc}") from exc
