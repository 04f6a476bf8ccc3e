"""OpenUSD export (usd-core ``pxr``) with UsdPhysics articulations.

Stage: Z up, metersPerUnit 1, kilogramsPerUnit 1, defaultPrim ``/World`` with a
``PhysicsScene``. Layout of one object ``obj`` (prim names from ``funart.export.names``)::

    /World/<obj>                      Xform at T_world_obj
        <obj>__base                   Xform, RigidBodyAPI + MassAPI + ArticulationRootAPI
            visual                    Mesh (render)
            collision/<obj>__base__hull<i>   Mesh, CollisionAPI + MeshCollisionAPI "convexHull" (guide)
            <obj>__<fie>              Xform at T_obj_fie (a FIE frame)
        <obj>__<part>                 Xform, RigidBodyAPI + MassAPI (same children)
        <obj>__<fie>                  a jointed FIE (``funart.export.fie_links``): its faces, one
                                      hull, its frame; the owner's visual leaves its faces out
        joints/                       Scope
            <obj>__root               PhysicsFixedJoint, no body0, body1 = base
            <obj>__<part>             PhysicsRevoluteJoint / PhysicsPrismaticJoint / PhysicsFixedJoint
            <obj>__<fie>              the jointed FIE's joint, body0 = its owner
    /World/room/room__floor ...       static colliders (CollisionAPI, no rigid body)

Every body prim has the identity transform under its object, i.e. body frames are the object
frame at rest (as in MJCF), so mesh points are written unchanged. Rigid bodies are siblings,
never nested. USD joints only have axis X/Y/Z: every joint uses axis "X" with
localRot0 = localRot1 = the rotation taking +X onto ``Joint.axis`` and localPos0 = localPos1 =
``Joint.origin`` (both bodies share a frame), so the two joint frames coincide at rest.
Revolute limits are in DEGREES (converted here, the only place), prismatic limits in metres;
continuous joints are revolute joints without limits. Mass properties: ``funart.export.inertia``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from funart.export.collision import SceneCollision
from funart.export.fie_links import fie_links, rigid_visual
from funart.export.inertia import DEFAULT_DENSITY, body_inertial
from funart.export.mjcf import FormatExport, fie_frame, part_order
from funart.export.names import ROOM, body_name, fie_name, hull_name, joint_name, room_name, scene_names
from funart.fsio import atomic_output_dir, atomic_write_text
from funart.geometry import quat_from_matrix, rotation_between
from funart.scene import BASE, ArticulatedObject, SceneGraph, single_object_scene

log = logging.getLogger(__name__)

SCENE_USD = "scene.usda"
WORLD = "/World"


@dataclass(frozen=True)
class UsdOptions:
    """Choices of the USD exporter."""

    include_room: bool = True
    include_visual: bool = True
    per_object: bool = False
    """also write ``<obj>.usda`` per object (object at the origin, no room)"""
    density_kg_m3: float = DEFAULT_DENSITY


def x_onto(axis: np.ndarray) -> np.ndarray:
    """(3, 3) rotation taking +X onto the unit ``axis`` (a USD joint's axis is X, Y or Z of its frame)."""
    return rotation_between(np.array([1.0, 0.0, 0.0]), np.asarray(axis, dtype=np.float64))


def _gf_quat(R: np.ndarray):
    from pxr import Gf

    w, x, y, z = quat_from_matrix(R)
    return Gf.Quatf(float(w), Gf.Vec3f(float(x), float(y), float(z)))


def _matrix4d(T: np.ndarray):
    from pxr import Gf

    return Gf.Matrix4d(np.asarray(T, dtype=np.float64).T.tolist())  # USD uses row vectors: transpose


def _mesh_prim(stage, path: str, mesh: trimesh.Trimesh, purpose: str | None = None):
    from pxr import UsdGeom, Vt

    prim = UsdGeom.Mesh.Define(stage, path)
    points = Vt.Vec3fArray.FromNumpy(np.asarray(mesh.vertices, dtype=np.float32))
    prim.CreatePointsAttr(points)
    prim.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(mesh.faces), 3, dtype=np.int32)))
    prim.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(np.asarray(mesh.faces, dtype=np.int32).ravel()))
    prim.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    prim.CreateExtentAttr(UsdGeom.PointBased.ComputeExtent(points))
    if purpose:
        prim.CreatePurposeAttr(purpose)
    return prim


