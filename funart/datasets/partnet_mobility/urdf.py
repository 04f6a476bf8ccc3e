"""``mobility.urdf`` read through yourdfpy into the small typed view the importer works on.

yourdfpy parses the XML (origins, rpy, axes, limits, mesh names and scales); this module checks
what the importer relies on (joint types, limits, parents, one root, no cycle) and turns a failure
into one ``InputError`` line naming the file, the joint or link and the field. Frames: every
transform is URDF-native (parent link frame), source units.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from funart.errors import InputError
from funart.scene import BASE

URDF_FILE = "mobility.urdf"
MOVABLE_JOINT_TYPES = ("revolute", "prismatic", "continuous")


@dataclass(frozen=True)
class Geometry:
    """One URDF visual or collision element."""

    name: str  # PartNet visual names are "<result.json node name>-<node id>"
    filename: str | None  # mesh file relative to the object folder; None for primitives
    primitive: str | None  # "box" / "cylinder" / "sphere" when not a mesh
    T_link_geom: np.ndarray  # (4, 4) rigid
    scale: np.ndarray  # (3,) mesh scale

    @property
    def node_name(self) -> str:
        """The visual name without its ``-<id>`` suffix (``glass-5`` -> ``glass``)."""
        head, sep, tail = self.name.rpartition("-")
        return head if sep and tail.isdigit() else self.name


@dataclass(frozen=True)
class Link:
    name: str
    visuals: tuple[Geometry, ...]
    collisions: tuple[Geometry, ...]


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    type: str
    parent: str
    child: str
    T_parent_joint: np.ndarray  # (4, 4) joint frame in the parent link frame
    axis: np.ndarray  # (3,) as published (not necessarily unit)
    lower: float | None
    upper: float | None


@dataclass(frozen=True)
class Urdf:
    """The URDF's links and joints. ``joints`` is keyed by child link; ``order`` is URDF order."""

    path: Path
    links: dict[str, Link]
    joints: dict[str, UrdfJoint]
    root: str
    order: tuple[str, ...]

    def rest_transforms(self) -> dict[str, np.ndarray]:
        """T_root_link (4, 4) of every link at q = 0."""
        out = {self.root: np.eye(4)}

        def get(name: str) -> np.ndarray:
            if name not in out:
                j = self.joints[name]
                out[name] = get(j.parent) @ j.T_parent_joint
            return out[name]

        for name in self.order:
            get(name)
        return out

    def body_key(self, link: str) -> str:
        """The movable link whose rigid body holds ``link`` (BASE when fixed to the root)."""
        node = link
        while node in self.joints:
            if self.joints[node].type != "fixed":
                return node
            node = self.joints[node].parent
        return BASE

    def ancestors(self, link: str) -> list[str]:
        out, node = [], link
        while node in self.joints:
            node = self.joints[node].parent
            out.append(node)
        return out


def _geometry(geom, where: str) -> Geometry:
    """A yourdfpy Visual / Collision as a ``Geometry``."""
    g = geom.geometry
    if g is None:
        raise InputError(f"{where}.geometry: missing")
    T = np.eye(4) if geom.origin is None else np.asarray(geom.origin, dtype=np.float64)
    if not np.all(np.isfinite(T)):
        raise InputError(f"{where}.origin: non-finite values")
    if g.mesh is not None:
        if not g.mesh.filename:
            raise InputError(f"{where}.geometry.mesh.filename: missing")
        scale = np.ones(3) if g.mesh.scale is None else np.broadcast_to(np.asarray(g.mesh.scale, dtype=np.float64), (3,)).copy()
        if not np.all(np.isfinite(scale)):
            raise InputError(f"{where}.geometry.mesh.scale: expected 3 finite numbers, got {g.mesh.scale!r}")
        return Geometry(geom.name or "", g.mesh.filename, None, T, scale)
    shape = next((k for k in ("box", "cylinder", "sphere") if getattr(g, k, None) is not None), "primitive")
    return Geometry(geom.name or "", None, shape, T, np.ones(3))


