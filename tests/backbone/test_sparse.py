"""Sparse tensor structure: neighbour maps, 2x2x2 packing, subdivision."""

from __future__ import annotations

import itertools

import pytest
import torch

from funart.backbone import sparse
from funart.backbone.sparse import (
    KERNEL_OFFSETS,
    SparseVoxelTensor,
    build_neighbour_map,
    build_pack_map,
    children_from_subdivision,
    pack_features,
    unpack_features,
)


def random_coords(batch: int, shape: tuple[int, int, int], density: float, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    mask = torch.rand((batch, *shape), generator=g) < density
    coords = torch.nonzero(mask)
    return coords[torch.randperm(len(coords), generator=g)]  # unsorted rows


def brute_force_table(coords: torch.Tensor) -> torch.Tensor:
    index = {tuple(c.tolist()): i for i, c in enumerate(coords)}
    table = torch.full((len(coords), 27), -1, dtype=torch.int64)
    for i, c in enumerate(coords.tolist()):
        for k, (dx, dy, dz) in enumerate(itertools.product((-1, 0, 1), repeat=3)):
            table[i, k] = index.get((c[0], c[1] + dx, c[2] + dy, c[3] + dz), -1)
    return table


def test_kernel_offset_order_is_official():
    # k = 9 (dx + 1) + 3 (dy + 1) + (dz + 1)
    for k, (dx, dy, dz) in enumerate(KERNEL_OFFSETS.tolist()):
        assert k == 9 * (dx + 1) + 3 * (dy + 1) + (dz + 1)


@pytest.mark.parametrize("dense_lookup", [True, False])
def test_neighbour_map_matches_brute_force(monkeypatch, dense_lookup):
    if not dense_lookup:
        monkeypatch.setattr(sparse, "_DENSE_LOOKUP_MAX", 0)  # force sorted keys + searchsorted
    coords = random_coords(2, (5, 6, 4), 0.35, seed=1)
    nm = build_neighbour_map(coords, (5, 6, 4))
    assert torch.equal(nm.table, brute_force_table(coords))
    for k, pair in enumerate(nm.pairs):
        if k == sparse.CENTRE_OFFSET:
            assert pair is None
            continue
        out_rows, in_rows = pair
        assert torch.equal(nm.table[out_rows, k], in_rows)
        assert int((nm.table[:, k] >= 0).sum()) == len(out_rows)


def test_neighbour_map_rejects_duplicates():
    coords = torch.tensor([[0, 1, 1, 1], [0, 1, 1, 1]])
    with pytest.raises(ValueError, match="duplicate"):
        build_neighbour_map(coords, (4, 4, 4))


def test_pack_map_child_index_and_channel_layout():
    # Two fine voxels in the same 2x2x2 block: children (1,0,1) -> 1 + 4 = 5 and (0,1,0) -> 2.
    coords = torch.tensor([[0, 3, 2, 5], [0, 2, 3, 4], [1, 0, 0, 0]])
    pm = build_pack_map(coords, (6, 6, 6))
    assert pm.coarse_coords.tolist() == [[0, 1, 1, 2], [1, 0, 0, 0]]
    assert pm.parent.tolist() == [0, 0, 1]
    assert pm.child.tolist() == [5, 2, 0]
    feats = torch.arange(3 * 2, dtype=torch.float32).reshape(3, 2) + 1  # C = 2
    packed = pack_features(feats, pm)  # (2, 16): channel = child * C + c
    expected = torch.zeros(2, 16)
    expected[0, 10:12] = feats[0]
    expected[0, 4:6] = feats[1]
    expected[1, 0:2] = feats[2]
    assert torch.equal(packed, expected)
    assert torch.equal(unpack_features(packed, pm), feats)
    sub = pm.subdivision()
    assert sub.tolist() == [[False, False, True, False, False, True, False, False], [True] + [False] * 7]


def test_children_from_subdivision_rebuilds_the_fine_voxels():
    coords = random_coords(2, (8, 6, 10), 0.3, seed=3)
    pm = build_pack_map(coords, (8, 6, 10))
    coarse = SparseVoxelTensor(pm.coarse_coords, torch.zeros(len(pm.coarse_coords), 8), pm.coarse_shape, 2)
    rebuilt = children_from_subdivision(coarse, pm.subdivision())
    as_set = lambda c: {tuple(r) for r in c.tolist()}  # noqa: E731
    assert as_set(rebuilt.fine_coords) == as_set(coords)
    assert len(rebuilt.fine_coords) == len(coords)
    # The rebuilt map packs like the original one.
    feats = torch.randn(len(coords), 3)
    order = {tuple(r): i for i, r in enumerate(coords.tolist())}
    perm = torch.tensor([order[tuple(r)] for r in rebuilt.fine_coords.tolist()])
    assert torch.equal(pack_features(feats, pm), pack_features(feats[perm], rebuilt))


def test_dense_and_from_batch():
    c0 = torch.tensor([[0, 0, 0], [1, 2, 3]])
    c1 = torch.tensor([[3, 3, 3]])
    x = SparseVoxelTensor.from_batch([c0, c1], [torch.ones(2, 2), 2 * torch.ones(1, 2)], 4)
    assert x.batch_size == 2 and x.coords.tolist() == [[0, 0, 0, 0], [0, 1, 2, 3], [1, 3, 3, 3]]
    d = x.dense()
    assert d.shape == (2, 2, 4, 4, 4)
    assert d[0, :, 1, 2, 3].tolist() == [1.0, 1.0] and d[1, :, 3, 3, 3].tolist() == [2.0, 2.0]
    assert float(d.sum()) == 2 * 2 + 2 * 2
