"""funart.raycast: the shared open3d ray caster (mesh indices, misses, closest points)."""

from __future__ import annotations

import numpy as np
import trimesh

from funart.raycast import Raycaster


def _box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    m = trimesh.creation.box(bounds=np.array([lo, hi], dtype=float))
    return m.vertices, m.faces


def test_hits_report_the_mesh_index_in_the_given_list():
    near, far = _box((-1, -1, 1), (1, 1, 2)), _box((-1, -1, 5), (1, 1, 6))
    # a missing and an empty mesh before the real ones: indices still follow the list
    caster = Raycaster([None, (np.zeros((0, 3)), np.zeros((0, 3), int)), far, near])
    rays = np.array([[0, 0, 0, 0, 0, 1.0], [3.0, 0, 0, 0, 0, 1.0], [0, 0, 3.0, 0, 0, 1.0]])
    hits = caster.cast(rays)
    np.testing.assert_array_equal(hits.mesh, [3, -1, 2])
    np.testing.assert_allclose(hits.t, [1.0, np.inf, 2.0], atol=1e-6)
    np.testing.assert_allclose(hits.normal[0], [0, 0, -1], atol=1e-6)
    np.testing.assert_array_equal(hits.normal[1], 0.0)
    assert hits.face[1] == -1 and hits.face[0] >= 0 and list(hits.hit) == [True, False, True]
    grid = caster.cast(np.broadcast_to(rays[0], (4, 5, 6)))  # leading shape kept
    assert grid.t.shape == (4, 5) and grid.normal.shape == (4, 5, 3) and np.all(grid.mesh == 3)


def test_empty_caster_and_closest_points():
    empty = Raycaster([None])
    assert empty.empty
    miss = empty.cast(np.array([[0, 0, 0, 0, 0, 1.0]]))
    assert np.isinf(miss.t[0]) and miss.mesh[0] == -1
    caster = Raycaster([None, _box((-1, -1, 1), (1, 1, 2))])
    pts, mesh = caster.closest_points(np.array([[0, 0, 0.0], [0, 0, 3.0]]))
    np.testing.assert_allclose(pts, [[0, 0, 1.0], [0, 0, 2.0]], atol=1e-6)
    np.testing.assert_array_equal(mesh, [1, 1])
