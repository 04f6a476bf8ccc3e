"""Assemble an ArticulatedObject from tagged solids: meshes, FIE face regions, grasp frames.

Category generators describe an object as a base solid plus parts (solid, label, joint) and
FIE specifications; every FIE's faces are the faces whose manifold provenance carries the FIE's
name (see ``csg.tagged``). ``ObjectBuilder.build`` converts, validates (watertight, consistently
wound, positive volume, one connected body) and computes each FIE's grasp frame
(``funart.geometry.grasp_frame``, z = the spec's normal).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from funart.errors import ConfigError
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


class ObjectBuilder:
    """Collects the base solid, parts and FIEs of one object (object frame, m, front -Y)."""

    def __init__(self, category: str):
        self.category = category
        self.base: Solid | None = None
        self.base_fies: list[FIESpec] = []
        self.parts: list[PartSpec] = []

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

    def recentre(self) -> np.ndarray:
        """Shift everything so the base footprint is centred on the origin with its bottom at
        z = 0 (the object-frame convention); returns the applied (3,) offset."""
        lo, hi = self.base.bounds
        offset = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
        self.base = self.base.translate(offset)
        self.parts = [translate_part(p, offset) for p in self.parts]
        self.base_fies = [shift_fie(f, offset) for f in self.base_fies]
        return offset

    def count(self, label: str) -> int:
        """Number of parts with ``label`` so far (for names like door0, door1)."""
        return sum(1 for p in self.parts if p.label == label)

    def build(self, name: str, source: dict[str, Any]) -> ArticulatedObject:
        if self.base is None:
            raise ConfigError(f"{self.category}: no base solid")
        base_tm = _checked_mesh(self.base, f"{self.category}.base")
        base_fies = [_make_fie(s, base_tm, f"{self.category}.base") for s in self.base_fies]
        parts = []
        for spec in self.parts:
            tm = _checked_mesh(spec.solid, f"{self.category}.{spec.name}")
            fies = [_make_fie(s, tm, f"{self.category}.{spec.name}") for s in spec.fies]
            parts.append(Part(name=spec.name, label=spec.label, joint=spec.joint, mesh=tm.mesh, fies=fies,
                              extras=dict(spec.extras)))
        return ArticulatedObject(name=name, category=self.category, base_mesh=base_tm.mesh, parts=parts,
                                 base_fies=base_fies, source=source)


__all__ = ["BASE", "FIESpec", "ObjectBuilder", "PartSpec", "shift_fie", "translate_part"]
