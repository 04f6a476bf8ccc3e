"""Functional elements of a PartNet-Mobility object: which faces, which label, which frame.

Sources of FIEs on one body (the base or a movable part), in this order:

1. Jointed elements: a movable link whose role is an FIE (``categories.link_role``: knobs,
   buttons, switches, lever handles) is appended to the body it is hinged on (its owner) and
   becomes one FIE covering all of its faces, with its joint (``FunctionalElement.joint``). An
   element hinged on another element moves with it (it joins that element's region; its own
   joint is noted in the report, not kept).
2. result.json: a piece whose node, or the nearest ancestor of that node, is named handle /
   knob / button / switch belongs to that node's FIE (door 8867 and 9128 keep their handles as
   non-leaf ``handle`` nodes whose leaves are ``fixed_part`` pieces; one FIE per such node, so two
   handle leaves are two FIEs).
3. Links fixed to a movable link whose name contains ``handle`` (SAPIEN's handle links).

FIE names are ``<owner>_<label><k>`` (``door0_handle0``, ``base_knob3``). The grasp frame
``T_obj_fie`` (``grasp_frame``) is ``funart.geometry.grasp_frame`` of the region (the one rule for
ground truth and predictions) with z along the normal of the nearest support surface (the owner
without the region) pointing out towards the element (for a jointed element, a direction its
owner leaves open: a rocker sunk in a pocket faces out of the plate, not into a pocket wall).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from funart.datasets.partnet_mobility.annotations import PartTree
from funart.datasets.partnet_mobility.bodies import Piece
from funart.datasets.partnet_mobility.categories import fie_label
from funart.datasets.partnet_mobility.kinematics import centroid
from funart.geometry import grasp_frame as geometry_grasp_frame
from funart.geometry import triangle_samples
from funart.scene import BASE, FunctionalElement, Joint


def _support_normal(triangles: np.ndarray, centre: np.ndarray, hint: np.ndarray | None, flush_m: float = 1e-6) -> np.ndarray | None:
    """Unit normal of the surface ``triangles`` (T, 3, 3) nearest to ``centre``, or None.

    The triangles within 1.25 x the nearest distance (plus 1 mm) vote with their normals,
    weighted by area and each turned towards ``centre``; when ``centre`` is within ``flush_m``
    of the surface (a handle region flush with, or sunk into, its door) they are turned
    towards ``hint`` instead.
    """
    if len(triangles) == 0:
        return None
    lo, hi = triangles.min(1), triangles.max(1)
    box_d = np.linalg.norm(np.maximum(0.0, np.maximum(lo - centre, centre - hi)), axis=1)
    # any triangle's far box corner bounds the nearest distance from above
    bound = float(np.min(np.linalg.norm(np.maximum(np.abs(lo - centre), np.abs(hi - centre)), axis=1)))
    idx = np.flatnonzero(box_d <= bound)
    tri = triangles[idx]
    cp = trimesh.triangles.closest_point(tri, np.broadcast_to(centre, (len(tri), 3)).copy())
    d = np.linalg.norm(cp - centre, axis=1)
    near = d <= 1.25 * d.min() + 1e-3
    tri, cp, d = tri[near], cp[near], d[near]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(n, axis=1)
    ok = area > 1e-15
    if not ok.any():
        return None
    n, area, cp, d = n[ok] / area[ok, None], area[ok], cp[ok], d[ok]
    towards = centre - cp
    if hint is not None and d.min() < flush_m:
        towards[:] = hint
    sign = np.sign(np.einsum("ij,ij->i", n, towards))
    sign[sign == 0] = 1.0
    z = (n * (sign * area)[:, None]).sum(0)
    zn = float(np.linalg.norm(z))
    return z / zn if zn > 1e-12 else None


_AXIS_DIRECTIONS = np.array([[0, -1.0, 0], [0, 0, 1.0], [-1.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0], [0, 0, -1.0]])


def _blocked(support: trimesh.Trimesh, points: np.ndarray, d: np.ndarray, reach_m: float) -> bool:
    """Whether most of 5 rays leaving the element ``points`` (P, 3) along ``d`` hit ``support``
    within ``reach_m`` (rays start on the element's far side along d)."""
    c = points.mean(0)
    helper = np.array([1.0, 0, 0]) if abs(d[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(d, helper)
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    rel = points - c
    far = float(np.max(rel @ d)) + 1e-4 * reach_m
    su, sv = 0.3 * np.ptp(rel @ u), 0.3 * np.ptp(rel @ v)
    origins = c + far * d + np.array([[0, 0], [su, 0], [-su, 0], [0, sv], [0, -sv]]) @ np.stack([u, v])
    locations, index, _ = support.ray.intersects_location(origins, np.broadcast_to(d, origins.shape), multiple_hits=False)
    hits = np.zeros(len(origins), bool)
    if len(index):
        hits[index[np.linalg.norm(locations - origins[index], axis=1) <= reach_m]] = True
    return int(hits.sum()) >= 3


def exposed_normal(support: np.ndarray, vertices: np.ndarray, faces: np.ndarray, z: np.ndarray | None) -> np.ndarray | None:
    """The direction a jointed element is reached from: open in front of it, its support behind.

    ``z`` (the support normal) is kept when the support does not block it and does block -z;
    else the first object axis of -Y (the object front), +Z, -X, +X, +Y, -Z that is open with
    the support behind; else the first open one; else ``z``.

    support (T, 3, 3): the owner without its elements; vertices / faces: the element's triangles.
    Why: a rocker sunk into a pocket, or filling a window, of its plate has the pocket's walls as
    the nearest support, whose normal points sideways, into the plate or through the window.
    """
    if len(support) == 0:
        return z
    mesh = trimesh.Trimesh(support.reshape(-1, 3), np.arange(3 * len(support)).reshape(-1, 3), process=False)
    points = vertices[np.unique(faces)]
    reach = 3.0 * float(np.max(np.ptp(points, axis=0))) + 1e-9

    def open_(d: np.ndarray) -> bool:
        return not _blocked(mesh, points, d, reach)

    if z is not None and open_(z) and not open_(-z):
        return z
    free = [d for d in _AXIS_DIRECTIONS if open_(d)]
    return next((d for d in free if not open_(-d)), free[0] if free else z)


def grasp_frame(
    vertices: np.ndarray,
    faces: np.ndarray,
    region: np.ndarray,
    support: np.ndarray | None,
    outward_hint: np.ndarray | None = None,
    standing_off: bool = False,
) -> np.ndarray:
    """(4, 4) grasp frame of a FIE region (object frame, m).

    vertices (V, 3) / faces (F, 3): the owner mesh; region (M,) its face indices of the FIE;
    support (T, 3, 3): triangles of the surface the element sits on (the owner without the
    region); None or empty: identity rotation.
    outward_hint (3,): a direction out of the object, deciding the sign of z for elements whose
    centroid lies within 20% of their middle extent from the support (flush or sunk in), unless
    ``standing_off`` (a jointed element: its own body, whose z must also be a direction the
    support leaves open, ``exposed_normal``).
    The frame is ``funart.geometry.grasp_frame`` of the region with that z (identity rotation
    when there is none).
    """
    rf = faces[region]
    z = None
    if support is not None and len(support):
        middle = float(np.median(np.ptp(vertices[rf].reshape(-1, 3), axis=0)))
        z = _support_normal(support, centroid(vertices, rf), outward_hint, flush_m=1e-9 if standing_off else 0.2 * middle)
        if standing_off:
            z = exposed_normal(support, vertices, rf, z)
    points, weights = triangle_samples(vertices[rf])
    return geometry_grasp_frame(points, z, weights)


@dataclass
class Region:
    """One FIE before naming: its label, faces of the owner mesh, provenance, optional joint."""

    label: str
    ranges: list[np.ndarray] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    joint: Joint | None = None

    def faces(self) -> np.ndarray:
        return np.unique(np.concatenate(self.ranges)) if self.ranges else np.zeros(0, np.int64)


def node_fie(tree: PartTree, node_id: int | None) -> tuple[str, int, str] | None:
    """(label, node id, node name) of the nearest node at or above ``node_id`` naming an FIE."""
    if node_id is None:
        return None
    for node in tree.lineage(node_id):
        if (label := fie_label(node.name)) is not None:
            return label, node.id, node.name
    return None


def body_regions(key: str, pieces: list[Piece], tree: PartTree, elements: dict[str, Region]) -> list[Region]:
    """The FIE regions of one body, in the order their first piece appears.

    key: BASE or the body's movable link; pieces: the body's pieces (owner-mesh face ranges);
    elements: jointed-element link -> its region (faces filled here from the pieces of that link
    and of the links that joined it, ``Region.info["links"]``).
    """
    member = {link: el for el in elements.values() for link in el.info["links"]}
    groups: dict[tuple, Region] = {}
    for piece in pieces:
        if piece.link in member:
            el = member[piece.link]
            groups.setdefault(("element", el.info["source_link"]), el).ranges.append(piece.faces)
            continue
        found = node_fie(tree, piece.node_id)
        if found is not None:
            label, nid, name = found
            region = groups.setdefault(("node", nid), Region(label, info={"source_node": nid, "source_name": name}))
        elif key != BASE and piece.link != key and "handle" in piece.link.lower():
            region = groups.setdefault(("link", piece.link), Region("handle", info={"source_link": piece.link}))
        else:
            continue
        region.ranges.append(piece.faces)
    return list(groups.values())


def make_fies(owner: str, vertices: np.ndarray, faces: np.ndarray, regions: list[Region], obj_centre: np.ndarray) -> list[FunctionalElement]:
    """Named FIEs with grasp frames from the regions of one owner mesh (object frame); the support
    of every region is the owner without that region and without the jointed elements."""
    out: list[FunctionalElement] = []
    counts: dict[str, int] = {}
    elements = np.zeros(len(faces), bool)  # jointed elements are never a support
    for region in regions:
        if region.joint is not None and region.ranges:
            elements[region.faces()] = True
    for region in regions:
        rf = region.faces()
        if rf.size == 0:
            continue
        keep = ~elements
        keep[rf] = False
        support = vertices[faces[keep]]
        centre = centroid(vertices, faces[rf])
        jointed = region.joint is not None
        T = grasp_frame(vertices, faces, rf, support, outward_hint=centre - obj_centre, standing_off=jointed)
        name = f"{owner}_{region.label}{counts.get(region.label, 0)}"
        counts[region.label] = counts.get(region.label, 0) + 1
        joint = None
        if jointed:
            j = region.joint
            joint = Joint(j.type, j.axis, j.origin, j.lower, j.upper, owner)
        out.append(FunctionalElement(name, region.label, face_indices=rf, T_obj_fie=T, extras=dict(region.info), joint=joint))
    return out


__all__ = ["Region", "body_regions", "grasp_frame", "make_fies", "node_fie"]
