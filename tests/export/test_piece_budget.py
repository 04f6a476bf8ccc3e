"""The piece budget holds: pieces merged cheapest first, flat neighbours before openings and
corners, and a small curved component within its share through the real surface pieces."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from funart.export.collision import CollisionConfig, _surface_arrays
from funart.export.piece_budget import merge_pieces


def _slab(x0: float, x1: float, y0: float = 0.0, y1: float = 0.1, z: float = 0.0) -> np.ndarray:
    return np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1)], dtype=np.float64)


def test_within_budget_is_unchanged_and_the_budget_is_checked():
    pieces = [_slab(0, 1), _slab(2, 3)]
    assert merge_pieces(pieces, 2) is not pieces and all(a is b for a, b in zip(merge_pieces(pieces, 2), pieces))
    with pytest.raises(ValueError, match="max_pieces"):
        merge_pieces(pieces, 0)


def test_strips_side_by_side_join_before_strips_across_an_opening():
    # a panel of strips x 0..0.3 and 0.7..1.0 (an opening between): four strips to three, then to two
    pieces = [_slab(0.0, 0.1), _slab(0.1, 0.2), _slab(0.2, 0.3), _slab(0.7, 1.0)]
    three = merge_pieces(pieces, 3)
    assert len(three) == 3
    assert not any(p[:, 0].min() < 0.5 < p[:, 0].max() for p in three)  # nothing spans the opening
    two = merge_pieces(pieces, 2)
    spans = sorted((float(p[:, 0].min()), float(p[:, 0].max())) for p in two)
    assert spans == [(0.0, 0.3), (0.7, 1.0)]


def test_an_inside_corner_is_filled_last():
    floor = [_slab(0.0, 0.1, 0.0, 0.5), _slab(0.1, 0.2, 0.0, 0.5)]
    wall = np.array([[0.2, y, z] for y in (0.0, 0.5) for z in (0.0, 0.3)])  # upright, at the floor's edge
    out = merge_pieces([*floor, wall], 2)
    assert len(out) == 2 and any(np.ptp(p[:, 2]) == 0.0 and np.ptp(p[:, 0]) == pytest.approx(0.2) for p in out)


def test_merging_is_deterministic():
    rng = np.random.default_rng(0)
    pieces = [rng.random((6, 3)) * 0.05 + rng.random(3) for _ in range(40)]
    a, b = merge_pieces(pieces, 7), merge_pieces([p.copy() for p in pieces], 7)
    assert len(a) == 7 and all(np.array_equal(x, y) for x, y in zip(a, b))


def test_a_small_open_ring_stays_within_its_share_without_filling_its_middle():
    tube = trimesh.creation.cylinder(radius=0.04, height=0.02, sections=64)
    tube.update_faces(np.abs(tube.face_normals[:, 2]) < 0.5)  # open: no caps
    tube.remove_unreferenced_vertices()
    assert not tube.is_watertight
    pieces = _surface_arrays(tube, CollisionConfig(), 8)
    assert len(pieces) <= 8
    hulls = [trimesh.convex.convex_hull(p) for p in pieces]
    assert not any(h.contains([[0.0, 0.0, 0.0]])[0] for h in hulls)  # the ring's middle stays empty
    covered = np.concatenate(pieces)
    assert np.linalg.norm(covered[:, :2], axis=1).max() == pytest.approx(0.04, abs=1e-3)
