"""MJCF export built with MuJoCo's spec API (``mujoco.MjSpec``).

Model layout (the naming contract of ``funart.export.names``, relied on by ``sim_check``):

- body ``{obj}__base`` in the worldbody at ``T_world_obj``, with NO joint: the base is welded to
  the world, so door-vs-carcass contacts are reported (MuJoCo filters parent-child contacts
  unless the parent is static);
- body ``{obj}__{part}`` nested under its joint parent's body with the identity pose: every body
  frame of an object is the object frame at rest, so hull vertices (object frame) need no
  per-part transform and joint ``pos`` / ``axis`` are ``Joint.origin`` / ``Joint.axis``;
- joint ``{obj}__{part}``: hinge (revolute: limited; continuous: unlimited) or slide; fixed
  parts get no joint;
- one mesh geom ``{obj}__{body}__hull{i}`` per convex hull (group 3, ``maxhullvert``), optional
  visual geoms ``{obj}__{body}__visual`` (group 2, contype = conaffinity = 0);
- explicit inertials (``funart.export.inertia``); sites ``{obj}__{fie}`` at the FIE frames;
- a jointed FIE (knob, button, rocker, lever handle; ``funart.export.fie_links``): body
  ``{obj}__{fie}`` under its owner's body, with joint ``{obj}__{fie}``, one hull of its faces, and
  its site; the owner's visual leaves its faces out;
- room boxes ``room__floor``, ``room__wall_south``... as static worldbody geoms.

``build_mjspec`` keeps meshes inline (vertex lists), for in-memory use; ``export_mjcf`` writes
``scene.xml`` with ``meshes/<geom>.obj`` files, checks it compiles, all atomically.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from funart.errors import ExportError, listed
from funart.export.collision import SceneCollision
from funart.export.fie_links import fie_links, rigid_visual
from funart.export.inertia import DEFAULT_DENSITY, body_inertial
from funart.export.meshfile import obj_bytes
from funart.export.names import body_name, fie_name, hull_name, joint_name, room_name, safe_name, scene_names, visual_name
from funart.fsio import atomic_output_dir, atomic_write_bytes, atomic_write_text
from funart.geometry import quat_from_matrix
from funart.scene import BASE, ArticulatedObject, Part, SceneGraph

log = logging.getLogger(__name__)

SCENE_XML = "scene.xml"
MESH_DIR = "meshes"
COLLISION_GROUP = 3
VISUAL_GROUP = 2
SITE_GROUP = 4


@dataclass(frozen=True)
class MjcfOptions:
    """Choices of the MJCF exporter."""

    include_room: bool = True
    include_visual: bool = False
    density_kg_m3: float = DEFAULT_DENSITY
    max_hull_vertices: int = 64
    site_size_m: float = 0.01


@dataclass
class FormatExport:
    """What an exporter wrote: the main file, every file (relative paths), warnings."""

    path: Path
    files: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


def part_order(obj: ArticulatedObject) -> list[Part]:
    """Parts with every joint parent before its children (stable otherwise)."""
    done: set[str] = {BASE}
    order: list[Part] = []
    pending = list(obj.parts)
    while pending:
        ready = [p for p in pending if p.joint.parent in done]
        if not ready:  # the data model rejects cycles; this guards against a mutated object
            raise ExportError(f"object[{obj.name}]: cannot order parts {listed([p.name for p in pending])} (cyclic joint parents)")
        for p in ready:
            order.append(p)
            done.add(p.name)
        pending = [p for p in pending if p.name not in done]
    return order


def fie_frame(part_mesh: trimesh.Trimesh | None, fie) -> np.ndarray | None:
    """(4, 4) frame of a FIE in the object frame: ``T_obj_fie``, else the centroid of its faces
    (identity rotation), else the centre of its grounding box, else None."""
    if fie.T_obj_fie is not None:
        return fie.T_obj_fie
    T = np.eye(4)
    if fie.face_indices is not None and part_mesh is not None:
        T[:3, 3] = part_mesh.triangles_center[fie.face_indices].mean(0)
        return T
    if fie.grounding is not None:
        T[:3, 3] = (np.asarray(fie.grounding.bbox_min) + np.asarray(fie.grounding.bbox_max)) / 2
        return T
    return None


class _MeshSink:
    """Adds meshes to the spec inline, or as OBJ files under ``folder/meshes``."""

    def __init__(self, spec, folder: Path | None, max_hull_vertices: int):
        self.spec, self.folder, self.maxhullvert = spec, folder, max_hull_vertices
        self.files: list[str] = []

    def add(self, name: str, mesh: trimesh.Trimesh, shell: bool = False) -> None:
        import mujoco

        m = self.spec.add_mesh(name=name)
        m.maxhullvert = self.maxhullvert
        if shell:  # visual meshes need not be closed volumes
            m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        if self.folder is None:
            m.uservert = np.asarray(mesh.vertices, dtype=np.float64).ravel().tolist()
            m.userface = np.asarray(mesh.faces, dtype=np.int64).ravel().tolist()
        else:
            rel = f"{name}.obj"
            atomic_write_bytes(self.folder / MESH_DIR / rel, obj_bytes(mesh))
            m.file = rel
            self.files.append(f"{MESH_DIR}/{rel}")


def _build(scene: SceneGraph, collision: SceneCollision, options: MjcfOptions, folder: Path | None):
    import mujoco

    scene_names(scene)  # raises on clashing or invalid names
    spec = mujoco.MjSpec()
    spec.modelname = safe_name(scene.name)
    spec.compiler.degree = False  # angle="radian"
    spec.compiler.autolimits = True
    if folder is not None:
        spec.meshdir = MESH_DIR
        spec.modelfiledir = str(folder)
    sink = _MeshSink(spec, folder, options.max_hull_vertices)
    warnings: list[str] = []

    def add_geometry(body, obj: ArticulatedObject, name: str, hulls, mesh, visual, rgba) -> None:
        for i, hull in enumerate(hulls):
            gname = hull_name(obj.name, name, i)
            sink.add(gname, hull)
            body.add_geom(name=gname, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=gname, group=COLLISION_GROUP, rgba=rgba)
        if options.include_visual and visual is not None:
            vname = visual_name(obj.name, name)
            sink.add(vname, visual, shell=True)
            body.add_geom(name=vname, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=vname, group=VISUAL_GROUP, contype=0, conaffinity=0, rgba=rgba)
        inertial, inertial_warnings = body_inertial(mesh, hulls, options.density_kg_m3)
        warnings.extend(f"{obj.name}/{name}: {w}" for w in inertial_warnings)
        body.explicitinertial = True
        body.mass = inertial.mass_kg
        moments, R = inertial.principal()
        body.ipos = inertial.com.tolist()
        body.iquat = quat_from_matrix(R).tolist()
        body.inertia = moments.tolist()

    def add_body_geometry(body, obj: ArticulatedObject, name: str, rgba) -> None:
        add_geometry(body, obj, name, collision.hulls(obj.name, name), collision.body_mesh(obj, name), rigid_visual(obj, name, collision), rgba)

    def add_sites(body, obj: ArticulatedObject, mesh, fies) -> None:
        for fie in fies:
            T = fie_frame(mesh, fie)
            if T is None:
                warnings.append(f"{obj.name}/{fie.name}: no frame, no site written")
                continue
            body.add_site(
                name=fie_name(obj.name, fie.name), pos=T[:3, 3].tolist(), quat=quat_from_matrix(T[:3, :3]).tolist(),
                size=[options.site_size_m, 0, 0], group=SITE_GROUP,
            )

    def add_joint(body, obj: ArticulatedObject, name: str, j) -> None:
        if j.type == "fixed":
            return
        jtype = mujoco.mjtJoint.mjJNT_SLIDE if j.type == "prismatic" else mujoco.mjtJoint.mjJNT_HINGE
        joint = body.add_joint(name=joint_name(obj.name, name), type=jtype, pos=list(j.origin), axis=list(j.axis))
        if j.limits is not None:
            joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            joint.range = [j.lower, j.upper]
        else:
            joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE

    for obj in scene.objects:
        T = obj.T_world_obj
        links = fie_links(obj, collision)
        on_links = {fl.name for fl in links}
        base = spec.worldbody.add_body(name=body_name(obj.name, BASE), pos=T[:3, 3].tolist(), quat=quat_from_matrix(T[:3, :3]).tolist())
        add_body_geometry(base, obj, BASE, [0.7, 0.6, 0.5, 1.0])
        add_sites(base, obj, obj.base_mesh, [f for f in obj.base_fies if f.name not in on_links])
        bodies = {BASE: base}
        for part in part_order(obj):
            body = bodies[part.joint.parent].add_body(name=body_name(obj.name, part.name))
            bodies[part.name] = body
            add_joint(body, obj, part.name, part.joint)
            add_body_geometry(body, obj, part.name, [0.3, 0.5, 0.8, 1.0])
            add_sites(body, obj, collision.body_mesh(obj, part.name), [f for f in part.fies if f.name not in on_links])
        for fl in links:
            body = bodies[fl.owner].add_body(name=body_name(obj.name, fl.name))
            add_joint(body, obj, fl.name, fl.joint)
            warnings.extend(fl.warnings)
            add_geometry(body, obj, fl.name, list(fl.hulls), fl.mesh, fl.mesh, [0.2, 0.8, 0.8, 1.0])
            add_sites(body, obj, collision.body_mesh(obj, fl.owner), [fl.fie])

    if options.include_room and scene.room is not None:
        for key, box in scene.room.static_meshes().items():
            lo, hi = box.bounds
            spec.worldbody.add_geom(
                name=room_name(key), type=mujoco.mjtGeom.mjGEOM_BOX, pos=((lo + hi) / 2).tolist(),
                size=((hi - lo) / 2).tolist(), rgba=[0.85, 0.85, 0.8, 1.0 if key == "floor" else 0.3],
            )
    return spec, sink.files, warnings


def build_mjspec(
    scene: SceneGraph, collision: SceneCollision, include_room: bool = True, options: MjcfOptions | None = None
) -> "mujoco.MjSpec":  # noqa: F821
    """An uncompiled ``mujoco.MjSpec`` of ``scene`` with inline meshes (see the module docstring)."""
    opts = MjcfOptions(include_room=include_room) if options is None else options
    spec, _, warnings = _build(scene, collision, opts, None)
    for w in warnings:
        log.info("mjcf: %s", w)
    return spec


def write_mjcf(scene: SceneGraph, collision: SceneCollision, out_dir: str | Path, options: MjcfOptions | None = None) -> FormatExport:
    """Write ``out_dir/scene.xml`` + ``out_dir/meshes/*.obj`` atomically, after checking that the
    written model compiles with ``MjModel.from_xml_path``; returns what was written."""
    import mujoco

    opts = MjcfOptions(include_visual=True) if options is None else options
    out_dir = Path(out_dir)
    with atomic_output_dir(out_dir) as tmp:
        spec, files, warnings = _build(scene, collision, opts, tmp)
        try:
            spec.compile()
            xml = spec.to_xml()
        except Exception as exc:
            raise ExportError(f"MJCF of scene {scene.name!r} does not compile: {exc}") from exc
        atomic_write_text(tmp / SCENE_XML, xml)
        try:
            mujoco.MjModel.from_xml_path(str(tmp / SCENE_XML))
        except Exception as exc:
            raise ExportError(f"written {SCENE_XML} of scene {scene.name!r} does not load in MuJoCo: {exc}") from exc
    return FormatExport(out_dir / SCENE_XML, [SCENE_XML, *files], warnings)


def export_mjcf(scene: SceneGraph, collision: SceneCollision, out_dir: str | Path, options: MjcfOptions | None = None) -> Path:
    """Write the scene as MJCF (``scene.xml`` + one OBJ per hull) atomically; returns scene.xml."""
    return write_mjcf(scene, collision, out_dir, options).path
