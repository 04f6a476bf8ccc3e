"""Checks that every body of an exported file has collision geometry, one per format.

A body with mass but no collider falls through the floor and passes through every part that
should block it, so a joint sweep on it proves nothing; none of the standard validators
reports it. Each function returns ``(where, message)`` pairs, one per body without a collider
(``funart.export.validate`` turns them into issues of its ``collision`` check).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

MESSAGE = "body has no collision geometry (it would pass through everything in simulation)"


def urdf_links_without_collision(root: ET.Element) -> list[tuple[str, str]]:
    """Links with an ``<inertial>`` (a physical body) but no ``<collision>``."""
    return [(link.get("name", "?"), MESSAGE) for link in root.iter("link")
            if link.find("inertial") is not None and link.find("collision") is None]


def mjcf_bodies_without_collision(model) -> list[tuple[str, str]]:
    """Bodies of a compiled ``mujoco.MjModel`` (the world aside) with mass but no geom that
    collides (contype or conaffinity set)."""
    colliding = {int(model.geom_bodyid[g]) for g in range(model.ngeom) if model.geom_contype[g] or model.geom_conaffinity[g]}
    return [(model.body(b).name, MESSAGE) for b in range(1, model.nbody) if model.body_mass[b] > 0 and b not in colliding]


def usd_bodies_without_collision(stage) -> list[tuple[str, str]]:
    """Rigid bodies without a ``CollisionAPI`` prim among their descendants (a nested rigid
    body's colliders are its own)."""
    from pxr import Usd, UsdPhysics

    out = []
    for prim in stage.Traverse():
        if not prim.HasAPI(UsdPhysics.RigidBodyAPI):
            continue
        found = False
        it = iter(Usd.PrimRange(prim))
        next(it)  # the body itself
        for child in it:
            if child.HasAPI(UsdPhysics.RigidBodyAPI):
                it.PruneChildren()
                continue
            if child.HasAPI(UsdPhysics.CollisionAPI):
                found = True
                break
        if not found:
            out.append((str(prim.GetPath()), MESSAGE))
    return out
