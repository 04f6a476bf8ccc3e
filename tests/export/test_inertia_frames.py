"""Mass properties guards and frame helpers."""

from __future__ import annotations

import numpy as np
import trimesh

from funart.export.fixtures import box
from funart.export.inertia import body_inertial, repair_inertia
from funart.geometry import rotation_about_axis


def _valid(inertial):
    w, R = inertial.principal()
    a, b, c = np.sort(w)
    return inertial.mass_kg > 0 and a > 0 and a + b >= c * (1 - 1e-9) and np.isclose(np.linalg.det(R), 1.0)


def test_box_mass_properties_are_exact():
    inertial, warnings = body_inertial(box((0, 0, 0), (0.2, 0.4, 0.6)), [], density=500.0)
    assert not warnings and inertial.source == "mesh"
    m = 500.0 * 0.048
    assert np.isclose(inertial.mass_kg, m)
    np.testing.assert_allclose(inertial.com, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(np.diag(inertial.inertia), m / 12 * np.array([0.16 + 0.36, 0.04 + 0.36, 0.04 + 0.16]))


def test_open_mesh_uses_hulls_then_bbox_then_a_default():
    closed = box((0, 0, 0), (0.1, 0.1, 0.1))
    open_mesh = trimesh.Trimesh(closed.vertices, closed.faces[:-2])
    inertial, _ = body_inertial(open_mesh, [closed], density=1000.0)
    assert inertial.source == "hulls" and np.isclose(inertial.mass_kg, 1.0)
    inertial, warnings = body_inertial(open_mesh, [], density=1000.0)
    assert inertial.source == "bbox" and warnings and _valid(inertial)
    inertial, warnings = body_inertial(None, [])
    assert inertial.source == "default" and warnings and _valid(inertial)


def test_tiny_and_flat_bodies_get_valid_inertias():
    speck = box((0, 0, 0), (1e-4, 1e-4, 1e-4))
    inertial, warnings = body_inertial(speck, [], density=500.0, min_mass_kg=1e-3)
    assert inertial.mass_kg == 1e-3 and any("raised" in w for w in warnings) and _valid(inertial)
    sheet = box((0, 0, 0), (0.5, 0.5, 1e-6))
    inertial, _ = body_inertial(sheet, [], density=500.0)
    assert _valid(inertial)
    # a tensor violating the triangle inequality is clipped, keeping its axes
    R = rotation_about_axis([1, 2, 3], 0.7)
    bad = R @ np.diag([0.001, 0.001, 1.0]) @ R.T
    fixed, changed = repair_inertia(1.0, bad, 0.005)
    w = np.sort(np.linalg.eigvalsh(fixed))
    assert changed and w[0] + w[1] >= w[2] - 1e-12
