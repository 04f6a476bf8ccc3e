"""Assemble an ArticulatedObject from tagged solids: meshes, FIE face regions, grasp frames.

Category generators describe an object as a base solid plus parts (solid, label, joint), FIE
specifications, and elements (``ElementSpec``: knobs, buttons, rockers with a body and a joint of
their own). A rigid FIE's faces are the faces whose manifold provenance carries the FIE's name
(see ``csg.tagged``). An element becomes an FIE of its joint parent with that joint
(``FunctionalElement.joint``): its closed solid is appended to the owner's mesh and the FIE
covers all of its faces (everything that moves); the grasp frame is computed on its tagged grip
faces (their owner-mesh indices in ``extras["grip_faces"]``). ``ObjectBuilder.build`` converts,
validates (every body and every element one watertight, consistently wound solid of positive
volume) and computes each FIE's grasp frame
(``funart.geometry.grasp_frame``, z = the spec's normal).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import trimesh

from funart.errors import ConfigError, listed
from funart.geometry import grasp_frame, triangle_samples
from funart.procgen.csg import Solid, TaggedMesh, to_trimesh
from funart.scene.joint import BASE, Joint
from funart.scene.objects import ArticulatedObject, FunctionalElement, Grounding, Part

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FIESpec:
    """A functional element to extract from its owner's tagged faces.

    name: FIE name, also the provenance tag of its faces. label: handle/knob/button/switch.
    normal: (3,) unit vector out of the mounting surface (object frame), the grasp frame's z.
    tool_bounds: (2, 3) bounds of the tool solid that made the region (object frame, m).
    style: generator style (bar, knob, recessed, lever, rotary, push, rocker).
    """

    name: str
    label: str
    normal: tuple[float, float, float]
    tool_bounds: tuple[tuple[float, float, float], tuple[float, float, float]]
    style: str


@dataclass
class PartSpec:
    name: str
    label: str
    solid: Solid
    joint: Joint
    fies: list[FIESpec] = field(default_factory=list)
    extras: dict[str, Any] = field(default_factory=dict)


@dataclass
class ElementSpec:
    """A functional element with its own body and joint (a knob, push button or rocker).

    fie: its label, grasp normal, style and grip tag (``fie.name`` is the FIE's name and the
    provenance tag of the grip faces, which carry the grasp frame). solid: everything that moves
    with the element (grip + shaft / plunger). joint: its motion, ``joint.parent`` its owner.
    """

    fie: FIESpec
    solid: Solid
    joint: Joint
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.fie.name


def shift_fie(spec: FIESpec, offset: np.ndarray) -> FIESpec:
    """The same FIE with its tool box moved by ``offset`` (m)."""
    lo, hi = (np.asarray(v) + offset for v in spec.tool_bounds)
    return replace(spec, tool_bounds=(tuple(lo.tolist()), tuple(hi.tolist())))


def translate_part(spec: PartSpec, offset: np.ndarray) -> PartSpec:
    """The same part moved by ``offset`` (solid, joint origin and FIE tool boxes)."""
    if not np.any(offset):
        return spec
    j = spec.joint
    joint = Joint(j.type, j.axis, tuple((np.asarray(j.origin) + offset).tolist()), j.lower, j.upper, j.parent)
    fies = [shift_fie(f, offset) for f in spec.fies]
    return PartSpec(spec.name, spec.label, spec.solid.translate(offset), joint, fies, dict(spec.extras))


def _checked_mesh(solid: Solid, what: str) -> TaggedMesh:
    tm = to_trimesh(solid)
    m = tm.mesh
    n_comp = solid.n_components()
    if not (m.is_watertight and m.is_winding_consistent) or m.volume <= 0 or n_comp != 1:
        raise ConfigError(
            f"{what}: generated mesh is not one closed solid (watertight={m.is_watertight}, "
            f"winding={m.is_winding_consistent}, volume={m.volume:.3g}, components={n_comp})"
        )
    return tm


def _make_fie(spec: FIESpec, tm: TaggedMesh, owner: str) -> FunctionalElement:
    faces = tm.faces_of(spec.name)
    if faces.size == 0:
        raise ConfigError(f"{owner}: FIE {spec.name!r} has no faces in the generated mesh")
    points, weights = triangle_samples(tm.mesh.triangles[faces])
    T = grasp_frame(points, np.asarray(spec.normal), weights)
    verts = tm.mesh.vertices[np.unique(tm.mesh.faces[faces])]
    return FunctionalElement(
        name=spec.name,
        label=spec.label,
        face_indices=faces,
        T_obj_fie=T,
        grounding=Grounding.from_points(verts),
        extras={"style": spec.style, "tool_bbox_m": [list(spec.tool_bounds[0]), list(spec.tool_bounds[1])]},
    )


def _with_elements(owner_tm: TaggedMesh, elements: list[ElementSpec], what: str) -> tuple[trimesh.Trimesh, list[FunctionalElement]]:
    """The owner's mesh with each element's closed mesh appended, and the elements' FIEs."""
    meshes, fies = [owner_tm.mesh], []
    n = len(owner_tm.mesh.faces)
    for el in elements:
        tm = _checked_mesh(el.solid, f"{what}.{el.name}")
        grip = _make_fie(el.fie, tm, f"{what}.{el.name}")
        faces = np.arange(n, n + len(tm.mesh.faces))
        n += len(tm.mesh.faces)
        meshes.append(tm.mesh)
        extras = {**grip.extras, **el.extras, "grip_faces": (faces[0] + grip.face_indices).tolist()}
        fies.append(FunctionalElement(el.name, el.fie.label, face_indices=faces, T_obj_fie=grip.T_obj_fie,
                                      grounding=Grounding.from_points(tm.mesh.vertices), extras=extras, joint=el.joint))
    if len(meshes) == 1:
        return owner_tm.mesh, fies
    return trimesh.util.concatenate(meshes), fies


