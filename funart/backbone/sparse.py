"""Sparse voxel tensors and the structure they share across a network's levels.

A :class:`SparseVoxelTensor` holds active voxels ``coords (N, 4) int64 [batch, x, y, z]``
(grid units at its own level) and their features ``feats (N, C)``. Tensors derived from one
another at the same level share ``coords`` and a :class:`StructureCache`; the cache stores
what is expensive to recompute and what the decoder must reuse to stay aligned with the
encoder's input voxels:

- ``("neighbours", stride)``: the submanifold 3x3x3 neighbour map and its per-offset pairs,
- ``("s2c", stride)``: fine -> coarse packing map of a space-to-channel step at that stride,
- ``("c2s", 2*stride)``: the inverse map, so a channel-to-space step at the coarse level
  rebuilds exactly the encoder's fine voxels, in the encoder's row order,
- ``("subdivision", 2*stride)``: which of the 8 children of each coarse voxel exist
  (the ground truth of the decoder's ``to_subdiv`` logits),
- backend-specific data (e.g. spconv index pairs).

``stride`` is the level's voxel size in units of the input grid (1, 2, 4, 8, 16).
Only torch is imported here; spconv only in :mod:`funart.backbone.conv` when used.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import torch

log = logging.getLogger(__name__)

# The 27 offsets of a 3x3x3 kernel, flat index k = 9*(dx+1) + 3*(dy+1) + (dz+1) (the official
# TRELLIS.2 / flex_gemm order; weights are stored [Co, 3(dx), 3(dy), 3(dz), Ci]).
KERNEL_OFFSETS = torch.tensor(
    [[dx, dy, dz] for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)], dtype=torch.int64
)
CENTRE_OFFSET = 13


class StructureCache:
    """A dict of per-level structure shared by every tensor of one network pass."""

    __slots__ = ("_data",)

    def __init__(self) -> None:
        self._data: dict[tuple[str, int], Any] = {}

    def get(self, name: str, stride: int) -> Any:
        return self._data.get((name, int(stride)))

    def set(self, name: str, stride: int, value: Any) -> None:
        self._data[(name, int(stride))] = value

    def keys(self) -> list[tuple[str, int]]:
        return sorted(self._data)

    def clear(self) -> None:
        self._data.clear()

    def __repr__(self) -> str:
        return f"StructureCache({self.keys()})"


class SparseVoxelTensor:
    """Active voxels of one level and their features.

    coords: (N, 4) int64 [batch, x, y, z], grid units of this level, x, y, z in
        [0, spatial_shape); rows need not be sorted.
    feats: (N, C) float tensor on the same device.
    spatial_shape: grid size (Sx, Sy, Sz) at this level.
    batch_size: number of objects (batch ids in [0, batch_size)).
    stride: voxel size of this level in input-grid units.
    cache: the shared :class:`StructureCache` (a new one when omitted).
    """

    __slots__ = ("coords", "feats", "spatial_shape", "batch_size", "stride", "cache")

    def __init__(
        self,
        coords: torch.Tensor,
        feats: torch.Tensor,
        spatial_shape: Sequence[int],
        batch_size: int | None = None,
        stride: int = 1,
        cache: StructureCache | None = None,
    ):
        if coords.ndim != 2 or coords.shape[1] != 4:
            raise ValueError(f"SparseVoxelTensor: coords must be (N, 4) [b, x, y, z], got {tuple(coords.shape)}")
        if feats.ndim != 2 or feats.shape[0] != coords.shape[0]:
            raise ValueError(
                f"SparseVoxelTensor: feats must be (N, C) with N = {coords.shape[0]}, got {tuple(feats.shape)}"
            )
        self.coords = coords.to(torch.int64)
        self.feats = feats
        self.spatial_shape = tuple(int(s) for s in spatial_shape)
        if len(self.spatial_shape) != 3:
            raise ValueError(f"SparseVoxelTensor: spatial_shape must have 3 entries, got {spatial_shape}")
        if batch_size is None:
            batch_size = int(self.coords[:, 0].max().item()) + 1 if len(self.coords) else 1
        self.batch_size = int(batch_size)
        self.stride = int(stride)
        self.cache = cache if cache is not None else StructureCache()

    # -- construction -------------------------------------------------------------------
    @classmethod
    def from_batch(
        cls, coords_list: Sequence[torch.Tensor], feats_list: Sequence[torch.Tensor], resolution: int
    ) -> "SparseVoxelTensor":
        """Stack per-object (Ni, 3) coords and (Ni, C) feats into one batch (batch id = list index)."""
        if len(coords_list) != len(feats_list) or not coords_list:
            raise ValueError("SparseVoxelTensor.from_batch: need equally many (>= 1) coords and feats")
        coords = torch.cat(
            [
                torch.cat([torch.full((len(c), 1), b, dtype=torch.int64, device=c.device), c.to(torch.int64)], 1)
                for b, c in enumerate(coords_list)
            ]
        )
        feats = torch.cat(list(feats_list))
        return cls(coords, feats, (resolution,) * 3, batch_size=len(coords_list), stride=1)

    def replace(self, feats: torch.Tensor) -> "SparseVoxelTensor":
        """Same voxels (and shared cache), new (N, C') features."""
        return SparseVoxelTensor(self.coords, feats, self.spatial_shape, self.batch_size, self.stride, self.cache)

    # -- views ----------------------------------------------------------------------------
    @property
    def num_voxels(self) -> int:
        return int(self.coords.shape[0])

    @property
    def channels(self) -> int:
        return int(self.feats.shape[1])

    @property
    def device(self) -> torch.device:
        return self.feats.device

    def batch_slices(self) -> list[torch.Tensor]:
        """Row indices of each object in the batch: list of (Ni,) int64."""
        b = self.coords[:, 0]
        return [torch.nonzero(b == i, as_tuple=False).squeeze(1) for i in range(self.batch_size)]

    def dense(self) -> torch.Tensor:
        """(B, C, Sx, Sy, Sz) dense copy with zeros at inactive voxels (for tests, small grids)."""
        out = self.feats.new_zeros((self.batch_size, self.channels, *self.spatial_shape))
        c = self.coords
        out[c[:, 0], :, c[:, 1], c[:, 2], c[:, 3]] = self.feats
        return out

    def __repr__(self) -> str:
        return (
            f"SparseVoxelTensor(N={self.num_voxels}, C={self.channels}, shape={self.spatial_shape}, "
            f"batch={self.batch_size}, stride={self.stride}, dtype={self.feats.dtype}, device={self.device})"
        )


# -- neighbour maps -------------------------------------------------------------------------


def _padded_keys(coords: torch.Tensor, spatial_shape: Sequence[int]) -> tuple[torch.Tensor, torch.Tensor]:
    """Linear keys of (N, 4) coords in a grid padded by one voxel on each side (no wrap-around
    for +-1 offsets), and the key deltas (27,) of the kernel offsets."""
    sx, sy, sz = (int(s) + 2 for s in spatial_shape)
    c = coords.to(torch.int64)
    keys = ((c[:, 0] * sx + (c[:, 1] + 1)) * sy + (c[:, 2] + 1)) * sz + (c[:, 3] + 1)
    off = KERNEL_OFFSETS.to(coords.device)
    deltas = (off[:, 0] * sy + off[:, 1]) * sz + off[:, 2]
    return keys, deltas


@dataclass(frozen=True)
class NeighbourMap:
    """Submanifold 3x3x3 neighbourhood of N voxels.

    table: (N, 27) int64, row of the voxel at coords[i] + offset_k, or -1 when inactive.
    pairs: per offset k, (out_rows (Mk,), in_rows (Mk,)) int64 with out_i += W_k x[in_i]
        (k = 13, the centre, is the identity and is not stored: ``pairs[13]`` is None).
    """

    table: torch.Tensor
    pairs: tuple[tuple[torch.Tensor, torch.Tensor] | None, ...]

    @property
    def num_pairs(self) -> int:
        return int(sum(len(p[0]) for p in self.pairs if p is not None)) + int(self.table.shape[0])


_DENSE_LOOKUP_MAX = 1 << 25  # entries of a transient int32 lookup grid (128 MiB)


def _lookup_table(keys: torch.Tensor, query: torch.Tensor) -> torch.Tensor:
    """Rows of ``query`` keys among ``keys`` (-1 when absent): (N,) keys, any-shape query."""
    n = keys.shape[0]
    size = int(query.max().item()) + 1 if query.numel() else 1
    if size <= _DENSE_LOOKUP_MAX:
        # Direct addressing: one scatter and one gather, ~5x faster than searchsorted.
        grid = torch.full((size,), -1, dtype=torch.int64, device=keys.device)
        rows = torch.arange(n, device=keys.device)
        grid[keys] = rows
        if n and not bool((grid[keys] == rows).all()):
            raise ValueError("build_neighbour_map: duplicate voxel coordinates")
        return grid[query]
    sorted_keys, order = torch.sort(keys)
    if n > 1 and bool((sorted_keys[1:] == sorted_keys[:-1]).any()):
        raise ValueError("build_neighbour_map: duplicate voxel coordinates")
    flat = query.reshape(-1)
    pos = torch.searchsorted(sorted_keys, flat).clamp_(max=max(n - 1, 0))
    found = sorted_keys[pos] == flat
    return torch.where(found, order[pos], torch.full_like(pos, -1)).reshape(query.shape)


def build_neighbour_map(coords: torch.Tensor, spatial_shape: Sequence[int]) -> NeighbourMap:
    """Neighbour map of (N, 4) [b, x, y, z] coords (keys in a padded grid; direct addressing
    when the grid is small, else sorted keys + searchsorted). Duplicate coords are an error."""
    keys, deltas = _padded_keys(coords, spatial_shape)
    if keys.numel() == 0:
        empty = torch.zeros(0, dtype=torch.int64, device=coords.device)
        pairs = tuple(None if k == CENTRE_OFFSET else (empty, empty) for k in range(27))
        return NeighbourMap(table=torch.zeros((0, 27), dtype=torch.int64, device=coords.device), pairs=pairs)
    table = _lookup_table(keys, keys[:, None] + deltas[None, :])  # [N, 27]
    found = table >= 0
    pairs: list[tuple[torch.Tensor, torch.Tensor] | None] = []
    for k in range(27):
        if k == CENTRE_OFFSET:
            pairs.append(None)
            continue
        out_rows = torch.nonzero(found[:, k], as_tuple=False).squeeze(1)
        pairs.append((out_rows, table[out_rows, k]))
    return NeighbourMap(table=table, pairs=tuple(pairs))


def neighbour_map(x: SparseVoxelTensor) -> NeighbourMap:
    """The cached neighbour map of ``x``'s level (built on first use)."""
    nm = x.cache.get("neighbours", x.stride)
    if nm is None or nm.table.shape[0] != x.num_voxels or nm.table.device != x.coords.device:
        nm = build_neighbour_map(x.coords, x.spatial_shape)
        x.cache.set("neighbours", x.stride, nm)
    return nm


# -- space <-> channel ----------------------------------------------------------------------


@dataclass(frozen=True)
class PackMap:
    """2x2x2 packing between a fine level and the next coarse level.

    fine_coords: (Nf, 4) fine voxels (the row order of the fine tensor).
    coarse_coords: (Nc, 4) coarse voxels, sorted by (batch, x, y, z).
    parent: (Nf,) int64 coarse row of each fine voxel.
    child: (Nf,) int64 child index x%2 + 2*(y%2) + 4*(z%2).
    fine_shape / coarse_shape: spatial shapes of the two levels.
    """

    fine_coords: torch.Tensor
    coarse_coords: torch.Tensor
    parent: torch.Tensor
    child: torch.Tensor
    fine_shape: tuple[int, int, int]
    coarse_shape: tuple[int, int, int]

    @property
    def slot(self) -> torch.Tensor:
        """(Nf,) row in the (Nc*8, C) unpacked view: parent*8 + child."""
        return self.parent * 8 + self.child

    def subdivision(self) -> torch.Tensor:
        """(Nc, 8) bool: which children of each coarse voxel exist."""
        sub = torch.zeros((self.coarse_coords.shape[0], 8), dtype=torch.bool, device=self.parent.device)
        sub[self.parent, self.child] = True
        return sub


def build_pack_map(coords: torch.Tensor, spatial_shape: Sequence[int]) -> PackMap:
    """Coarse voxels of (N, 4) fine coords: parent = floor(c / 2), child = x%2 + 2(y%2) + 4(z%2)."""
    c = coords.to(torch.int64)
    coarse_shape = tuple((int(s) + 1) // 2 for s in spatial_shape)
    half = torch.cat([c[:, :1], torch.div(c[:, 1:], 2, rounding_mode="floor")], 1)
    sub = c[:, 1:] % 2
    child = sub[:, 0] + 2 * sub[:, 1] + 4 * sub[:, 2]
    sx, sy, sz = coarse_shape
    code = ((half[:, 0] * sx + half[:, 1]) * sy + half[:, 2]) * sz + half[:, 3]
    ucode, parent = torch.unique(code, sorted=True, return_inverse=True)
    coarse = torch.stack(
        [ucode // (sx * sy * sz), (ucode // (sy * sz)) % sx, (ucode // sz) % sy, ucode % sz], 1
    )
    return PackMap(c, coarse, parent, child, tuple(int(s) for s in spatial_shape), coarse_shape)


def pack_features(feats: torch.Tensor, pm: PackMap) -> torch.Tensor:
    """(Nf, C) fine features -> (Nc, 8C) coarse, channel = child*C + c, missing children zero."""
    nc, c = pm.coarse_coords.shape[0], feats.shape[1]
    packed = feats.new_zeros((nc * 8, c)).index_copy(0, pm.slot, feats)  # [Nc*8, C], row parent*8+child
    return packed.reshape(nc, 8 * c)


def unpack_features(feats: torch.Tensor, pm: PackMap) -> torch.Tensor:
    """(Nc, 8C) coarse features -> (Nf, C) features of the map's fine voxels."""
    nc, c8 = feats.shape
    if c8 % 8:
        raise ValueError(f"unpack_features: channels must be divisible by 8, got {c8}")
    return feats.reshape(nc * 8, c8 // 8).index_select(0, pm.slot)


def s2c_structure(x: SparseVoxelTensor) -> PackMap:
    """The pack map from ``x``'s level to the next coarser one (cached). Registers the inverse
    map (for the decoder's channel-to-space) and the ground-truth subdivision at the coarse
    level in the shared cache."""
    pm = x.cache.get("s2c", x.stride)
    if pm is None or pm.fine_coords.shape[0] != x.num_voxels:
        pm = build_pack_map(x.coords, x.spatial_shape)
        x.cache.set("s2c", x.stride, pm)
        x.cache.set("c2s", 2 * x.stride, pm)
        x.cache.set("subdivision", 2 * x.stride, pm.subdivision())
    return pm


def space_to_channel(x: SparseVoxelTensor, pm: PackMap | None = None) -> SparseVoxelTensor:
    """Pack each 2x2x2 block of ``x`` into one coarse voxel: (Nf, C) -> (Nc, 8C)."""
    pm = pm if pm is not None else s2c_structure(x)
    return SparseVoxelTensor(
        pm.coarse_coords, pack_features(x.feats, pm), pm.coarse_shape, x.batch_size, 2 * x.stride, x.cache
    )


def children_from_subdivision(coarse: SparseVoxelTensor, subdivision: torch.Tensor) -> PackMap:
    """Fine voxels selected by a (Nc, 8) bool mask, in parent order then child order."""
    parent, child = torch.nonzero(subdivision.to(torch.bool), as_tuple=True)
    c = coarse.coords[parent]
    bits = torch.stack([child % 2, (child // 2) % 2, child // 4], 1)
    fine = torch.cat([c[:, :1], c[:, 1:] * 2 + bits], 1)
    fine_shape = tuple(2 * s for s in coarse.spatial_shape)
    return PackMap(fine, coarse.coords, parent, child, fine_shape, coarse.spatial_shape)


def c2s_structure(
    x: SparseVoxelTensor, subdivision: torch.Tensor | None = None
) -> tuple[PackMap, StructureCache]:
    """Fine structure for a channel-to-space step at ``x``'s level.

    With the cached map of this level (the encoder's structure, when decoding the encoder's
    own output) the fine voxels are the encoder's, in the encoder's row order, and the shared
    cache is kept. Otherwise the (Nc, 8) bool ``subdivision`` chooses the children and the
    fine level starts a new, empty cache. Returns (map, cache of the fine level).
    """
    pm = x.cache.get("c2s", x.stride)
    if pm is not None and pm.coarse_coords.shape[0] == x.num_voxels:
        return pm, x.cache
    if subdivision is None:
        raise ValueError("c2s_structure: no cached structure for this level; pass a (N, 8) subdivision mask")
    return children_from_subdivision(x, subdivision), StructureCache()


def channel_to_space(
    x: SparseVoxelTensor, pm: PackMap, cache: StructureCache | None = None
) -> SparseVoxelTensor:
    """Unpack (Nc, 8C) coarse features into the map's fine voxels (Nf, C)."""
    return SparseVoxelTensor(
        pm.fine_coords,
        unpack_features(x.feats, pm),
        pm.fine_shape,
        x.batch_size,
        max(x.stride // 2, 1),
        cache if cache is not None else x.cache,
    )