def _collider(stage, path: str, mesh: trimesh.Trimesh):
    from pxr import UsdGeom, UsdPhysics

    prim = _mesh_prim(stage, path, mesh, UsdGeom.Tokens.guide)
    UsdPhysics.CollisionAPI.Apply(prim.GetPrim())
    UsdPhysics.MeshCollisionAPI.Apply(prim.GetPrim()).CreateApproximationAttr(UsdPhysics.Tokens.convexHull)
    return prim


def _body(stage, path: str, key: str, obj: ArticulatedObject, mesh, hulls, visual, opts: UsdOptions, warnings: list[str]):
    """A rigid body prim: ``mesh`` for mass properties, ``visual`` drawn, ``hulls`` colliders."""
    from pxr import Gf, UsdGeom, UsdPhysics

    xf = UsdGeom.Xform.Define(stage, path)
    prim = xf.GetPrim()
    UsdPhysics.RigidBodyAPI.Apply(prim)
    inertial, inertial_warnings = body_inertial(mesh, hulls, opts.density_kg_m3)
    warnings.extend(f"{obj.name}/{key}: {w}" for w in inertial_warnings)
    mass = UsdPhysics.MassAPI.Apply(prim)
    moments, R = inertial.principal()
    mass.CreateMassAttr(float(inertial.mass_kg))
    mass.CreateCenterOfMassAttr(Gf.Vec3f(*map(float, inertial.com)))
    mass.CreateDiagonalInertiaAttr(Gf.Vec3f(*map(float, moments)))
    mass.CreatePrincipalAxesAttr(_gf_quat(R))
    if opts.include_visual and visual is not None:
        _mesh_prim(stage, f"{path}/visual", visual, UsdGeom.Tokens.render)
    if hulls:
        UsdGeom.Scope.Define(stage, f"{path}/collision")
        for i, hull in enumerate(hulls):
            _collider(stage, f"{path}/collision/{hull_name(obj.name, key, i)}", hull)
    return prim


def _joint(stage, path: str, j, body0: str, body1: str):
    from pxr import Gf, UsdPhysics

    if j.type in ("revolute", "continuous"):
        joint = UsdPhysics.RevoluteJoint.Define(stage, path)
    elif j.type == "prismatic":
        joint = UsdPhysics.PrismaticJoint.Define(stage, path)
    else:
        joint = UsdPhysics.FixedJoint.Define(stage, path)
    joint.CreateBody0Rel().SetTargets([body0])
    joint.CreateBody1Rel().SetTargets([body1])
    rot = _gf_quat(x_onto(j.axis_array)) if j.type != "fixed" else Gf.Quatf(1.0)
    origin = Gf.Vec3f(*map(float, j.origin))
    joint.CreateLocalPos0Attr(origin)
    joint.CreateLocalPos1Attr(origin)
    joint.CreateLocalRot0Attr(rot)
    joint.CreateLocalRot1Attr(rot)
    if j.type == "fixed":
        return joint
    joint.CreateAxisAttr(UsdPhysics.Tokens.x)
    if j.type == "revolute":
        joint.CreateLowerLimitAttr(float(math.degrees(j.lower)))
        joint.CreateUpperLimitAttr(float(math.degrees(j.upper)))
    elif j.type == "prismatic":
        joint.CreateLowerLimitAttr(float(j.lower))
        joint.CreateUpperLimitAttr(float(j.upper))
    return joint


