"""Rigid bodies of an object once its jointed FIEs are cut out of their owners' meshes.

A jointed FIE (a knob, button, rocker or lever handle with ``FunctionalElement.joint``) is a face
region of its owner's mesh that moves on its own joint. Simulators and exporters need it as a
body of its own: ``split_owner_mesh`` separates an owner's mesh into the rigid remainder and one
piece per jointed FIE (faces unchanged, unreferenced vertices dropped, object frame);
``fie_bodies_as_parts`` gives the whole object in that form, each jointed FIE a ``Part`` of its
own, for sweeps and simulators that only know parts (it is not the object model: an FIE is never
a movable part).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

from funart.scene.joint import BASE
from funart.scene.objects import ArticulatedObject, FunctionalElement, Part


def submesh(mesh: trimesh.Trimesh, faces: np.ndarray) -> trimesh.Trimesh | None:
    """The faces ``faces`` (M,) of ``mesh`` as a mesh of their own (vertex order kept), or None."""
    faces = np.asarray(faces, dtype=np.int64)
    if faces.size == 0:
        return None
    tri = np.asarray(mesh.faces)[faces]
    used, inverse = np.unique(tri.ravel(), return_inverse=True)
    return trimesh.Trimesh(np.asarray(mesh.vertices)[used], inverse.reshape(-1, 3), process=False)


def jointed_with_faces(fies: Sequence[FunctionalElement]) -> list[FunctionalElement]:
    """The FIEs of ``fies`` that have a joint and a face region (the ones that become bodies)."""
    return [f for f in fies if f.joint is not None and f.face_indices is not None]


def split_owner_mesh(mesh: trimesh.Trimesh | None, fies: Sequence[FunctionalElement]) -> tuple[trimesh.Trimesh | None, dict[str, trimesh.Trimesh]]:
    """(rigid remainder or None when nothing is left, {FIE name: its moving piece}) of one owner.

    mesh: the owner's mesh (object frame); fies: the owner's FIEs (those without a joint or
    without faces stay in the remainder). A mesh of None gives (None, {}).
    """
    if mesh is None:
        return None, {}
    moving = jointed_with_faces(fies)
    if not moving:
        return mesh, {}
    pieces: dict[str, trimesh.Trimesh] = {}
    taken = np.zeros(len(mesh.faces), dtype=bool)
    for fie in moving:
        piece = submesh(mesh, fie.face_indices)
        if piece is not None:
            pieces[fie.name] = piece
        taken[fie.face_indices] = True
    rest = submesh(mesh, np.flatnonzero(~taken))
    return rest, pieces


def _kept_fies(fies: Sequence[FunctionalElement], taken: np.ndarray) -> list[FunctionalElement]:
    """The FIEs that stay on an owner, face indices renumbered for the faces left after ``taken``."""
    from dataclasses import replace

    new_index = np.cumsum(~taken) - 1
    out = []
    for f in fies:
        if f.joint is not None and f.face_indices is not None:
            continue
        faces = f.face_indices
        if faces is not None:
            faces = new_index[faces[~taken[faces]]]
            if faces.size == 0:
                continue
        out.append(replace(f, face_indices=faces))
    return out


def fie_bodies_as_parts(obj: ArticulatedObject) -> ArticulatedObject:
    """``obj`` with each jointed FIE cut out of its owner as a ``Part`` (label = the FIE's label,
    joint = the FIE's joint, named like the FIE, no FIEs on it); other FIEs keep their faces."""
    from dataclasses import replace

    owners: list[tuple[str, trimesh.Trimesh | None, list[FunctionalElement]]] = [(BASE, obj.base_mesh, list(obj.base_fies))]
    owners += [(p.name, p.mesh, list(p.fies)) for p in obj.parts]
    meshes: dict[str, trimesh.Trimesh | None] = {}
    fies: dict[str, list[FunctionalElement]] = {}
    extra_parts: list[Part] = []
    for owner, mesh, owned in owners:
        rest, pieces = split_owner_mesh(mesh, owned)
        if not pieces:
            meshes[owner], fies[owner] = mesh, owned
            continue
        taken = np.zeros(len(mesh.faces), dtype=bool)
        for f in jointed_with_faces(owned):
            taken[f.face_indices] = True
        meshes[owner], fies[owner] = rest, _kept_fies(owned, taken)
        for f in jointed_with_faces(owned):
            if f.name in pieces:
                extra_parts.append(Part(f.name, f.label, f.joint, mesh=pieces[f.name], extras={"fie_body": True, **f.extras}))
    parts = [replace(p, mesh=meshes[p.name], fies=fies[p.name]) for p in obj.parts] + extra_parts
    return ArticulatedObject(obj.name, obj.category, meshes[BASE], parts, fies[BASE], obj.T_world_obj, obj.source,
                             obj.grounding, obj.scores, obj.extras)


def owner_fies(obj: ArticulatedObject, owner: str) -> list[FunctionalElement]:
    """The FIEs of one body (``"base"`` or a part name)."""
    return list(obj.base_fies) if owner == BASE else list(obj.part(owner).fies)


__all__ = ["fie_bodies_as_parts", "jointed_with_faces", "owner_fies", "split_owner_mesh", "submesh"]
