"""``load_partnet_mobility``: one object folder -> a metric, Z-up ``ArticulatedObject``.

The steps, each in its own module: read the URDF (``urdf``) and the annotation files that exist
(``annotations``); place every visual in its rigid body (``bodies``); decide what each movable
link is (``categories.link_role``); turn the front to -Y, scale to metres and re-pose joints
whose rest is outside their range (``kinematics``); append jointed elements to their owners and
find every FIE (``fies``); build the object and its import report (``report``).

Parts are named ``<label><k>`` (``door0``, ``drawer2``, ``wheel0``); a horizontal-hinge door of
StorageFurniture is a ``flap`` (appliance doors stay doors). Rest states are kept as published
when inside the range, even when a part is modelled open (fridge 10905's door rests 110 degrees
open; its closed state is q = lower). Provenance is in ``obj.source`` (dataset, id, category,
``scale_m_per_unit``, ``urdf_to_obj`` = R, s, t, ``R_urdf_native``, the rotation of PartNet's
native Y-up frame into the URDF base frame, front and size decisions) and per part / FIE in
``extras`` (``source_link``, ``source_joint``, ``source_label``, ``rest_offset`` (q_source = q +
rest_offset) and ``source_limits`` for re-posed joints).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from funart.datasets.partnet_mobility.annotations import (
    INDEX_FILE,
    Annotations,
    IndexEntry,
    index_entry_for,
    object_folder,
    read_annotations,
    read_index,
)
from funart.datasets.partnet_mobility.bodies import Body, assemble_bodies
from funart.datasets.partnet_mobility.categories import LinkRole, category_label, link_role, size_for
from funart.datasets.partnet_mobility.fies import Region, body_regions, make_fies
from funart.datasets.partnet_mobility.kinematics import JointSpec, centroid, cross_check, front_cue, front_rotation, joint_specs, repose
from funart.datasets.partnet_mobility.report import REPORT_KEY, ImportReport, LinkDecision
from funart.datasets.partnet_mobility.urdf import URDF_FILE, Urdf, read_urdf
from funart.errors import InputError, listed
from funart.scene import BASE, ArticulatedObject, Part, sanitize_name

log = logging.getLogger(__name__)

DATASET = "partnet-mobility"


def _category_of(folder: Path, ann: Annotations, entry: IndexEntry | None) -> tuple[str, str | None]:
    """INDEX.tsv row, else meta.json ``model_cat``, else object_meta_info.json ``Category``."""
    if entry is not None:
        return entry.category, entry.subcategory
    for meta, key in ((ann.meta, "model_cat"), (ann.object_meta, "Category")):
        if isinstance(meta, dict) and isinstance(meta.get(key), str) and meta[key].strip():
            return meta[key].strip(), None
    log.warning("%s: no INDEX.tsv row, no meta.json model_cat, no object_meta_info.json Category: category 'other'", folder)
    return "other", None


def _measure(vertices: np.ndarray, dimension: str) -> float:
    ext = vertices.max(0) - vertices.min(0)
    return float({"height": ext[2], "width": ext[0], "max": ext.max()}[dimension])


def _roles(urdf: Urdf, ann: Annotations, specs: dict[str, JointSpec], category: str) -> dict[str, LinkRole]:
    out = {}
    for link, spec in specs.items():
        head, _, tail = link.partition("_")
        mv = ann.mobility.get(int(tail)) if head == "link" and tail.isdigit() else None
        visual_names = [g.node_name for g in urdf.links[link].visuals]
        out[link] = link_role(category, ann.semantics.get(link, ("", ""))[1], mv.name if mv else "", visual_names, spec.type,
                              spec.parent_body != BASE)
    return out


@dataclass
class _Frame:
    """p_obj = s * R @ p_urdf + t and how it was chosen."""

    R: np.ndarray
    s: float
    t: np.ndarray
    front_axis: str
    front_from: str
    front_stats: dict
    size_reference: dict


def _place(bodies: dict[str, Body], specs: dict[str, JointSpec], roles: dict[str, LinkRole], category: str,
           subcategory: str | None, where: Path, name: str) -> _Frame:
    """Rotate the front to -Y, scale to metres, re-pose out-of-range rests, put the footprint at the origin."""
    cues = []
    for link, spec in specs.items():
        v, f = bodies[link].arrays()
        if (c := front_cue(spec, roles[link].label, centroid(v, f) if len(f) else None)) is not None:
            cues.append(c)
    R, front_axis, front_from, front_stats = front_rotation(cues)
    base_v, _ = bodies[BASE].arrays()
    all_v = np.concatenate([b.arrays()[0] for b in bodies.values()])
    if len(all_v) == 0:
        raise InputError(f"{where / URDF_FILE}: no mesh geometry in any link")
    size = size_for(category, subcategory)
    measured = _measure((base_v if len(base_v) and size.measured_on == "base" else all_v) @ R.T, size.dimension)
    if not measured > 0:
        raise InputError(f"{where}: the base body has zero {size.dimension}; cannot scale to {size.size_m} m")
    s = size.size_m / measured
    for body in bodies.values():
        body.transform(lambda v: v @ R.T * s)
    for spec in specs.values():
        spec.rigid(R, s, np.zeros(3))

    def move(link: str, M: np.ndarray) -> None:
        bodies[link].transform(lambda v: v @ M[:3, :3].T + M[:3, 3])

    for link in repose(specs, move):
        log.info("%s: %s rest q=0 lies outside its range; re-posed to the nearest limit (offset %.4g)", name, link, specs[link].rest_offset)
    every = np.concatenate([b.arrays()[0] for b in bodies.values() if b.n_vertices])
    lo, hi = every.min(0), every.max(0)
    t = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    for body in bodies.values():
        body.transform(lambda v: v + t)
    for spec in specs.values():
        spec.origin = spec.origin + t
    reference = {"dimension": size.dimension, "size_m": size.size_m, "measured_units": measured, "on": size.measured_on}
    return _Frame(R, s, t, front_axis, front_from, front_stats, reference)


def _owner_of(link: str, specs: dict[str, JointSpec], roles: dict[str, LinkRole]) -> str:
    """The nearest body above ``link`` that is not a jointed element (BASE or a part link)."""
    body = specs[link].parent_body
    while body != BASE and roles[body].role == "fie":
        body = specs[body].parent_body
    return body


def _elements(bodies: dict[str, Body], specs: dict[str, JointSpec], roles: dict[str, LinkRole], report: ImportReport) -> dict[str, dict[str, Region]]:
    """Append every jointed element's body to its owner; owner -> {element link: its region}."""
    out: dict[str, dict[str, Region]] = {}
    for link, role in roles.items():
        if role.role != "fie":
            continue
        parent = specs[link].parent_body
        if parent != BASE and roles[parent].role == "fie":
            continue  # joins the element it is hinged on (below)
        owner = _owner_of(link, specs, roles)
        spec = specs[link]
        info = {"source_link": link, "source_joint": spec.urdf_joint, "source_label": role.source_label, "rule": role.rule, "links": [link]}
        if spec.rest_offset is not None:
            info.update(rest_offset=spec.rest_offset, source_limits=[spec.lower + spec.rest_offset, spec.upper + spec.rest_offset])  # type: ignore[operator]
        out.setdefault(owner, {})[link] = Region(role.label, info=info, joint=spec.joint(BASE))
    for link, role in roles.items():  # elements on elements move with the outer one
        if role.role == "fie" and specs[link].parent_body != BASE and roles[specs[link].parent_body].role == "fie":
            outer = specs[link].parent_body
            while specs[outer].parent_body != BASE and roles[specs[outer].parent_body].role == "fie":
                outer = specs[outer].parent_body
            owner = _owner_of(outer, specs, roles)
            out[owner][outer].info["links"].append(link)
            report.notes.append(f"link {link}: a {role.label} hinged on the element {outer}; it joins that element (its own joint {specs[link].urdf_joint} is not kept)")
    for owner, elements in out.items():
        for element in elements.values():
            for link in element.info["links"]:
                bodies[owner].absorb(bodies.pop(link))
    return out


