"""The types a twin reader produces, and the twin that FunArt checks.

A reader (``funart.twins.urdf`` / ``mjcf`` / ``usd``) turns a file into ``SourceModel``s: the
kinematic tree at rest in the file's world frame (metres, Z up), every link with its visual
meshes and its collision geometry exactly as the file gives it (``SourceGeometry``: a mesh, or a
primitive as a mesh, and where it came from). ``funart.twins.build`` turns them into a ``Twin``:
a FunArt scene graph (one object per model, parts in the object frame at rest) and a
``SceneCollision`` whose pieces are the source's collision geometry unchanged. Nothing is
convexified here: MuJoCo takes the convex hull of every mesh it collides, as it does with the
user's own file, which is what the check must see.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from funart.errors import listed
from funart.export.collision import SceneCollision
from funart.scene import SceneGraph

WARNING_CODES: dict[str, str] = {
    "joint_without_limits": "a revolute / prismatic joint without limits: swept over the default span (see funart.twins.build)",
    "joint_zero_range": "a joint whose range is a single value: it cannot move, so it is not checked",
    "limit_unit": "joint limits that do not fit the object: probably degrees given as radians (or the reverse), or millimetres as metres; checked as given",
    "rest_outside_limits": "the file's rest pose (q = 0) lies outside the joint's limits: the sweep covers the limits and rest",
    "unsupported_joint": "a joint type FunArt does not sweep (floating, planar, ball, several joints on one body): not checked",
    "floating_base": "the root body has a free / floating joint: welded at its rest pose",
    "mimic_joint": "a mimic joint: swept on its own (the coupling is not modelled)",
    "axis_not_unit": "a joint axis that is not a unit vector: normalised, as MuJoCo and the URDF spec do",
    "package_guess": "a package:// found by an ancestor folder's name, without a package.xml naming it",
    "mesh_unit": "a mesh whose size does not fit the joint geometry: probably in another unit (mm, cm, inch) without a scale",
    "no_collision": "a body without collision geometry: nothing of it can collide",
    "collision_approximation": "a USD collider approximation FunArt reproduces differently (see funart.twins.usd)",
    "unsupported_geometry": "collision geometry FunArt cannot turn into a mesh (height field, SDF): left out",
    "flat_collision": "a flat collision mesh MuJoCo cannot build a hull of: checked thickened to 1 mm (needles are left out)",
    "nonconvex_collision": "a collision mesh that is not convex: MuJoCo collides its convex hull, which fills its cavities",
}


@dataclass(frozen=True)
class TwinWarning:
    """A named finding about the user's file: ``code`` (a key of WARNING_CODES), where, what."""

    code: str
    where: str
    message: str

    def __post_init__(self) -> None:
        if self.code not in WARNING_CODES:
            raise ValueError(f"unknown twin warning code {self.code!r}, expected one of {listed(sorted(WARNING_CODES))}")

    def __str__(self) -> str:
        return f"{self.code}: {self.where}: {self.message}"

    def to_dict(self) -> dict:
        return {"code": self.code, "where": self.where, "message": self.message}


@dataclass(frozen=True)
class SourceGeometry:
    """One visual or collision element of the source, as a triangle mesh.

    mesh: the geometry (the reader's world frame at rest, m; the object frame once in a Twin).
    link: the source link / body / prim that owns it. name: the element's name in the file
    (or ``<link>:collision[i]``). kind: "mesh" or the primitive it was made from (box, sphere,
    cylinder, capsule, ellipsoid, plane). file: the mesh reference as written (e.g.
    ``package://cab/meshes/base.obj``), path: where it was read from. approximation: how the
    source's simulator is asked to collide it ("convexHull" unless the file says otherwise).
    """

    mesh: trimesh.Trimesh
    link: str
    name: str
    kind: str = "mesh"
    file: str | None = None
    path: str | None = None
    approximation: str = "convexHull"

    @property
    def label(self) -> str:
        """How the report names it: the file as written, else the element."""
        return self.file or f"{self.kind} {self.name}"

    def meta(self) -> dict:
        return {"link": self.link, "name": self.name, "kind": self.kind, "file": self.file, "path": self.path, "approximation": self.approximation}


@dataclass
class SourceLink:
    """A link / body of the source at rest: pose (4, 4) in the reader's world frame, its geometry."""

    name: str
    T_world_link: np.ndarray
    visuals: list[SourceGeometry] = field(default_factory=list)
    collisions: list[SourceGeometry] = field(default_factory=list)


@dataclass
class SourceJoint:
    """A joint of the source at rest, in the reader's world frame.

    type: revolute, continuous, prismatic, fixed, or what FunArt does not sweep (floating,
    planar, ball, ...). axis: unit (3,), origin: (3,) a point on the axis (m). limits: (lower,
    upper) in rad or m relative to the rest pose, None when the file gives none.
    """

    name: str
    type: str
    parent: str
    child: str
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    limits: tuple[float, float] | None = None
    mimic: str | None = None


@dataclass
class SourceModel:
    """One articulated model of a file: links by name, joints (child -> parent), the root link."""

    name: str
    root: str
    links: dict[str, SourceLink]
    joints: list[SourceJoint]


@dataclass
class SourceFile:
    """What a reader returns: the models of one file, its format, and what it noticed."""

    path: Path
    format: str
    models: list[SourceModel]
    warnings: list[TwinWarning] = field(default_factory=list)


@dataclass
class Twin:
    """A user's twin ready for ``funart.twins.check``.

    scene: the scene graph (object frame at rest). collision: the source collision geometry per
    body, unchanged. geometry: MuJoCo geom name (``{obj}__{body}__hull{i}``) -> its source (mesh
    in the object frame). links / joints: ``"obj/body"`` / ``"obj/part"`` -> the source link /
    joint name. not_checked: ``"obj/part"`` -> why its joint is not swept. spans: ``"obj/part"``
    -> how the swept range was chosen when the file gives no usable limits.
    """

    path: Path
    format: str
    scene: SceneGraph
    collision: SceneCollision
    geometry: dict[str, SourceGeometry] = field(default_factory=dict)
    warnings: list[TwinWarning] = field(default_factory=list)
    links: dict[str, str] = field(default_factory=dict)
    joints: dict[str, str] = field(default_factory=dict)
    not_checked: dict[str, str] = field(default_factory=dict)
    spans: dict[str, str] = field(default_factory=dict)

    def part_name(self, obj: str, name: str) -> str:
        """The FunArt part of ``name``: a part name, a source link or a source joint name."""
        o = self.scene.object(obj)
        if any(p.name == name for p in o.parts):
            return name
        for table in (self.joints, self.links):
            for key, source in table.items():
                o_name, _, part = key.partition("/")
                if o_name == obj and source == name and part != "base":
                    return part
        raise KeyError(f"object {obj!r} has no part, link or joint {name!r}. Parts: {listed([p.name for p in o.parts])}, joints: "
                       f"{listed(sorted(v for k, v in self.joints.items() if k.startswith(obj + '/')))}")
