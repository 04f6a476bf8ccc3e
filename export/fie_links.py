"""Jointed FIEs as small child links, shared by the URDF, MJCF and USD exporters.

An FIE with its own joint (a knob, button, rocker or lever handle, ``FunctionalElement.joint``)
is a face region of its owner's mesh. So that a twin keeps the element's motion, every exporter
writes it as a body ``{obj}__{fie}`` under its owner's body with the joint ``{obj}__{fie}`` (the
FIE's type, axis, origin and range): its visual is the region's faces, its collision one convex
hull of them (``clean_hulls``: thickened when flat), its inertia from both; the owner's visual is
the rest of its mesh. The owner's collision hulls come from ``funart.export.collision`` and still
include the element at rest (the decomposition runs on whole bodies).

FIEs without faces (predictions that only carry an O-Voxel mask) and FIEs without a joint stay
frames on their owner, as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from funart.export.collision import SceneCollision, clean_hulls
from funart.scene import BASE, ArticulatedObject, FunctionalElement, Joint
from funart.scene.bodies import owner_fies, split_owner_mesh

MIN_THICKNESS_M = 0.001


@dataclass(frozen=True)
class FieLink:
    """One jointed FIE as a child link of ``owner`` (``"base"`` or a part name); object frame."""

    fie: FunctionalElement
    owner: str
    mesh: trimesh.Trimesh
    hulls: tuple[trimesh.Trimesh, ...]
    warnings: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        return self.fie.name

    @property
    def joint(self) -> Joint:
        return self.fie.joint  # type: ignore[return-value]


def fie_links(obj: ArticulatedObject, collision: SceneCollision) -> list[FieLink]:
    """The jointed FIEs of ``obj`` that have faces, owners in part order (base first)."""
    out = []
    for owner in [BASE, *(p.name for p in obj.parts)]:
        _, pieces = split_owner_mesh(collision.body_mesh(obj, owner), owner_fies(obj, owner))
        for fie in owner_fies(obj, owner):
            if fie.name not in pieces:
                continue
            piece = pieces[fie.name]
            hulls, warnings = clean_hulls([np.asarray(piece.vertices)], MIN_THICKNESS_M)
            out.append(FieLink(fie, owner, piece, tuple(hulls), tuple(f"{obj.name}/{fie.name}: {w}" for w in warnings)))
    return out


def rigid_visual(obj: ArticulatedObject, body: str, collision: SceneCollision) -> trimesh.Trimesh | None:
    """A body's visual mesh without its jointed FIEs' faces (those move on their own links)."""
    rest, _ = split_owner_mesh(collision.body_mesh(obj, body), owner_fies(obj, body))
    return rest


__all__ = ["FieLink", "fie_links", "rigid_visual"]
