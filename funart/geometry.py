"""Frames and shared geometry: the one home for FunArt's frame maths (numpy only, float64).

- Rigid transforms: (4, 4) homogeneous, metres. Names follow the frames: ``T_a_b`` maps b
  coordinates into a coordinates (../shared/CONVENTIONS.md); ``as_transform`` is the one place
  where ``None`` means identity.
- Rotations: about an axis (right-hand rule), between two vectors, as quaternions (w, x, y, z):
  scalar first, the order MuJoCo's ``quat`` attributes and USD's ``Gf.Quatf(real, imaginary)``
  use, and as URDF roll-pitch-yaw (fixed axes, R = Rz(yaw) Ry(pitch) Rx(roll)), radians.
- The canonical object frame the backbone reads (``Canonicalization``, tau) and the O-Voxel grid
  behind it: a point p of the canonical cube [-0.5, 0.5]^3 has grid coordinates (p + 0.5) R, and
  cell (i, j, k) has its centre at grid (i, j, k) + 0.5.
- The grasp frame of a functional element (``grasp_frame``): one rule for ground truth
  (procedural, PartNet-Mobility) and predictions (decoder, geometric rules) alike.
"""

from __future__ import annotations

import math

import numpy as np

# ------------------------------------------------------------------------------------------------
# vectors and rigid transforms
# ------------------------------------------------------------------------------------------------


def unit(v: np.ndarray, what: str = "vector") -> np.ndarray:
    """(3,) float64 ``v / |v|``; ValueError naming ``what`` when ``v`` is zero or not finite."""
    v = np.asarray(v, dtype=np.float64)
    n = float(np.linalg.norm(v))
    if not (math.isfinite(n) and n > 0.0):
        raise ValueError(f"{what}: cannot normalise {v.tolist()} (norm {n:g})")
    return v / n


def as_transform(T: np.ndarray | None) -> np.ndarray:
    """``T`` as a (4, 4) float64 array (not copied when it already is one); ``None`` means identity
    (optional frame arguments)."""
    if T is None:
        return np.eye(4)
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"expected a (4, 4) transform, got shape {T.shape}")
    return T


def make_transform(rotation: np.ndarray | None = None, translation: np.ndarray | None = None) -> np.ndarray:
    """(4, 4) float64 from a (3, 3) rotation and a (3,) translation (identity where omitted)."""
    T = np.eye(4)
    if rotation is not None:
        T[:3, :3] = rotation
    if translation is not None:
        T[:3, 3] = translation
    return T


