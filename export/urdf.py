"""URDF export: one URDF per object (object frame) and an optional scene URDF (world frame).

Layout written by ``write_urdf``::

    <obj>/<obj>.urdf            base link at the object origin
    <obj>/meshes/<name>.obj     one OBJ per collision hull + one visual OBJ per body (link frame)
    scene.urdf                  (optional) link "world", every object fixed at T_world_obj,
                                link "room" with the floor and walls as boxes

Link frames: the base link is the object frame; the link of a part is the object frame at rest
translated to ``Joint.origin`` (axis-aligned with the object frame, rpy = 0), so the joint
``<origin>`` is the offset between the parent's and the child's origins and ``<axis>`` is
``Joint.axis``. Mesh files are written in their link frame. Continuous joints are
``continuous`` (no ``<limit>``); revolute / prismatic limits carry ``effort`` and ``velocity``.
A jointed FIE (knob, button, rocker, lever handle) is a link ``{obj}__{fie}`` with its joint
``{obj}__{fie}`` under its owner's link (``funart.export.fie_links``), its link frame at the
FIE joint's origin.
Inertials come from ``funart.export.inertia`` (full tensor about the centre of mass).

The ``<mujoco><compiler .../></mujoco>`` block makes MuJoCo keep the base link
(``fusestatic="false"``), drop visual geoms (``discardvisual="true"``) and resolve mesh paths
relative to the URDF file (``strippath="false"``). MuJoCo does not schema-check this block.
"""

from __future__ import annotations

import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from funart.export.collision import SceneCollision
from funart.export.fie_links import FieLink, fie_links, rigid_visual
from funart.export.inertia import DEFAULT_DENSITY, body_inertial
from funart.export.meshfile import obj_bytes
from funart.export.mjcf import FormatExport, part_order
from funart.export.names import ROOM, body_name, hull_name, joint_name, room_name, safe_name, scene_names, visual_name
from funart.fsio import atomic_output_dir, atomic_write_bytes, atomic_write_text
from funart.geometry import make_transform, rpy_from_matrix
from funart.scene import BASE, ArticulatedObject, SceneGraph

log = logging.getLogger(__name__)

SCENE_URDF = "scene.urdf"
WORLD_LINK = "world"


@dataclass(frozen=True)
class UrdfOptions:
    """Choices of the URDF exporter. Efforts in N m (revolute) or N (prismatic), velocities in
    rad/s or m/s: nominal values for simulators that require them, not identified ones."""

    scene_urdf: bool = True
    include_room: bool = True
    include_visual: bool = True
    density_kg_m3: float = DEFAULT_DENSITY
    effort: float = 50.0
    velocity: float = 2.0


def _fmt(values) -> str:
    return " ".join(f"{float(v):.12g}" for v in np.atleast_1d(values))


def link_origin(obj: ArticulatedObject, body: str) -> np.ndarray:
    """(3,) origin of a body's link frame in the object frame (base: 0; part: Joint.origin)."""
    return np.zeros(3) if body == BASE else obj.part(body).joint.origin_array


def _origin(parent: ET.Element, xyz, rpy=(0.0, 0.0, 0.0)) -> None:
    ET.SubElement(parent, "origin", xyz=_fmt(xyz), rpy=_fmt(rpy))


def _mujoco_block(robot: ET.Element) -> None:
    mj = ET.SubElement(robot, "mujoco")
    ET.SubElement(mj, "compiler", angle="radian", fusestatic="false", discardvisual="true", strippath="false", balanceinertia="false")


