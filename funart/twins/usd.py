"""Read a USD articulation (usd-core: UsdGeom + UsdPhysics) into a ``SourceFile``.

The stage is one model rooted at the world: static colliders (no rigid-body ancestor) are the
root link's geometry; every rigid body (``RigidBodyAPI``) hangs from its joint's ``body0``
(``body1`` is the child; no ``body0``, or a static prim without a rigid-body ancestor: the world;
``body0`` alone: that body held by the world, its axis reversed since body1 moves relative to
body0). A rigid body without any joint is welded at
its authored pose (``floating_base``). The authored pose is the rest pose (q = 0).

Units and axes: a referenced layer whose metersPerUnit / upAxis differs from the stage's is named
(``mesh_unit``) and read in the stage's, as USD composes it. Points are scaled by the stage's ``metersPerUnit`` (USD's fallback, 0.01, is
used when unauthored, with a ``mesh_unit`` warning) and a Y-up stage is turned Z-up (+90 deg
about X). Joints: the joint frame is body0's frame composed with ``localPos0`` / ``localRot0``,
``axis`` X / Y / Z in it; revolute limits are degrees (converted to radians), prismatic limits
stage units; unauthored or infinite limits mean none. Revolute, prismatic and fixed joints are
read; spherical, distance and generic (D6) joints are "not checked".

Instanceable prims are read through their instance proxies (Isaac Sim assets keep their
colliders in instanceable references), references and payloads as composed.

Colliders (``CollisionAPI``): meshes (polygons fanned into triangles), cubes, spheres, cylinders,
capsules and cones. ``MeshCollisionAPI`` approximation: "none", "convexHull" and
"meshSimplification" are collided as given (MuJoCo takes the convex hull); "boundingCube" /
"boundingSphere" become that box / sphere in the collider's frame; "convexDecomposition" and
"sdf" are decomposed by FunArt's CoACD (``funart.twins.build``). Visual geometry: the other
gprims under a body whose purpose is not "guide".
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh

from funart.errors import TwinFormatError
from funart.twins import meshes
from funart.twins.model import SourceFile, SourceGeometry, SourceJoint, SourceLink, SourceModel, TwinWarning

WORLD = "world"
_AXES = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}


def _matrix(gf) -> np.ndarray:
    return np.asarray(gf, dtype=np.float64).T  # USD matrices act on row vectors


def _rigid(M: np.ndarray) -> np.ndarray:
    """The rotation + translation of a (4, 4) that may carry scale (polar decomposition)."""
    U, _, Vt = np.linalg.svd(M[:3, :3])
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, M[:3, 3]
    return T


def _quat_matrix(q) -> np.ndarray:
    """(3, 3) rotation of a Gf quaternion (None = identity)."""
    if q is None:
        return np.eye(3)
    w, (x, y, z) = float(q.GetReal()), (float(v) for v in q.GetImaginary())
    n = math.sqrt(w * w + x * x + y * y + z * z) or 1.0
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _get(attr, default=None):
    if not attr or not attr.HasAuthoredValue():
        v = attr.Get() if attr else None
        return default if v is None else v
    return attr.Get()


def layer_unit_warnings(stage, path: Path) -> list[TwinWarning]:
    """``mesh_unit`` for each referenced layer whose metersPerUnit or upAxis differs from the stage's:
    USD composes its prims unscaled, so they are read in the stage's unit and axes (as PhysX reads them)."""
    from pxr import UsdGeom

    root = stage.GetRootLayer()
    mine = {"metersPerUnit": float(UsdGeom.GetStageMetersPerUnit(stage)), "upAxis": str(UsdGeom.GetStageUpAxis(stage))}
    out = []
    for layer in stage.GetUsedLayers():
        if layer == root or layer.anonymous:
            continue
        for key, value in mine.items():
            if layer.pseudoRoot.HasInfo(key) and layer.pseudoRoot.GetInfo(key) != value and not (
                    key == "metersPerUnit" and math.isclose(float(layer.pseudoRoot.GetInfo(key)), value)):
                out.append(TwinWarning("mesh_unit", f"layer {Path(layer.realPath or layer.identifier).name}",
                                       f"{key} {layer.pseudoRoot.GetInfo(key)} while stage {path.name} says {value}: its prims are read in the "
                                       f"stage's {'unit' if key == 'metersPerUnit' else 'axes'} (USD composes them unconverted), as PhysX reads them"))
    return out


