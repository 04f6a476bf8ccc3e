"""Geometry of a twin's elements as triangle meshes: mesh files and primitives.

Primitives become meshes with the frame conventions of URDF / MJCF / USD: centred on their frame,
cylinders and capsules along local z. Round shapes are tessellated (``SEGMENTS`` around,
vertices on the true surface), so a tessellated cylinder lies inside the true one by at most
r (1 - cos(pi / SEGMENTS)) (0.5 % of r at 32 segments). Mesh files are read with trimesh
(OBJ, STL, PLY, DAE through pycollada, GLB / GLTF); a file holding several meshes becomes one.
A COLLADA file's ``<asset><unit meter>`` is applied (RViz and Gazebo honour it; a CAD export
in millimetres says ``meter="0.001"``), before the URDF's ``<mesh scale>``; its ``up_axis`` is not
(RViz and MoveIt drop the root transform it implies, so ROS meshes are authored that way).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from funart.errors import TwinFormatError

SEGMENTS = 32


def load_mesh_file(path: Path, where: str, scale: np.ndarray | None = None) -> trimesh.Trimesh:
    """The triangles of a mesh file (its own frame, m: file units, a DAE's unit applied, times ``scale`` (3,))."""
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:
        raise TwinFormatError(f"{where}: cannot read mesh {path}: {type(exc).__name__}: {exc}") from None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise TwinFormatError(f"{where}: mesh {path} has no triangles")
    mesh = trimesh.Trimesh(np.asarray(loaded.vertices, dtype=np.float64), np.asarray(loaded.faces, dtype=np.int64), process=False)
    if not np.all(np.isfinite(mesh.vertices)):
        raise TwinFormatError(f"{where}: mesh {path} has non-finite vertices")
    unit = collada_unit_m(loaded, path, where)
    if unit != 1.0:
        mesh.vertices = mesh.vertices * unit
    if scale is not None:
        s = np.asarray(scale, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(s)) or np.any(s == 0):
            raise TwinFormatError(f"{where}: mesh scale {s.tolist()} must be finite and non-zero")
        mesh.vertices = mesh.vertices * s
        if np.prod(s) < 0:  # a mirror turns the triangles inside out
            mesh.faces = mesh.faces[:, ::-1]
    return mesh


def collada_unit_m(loaded: trimesh.Trimesh, path: Path, where: str) -> float:
    """Metres per unit of a loaded COLLADA file (``<unit meter>``, 1 when absent or another format)."""
    if path.suffix.lower() != ".dae":
        return 1.0
    units = loaded.metadata.get("units")
    if not units:
        return 1.0
    try:
        unit = float(trimesh.units.unit_conversion(str(units), "meters"))
    except Exception:  # trimesh names it "<meter> * meters"; anything else is unreadable
        raise TwinFormatError(f"{where}: mesh {path}: cannot read its COLLADA <unit> ({units!r})") from None
    if not (np.isfinite(unit) and unit > 0):
        raise TwinFormatError(f"{where}: mesh {path}: COLLADA <unit meter> must be a positive number, got {unit}")
    return unit


def box(size: np.ndarray) -> trimesh.Trimesh:
    """Box of full extents ``size`` (3,) m centred on its frame."""
    return trimesh.creation.box(extents=np.asarray(size, dtype=np.float64))


def sphere(radius: float) -> trimesh.Trimesh:
    return trimesh.creation.icosphere(subdivisions=3, radius=float(radius))


def cylinder(radius: float, length: float) -> trimesh.Trimesh:
    """Cylinder along local z, centred, full ``length``."""
    return trimesh.creation.cylinder(radius=float(radius), height=float(length), sections=SEGMENTS)


def capsule(radius: float, length: float) -> trimesh.Trimesh:
    """Capsule along local z: a cylinder of full ``length`` between the centres of two hemispheres."""
    return trimesh.creation.capsule(height=float(length), radius=float(radius), count=[SEGMENTS, SEGMENTS // 2])


def ellipsoid(radii: np.ndarray) -> trimesh.Trimesh:
    m = sphere(1.0)
    m.vertices = m.vertices * np.asarray(radii, dtype=np.float64)
    return m


def plane_box(half_x: float, half_y: float, thickness_m: float = 0.1) -> trimesh.Trimesh:
    """A finite slab standing for an infinite plane: its top face is the plane (z = 0)."""
    m = trimesh.creation.box(extents=(2 * half_x, 2 * half_y, thickness_m))
    m.apply_translation((0.0, 0.0, -thickness_m / 2))
    return m


def positive_sizes(values, n: int, where: str) -> np.ndarray:
    """(n,) finite positive sizes or a TwinFormatError naming ``where``."""
    try:
        v = np.asarray(values, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise TwinFormatError(f"{where}: expected {n} numbers, got {values!r}") from None
    if v.size != n or not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise TwinFormatError(f"{where}: expected {n} positive finite numbers, got {v.tolist()}")
    return v