class _ObjectWriter:
    """Builds the link / joint elements of one object and writes its mesh files."""

    def __init__(self, obj: ArticulatedObject, collision: SceneCollision, options: UrdfOptions, folder: Path):
        self.obj, self.collision, self.opts, self.folder = obj, collision, options, folder
        self.files: list[str] = []
        self.warnings: list[str] = []
        self.written: set[str] = set()

    def _mesh_file(self, name: str, mesh, offset: np.ndarray) -> str:
        rel = f"meshes/{name}.obj"
        if rel not in self.written:
            atomic_write_bytes(self.folder / rel, obj_bytes(mesh, make_transform(translation=-offset)))
            self.written.add(rel)
        self.files.append(f"{self.obj.name}/{rel}")
        return rel

    def _link(self, robot: ET.Element, key: str, offset: np.ndarray, mesh, hulls, visual, prefix: str) -> None:
        """One link: ``key`` a body or jointed-FIE name, ``offset`` its frame's origin (object frame);
        ``mesh`` for inertia, ``visual`` drawn, ``hulls`` the colliders (object frame)."""
        obj = self.obj
        link = ET.SubElement(robot, "link", name=body_name(obj.name, key))
        inertial, warnings = body_inertial(mesh, hulls, self.opts.density_kg_m3)
        self.warnings.extend(f"{obj.name}/{key}: {w}" for w in warnings)
        el = ET.SubElement(link, "inertial")
        _origin(el, inertial.com - offset)
        ET.SubElement(el, "mass", value=f"{inertial.mass_kg:.12g}")
        I = inertial.inertia
        ET.SubElement(el, "inertia", ixx=f"{I[0, 0]:.12g}", ixy=f"{I[0, 1]:.12g}", ixz=f"{I[0, 2]:.12g}",
                      iyy=f"{I[1, 1]:.12g}", iyz=f"{I[1, 2]:.12g}", izz=f"{I[2, 2]:.12g}")
        if self.opts.include_visual and visual is not None:
            vis = ET.SubElement(link, "visual", name=visual_name(obj.name, key))
            _origin(vis, (0, 0, 0))
            ET.SubElement(ET.SubElement(vis, "geometry"), "mesh", filename=prefix + self._mesh_file(visual_name(obj.name, key), visual, offset))
        for i, hull in enumerate(hulls):
            name = hull_name(obj.name, key, i)
            c = ET.SubElement(link, "collision", name=name)
            _origin(c, (0, 0, 0))
            ET.SubElement(ET.SubElement(c, "geometry"), "mesh", filename=prefix + self._mesh_file(name, hull, offset))

    def link(self, robot: ET.Element, body: str, prefix: str) -> None:
        obj = self.obj
        mesh = self.collision.body_mesh(obj, body)
        self._link(robot, body, link_origin(obj, body), mesh, self.collision.hulls(obj.name, body), rigid_visual(obj, body, self.collision), prefix)

    def _joint(self, robot: ET.Element, key: str, j, offset: np.ndarray) -> None:
        obj = self.obj
        el = ET.SubElement(robot, "joint", name=joint_name(obj.name, key), type=j.type)
        _origin(el, offset - link_origin(obj, j.parent))
        ET.SubElement(el, "parent", link=body_name(obj.name, j.parent))
        ET.SubElement(el, "child", link=body_name(obj.name, key))
        if j.type != "fixed":
            ET.SubElement(el, "axis", xyz=_fmt(j.axis))
        if j.limits is not None:
            ET.SubElement(el, "limit", lower=f"{j.lower:.12g}", upper=f"{j.upper:.12g}", effort=f"{self.opts.effort:g}", velocity=f"{self.opts.velocity:g}")

    def joint(self, robot: ET.Element, part) -> None:
        self._joint(robot, part.name, part.joint, link_origin(self.obj, part.name))

    def fie_link(self, robot: ET.Element, fl: FieLink, prefix: str) -> None:
        """A jointed FIE: its link (frame at the FIE joint's origin) and its joint to the owner."""
        offset = fl.joint.origin_array
        self.warnings.extend(fl.warnings)
        self._link(robot, fl.name, offset, fl.mesh, list(fl.hulls), fl.mesh, prefix)
        self._joint(robot, fl.name, fl.joint, offset)

    def elements(self, robot: ET.Element, prefix: str = "") -> None:
        self.link(robot, BASE, prefix)
        for part in part_order(self.obj):
            self.link(robot, part.name, prefix)
            self.joint(robot, part)
        for fl in fie_links(self.obj, self.collision):
            self.fie_link(robot, fl, prefix)


def _to_text(robot: ET.Element) -> str:
    ET.indent(robot, space="  ")
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def _room_link(robot: ET.Element, scene: SceneGraph) -> None:
    link = ET.SubElement(robot, "link", name=ROOM)
    for key, box in scene.room.static_meshes().items():
        lo, hi = box.bounds
        c = ET.SubElement(link, "collision", name=room_name(key))
        _origin(c, (lo + hi) / 2)
        ET.SubElement(ET.SubElement(c, "geometry"), "box", size=_fmt(hi - lo))
    joint = ET.SubElement(robot, "joint", name=f"{ROOM}__fixed", type="fixed")
    _origin(joint, (0, 0, 0))
    ET.SubElement(joint, "parent", link=WORLD_LINK)
    ET.SubElement(joint, "child", link=ROOM)


def write_urdf(scene: SceneGraph, collision: SceneCollision, out_dir: str | Path, options: UrdfOptions | None = None) -> FormatExport:
    """Write one URDF per object (and ``scene.urdf``) under ``out_dir`` atomically.

    Returns the scene URDF as ``path`` when written, else the first object's URDF.
    """
    opts = options or UrdfOptions()
    scene_names(scene)
    out_dir = Path(out_dir)
    files: list[str] = []
    warnings: list[str] = []
    with atomic_output_dir(out_dir) as tmp:
        scene_robot = ET.Element("robot", name=safe_name(scene.name))
        _mujoco_block(scene_robot)
        ET.SubElement(scene_robot, "link", name=WORLD_LINK)
        for obj in scene.objects:
            writer = _ObjectWriter(obj, collision, opts, tmp / obj.name)
            robot = ET.Element("robot", name=obj.name)
            _mujoco_block(robot)
            writer.elements(robot)
            atomic_write_text(tmp / obj.name / f"{obj.name}.urdf", _to_text(robot))
            files.append(f"{obj.name}/{obj.name}.urdf")
            if opts.scene_urdf:
                # the same links and joints, meshes referenced from the object's folder
                writer.files = []
                writer.elements(scene_robot, prefix=f"{obj.name}/")
                fixed = ET.SubElement(scene_robot, "joint", name=f"{obj.name}__placement", type="fixed")
                _origin(fixed, obj.T_world_obj[:3, 3], rpy_from_matrix(obj.T_world_obj[:3, :3]))
                ET.SubElement(fixed, "parent", link=WORLD_LINK)
                ET.SubElement(fixed, "child", link=body_name(obj.name, BASE))
            files.extend(sorted(set(writer.files)))
            warnings.extend(dict.fromkeys(writer.warnings))
        if opts.scene_urdf:
            if opts.include_room and scene.room is not None:
                _room_link(scene_robot, scene)
            atomic_write_text(tmp / SCENE_URDF, _to_text(scene_robot))
            files.insert(0, SCENE_URDF)
    main = out_dir / (SCENE_URDF if opts.scene_urdf else files[0])
    return FormatExport(main, sorted(set(files), key=files.index), warnings)


def export_urdf(scene: SceneGraph, collision: SceneCollision, out_dir: str | Path, options: UrdfOptions | None = None) -> Path:
    """Write the URDFs of ``scene`` under ``out_dir``; returns the main URDF path."""
    return write_urdf(scene, collision, out_dir, options).path