class _StageReader:
    def __init__(self, path: Path, stage):
        from pxr import Usd, UsdGeom

        self.path, self.stage = path, stage
        self.warnings: list[TwinWarning] = []
        if stage.HasAuthoredMetadata("metersPerUnit"):
            self.mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
        else:
            self.mpu = 0.01
            self.warnings.append(TwinWarning("mesh_unit", f"stage {path.name}", "metersPerUnit is not authored: USD's default 0.01 (centimetres) is used"))
        fix = np.eye(4)
        if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y:
            fix[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # +90 deg about X: +Y -> +Z
        self.T_fix = fix @ np.diag([self.mpu, self.mpu, self.mpu, 1.0])
        self.cache = UsdGeom.XformCache(Usd.TimeCode.Default())
        self.warnings.extend(layer_unit_warnings(stage, path))

    def world(self, prim) -> np.ndarray:
        """(4, 4) local-to-world of ``prim`` in metres, Z up (may carry the prim's scale)."""
        return self.T_fix @ _matrix(self.cache.GetLocalToWorldTransform(prim))

    def shape(self, prim, approximation: str) -> tuple[trimesh.Trimesh | None, str]:
        """The prim's geometry in its own frame (stage units) and its kind."""
        from pxr import UsdGeom

        where = f"{self.path.name}: prim {prim.GetPath()}"
        if prim.IsA(UsdGeom.Mesh):
            m = UsdGeom.Mesh(prim)
            pts = np.asarray(_get(m.GetPointsAttr(), []), dtype=np.float64).reshape(-1, 3)
            counts = np.asarray(_get(m.GetFaceVertexCountsAttr(), []), dtype=np.int64)
            idx = np.asarray(_get(m.GetFaceVertexIndicesAttr(), []), dtype=np.int64)
            if len(pts) == 0 or len(counts) == 0 or counts.sum() != len(idx) or (len(idx) and (idx.min() < 0 or idx.max() >= len(pts))):
                raise TwinFormatError(f"{where}: mesh points / faceVertexCounts / faceVertexIndices do not fit together")
            tris, start = [], 0
            for c in counts.tolist():
                tris.extend((idx[start], idx[start + k], idx[start + k + 1]) for k in range(1, c - 1))
                start += c
            mesh, kind = trimesh.Trimesh(pts, np.asarray(tris, dtype=np.int64).reshape(-1, 3), process=False), "mesh"
        elif prim.IsA(UsdGeom.Cube):
            mesh, kind = meshes.box(np.full(3, float(_get(UsdGeom.Cube(prim).GetSizeAttr(), 2.0)))), "box"
        elif prim.IsA(UsdGeom.Sphere):
            mesh, kind = meshes.sphere(float(_get(UsdGeom.Sphere(prim).GetRadiusAttr(), 1.0))), "sphere"
        elif prim.IsA(UsdGeom.Cylinder) or prim.IsA(UsdGeom.Capsule) or prim.IsA(UsdGeom.Cone):
            g = (UsdGeom.Cylinder if prim.IsA(UsdGeom.Cylinder) else UsdGeom.Capsule if prim.IsA(UsdGeom.Capsule) else UsdGeom.Cone)(prim)
            r, h = float(_get(g.GetRadiusAttr(), 1.0)), float(_get(g.GetHeightAttr(), 2.0))
            kind = "cylinder" if prim.IsA(UsdGeom.Cylinder) else "capsule" if prim.IsA(UsdGeom.Capsule) else "cone"
            mesh = meshes.cylinder(r, h) if kind == "cylinder" else meshes.capsule(r, h) if kind == "capsule" else trimesh.creation.cone(r, h, sections=meshes.SEGMENTS).apply_translation((0, 0, -h / 2))
            axis = str(_get(g.GetAxisAttr(), "Z"))
            if axis in ("X", "Y"):
                R = np.eye(4)
                R[:3, :3] = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]]) if axis == "X" else np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
                mesh.apply_transform(R)
        else:
            return None, prim.GetTypeName() or "untyped prim"
        if approximation == "boundingCube":
            lo, hi = mesh.bounds
            mesh, kind = meshes.box(np.maximum(hi - lo, 1e-6)).apply_translation((lo + hi) / 2), f"{kind} (boundingCube)"
        elif approximation == "boundingSphere":
            c = mesh.bounds.mean(0)
            mesh, kind = meshes.sphere(float(np.linalg.norm(mesh.vertices - c, axis=1).max())).apply_translation(c), f"{kind} (boundingSphere)"
        return mesh, kind

    def geometry(self, prim, link: str, approximation: str) -> SourceGeometry | None:
        mesh, kind = self.shape(prim, approximation)
        if mesh is None:
            self.warnings.append(TwinWarning("unsupported_geometry", f"prim {prim.GetPath()}", f"a {kind} collider cannot be turned into a mesh: left out of the check"))
            return None
        mesh.apply_transform(self.world(prim))
        return SourceGeometry(mesh, link, str(prim.GetPath()), kind, None, None, approximation)