class ObjectBuilder:
    """Collects the base solid, parts and FIEs of one object (object frame, m, front -Y)."""

    def __init__(self, category: str):
        self.category = category
        self.base: Solid | None = None
        self.base_fies: list[FIESpec] = []
        self.parts: list[PartSpec] = []
        self.elements: list[ElementSpec] = []

    def add_base(self, solid: Solid) -> None:
        self.base = solid if self.base is None else self.base + solid

    def cut_base(self, tool: Solid) -> None:
        if self.base is None:
            raise ConfigError(f"{self.category}: cut_base before add_base")
        self.base = self.base - tool

    def add_part(self, spec: PartSpec) -> PartSpec:
        if any(p.name == spec.name for p in self.parts):
            raise ConfigError(f"{self.category}: duplicate part name {spec.name!r}")
        self.parts.append(spec)
        return spec

    def add_element(self, spec: ElementSpec) -> ElementSpec:
        """A knob / button / rocker on its owner ``spec.joint.parent`` (the base or a part)."""
        if any(e.name == spec.name for e in self.elements) or any(p.name == spec.name for p in self.parts):
            raise ConfigError(f"{self.category}: duplicate part/element name {spec.name!r}")
        self.elements.append(spec)
        return spec

    def recentre(self) -> np.ndarray:
        """Shift everything so the base footprint is centred on the origin with its bottom at
        z = 0 (the object-frame convention); returns the applied (3,) offset."""
        lo, hi = self.base.bounds
        offset = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
        self.base = self.base.translate(offset)
        self.parts = [translate_part(p, offset) for p in self.parts]
        self.base_fies = [shift_fie(f, offset) for f in self.base_fies]
        self.elements = [translate_element(e, offset) for e in self.elements]
        return offset

    def count(self, label: str) -> int:
        """Number of parts and elements with ``label`` so far (for names like door0, knob1)."""
        return sum(1 for p in self.parts if p.label == label) + sum(1 for e in self.elements if e.fie.label == label)

    def build(self, name: str, source: dict[str, Any]) -> ArticulatedObject:
        if self.base is None:
            raise ConfigError(f"{self.category}: no base solid")
        owners = {BASE, *(p.name for p in self.parts)}
        for el in self.elements:
            if el.joint.parent not in owners:
                raise ConfigError(f"{self.category}: element {el.name!r} sits on {el.joint.parent!r}, which is not a body (available: {listed(sorted(owners))})")
        base_tm = _checked_mesh(self.base, f"{self.category}.base")
        base_fies = [_make_fie(s, base_tm, f"{self.category}.base") for s in self.base_fies]
        base_mesh, base_elements = _with_elements(base_tm, [e for e in self.elements if e.joint.parent == BASE], f"{self.category}.base")
        parts = []
        for spec in self.parts:
            tm = _checked_mesh(spec.solid, f"{self.category}.{spec.name}")
            fies = [_make_fie(s, tm, f"{self.category}.{spec.name}") for s in spec.fies]
            mesh, elements = _with_elements(tm, [e for e in self.elements if e.joint.parent == spec.name], f"{self.category}.{spec.name}")
            parts.append(Part(name=spec.name, label=spec.label, joint=spec.joint, mesh=mesh, fies=fies + elements,
                              extras=dict(spec.extras)))
        return ArticulatedObject(name=name, category=self.category, base_mesh=base_mesh, parts=parts,
                                 base_fies=base_fies + base_elements, source=source)


def translate_element(spec: ElementSpec, offset: np.ndarray) -> ElementSpec:
    """The same element moved by ``offset`` (solid, joint origin and grip tool box)."""
    if not np.any(offset):
        return spec
    j = spec.joint
    joint = Joint(j.type, j.axis, tuple((np.asarray(j.origin) + offset).tolist()), j.lower, j.upper, j.parent)
    return ElementSpec(shift_fie(spec.fie, offset), spec.solid.translate(offset), joint, dict(spec.extras))


__all__ = ["BASE", "ElementSpec", "FIESpec", "ObjectBuilder", "PartSpec", "shift_fie", "translate_element", "translate_part"]
