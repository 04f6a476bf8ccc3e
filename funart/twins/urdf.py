"""Read a plain URDF (any robot or furniture description) into a ``SourceFile``.

The XML is first parsed with defusedxml (no entity expansion, no DTDs, no external references:
it is the user's file), then handed to yourdfpy for the URDF structure; FunArt reads the meshes
itself (``funart.twins.paths`` resolves ``package://``, ``file://`` and relative references,
``<mesh scale>`` is applied). Link frames at rest come from chaining the joint ``<origin>``s
from the root link (q = 0 everywhere); a joint's axis is given in the child link's frame.

URDF facts kept on purpose: a ``<limit>`` without ``lower`` / ``upper`` means [0, 0] (the URDF
spec's defaults), a revolute / prismatic joint without ``<limit>`` has no limits (reported by
``funart.twins.build``), the axis defaults to (1, 0, 0) and is normalised (the spec asks for a
unit vector; MuJoCo normalises, yourdfpy does not: ``axis_not_unit`` names it).
"""

from __future__ import annotations

import io
import logging
import os
from pathlib import Path

import numpy as np

from funart.errors import FunArtError, TwinFormatError, listed
from funart.twins import meshes
from funart.twins.model import SourceFile, SourceGeometry, SourceJoint, SourceLink, SourceModel, TwinWarning
from funart.twins.paths import PackageResolver

log = logging.getLogger(__name__)
XACRO_NS = "{http://www.ros.org/wiki/xacro}"
NEWLINE = b"\n"
URDF_TAGS = ("link", "joint", "material")


def safe_xml_root(path: Path, data: bytes, expected_tag: str, error: type[FunArtError] = TwinFormatError):
    """defusedxml root element of ``data``; a one-line ``error`` on bad or unsafe XML."""
    from defusedxml import DefusedXmlException
    from defusedxml import ElementTree as SafeET

    try:
        root = SafeET.fromstring(data)
    except DefusedXmlException as exc:
        raise error(f"{path}: refused unsafe XML ({type(exc).__name__}: entities, DTDs and external references are not accepted)") from None
    except SafeET.ParseError as exc:
        raise error(f"{path}: not well-formed XML: {exc}") from None
    if root.tag != expected_tag:
        raise error(f"{path}: expected a <{expected_tag}> root element, got <{root.tag}>")
    return root


def _refuse_unexpanded_xacro(path: Path, data: bytes, root) -> None:
    """A URDF that still holds xacro (``<xacro:...>`` elements, ``$(find ...)`` or ``${...}``
    values in its links, joints and materials) -> one line naming the first one and its line:
    yourdfpy would fail on a float or a path. ``<gazebo>``, ``<transmission>``, ``<ros2_control>``
    are not read, so what they hold does not matter."""
    read = [c for c in root if str(c.tag) in URDF_TAGS or str(c.tag).startswith(XACRO_NS) or str(c.tag).startswith("xacro:")]
    for el in (e for top in read for e in top.iter()):
        tag = str(el.tag)
        if tag.startswith(XACRO_NS) or tag.startswith("xacro:"):
            found = f"<xacro:{tag.rsplit('}', 1)[-1].split(':')[-1]}>"
            needle = tag.rsplit("}", 1)[-1].split(":")[-1]
            break
        hit = next(((k, v) for k, v in el.attrib.items() if "$(" in v or "${" in v), None)
        if hit is not None:
            found, needle = f"<{tag} {hit[0]}=\"{hit[1].strip()}\">", hit[1]
            break
    else:
        return
    at = data.find(needle.encode())
    line = f" (line {data.count(NEWLINE, 0, at) + 1})" if at >= 0 else ""
    raise TwinFormatError(f"{path}: {found}{line} is unexpanded xacro; expand it first (xacro robot.urdf.xacro > {path.name})")


def _origin(T) -> np.ndarray:
    return np.eye(4) if T is None else np.asarray(T, dtype=np.float64).reshape(4, 4)


class _GeometryReader:
    """Turns yourdfpy geometry elements into meshes in the URDF link frame; caches mesh files."""

    def __init__(self, urdf_path: Path, resolver: PackageResolver):
        self.urdf_path, self.resolver = urdf_path, resolver
        self._files: dict[tuple[str, tuple], object] = {}

    def element(self, link: str, role: str, index: int, el, T_world_link: np.ndarray) -> SourceGeometry:
        where = f"{self.urdf_path.name}: link {link!r} {role}[{index}]"
        g = el.geometry
        name = el.name or f"{link}:{role}[{index}]"
        file = path = None
        if g is None:
            raise TwinFormatError(f"{where}: <geometry> is empty")
        if g.mesh is not None:
            kind, file = "mesh", g.mesh.filename
            scale = None if g.mesh.scale is None else np.broadcast_to(np.asarray(g.mesh.scale, dtype=np.float64), (3,))
            resolved = self.resolver.resolve(file, f"{self.urdf_path.name}: link {link!r} {role} mesh")
            path = str(resolved)
            key = (path, None if scale is None else tuple(scale.tolist()))
            if key not in self._files:
                self._files[key] = meshes.load_mesh_file(resolved, where, scale)
            mesh = self._files[key].copy()
        elif g.box is not None:
            kind, mesh = "box", meshes.box(meshes.positive_sizes(g.box.size, 3, f"{where} <box size>"))
        elif g.cylinder is not None:
            kind = "cylinder"
            r, length = meshes.positive_sizes([g.cylinder.radius, g.cylinder.length], 2, f"{where} <cylinder radius length>")
            mesh = meshes.cylinder(r, length)
        elif g.sphere is not None:
            kind, mesh = "sphere", meshes.sphere(meshes.positive_sizes([g.sphere.radius], 1, f"{where} <sphere radius>")[0])
        else:
            raise TwinFormatError(f"{where}: <geometry> holds no box, cylinder, sphere or mesh")
        mesh.apply_transform(T_world_link @ _origin(el.origin))
        return SourceGeometry(mesh, link, name, kind, file, path)