def read_usd(path: str | Path) -> SourceFile:
    """The model of a USD stage (world frame in metres, Z up)."""
    from pxr import Tf, Usd, UsdGeom, UsdPhysics

    path = Path(path)
    if not path.is_file():
        raise TwinFormatError(f"{path}: USD file not found")
    try:
        stage = Usd.Stage.Open(str(path))
    except Tf.ErrorException as exc:
        raise TwinFormatError(f"{path}: cannot open the USD stage: {str(exc).strip().splitlines()[-1]}") from None
    if stage is None:
        raise TwinFormatError(f"{path}: cannot open the USD stage")
    r = _StageReader(path, stage)
    prims = list(stage.Traverse(Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)))  # instanceable colliders (Isaac assets) included
    bodies = [p for p in prims if p.HasAPI(UsdPhysics.RigidBodyAPI)]
    names = [b.GetName() for b in bodies]
    link_of = {str(b.GetPath()): (b.GetName() if names.count(b.GetName()) == 1 else str(b.GetPath())) for b in bodies}
    links = {WORLD: SourceLink(WORLD, np.eye(4))}
    for b in bodies:
        links[link_of[str(b.GetPath())]] = SourceLink(link_of[str(b.GetPath())], _rigid(r.world(b)))

    def owner(prim) -> str:
        p = prim
        while p and p.IsValid() and not p.IsPseudoRoot():
            if str(p.GetPath()) in link_of:
                return link_of[str(p.GetPath())]
            p = p.GetParent()
        return WORLD

    for p in prims:
        if not p.IsA(UsdGeom.Gprim):
            continue
        link = owner(p)
        if p.HasAPI(UsdPhysics.CollisionAPI):
            approx = "none"
            if p.HasAPI(UsdPhysics.MeshCollisionAPI):
                approx = str(_get(UsdPhysics.MeshCollisionAPI(p).GetApproximationAttr(), "none"))
            g = r.geometry(p, link, approx)
            if g is not None:
                links[link].collisions.append(g)
        elif link != WORLD and str(_get(UsdGeom.Imageable(p).GetPurposeAttr(), "default")) != "guide":
            mesh, _ = r.shape(p, "none")
            if mesh is not None:
                links[link].visuals.append(SourceGeometry(mesh.apply_transform(r.world(p)), link, str(p.GetPath()), "mesh"))

    def body_of(joint, target) -> str:
        """The link a joint's body relationship names: a rigid body, or the world for a static prim."""
        prim = stage.GetPrimAtPath(target)
        if not prim or not prim.IsValid():
            raise TwinFormatError(f"{path.name}: joint {joint.GetPath()}: body target {target} does not exist")
        link = owner(prim)
        if link != WORLD and str(target) not in link_of:
            raise TwinFormatError(f"{path.name}: joint {joint.GetPath()}: body target {target} lies inside rigid body {link!r}: "
                                  f"expected the rigid body prim itself (RigidBodyAPI) or a static prim")
        return link

    joints, children = [], set()
    for p in prims:
        if not p.IsA(UsdPhysics.Joint):
            continue
        j = UsdPhysics.Joint(p)
        t0, t1 = j.GetBody0Rel().GetTargets(), j.GetBody1Rel().GetTargets()
        b0, b1 = (body_of(p, t[0]) if t else WORLD for t in (t0, t1))
        if b0 == WORLD and b1 == WORLD:
            continue  # nothing that moves
        reversed_ = b1 == WORLD  # body0 alone (or on a static prim): it moves by -q relative to the world
        child, parent = (b0, WORLD) if reversed_ else (b1, b0)
        if child in children:
            raise TwinFormatError(f"{path.name}: rigid body {child!r} is body1 of two joints (joints form a tree: body0 = parent, body1 = child)")
        children.add(child)
        T0 = r.world(stage.GetPrimAtPath(t0[0])) if t0 else r.T_fix
        pos = np.asarray(_get(j.GetLocalPos0Attr(), (0.0, 0.0, 0.0)), dtype=np.float64)
        origin = T0[:3, :3] @ pos + T0[:3, 3]
        R_joint = _rigid(T0)[:3, :3] @ _quat_matrix(_get(j.GetLocalRot0Attr()))
        name = p.GetName()
        if p.IsA(UsdPhysics.RevoluteJoint) or p.IsA(UsdPhysics.PrismaticJoint):
            rev = p.IsA(UsdPhysics.RevoluteJoint)
            jj = UsdPhysics.RevoluteJoint(p) if rev else UsdPhysics.PrismaticJoint(p)
            axis = (-1.0 if reversed_ else 1.0) * (R_joint @ _AXES.get(str(_get(jj.GetAxisAttr(), "X")), _AXES["X"]))
            lo, hi = _get(jj.GetLowerLimitAttr()), _get(jj.GetUpperLimitAttr())
            limits = None
            if lo is not None and hi is not None and math.isfinite(lo) and math.isfinite(hi):
                f = math.radians(1.0) if rev else r.mpu
                limits = (float(lo) * f, float(hi) * f)
                if limits[0] > limits[1]:
                    raise TwinFormatError(f"{path.name}: joint {p.GetPath()}: lowerLimit {lo} > upperLimit {hi}")
            joints.append(SourceJoint(name, "revolute" if rev else "prismatic", parent, child, axis=axis, origin=origin, limits=limits))
        elif p.IsA(UsdPhysics.FixedJoint):
            joints.append(SourceJoint(name, "fixed", parent, child, origin=origin))
        else:
            joints.append(SourceJoint(name, p.GetTypeName() or "generic joint", parent, child, origin=origin))
    for b in bodies:
        link = link_of[str(b.GetPath())]
        if link not in children:
            r.warnings.append(TwinWarning("floating_base", f"rigid body {link!r}", "no joint holds it: welded at its authored pose"))
            joints.append(SourceJoint(f"{link}__welded", "fixed", WORLD, link, origin=links[link].T_world_link[:3, 3].copy()))
    default = stage.GetDefaultPrim()
    name = default.GetName() if default and default.IsValid() else path.stem
    return SourceFile(path, "usd", [SourceModel(name, WORLD, links, joints)], r.warnings)