def build_stage(scene: SceneGraph, collision: SceneCollision, options: UsdOptions | None = None):
    """An in-memory ``Usd.Stage`` of ``scene`` (see the module docstring); returns (stage, warnings)."""
    from pxr import Gf, Usd, UsdGeom, UsdPhysics

    opts = options or UsdOptions()
    scene_names(scene)
    warnings: list[str] = []
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    UsdPhysics.SetStageKilogramsPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, WORLD)
    stage.SetDefaultPrim(world.GetPrim())
    physics = UsdPhysics.Scene.Define(stage, f"{WORLD}/physicsScene")
    physics.CreateGravityDirectionAttr(Gf.Vec3f(0.0, 0.0, -1.0))
    physics.CreateGravityMagnitudeAttr(9.81)

    for obj in scene.objects:
        root = f"{WORLD}/{obj.name}"
        UsdGeom.Xform.Define(stage, root).AddTransformOp().Set(_matrix4d(obj.T_world_obj))
        bodies: dict[str, str] = {}
        for body in [BASE, *(p.name for p in part_order(obj))]:
            path = f"{root}/{body_name(obj.name, body)}"
            _body(stage, path, body, obj, collision.body_mesh(obj, body), collision.hulls(obj.name, body), rigid_visual(obj, body, collision), opts, warnings)
            bodies[body] = path
        links = fie_links(obj, collision)
        for fl in links:
            path = f"{root}/{body_name(obj.name, fl.name)}"
            _body(stage, path, fl.name, obj, fl.mesh, list(fl.hulls), fl.mesh, opts, warnings)
            warnings.extend(fl.warnings)
            bodies[fl.name] = path
        UsdPhysics.ArticulationRootAPI.Apply(stage.GetPrimAtPath(bodies[BASE]))
        on_links = {fl.name for fl in links}
        for owner, fie in obj.all_fies:
            body = BASE if owner is None else owner.name
            T = fie_frame(collision.body_mesh(obj, body), fie)
            if T is None:
                warnings.append(f"{obj.name}/{fie.name}: no frame, no FIE Xform written")
                continue
            parent = bodies[fie.name] if fie.name in on_links else bodies[body]
            UsdGeom.Xform.Define(stage, f"{parent}/{fie_name(obj.name, fie.name)}").AddTransformOp().Set(_matrix4d(T))
        UsdGeom.Scope.Define(stage, f"{root}/joints")
        fixed = UsdPhysics.FixedJoint.Define(stage, f"{root}/joints/{obj.name}__root")
        fixed.CreateBody1Rel().SetTargets([bodies[BASE]])
        # no body0: the base is fixed to the world; frame 0 (world) must meet frame 1 (base origin)
        fixed.CreateLocalPos0Attr(Gf.Vec3f(*map(float, obj.T_world_obj[:3, 3])))
        fixed.CreateLocalRot0Attr(_gf_quat(obj.T_world_obj[:3, :3]))
        for part in obj.parts:
            _joint(stage, f"{root}/joints/{joint_name(obj.name, part.name)}", part.joint, bodies[part.joint.parent], bodies[part.name])
        for fl in links:
            _joint(stage, f"{root}/joints/{joint_name(obj.name, fl.name)}", fl.joint, bodies[fl.owner], bodies[fl.name])

    if opts.include_room and scene.room is not None:
        UsdGeom.Xform.Define(stage, f"{WORLD}/{ROOM}")
        for key, box in scene.room.static_meshes().items():
            _collider(stage, f"{WORLD}/{ROOM}/{room_name(key)}", box).CreatePurposeAttr(UsdGeom.Tokens.default_)
    return stage, warnings


def write_usd(scene: SceneGraph, collision: SceneCollision, out_dir: str | Path, options: UsdOptions | None = None) -> FormatExport:
    """Write ``out_dir/scene.usda`` (and ``<obj>.usda`` with ``per_object``) atomically."""
    opts = options or UsdOptions()
    out_dir = Path(out_dir)
    files, warnings = [SCENE_USD], []
    with atomic_output_dir(out_dir) as tmp:
        stage, w = build_stage(scene, collision, opts)
        warnings.extend(w)
        atomic_write_text(tmp / SCENE_USD, stage.GetRootLayer().ExportToString())
        if opts.per_object:
            for obj in scene.objects:
                placed = ArticulatedObject(
                    obj.name, obj.category, obj.base_mesh, obj.parts, obj.base_fies, np.eye(4), obj.source, obj.grounding, obj.scores, obj.extras
                )
                one, _ = build_stage(single_object_scene(placed, obj.name), collision, opts)
                atomic_write_text(tmp / f"{obj.name}.usda", one.GetRootLayer().ExportToString())
                files.append(f"{obj.name}.usda")
    return FormatExport(out_dir / SCENE_USD, files, list(dict.fromkeys(warnings)))


def export_usd(scene: SceneGraph, collision: SceneCollision, out_dir: str | Path, options: UsdOptions | None = None) -> Path:
    """Write the scene as OpenUSD (``scene.usda``) atomically; returns its path."""
    return write_usd(scene, collision, out_dir, options).path