def read_urdf(path: str | Path, package_dirs: dict[str, Path] | None = None, environ: dict[str, str] | None = None) -> SourceFile:
    """The one model of a URDF file (links at rest in the root link's frame, m)."""
    import yourdfpy

    path = Path(path)
    if path.name.endswith(".xacro"):
        raise TwinFormatError(f"{path}: a xacro file; expand it first (xacro {path.name} > robot.urdf)")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TwinFormatError(f"{path}: cannot read: {exc.strerror}") from None
    _refuse_unexpanded_xacro(path, data, safe_xml_root(path, data, "robot"))
    try:
        robot = yourdfpy.URDF.load(io.BytesIO(data), build_scene_graph=False, load_meshes=False, load_collision_meshes=False).robot
    except Exception as exc:  # yourdfpy raises its own URDFError types and plain ValueErrors
        raise TwinFormatError(f"{path}: not a valid URDF: {type(exc).__name__}: {exc}") from None
    if not robot.links:
        raise TwinFormatError(f"{path}: the URDF has no <link>")
    links = {link.name: link for link in robot.links}
    if len(links) != len(robot.links):
        raise TwinFormatError(f"{path}: duplicate link names")
    parent_joint: dict[str, object] = {}
    for j in robot.joints:
        for end in (j.parent, j.child):
            if end not in links:
                raise TwinFormatError(f"{path}: joint {j.name!r} names link {end!r}, which does not exist. Links: {listed(sorted(links))}")
        if j.child in parent_joint:
            raise TwinFormatError(f"{path}: link {j.child!r} is the child of two joints ({parent_joint[j.child].name!r}, {j.name!r})")
        parent_joint[j.child] = j
    roots = [n for n in links if n not in parent_joint]
    if len(roots) != 1:
        raise TwinFormatError(f"{path}: expected one root link (a link that is no joint's child), found {listed(sorted(roots)) if roots else 'none (a cycle)'}")
    root = roots[0]

    # link frames at rest, parents before children
    T: dict[str, np.ndarray] = {root: np.eye(4)}
    pending = list(robot.joints)
    while pending:
        ready = [j for j in pending if j.parent in T]
        if not ready:
            raise TwinFormatError(f"{path}: joints {listed([j.name for j in pending])} are not connected to the root link {root!r}")
        for j in ready:
            T[j.child] = T[j.parent] @ _origin(j.origin)
        pending = [j for j in pending if j.child not in T]

    resolver = PackageResolver(path.parent, dict(package_dirs or {}), dict(os.environ if environ is None else environ))
    reader = _GeometryReader(path, resolver)
    source_links: dict[str, SourceLink] = {}
    for name, link in links.items():
        sl = SourceLink(name, T[name])
        sl.visuals = [reader.element(name, "visual", i, v, T[name]) for i, v in enumerate(link.visuals)]
        sl.collisions = [reader.element(name, "collision", i, c, T[name]) for i, c in enumerate(link.collisions)]
        source_links[name] = sl

    joints, warnings = [], []
    for j in robot.joints:
        Tc = T[j.child]
        axis = np.asarray(j.axis if j.axis is not None else (1.0, 0.0, 0.0), dtype=np.float64)
        norm = float(np.linalg.norm(axis))
        if j.type in ("revolute", "continuous", "prismatic") and not (np.isfinite(norm) and norm > 1e-9):
            raise TwinFormatError(f"{path}: joint {j.name!r}: <axis xyz> {axis.tolist()} is not a direction")
        limits = None
        if j.type in ("revolute", "prismatic") and j.limit is not None:
            lo = 0.0 if j.limit.lower is None else float(j.limit.lower)  # URDF's defaults
            hi = 0.0 if j.limit.upper is None else float(j.limit.upper)
            if not (np.isfinite(lo) and np.isfinite(hi)) or lo > hi:
                raise TwinFormatError(f"{path}: joint {j.name!r}: <limit lower={lo} upper={hi}>: expected finite lower <= upper")
            limits = (lo, hi)
        if j.type in ("revolute", "continuous", "prismatic") and abs(norm - 1.0) > 1e-6:
            warnings.append(TwinWarning("axis_not_unit", f"joint {j.name!r}", f"<axis xyz=\"{' '.join(f'{v:g}' for v in axis)}\"> has length {norm:.4g}: "
                                        f"normalised, as MuJoCo does (tools that do not normalise move the part {norm:.4g}x as far)"))
        joints.append(SourceJoint(
            j.name, j.type, j.parent, j.child,
            axis=Tc[:3, :3] @ (axis / norm if norm > 0 else axis), origin=Tc[:3, 3].copy(), limits=limits,
            mimic=None if j.mimic is None else j.mimic.joint,
        ))
    for name, folder in resolver.guessed.items():
        warnings.append(TwinWarning("package_guess", f"package {name!r}", f"no package.xml names it: the URDF's ancestor folder {folder} is taken as its root"))
    return SourceFile(path, "urdf", [SourceModel(robot.name or path.stem, root, source_links, joints)], warnings)