def read_urdf(path: Path) -> Urdf:
    """Parse and check ``mobility.urdf``; every error names the file and the element."""
    import defusedxml
    import defusedxml.ElementTree as safe_et
    import yourdfpy

    if not path.is_file():
        raise InputError(f"{path}: missing (a PartNet-Mobility object folder needs {URDF_FILE})")
    # yourdfpy recovers from broken XML with a log line; a strict parse refuses it first, and
    # defusedxml refuses entity declarations and external references (XML bombs, file reads)
    try:
        root = safe_et.parse(str(path)).getroot()
    except defusedxml.DefusedXmlException as exc:
        raise InputError(f"{path}: refused unsafe XML ({exc})") from None
    except (safe_et.ParseError, OSError) as exc:
        raise InputError(f"{path}: malformed XML: {exc}") from None
    if root.tag != "robot":
        raise InputError(f"{path}: root element is <{root.tag}>, expected <robot>")
    try:
        robot = yourdfpy.URDF.load(str(path), build_scene_graph=False, build_collision_scene_graph=False, load_meshes=False).robot
    except (ValueError, TypeError, AttributeError, KeyError) as exc:
        raise InputError(f"{path}: malformed URDF: {exc}") from None
    links: dict[str, Link] = {}
    order: list[str] = []
    for i, link in enumerate(robot.links):
        if not link.name:
            raise InputError(f"{path}: link[{i}].name: missing")
        if link.name in links:
            raise InputError(f"{path}: duplicate link name {link.name!r}")
        vis = tuple(_geometry(v, f"{path}: link[{link.name}].visual[{k}]") for k, v in enumerate(link.visuals))
        col = tuple(_geometry(c, f"{path}: link[{link.name}].collision[{k}]") for k, c in enumerate(link.collisions))
        links[link.name] = Link(link.name, vis, col)
        order.append(link.name)
    if not links:
        raise InputError(f"{path}: no <link> elements")
    joints: dict[str, UrdfJoint] = {}
    for i, j in enumerate(robot.joints):
        name = j.name or f"joint[{i}]"
        where = f"{path}: joint[{name}]"
        if j.type not in (*MOVABLE_JOINT_TYPES, "fixed"):
            raise InputError(f"{where}.type: {j.type!r}, expected one of revolute / prismatic / continuous / fixed")
        for role, link in (("parent", j.parent), ("child", j.child)):
            if not link or link not in links:
                raise InputError(f"{where}.{role}.link: {link!r} is not a link of the URDF (available: {order})")
        if j.child in joints:
            raise InputError(f"{where}.child.link: link {j.child!r} is the child of two joints")
        axis = np.array([1.0, 0.0, 0.0]) if j.axis is None else np.asarray(j.axis, dtype=np.float64)
        if axis.shape != (3,) or not np.all(np.isfinite(axis)):
            raise InputError(f"{where}.axis.xyz: expected 3 finite numbers, got {j.axis!r}")
        lower = upper = None
        if j.type in ("revolute", "prismatic"):
            if j.limit is None:
                raise InputError(f"{where}.limit: a {j.type} joint needs <limit lower=.. upper=..>")
            lower = 0.0 if j.limit.lower is None else float(j.limit.lower)
            upper = 0.0 if j.limit.upper is None else float(j.limit.upper)
            if not (np.isfinite(lower) and np.isfinite(upper)):
                raise InputError(f"{where}.limit: expected finite lower / upper, got {lower}, {upper}")
            if lower > upper:
                raise InputError(f"{where}.limit: lower {lower} > upper {upper}")
        if j.type != "fixed" and not np.linalg.norm(axis) > 1e-9:
            raise InputError(f"{where}.axis.xyz: zero axis {axis.tolist()}")
        T = np.eye(4) if j.origin is None else np.asarray(j.origin, dtype=np.float64)
        joints[j.child] = UrdfJoint(name, j.type, j.parent, j.child, T, axis, lower, upper)
    roots = [n for n in order if n not in joints]
    if len(roots) != 1:
        raise InputError(f"{path}: expected one root link (a link that is no joint's child), got {roots}")
    for name in order:  # every link must reach the root without a cycle
        node, steps = name, 0
        while node in joints:
            node, steps = joints[node].parent, steps + 1
            if steps > len(order):
                raise InputError(f"{path}: the joints above link {name!r} form a cycle")
    return Urdf(path, links, joints, roots[0], tuple(order))


__all__ = ["MOVABLE_JOINT_TYPES", "URDF_FILE", "Geometry", "Link", "Urdf", "UrdfJoint", "read_urdf"]
