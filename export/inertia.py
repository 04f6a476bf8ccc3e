"""Mass properties of exported bodies: positive masses and inertias every simulator accepts.

Source of the mass properties, in order: the body's own mesh when it is a watertight volume
(exact), else the union of its convex collision hulls (always closed; overlaps count twice), else
the mesh's bounding box, else a small box at the origin. Then guards: mass >= ``min_mass_kg``,
principal moments >= the moments of a ``min_size_m`` cube of that mass, and the triangle
inequality I_a + I_b >= I_c that MuJoCo enforces (violations by round-off are clipped).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import trimesh

log = logging.getLogger(__name__)

DEFAULT_DENSITY = 500.0  # kg / m^3, between particle board and solid wood


@dataclass(frozen=True)
class Inertial:
    """Mass properties in the body frame: mass kg, centre of mass (3,) m, inertia (3, 3) kg m^2
    about the centre of mass (body-frame axes)."""

    mass_kg: float
    com: np.ndarray
    inertia: np.ndarray
    source: str = "mesh"

    def principal(self) -> tuple[np.ndarray, np.ndarray]:
        """(moments (3,), R (3, 3)): inertia = R diag(moments) R^T, R a proper rotation."""
        w, R = np.linalg.eigh(self.inertia)
        if np.linalg.det(R) < 0:
            R[:, 2] *= -1
        return w, R


def _box_inertial(lo: np.ndarray, hi: np.ndarray, density: float) -> tuple[float, np.ndarray, np.ndarray]:
    ext = np.maximum(hi - lo, 1e-6)
    m = density * float(np.prod(ext))
    a, b, c = ext**2
    return m, (lo + hi) / 2, m / 12.0 * np.diag([b + c, a + c, a + b])


def _combine(items: list[tuple[float, np.ndarray, np.ndarray]]) -> tuple[float, np.ndarray, np.ndarray]:
    """Sum of (mass, com, inertia about com) with the parallel-axis theorem."""
    mass = sum(m for m, _, _ in items)
    com = sum(m * c for m, c, _ in items) / mass
    inertia = np.zeros((3, 3))
    for m, c, I in items:
        d = c - com
        inertia += I + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return mass, com, inertia


def _mesh_props(mesh: trimesh.Trimesh, density: float) -> tuple[float, np.ndarray, np.ndarray]:
    mp = mesh.mass_properties  # unit density
    vol = float(mp["volume"])
    return density * vol, np.asarray(mp["center_mass"], float), density * np.asarray(mp["inertia"], float)


def repair_inertia(mass: float, inertia: np.ndarray, min_size_m: float) -> tuple[np.ndarray, bool]:
    """Clamp principal moments to >= mass * min_size^2 / 6 and enforce the triangle inequality.

    Returns (inertia (3, 3), changed). Keeps the principal axes.
    """
    inertia = 0.5 * (inertia + inertia.T)
    w, R = np.linalg.eigh(inertia)
    floor = mass * min_size_m**2 / 6.0
    w2 = np.maximum(w, floor)
    for _ in range(3):
        for i in range(3):
            j, k = (i + 1) % 3, (i + 2) % 3
            if w2[i] > w2[j] + w2[k]:
                w2[i] = w2[j] + w2[k]
    changed = bool(np.any(np.abs(w2 - w) > 1e-12 + 1e-9 * np.abs(w).max()))
    return R @ np.diag(w2) @ R.T, changed


def body_inertial(
    mesh: trimesh.Trimesh | None,
    hulls: list[trimesh.Trimesh],
    density: float = DEFAULT_DENSITY,
    min_mass_kg: float = 1e-3,
    min_size_m: float = 0.005,
) -> tuple[Inertial, list[str]]:
    """Mass properties of one body (body frame = the frame of ``mesh`` and ``hulls``), with warnings."""
    warnings: list[str] = []
    props = None
    source = "mesh"
    if mesh is not None and mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 1e-12:
        props = _mesh_props(mesh, density)
    elif hulls and sum(h.volume for h in hulls) > 1e-12:
        source = "hulls"
        props = _combine([_mesh_props(h, density) for h in hulls if h.volume > 0])
    elif mesh is not None:
        source = "bbox"
        warnings.append("mass from the bounding box (mesh not a closed volume and no hulls)")
        props = _box_inertial(mesh.bounds[0], mesh.bounds[1], density)
    else:
        source = "default"
        warnings.append(f"no geometry: a {min_size_m:g} m box of {min_mass_kg:g} kg at the body origin")
        half = np.full(3, min_size_m / 2)
        props = _box_inertial(-half, half, min_mass_kg / min_size_m**3)
    mass, com, inertia = props
    if mass < min_mass_kg:
        inertia = inertia * (min_mass_kg / max(mass, 1e-12))
        warnings.append(f"mass {mass:.3g} kg raised to {min_mass_kg:g} kg")
        mass = min_mass_kg
    inertia, changed = repair_inertia(mass, inertia, min_size_m)
    if changed:
        log.debug("inertia clamped to a valid tensor (mass %.4g kg)", mass)
    return Inertial(float(mass), np.asarray(com, float), inertia, source), warnings