def _decision(link: str, spec: JointSpec, role: LinkRole, name: str, owner: str | None = None) -> LinkDecision:
    return LinkDecision(link, spec.urdf_joint, spec.type, role.role, name, role.label, role.source_label, role.label_from, role.rule, owner)


def _mesh(v: np.ndarray, f: np.ndarray) -> trimesh.Trimesh | None:
    return trimesh.Trimesh(v, f, process=False) if len(f) else None


def load_partnet_mobility(
    folder: str | Path,
    name: str | None = None,
    *,
    category: str | None = None,
    subcategory: str | None = None,
) -> ArticulatedObject:
    """Import one PartNet-Mobility object folder as a metric, Z-up ``ArticulatedObject``.

    folder: the object folder (``mobility.urdf`` and whichever annotation files exist). name:
    object name (default ``pm_<id>``). category / subcategory: override the category (default:
    the parent's INDEX.tsv row, else meta.json ``model_cat``, else object_meta_info.json
    ``Category``) and the INDEX.tsv source folder used to pick the ``SIZE_TABLE`` row. See the
    package docstring for frames, scale, labels and FIEs; ``obj.extras["import_report"]`` says
    what was decided and what was missing.
    """
    t0 = time.perf_counter()
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder (expected a PartNet-Mobility object folder with {URDF_FILE})")
    urdf = read_urdf(folder / URDF_FILE)
    ann = read_annotations(folder)
    cat, subcat = _category_of(folder, ann, index_entry_for(folder))
    category = category or cat
    subcategory = subcategory if subcategory is not None else subcat
    oid = folder.name
    name = name or sanitize_name(f"pm_{oid}")
    report = ImportReport(oid, str(folder.resolve()), category, subcategory)
    report.note_missing(ann.missing)

    bodies = assemble_bodies(folder, urdf, ann.tree, report.notes)
    specs = joint_specs(urdf)
    report.notes.extend(cross_check(urdf, ann.mobility, list(specs)))
    roles = _roles(urdf, ann, specs, category)
    frame = _place(bodies, specs, roles, category, subcategory, folder, name)
    for link, spec in specs.items():  # horizontal-hinge cabinet doors are flaps
        role = roles[link]
        if role.role == "part" and role.label == "door" and spec.type == "revolute" and abs(spec.axis[2]) < 0.5 and category == "StorageFurniture":
            roles[link] = LinkRole("part", "flap", role.source_label, role.label_from, role.rule + "; horizontal hinge on StorageFurniture: flap")
    elements = _elements(bodies, specs, roles, report)

    part_names: dict[str, str] = {}
    counters: dict[str, int] = {}
    for link, role in roles.items():
        if role.role != "fie":
            part_names[link] = f"{role.label}{counters.get(role.label, 0)}"
            counters[role.label] = counters.get(role.label, 0) + 1
    owner_name = {BASE: BASE, **part_names}
    every = np.concatenate([b.arrays()[0] for b in bodies.values() if b.n_vertices])
    obj_centre = (every.min(0) + every.max(0)) / 2
    fies = {}
    for key, body in bodies.items():
        v, f = body.arrays()
        regions = body_regions(key, body.pieces, ann.tree, elements.get(key, {}))
        fies[key] = make_fies(owner_name[key], v, f, regions, obj_centre) if len(f) else []
    for key, owned in fies.items():
        for fie in owned:
            fie.extras.pop("links", None)
            link = fie.extras.get("source_link")
            if fie.joint is not None and link in roles:
                report.links.append(_decision(link, specs[link], roles[link], fie.name, owner_name[key]))
    made = {d.link for d in report.links}
    for owner, owned in elements.items():
        report.notes.extend(f"link {link}: a {roles[link].label} without mesh geometry on {owner_name[owner]}: no FIE" for link in owned if link not in made)

    parts: list[Part] = []
    for link, spec in specs.items():
        role = roles[link]
        if role.role == "fie":
            continue
        parent = _owner_of(link, specs, roles)
        if parent != spec.parent_body:
            report.notes.append(f"link {link}: hinged on the element {spec.parent_body}; re-parented to {owner_name[parent]}")
        extras: dict[str, Any] = {"source_link": link, "source_joint": spec.urdf_joint, "source_label": role.source_label,
                                  "source_links": bodies[link].links}
        if abs(spec.axis_norm - 1.0) > 1e-6:
            extras["source_axis_norm"] = spec.axis_norm
        if spec.rest_offset is not None:
            q0 = spec.rest_offset
            extras.update(rest_offset=q0, source_limits=[spec.lower + q0, spec.upper + q0], source_rest_outside_range=True)  # type: ignore[operator]
        mesh = _mesh(*bodies[link].arrays())
        if mesh is None:
            report.notes.append(f"part {part_names[link]} ({link}): no mesh geometry")
        parts.append(Part(part_names[link], role.label, spec.joint(owner_name[parent]), mesh=mesh, fies=fies[link] if mesh is not None else [], extras=extras))
        report.links.append(_decision(link, spec, role, part_names[link]))
    report.links.sort(key=lambda d: list(specs).index(d.link))

    root_child = [c for c, j in urdf.joints.items() if j.parent == urdf.root]
    R_urdf_native = urdf.rest_transforms()[root_child[0]][:3, :3] if len(root_child) == 1 else np.eye(3)
    source = {
        "dataset": DATASET, "id": oid, "category": category, "subcategory": subcategory, "folder": str(folder.resolve()),
        "scale_m_per_unit": frame.s,
        "urdf_to_obj": {"rotation": frame.R.tolist(), "scale": frame.s, "translation_m": frame.t.tolist()},
        "R_urdf_native": np.round(R_urdf_native, 12).tolist(),
        "front_axis_urdf": frame.front_axis, "front_from": frame.front_from, "front_cues": frame.front_stats,
        "size_reference": frame.size_reference,
    }
    if ann.meta and ann.meta.get("model_id"):
        source["model_id"] = str(ann.meta["model_id"])
    for note in report.notes:
        log.debug("%s: %s", name, note)
    base_mesh = _mesh(*bodies[BASE].arrays())
    obj = ArticulatedObject(
        name=name, category=category_label(category), base_mesh=base_mesh, parts=parts,
        base_fies=fies[BASE] if base_mesh is not None else [], source=source, extras={REPORT_KEY: report.to_dict()},
    )
    log.debug("imported %s (%s) in %.2f s", folder, name, time.perf_counter() - t0)
    return obj


def iter_partnet_mobility(root: str | Path, ids: Iterable[str] | None = None) -> Iterator[ArticulatedObject]:
    """Import the objects listed in ``root/INDEX.tsv`` (in index order; only ``ids`` if given).

    Object folders are ``root/<id>``, else ``root/<source_folder>``.
    """
    root = Path(root)
    entries = read_index(root)
    if ids is not None:
        wanted = [str(i) for i in ids]
        known = {e.id for e in entries}
        missing = [i for i in wanted if i not in known]
        if missing:
            raise InputError(f"{root / INDEX_FILE}: no rows for ids {listed(missing)} (available: {listed(sorted(known)[:20])}...)")
        entries = [e for e in entries if e.id in set(wanted)]
    for entry in entries:
        folder = object_folder(root, entry)
        if not folder.is_dir():
            raise InputError(f"{root / INDEX_FILE}: object {entry.id}: folder {root / entry.id} does not exist")
        yield load_partnet_mobility(folder, category=entry.category, subcategory=entry.subcategory)


__all__ = ["DATASET", "iter_partnet_mobility", "load_partnet_mobility"]