def invert_transform(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid (4, 4) ``T_a_b`` -> ``T_b_a`` (R^T, -R^T t; exact for rigid transforms)."""
    T = np.asarray(T, dtype=np.float64)
    R_t = T[:3, :3].T
    return make_transform(R_t, -R_t @ T[:3, 3])


def compose(*transforms: np.ndarray) -> np.ndarray:
    """``T_a_b @ T_b_c @ ...`` -> ``T_a_z`` (identity for no arguments)."""
    out = np.eye(4)
    for T in transforms:
        out = out @ np.asarray(T, dtype=np.float64)
    return out


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply (4, 4) ``T`` to (N, 3) points (rotation and translation)."""
    points = np.asarray(points, dtype=np.float64)
    return points @ T[:3, :3].T + T[:3, 3]


def transform_directions(T: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Apply the rotation of (4, 4) ``T`` to (N, 3) or (3,) directions (axes, normals; no translation)."""
    return np.asarray(directions, dtype=np.float64) @ np.asarray(T, dtype=np.float64)[:3, :3].T


def is_rigid(T: np.ndarray, tol: float = 1e-4) -> bool:
    """True when ``T`` is a finite (4, 4) proper rigid transform (R^T R = I, det R = +1)."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return False
    R = T[:3, :3]
    return (
        np.allclose(R.T @ R, np.eye(3), atol=tol)
        and abs(np.linalg.det(R) - 1.0) < tol
        and np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=tol)
    )


def point_line_distance(points: np.ndarray, origin: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Distance of (N, 3) points (or one (3,) point) to the line through ``origin`` along ``axis``."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    d = np.asarray(points, float) - np.asarray(origin, float)
    return np.linalg.norm(d - np.outer(d @ axis, axis).reshape(d.shape), axis=-1)


def frame_from_xz(x: np.ndarray, z: np.ndarray, origin: np.ndarray = (0.0, 0.0, 0.0)) -> np.ndarray:
    """(4, 4) right-handed frame at ``origin`` with z along ``z`` and x along ``x`` made orthogonal
    to it (y = z x x). ValueError when ``x`` is parallel to ``z``."""
    z = unit(z, "frame z")
    x = np.asarray(x, dtype=np.float64)
    x = unit(x - (x @ z) * z, "frame x (parallel to z)")
    return make_transform(np.column_stack([x, np.cross(z, x), z]), origin)


# ------------------------------------------------------------------------------------------------
# rotations
# ------------------------------------------------------------------------------------------------


def rotation_about_axis(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """(3, 3) rotation by ``angle_rad`` about the unit ``axis`` (right-hand rule, Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle_rad) * K + (1.0 - np.cos(angle_rad)) * (K @ K)


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, 3) rotation taking unit vector ``a`` onto unit vector ``b`` (shortest arc)."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    b = np.asarray(b, float) / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    if c < -1.0 + 1e-12:  # opposite: rotate pi about any axis orthogonal to a
        ortho = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(ortho) < 1e-6:
            ortho = np.cross(a, [0.0, 1.0, 0.0])
        return rotation_about_axis(ortho, np.pi)
    K = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion (w, x, y, z), w >= 0, of a (3, 3) rotation matrix (Shepperd's method:
    the largest of w, x, y, z is found first, so no branch divides by a small number)."""
    R = np.asarray(R, dtype=np.float64)
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def matrix_from_quat(q_wxyz: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of a (w, x, y, z) quaternion (normalised first; ValueError when zero)."""
    w, x, y, z = unit(np.asarray(q_wxyz, dtype=np.float64).reshape(4), "quaternion (w, x, y, z)")
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_from_rpy(rpy: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of URDF roll-pitch-yaw (fixed axes): R = Rz(yaw) Ry(pitch) Rx(roll), radians."""
    r, p, y = (float(v) for v in np.asarray(rpy, dtype=np.float64).reshape(3))
    return rotation_about_axis([0, 0, 1], y) @ rotation_about_axis([0, 1, 0], p) @ rotation_about_axis([1, 0, 0], r)


def rpy_from_matrix(R: np.ndarray) -> np.ndarray:
    """(3,) URDF roll-pitch-yaw of a (3, 3) rotation (inverse of ``matrix_from_rpy``), radians.

    At gimbal lock (pitch = +-pi/2) roll and yaw turn about the same axis; all of it goes to yaw."""
    R = np.asarray(R, dtype=np.float64)
    pitch = math.asin(-max(-1.0, min(1.0, R[2, 0])))
    if abs(R[2, 0]) < 1.0 - 1e-9:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:
        roll = 0.0
        yaw = math.atan2(-R[0, 1], R[1, 1])
    return np.array([roll, pitch, yaw])


# ------------------------------------------------------------------------------------------------
# the canonical object frame and the O-Voxel grid
# ------------------------------------------------------------------------------------------------


class Canonicalization:
    """The seed's canonical object frame: tau(x) = s (x - t), t = bbox centre, s = 1 / largest side.

    Maps an object (world or object frame, m) into the cube [-0.5, 0.5]^3 the backbone expects;
    every prediction is mapped back with ``inverse`` before it leaves the model. ``margin`` < 1
    shrinks the scale slightly (TRELLIS.2 uses 0.99999) so the largest side stays strictly inside.
    """

    __slots__ = ("centre", "scale")

    def __init__(self, centre: np.ndarray, scale: float):
        centre = np.asarray(centre, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(centre)) or not np.isfinite(scale) or scale <= 0:
            raise ValueError(f"Canonicalization: need a finite centre and a positive scale, got {centre}, {scale}")
        self.centre = centre
        self.scale = float(scale)

    @classmethod
    def from_points(cls, points: np.ndarray, margin: float = 1.0) -> "Canonicalization":
        """Fit to (N, 3) points: t = centre of their axis-aligned bbox, s = margin / largest side."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(points) == 0:
            raise ValueError("Canonicalization.from_points: no points")
        lo, hi = points.min(0), points.max(0)
        side = float((hi - lo).max())
        if side <= 0:
            raise ValueError("Canonicalization.from_points: the points have zero extent")
        return cls((lo + hi) / 2, margin / side)

    def in_frame(self, T_world_frame: np.ndarray) -> "Canonicalization":
        """The same tau taking points of another frame: tau'(x) = tau(T_world_frame @ x).

        Only translations keep the (centre, scale) form; the world-aligned object frames of
        reconstructed instances are translations (a rotated frame raises ValueError)."""
        T = np.asarray(T_world_frame, dtype=np.float64)
        if T.shape != (4, 4) or not np.allclose(T[:3, :3], np.eye(3), atol=1e-9):
            raise ValueError(f"Canonicalization.in_frame: expected a (4, 4) translation-only transform, got {T.tolist()}")
        return Canonicalization(self.centre - T[:3, 3], self.scale)

    def forward(self, points: np.ndarray) -> np.ndarray:
        """tau: (N, 3) metric points -> canonical [-0.5, 0.5]^3."""
        return (np.asarray(points, dtype=np.float64) - self.centre) * self.scale

    def inverse(self, points: np.ndarray) -> np.ndarray:
        """tau^-1: canonical points -> metric points."""
        return np.asarray(points, dtype=np.float64) / self.scale + self.centre

    def inverse_length(self, length: np.ndarray | float) -> np.ndarray | float:
        """Canonical lengths (e.g. prismatic ranges) -> metres. Directions need no mapping."""
        return np.asarray(length) / self.scale

    def to_dict(self) -> dict:
        return {"centre": self.centre.tolist(), "scale": self.scale}

    @classmethod
    def from_dict(cls, d: dict) -> "Canonicalization":
        return cls(np.asarray(d["centre"], dtype=np.float64), float(d["scale"]))

    def __repr__(self) -> str:
        return f"Canonicalization(centre={self.centre.tolist()}, scale={self.scale:.6g})"


def grid_to_canonical(points_grid: np.ndarray, resolution: int) -> np.ndarray:
    """(N, 3) points in grid units of a resolution-R O-Voxel grid -> the canonical cube: g / R - 0.5."""
    return np.asarray(points_grid, dtype=np.float64) / resolution - 0.5


def canonical_to_grid(points: np.ndarray, resolution: int) -> np.ndarray:
    """(N, 3) canonical points -> grid units (inverse of ``grid_to_canonical``): (p + 0.5) R."""
    return (np.asarray(points, dtype=np.float64) + 0.5) * resolution


def cell_centres(coords: np.ndarray, resolution: int) -> np.ndarray:
    """(N, 3) integer cells of a resolution-R grid -> their centres in the canonical cube: (c + 0.5) / R - 0.5."""
    return grid_to_canonical(np.asarray(coords, dtype=np.float64) + 0.5, resolution)


# ------------------------------------------------------------------------------------------------
# grasp frames of functional elements
# ------------------------------------------------------------------------------------------------

ROUND_RATIO = 1.1
"""a region whose largest in-plane variance is at most this times the other one has no longest extent"""


def triangle_samples(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points and weights of a triangle soup for ``grasp_frame``: each triangle's three edge
    midpoints, each weighted by a third of its area. That quadrature rule is exact for
    polynomials of degree 2 over a triangle, so the weighted centroid and second moment are the
    surface's own: how finely or along which diagonals the region is triangulated does not move
    the frame. (3T, 3) points, (3T,) weights (uniform when the total area is zero)."""
    tri = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    mid = 0.5 * (tri + tri[:, [1, 2, 0]])  # (T, 3, 3) edge midpoints
    w = np.repeat(area / 3.0, 3) if area.sum() > 0 else np.ones(3 * len(tri))
    return mid.reshape(-1, 3), w


def outward_normal(points: np.ndarray, away_from: np.ndarray) -> np.ndarray | None:
    """(3,) unit normal of the plane the points spread in (their least-spread principal direction),
    turned to point away from ``away_from`` (e.g. the object's centre: out of the surface). None
    for fewer than 3 points or collinear ones. Used where the mounting surface is not known
    (the decoder's FIE masks)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 3:
        return None
    c = points.mean(0)
    _, sv, vt = np.linalg.svd(points - c, full_matrices=False)
    if sv[1] < 1e-9:
        return None
    n = vt[2]
    return -n if np.dot(n, c - np.asarray(away_from, dtype=np.float64)) < 0 else n


def _reference_x(z: np.ndarray) -> np.ndarray:
    """The object's +X projected into the plane normal to z, or +Y when z is within ~25 deg of X."""
    ref = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    return ref - (ref @ z) * z


def grasp_frame(points: np.ndarray, normal: np.ndarray | None, weights: np.ndarray | None = None) -> np.ndarray:
    """(4, 4) ``T_obj_fie`` of a functional element's region (object frame, m); the one rule for
    ground truth and predictions.

    points: (N, 3) samples of the region: a mesh region's ``triangle_samples`` with their area
    weights (ground truth) or O-Voxel cells (predictions, uniform weights). normal: (3,) direction out of the
    surface the element is mounted on, the grasp approach direction (procedural objects: the
    generator's; PartNet-Mobility: the support surface's; the geometric rules: the front face's;
    the decoder: ``outward_normal``); None: unknown, identity rotation.

    - origin: the weighted centroid of the points;
    - z: the normal;
    - x: the region's longest extent in the plane normal to z (principal axis of the weighted
      second moment of the projected points: a bar handle's length). A round region (largest
      in-plane variance <= ``ROUND_RATIO`` x the other: a knob, a square button) or one without
      spread has no longest extent: x is then the object's +X projected into the plane (+Y when
      z is within ~25 deg of X), so round elements share one orientation instead of one that
      spins with tessellation or voxel noise;
    - sign of x: its largest-magnitude component is positive (the first of equal ones), stable for
      the axis-aligned handles of upright objects;
    - y = z x x (right-handed).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        raise ValueError("grasp_frame: no points")
    w = np.ones(len(points)) if weights is None else np.asarray(weights, dtype=np.float64).reshape(-1)
    if w.shape != (len(points),) or not w.sum() > 0:
        raise ValueError(f"grasp_frame: expected {len(points)} weights with a positive sum, got shape {w.shape}")
    origin = (points * w[:, None]).sum(0) / w.sum()
    if normal is None or not np.linalg.norm(normal) > 1e-12:
        return make_transform(translation=origin)
    z = unit(normal, "grasp normal")
    d = points - origin
    d = d - np.outer(d @ z, z)
    evals, evecs = np.linalg.eigh((d * w[:, None]).T @ d / w.sum())  # ascending; evals[0] ~ 0 along z
    x = evecs[:, 2] - (evecs[:, 2] @ z) * z
    if evals[2] <= 1e-20 or evals[2] <= ROUND_RATIO * evals[1] or np.linalg.norm(x) < 1e-9:
        x = _reference_x(z)
    x = x / np.linalg.norm(x)
    if x[int(np.argmax(np.abs(x)))] < 0:
        x = -x
    return make_transform(np.column_stack([x, np.cross(z, x), z]), origin)


__all__ = [
    "Canonicalization",
    "ROUND_RATIO",
    "as_transform",
    "canonical_to_grid",
    "cell_centres",
    "compose",
    "frame_from_xz",
    "grasp_frame",
    "grid_to_canonical",
    "invert_transform",
    "is_rigid",
    "make_transform",
    "matrix_from_quat",
    "matrix_from_rpy",
    "outward_normal",
    "point_line_distance",
    "quat_from_matrix",
    "rotation_about_axis",
    "rotation_between",
    "rpy_from_matrix",
    "transform_directions",
    "transform_points",
    "triangle_samples",
    "unit",
]
