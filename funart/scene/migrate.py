"""Version-1 scene graphs -> the version-2 conventions (knobs, buttons, switches are jointed FIEs).

Version 1 made a knob, a button or a switch a ``Part`` with that label (and usually one FIE on
it); version 2 makes it an FIE of the body it sits on, carrying the part's joint
(``FunctionalElement.joint``). ``upgrade_v1_object`` rewrites one object:

- Each part labelled knob / button / switch (``V1_FIE_PART_LABELS``) becomes one FIE of its joint
  parent (the base or another part): its mesh is appended to the owner's mesh and the FIE covers
  exactly those faces (everything that moves with it); name, grasp frame, grounding, scores and
  extras come from the part's first FIE when it has one (else the part's name and grounding);
  the joint is the part's, with ``parent`` = the owner. A fixed joint gives an FIE without joint.
  A part without a mesh, or on an owner without one (predictions that carry only O-Voxel
  masks), gives an FIE with the part's grounding and no face indices.
- Parts whose joint parent was such an element are re-parented to the element's owner (their
  joints are in the object frame at rest, so the rest pose is unchanged; they no longer move
  with the element): listed in the notes.
- A part labelled ``other`` whose ``extras["source_label"]`` names a wheel or caster (the
  PartNet-Mobility importer's version-1 output) gets the void label ``wheel`` / ``caster``.

What changed is recorded in ``obj.extras["migrated_from_v1"]`` (a list of notes).
"""

from __future__ import annotations

import numpy as np
import trimesh

from funart.scene.joint import BASE, Joint
from funart.scene.objects import VOID_PART_LABELS, ArticulatedObject, FunctionalElement, Grounding, Part

V1_FIE_PART_LABELS: tuple[str, ...] = ("knob", "button", "switch")


def _appended(owner: trimesh.Trimesh, piece: trimesh.Trimesh) -> tuple[trimesh.Trimesh, np.ndarray]:
    """(owner + piece as one mesh, face indices of the piece in it); owner faces keep their indices."""
    n = len(owner.faces)
    merged = trimesh.Trimesh(
        np.concatenate([owner.vertices, piece.vertices]),
        np.concatenate([owner.faces, piece.faces + len(owner.vertices)]),
        process=False,
    )
    return merged, np.arange(n, n + len(piece.faces))


def _element_of(part: Part, owner: str, faces: np.ndarray | None) -> FunctionalElement:
    first = part.fies[0] if part.fies else None
    joint = None if part.joint.type == "fixed" else Joint(part.joint.type, part.joint.axis, part.joint.origin, part.joint.lower, part.joint.upper, owner)
    grounding = first.grounding if first is not None and first.grounding is not None else part.grounding
    if faces is None and grounding is None and part.mesh is not None:
        grounding = Grounding.from_points(part.mesh.vertices)
    extras = dict(first.extras) if first is not None else {}
    extras.update({"v1_part": part.name, **({"v1_part_extras": part.extras} if part.extras else {})})
    return FunctionalElement(
        name=first.name if first is not None else part.name,
        label=part.label,
        face_indices=faces,
        T_obj_fie=None if first is None else first.T_obj_fie,
        grounding=grounding,
        scores=(first.scores if first is not None and first.scores is not None else part.scores),
        extras=extras,
        joint=joint,
    )


def _void_label(part: Part) -> str | None:
    source = str(part.extras.get("source_label", "")).lower()
    if part.label != "other":
        return None
    return next((v for v in VOID_PART_LABELS if v in source), None)


def upgrade_v1_object(obj: ArticulatedObject) -> ArticulatedObject:
    """The version-2 form of an object read from a version-1 file (see the module docstring)."""
    elements = [p for p in obj.parts if p.label in V1_FIE_PART_LABELS]
    voids = {p.name: v for p in obj.parts if (v := _void_label(p)) is not None}
    if not elements and not voids:
        return obj
    notes: list[str] = []
    gone = {p.name for p in elements}

    def owner_of(part: Part) -> str:
        parent = part.joint.parent
        while parent in gone:  # an element on an element: the first real body above it
            parent = obj.part(parent).joint.parent
        return parent

    base_mesh = obj.base_mesh
    meshes = {p.name: p.mesh for p in obj.parts if p.name not in gone}
    new_fies: dict[str, list[FunctionalElement]] = {BASE: list(obj.base_fies), **{p.name: list(p.fies) for p in obj.parts if p.name not in gone}}
    for part in elements:
        owner = owner_of(part)
        faces = None
        owner_mesh = base_mesh if owner == BASE else meshes[owner]
        if part.mesh is not None and owner_mesh is not None:
            merged, faces = _appended(owner_mesh, part.mesh)
            if owner == BASE:
                base_mesh = merged
            else:
                meshes[owner] = merged
        new_fies[owner].append(_element_of(part, owner, faces))
        notes.append(f"part {part.name} ({part.label}, {part.joint.type}) -> FIE of {owner}")
    parts: list[Part] = []
    for p in obj.parts:
        if p.name in gone:
            continue
        joint = p.joint
        if joint.parent in gone:
            joint = Joint(joint.type, joint.axis, joint.origin, joint.lower, joint.upper, owner_of(p))
            notes.append(f"part {p.name}: joint parent {p.joint.parent} became an FIE; re-parented to {joint.parent}")
        label = voids.get(p.name, p.label)
        if label != p.label:
            notes.append(f"part {p.name}: label {p.label} -> {label} (void: {p.extras.get('source_label')})")
        parts.append(Part(p.name, label, joint, meshes[p.name], new_fies[p.name], p.free_range, p.grounding, p.scores, p.extras))
    extras = dict(obj.extras)
    extras["migrated_from_v1"] = notes
    return ArticulatedObject(obj.name, obj.category, base_mesh, parts, new_fies[BASE], obj.T_world_obj, obj.source, obj.grounding, obj.scores, extras)


__all__ = ["V1_FIE_PART_LABELS", "upgrade_v1_object"]
