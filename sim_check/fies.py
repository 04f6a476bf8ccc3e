"""Jointed FIEs in the check: a knob's turn, a button's press, a rocker's tilt swept like a part joint.

A jointed FIE (``FunctionalElement.joint``) is exported as a body ``{obj}__{fie}`` under its owner
with the joint ``{obj}__{fie}`` (``funart.export.fie_links``), so the MuJoCo model holds it as it
holds a part. ``fie_view`` gives the object in the form the sweep engines know, each sweepable
jointed FIE a ``Part`` of its own cut out of its owner (``funart.scene.bodies.fie_bodies_as_parts``
for face regions; O-Voxel masks carved out of their owner's cells for mask-only elements), and
says why each other jointed FIE cannot be swept. The view is not the object model: an FIE is
never a movable part, and results are written back to the FIE (``runner.write_back``).

On MuJoCo the owner's hulls that wrap or seat the element at rest are no obstacle of its sweep
(``owner_wrap_geoms``); ``notes["owner_hulls_ignored"]`` counts them. FIE joints are judged as given: no direction resolution and no range clipping (their ranges
come from the source or the element's kind, not from a span prediction).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from funart.errors import SimCheckError, listed
from funart.scene import BASE, ArticulatedObject, FunctionalElement, Part
from funart.scene.bodies import fie_bodies_as_parts

__all__ = ["FIE_NOT_APPLIED", "FIE_SKIPPED_FLAGS", "FieView", "fie_cell_object", "fie_view", "find_fie", "owner_wrap_geoms"]

FIE_NOT_APPLIED: dict[str, str] = {
    "does_not_clear_opening": "an element closes no opening",
    "opens_into_parent": "the exposure-normal heuristic judges a part opening out of its object; an element turning or "
                         "pressing in place moves across its own footprint (the collision sweep judges its motion)",
}
"""part checks whose flags a jointed FIE's sweep leaves out, and why"""
FIE_SKIPPED_FLAGS: tuple[str, ...] = tuple(FIE_NOT_APPLIED)


class FieView:
    """``obj`` as the engines see it with its jointed FIEs as parts (``parts``: the FIE names
    swept), and ``skipped``: FIE name -> why its joint cannot be swept."""

    def __init__(self, obj: ArticulatedObject, parts: list[str], skipped: dict[str, str]):
        self.obj, self.parts, self.skipped = obj, parts, skipped


def fie_view(obj: ArticulatedObject, engine: str, model_joints=None) -> FieView:
    """The sweep view of ``obj``'s jointed FIEs for ``engine`` ("mujoco" or "cells").

    mujoco: FIEs with a face region become parts (the exporter's child links); ``model_joints``:
    a predicate on the FIE name telling whether the compiled model has the joint. cells: FIEs
    with a non-empty O-Voxel mask become parts; their cells are taken from the owner
    (``fie_cell_object``).
    """
    jointed = [f for _, f in obj.jointed_fies]
    skipped: dict[str, str] = {}
    if engine == "mujoco":
        for f in jointed:
            if f.face_indices is None:
                skipped[f.name] = "no face region: the exporters keep it as a frame on its owner, so the model has no body or joint to sweep"
            elif model_joints is not None and not model_joints(f.name):
                skipped[f.name] = f"the MuJoCo model has no joint {obj.name}__{f.name}"
        return FieView(fie_bodies_as_parts(obj), [f.name for f in jointed if f.name not in skipped], skipped)
    keep = []
    for f in jointed:
        g = f.grounding
        if g is None or g.mask is None or g.mask_domain != "ovoxel" or len(g.mask) == 0:
            skipped[f.name] = "mask-only object and the element has no O-Voxel cells of its own (no 'ovoxel' mask): nothing to sweep"
        else:
            keep.append(f)
    names = {f.name for f in keep}
    parts = [replace(p, fies=[f for f in p.fies if f.name not in names]) for p in obj.parts]
    parts += [Part(f.name, f.label, f.joint, grounding=f.grounding, extras={"fie_body": True}) for f in keep]  # type: ignore[arg-type]
    view = ArticulatedObject(obj.name, obj.category, obj.base_mesh, parts, [f for f in obj.base_fies if f.name not in names],
                             obj.T_world_obj, obj.source, obj.grounding, obj.scores, obj.extras)
    return FieView(view, [f.name for f in keep], skipped)


def fie_cell_object(co, view: FieView):
    """The ``cells.CellObject`` of ``view``: ``co``'s cells with each swept FIE's mask its own
    body, taken out of its owner's cells and the base's."""
    from funart.sim_check.cells import CellObject

    bodies = dict(co.bodies)
    for name in view.parts:
        part = view.obj.part(name)
        mask = np.unique(np.asarray(part.grounding.mask, dtype=np.int64))  # type: ignore[union-attr]
        if mask.max() >= len(co.centres):
            raise SimCheckError(f"{view.obj.name}/{name}.grounding.mask: index {int(mask.max())} out of range for {len(co.centres)} O-Voxel cells")
        for owner in {part.joint.parent, BASE}:
            if owner in bodies:
                bodies[owner] = np.setdiff1d(bodies[owner], mask)
        bodies[name] = mask
    bodies = {b: idx for b, idx in bodies.items() if len(idx)}
    return CellObject(view.obj, co.centres, co.h, bodies, co.unknown, co.unknown_origin)


def owner_wrap_geoms(sim, obj: str, fie: str, touch_m: float) -> tuple[int, ...]:
    """The owner's collision geoms within ``touch_m`` of FIE ``fie``'s at rest (overlapping or touching).

    The owner's hulls are decomposed from its whole mesh, the element included
    (``funart.export.fie_links``), so the hulls at the element wrap it, fill its recess or seat it
    (overlaps of 1 to 20 mm on PartNet-Mobility knobs): as obstacles they block every knob turn
    and button press of ground truth. They are left out of the element's sweep; the owner's other
    hulls, the object's other bodies, other objects and the room stay obstacles. What this
    leaves unchecked: an element running into the very surface it sits on."""
    sim.reset()
    body = sim.part_body(obj, fie)
    own = sim.body_geoms([body])
    owner = sim.body_geoms([int(sim.model.body_parentid[body])])
    return tuple(int(g) for g in owner if any(sim.geom_distance(int(g), int(f), 2 * touch_m) < touch_m for f in own))


def find_fie(obj: ArticulatedObject, name: str) -> FunctionalElement:
    """The FIE ``name`` of ``obj`` (on the base or any part)."""
    for _, f in obj.all_fies:
        if f.name == name:
            return f
    raise KeyError(f"object {obj.name!r} has no FIE {name!r}. Available: {listed([f.name for _, f in obj.all_fies])}")
