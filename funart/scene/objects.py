"""Articulated objects: a base, movable parts with joints, and functional interactive elements.

Every geometry is in the object frame at rest (q = 0 for all joints), metres, Z up.
Ground truth and predictions share these types; predictions carry ``Scores``.

Movable parts, functional elements, void (README "Conventions"): a movable part is what a robot
opens (door, drawer, lid, flap, sliding panel, window). Knobs, buttons, switches and handles are
functional elements (FIEs), regions of their owner's mesh, even when they move: such an FIE keeps
its own small joint (``FunctionalElement.joint``) and is never a part. Wheels and casters are
parts with a void label (``VOID_PART_LABELS``): exported as the source says, ignored by the
evaluator and by training targets, not in ``movable_parts``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np
import trimesh

from funart.errors import SceneFormatError, listed, shown
from funart.geometry import is_rigid
from funart.scene.joint import BASE, Joint, PartKind

FIELabel = Literal["handle", "knob", "button", "switch"]
FIE_LABELS: tuple[str, ...] = get_args(FIELabel)

# Fine semantic labels of movable parts the asset library produces (the predictor's vocabulary).
# Other lowercase labels are accepted (open-vocabulary labellers, imported datasets).
# "knob", "button" and "switch" stay in this vocabulary only because the shipped predictor's
# label head was trained on it; importers and the procedural library never make such parts.
PART_LABELS: tuple[str, ...] = (
    "door",
    "drawer",
    "lid",
    "flap",
    "sliding_door",
    "window",
    "knob",
    "button",
    "switch",
    "seat",
    "other",
)

VOID_PART_LABELS: tuple[str, ...] = ("wheel", "caster")
"""Labels of parts that are neither movable parts nor FIEs (ignored by the evaluator)."""

MaskDomain = Literal["ovoxel", "points", "faces"]
MASK_DOMAINS: tuple[str, ...] = get_args(MaskDomain)

_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_LABEL_RE = re.compile(r"^[a-z][a-z0-9_]*$")


def check_name(name: str, field_name: str = "name") -> str:
    """Names become URDF link names, USD prim names and file names: ``[A-Za-z_][A-Za-z0-9_]*``."""
    if not isinstance(name, str) or not _NAME_RE.match(name) or name == BASE:
        raise SceneFormatError(
            f"{field_name}: {name!r} is not a valid name (expected [A-Za-z_][A-Za-z0-9_]*, not 'base')"
        )
    return name


def find_named(items, name: str, owner: str, what: str):
    """The item of ``items`` called ``name`` (lookups by name of parts, objects); a KeyError
    naming ``owner`` and listing the available names otherwise."""
    for item in items:
        if item.name == name:
            return item
    raise KeyError(f"{owner} has no {what} {name!r}. Available {what}s: {listed([i.name for i in items])}")


def sanitize_name(text: str) -> str:
    """Turn any text into a valid name (used by importers; never silently applied on load)."""
    out = re.sub(r"[^A-Za-z0-9_]", "_", str(text)).strip("_") or "unnamed"
    if out[0].isdigit():
        out = "n" + out
    return "base_" if out == BASE else out


def _check_label(label: str, field_name: str) -> str:
    if not isinstance(label, str) or not _LABEL_RE.match(label):
        raise SceneFormatError(f"{field_name}: {label!r} is not a valid label (expected lowercase [a-z][a-z0-9_]*)")
    return label


def _check_mesh(mesh: trimesh.Trimesh | None, field_name: str) -> None:
    if mesh is None:
        return
    if not isinstance(mesh, trimesh.Trimesh):
        raise SceneFormatError(f"{field_name}: expected a trimesh.Trimesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0:
        raise SceneFormatError(f"{field_name}: mesh is empty (no faces)")
    if not np.all(np.isfinite(mesh.vertices)):
        raise SceneFormatError(f"{field_name}: mesh has non-finite vertices")


def _check_score(value: float | None, field_name: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) or not math.isfinite(float(value)):
        raise SceneFormatError(f"{field_name}: expected a finite number or null, got {shown(value)}")
    if not 0.0 <= float(value) <= 1.0:
        raise SceneFormatError(f"{field_name}: expected a score in [0, 1], got {shown(value)}")
    return float(value)


@dataclass
class Scores:
    """Confidences in [0, 1] attached to predicted nodes (None on ground truth).

    predictor: the model's own confidence (class probability x estimated IoU).
    simulation: the MuJoCo sweep's confidence in the node's joint (sim_check).
    fused: the documented combination of both (sim_check.confidence).
    class_probs: per-class probabilities of the predictor, e.g. {"rotational": 0.8, ...}.
    """

    predictor: float | None = None
    simulation: float | None = None
    fused: float | None = None
    class_probs: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.predictor = _check_score(self.predictor, "scores.predictor")
        self.simulation = _check_score(self.simulation, "scores.simulation")
        self.fused = _check_score(self.fused, "scores.fused")
        self.class_probs = {
            str(k): _check_score(v, f"scores.class_probs[{k!r}]") for k, v in self.class_probs.items()  # type: ignore[misc]
        }

    @property
    def best(self) -> float | None:
        """The score to rank by: fused if present, else predictor, else simulation."""
        for value in (self.fused, self.predictor, self.simulation):
            if value is not None:
                return value
        return None


@dataclass
class Grounding:
    """Where a node is: an axis-aligned box (object frame, m) and an optional index mask.

    mask: (M,) int64 indices into the owning object's ``mask_domain`` array: O-Voxel cells
    ("ovoxel"), object surface points ("points") or the owner mesh's faces ("faces").
    """

    bbox_min: tuple[float, float, float]
    bbox_max: tuple[float, float, float]
    mask: np.ndarray | None = None
    mask_domain: MaskDomain | None = None

    def __post_init__(self) -> None:
        lo = np.asarray(self.bbox_min, dtype=np.float64)
        hi = np.asarray(self.bbox_max, dtype=np.float64)
        if lo.shape != (3,) or hi.shape != (3,) or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise SceneFormatError(f"grounding.bbox: expected two finite 3-vectors, got {self.bbox_min!r}, {self.bbox_max!r}")
        if np.any(lo > hi):
            raise SceneFormatError(f"grounding.bbox: bbox_min {lo.tolist()} exceeds bbox_max {hi.tolist()}")
        self.bbox_min = tuple(lo.tolist())  # type: ignore[assignment]
        self.bbox_max = tuple(hi.tolist())  # type: ignore[assignment]
        if (self.mask is None) != (self.mask_domain is None):
            raise SceneFormatError("grounding: mask and mask_domain must be given together")
        if self.mask is not None:
            if self.mask_domain not in MASK_DOMAINS:
                raise SceneFormatError(f"grounding.mask_domain: {self.mask_domain!r}, expected one of {listed(MASK_DOMAINS)}")
            mask = np.asarray(self.mask)
            if mask.ndim != 1 or not np.issubdtype(mask.dtype, np.integer) or (mask.size and mask.min() < 0):
                raise SceneFormatError(f"grounding.mask: expected (M,) non-negative integer indices, got {mask.dtype} {mask.shape}")
            self.mask = mask.astype(np.int64)

    @classmethod
    def from_points(cls, points: np.ndarray, mask: np.ndarray | None = None, mask_domain: MaskDomain | None = None) -> "Grounding":
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if len(points) == 0:
            raise SceneFormatError("grounding: cannot ground a node on zero points")
        return cls(tuple(points.min(0)), tuple(points.max(0)), mask, mask_domain)  # type: ignore[arg-type]


@dataclass
class FunctionalElement:
    """A functional interactive element (handle, knob, button, switch): a region of its owner.

    face_indices: (M,) indices into the owner's mesh faces (the part's mesh, or the object's base
    mesh for elements on the base); exact on ground truth, None on predictions that only carry a
    voxel mask. T_obj_fie: (4, 4) grasp frame in the object frame at rest (origin at the region's
    centroid, x along its longest extent, z out of the surface), or None when unknown.
    joint: the element's own motion relative to its owner (a knob's continuous turn, a button's
    press, a rocker's tilt, a lever handle's turn), in the object frame at rest like every joint,
    with ``joint.parent`` = the owner (a part name or ``"base"``); None for an element rigid with
    its owner. The faces of a jointed element (``face_indices``) are all the faces that move with
    it, so exporters can cut them out as a child link.
    """

    name: str
    label: str
    face_indices: np.ndarray | None = None
    T_obj_fie: np.ndarray | None = None
    grounding: Grounding | None = None
    scores: Scores | None = None
    extras: dict[str, Any] = field(default_factory=dict)
    joint: Joint | None = None

    def __post_init__(self) -> None:
        check_name(self.name, "fie.name")
        _check_label(self.label, f"fie[{self.name}].label")
        if self.label not in FIE_LABELS:
            raise SceneFormatError(f"fie[{self.name}].label: unknown FIE label {self.label!r}, expected one of {listed(FIE_LABELS)}")
        if self.face_indices is not None:
            faces = np.asarray(self.face_indices)
            if faces.ndim != 1 or faces.size == 0 or not np.issubdtype(faces.dtype, np.integer) or faces.min() < 0:
                raise SceneFormatError(f"fie[{self.name}].face_indices: expected a non-empty (M,) array of face indices")
            self.face_indices = faces.astype(np.int64)
        if self.T_obj_fie is not None:
            T = np.asarray(self.T_obj_fie, dtype=np.float64)
            if not is_rigid(T):
                raise SceneFormatError(f"fie[{self.name}].T_obj_fie: expected a (4, 4) rigid transform")
            self.T_obj_fie = T
        if self.joint is not None:
            if not isinstance(self.joint, Joint):
                raise SceneFormatError(f"fie[{self.name}].joint: expected a Joint or None, got {type(self.joint).__name__}")
            if self.joint.type == "fixed":
                raise SceneFormatError(f"fie[{self.name}].joint: a fixed joint is no motion; leave the joint out (None)")


def _check_fie_owner(fie: FunctionalElement, owner: str, where: str) -> None:
    if fie.joint is not None and fie.joint.parent != owner:
        raise SceneFormatError(
            f"{where}.fie[{fie.name}].joint.parent: {fie.joint.parent!r}, expected its owner {owner!r} (an FIE's joint moves it relative to its owner)"
        )


@dataclass
class Part:
    """A movable (or fixed) part: its mesh at rest, its joint, and the FIEs on it.

    free_range: the largest collision-free sub-interval of the joint range containing rest, when
    the part's surroundings restrict it (scene composer ground truth, or a simulation result).
    """

    name: str
    label: str
    joint: Joint
    mesh: trimesh.Trimesh | None = None
    fies: list[FunctionalElement] = field(default_factory=list)
    free_range: tuple[float, float] | None = None
    grounding: Grounding | None = None
    scores: Scores | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_name(self.name, "part.name")
        _check_label(self.label, f"part[{self.name}].label")
        if not isinstance(self.joint, Joint):
            raise SceneFormatError(f"part[{self.name}].joint: expected a Joint, got {type(self.joint).__name__}")
        _check_mesh(self.mesh, f"part[{self.name}].mesh")
        if self.free_range is not None:
            lo, hi = (float(v) for v in self.free_range)
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi or not lo <= 0.0 <= hi:
                raise SceneFormatError(f"part[{self.name}].free_range: expected finite lo <= 0 <= hi, got {self.free_range!r}")
            self.free_range = (lo, hi)
        if self.mesh is not None:
            for fie in self.fies:
                _check_faces_in_mesh(fie, self.mesh, f"part[{self.name}]")
        for fie in self.fies:
            _check_fie_owner(fie, self.name, f"part[{self.name}]")

    @property
    def kind(self) -> PartKind:
        return self.joint.kind

    @property
    def is_void(self) -> bool:
        """A wheel / caster: neither a movable part nor an FIE (``VOID_PART_LABELS``)."""
        return self.label in VOID_PART_LABELS


def _check_faces_in_mesh(fie: FunctionalElement, mesh: trimesh.Trimesh, owner: str) -> None:
    if fie.face_indices is not None and fie.face_indices.max() >= len(mesh.faces):
        raise SceneFormatError(
            f"{owner}.fie[{fie.name}].face_indices: index {int(fie.face_indices.max())} out of range for a mesh with {len(mesh.faces)} faces"
        )


@dataclass
class ArticulatedObject:
    """One object: a base body, parts in a kinematic tree rooted at the base, and FIEs.

    T_world_obj: (4, 4) pose of the object frame in the world (scene) frame.
    source: provenance, e.g. {"dataset": "partnet-mobility", "id": "10905", "scale_m_per_unit": 0.85}.
    """

    name: str
    category: str
    base_mesh: trimesh.Trimesh | None = None
    parts: list[Part] = field(default_factory=list)
    base_fies: list[FunctionalElement] = field(default_factory=list)
    T_world_obj: np.ndarray = field(default_factory=lambda: np.eye(4))
    source: dict[str, Any] = field(default_factory=dict)
    grounding: Grounding | None = None
    scores: Scores | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_name(self.name, "object.name")
        _check_label(self.category, f"object[{self.name}].category")
        _check_mesh(self.base_mesh, f"object[{self.name}].base_mesh")
        T = np.asarray(self.T_world_obj, dtype=np.float64)
        if not is_rigid(T):
            raise SceneFormatError(f"object[{self.name}].T_world_obj: expected a (4, 4) rigid transform")
        self.T_world_obj = T
        seen: set[str] = set()
        for node in [*self.parts, *self.base_fies, *(f for p in self.parts for f in p.fies)]:
            if node.name in seen:
                raise SceneFormatError(f"object[{self.name}]: duplicate part/FIE name {node.name!r}")
            seen.add(node.name)
        part_names = {p.name for p in self.parts}
        for part in self.parts:
            if part.joint.parent != BASE and part.joint.parent not in part_names:
                raise SceneFormatError(
                    f"object[{self.name}].part[{part.name}].joint.parent: no part named {part.joint.parent!r} "
                    f"(available: {listed(['base', *sorted(part_names)])})"
                )
        self._check_acyclic()
        if self.base_mesh is not None:
            for fie in self.base_fies:
                _check_faces_in_mesh(fie, self.base_mesh, f"object[{self.name}].base")
        for fie in self.base_fies:
            _check_fie_owner(fie, BASE, f"object[{self.name}].base")

    def _check_acyclic(self) -> None:
        parent = {p.name: p.joint.parent for p in self.parts}
        for start in parent:
            node, steps = start, 0
            while node != BASE:
                node, steps = parent[node], steps + 1
                if steps > len(parent):
                    raise SceneFormatError(f"object[{self.name}]: the joint parents of part {start!r} form a cycle")

    # -- lookup --------------------------------------------------------------------------------
    def part(self, name: str) -> Part:
        return find_named(self.parts, name, f"object {self.name!r}", "part")

    @property
    def movable_parts(self) -> list[Part]:
        """Parts with a non-fixed joint that are not void (wheels / casters are not counted)."""
        return [p for p in self.parts if p.kind != "fixed" and not p.is_void]

    @property
    def all_fies(self) -> list[tuple[Part | None, FunctionalElement]]:
        """Every FIE with its owning part (None for FIEs on the base)."""
        return [(None, f) for f in self.base_fies] + [(p, f) for p in self.parts for f in p.fies]

    @property
    def jointed_fies(self) -> list[tuple[Part | None, FunctionalElement]]:
        """The FIEs with their own joint (knobs, buttons, switches, lever handles), with owners."""
        return [(p, f) for p, f in self.all_fies if f.joint is not None]

    # -- kinematics ----------------------------------------------------------------------------
    def T_obj_part(self, name: str, q: Mapping[str, float] | None = None) -> np.ndarray:
        """(4, 4) pose of a part's body in the object frame at joint values ``q`` (missing = 0).

        Joints are expressed in the object frame at rest, so a child moves with its parent:
        T_obj_child(q) = T_obj_parent(q) @ motion_child(q_child).
        """
        q = q or {}
        unknown = set(q) - {p.name for p in self.parts}
        if unknown:
            raise KeyError(f"object {self.name!r} has no parts {listed(sorted(unknown))}. Available parts: {listed([p.name for p in self.parts])}")
        part = self.part(name)
        T = part.joint.motion(float(q.get(name, 0.0)))
        if part.joint.parent != BASE:
            T = self.T_obj_part(part.joint.parent, q) @ T
        return T

    def mesh_at(self, q: Mapping[str, float] | None = None, include_base: bool = True) -> trimesh.Trimesh:
        """The whole object as one mesh (object frame) with joints at values ``q``."""
        meshes = [self.base_mesh.copy()] if include_base and self.base_mesh is not None else []
        for part in self.parts:
            if part.mesh is not None:
                meshes.append(part.mesh.copy().apply_transform(self.T_obj_part(part.name, q)))
        if not meshes:
            raise SceneFormatError(f"object[{self.name}]: no geometry to build a mesh from")
        return trimesh.util.concatenate(meshes)

    def bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned bounds of the object at rest, object frame."""
        return self.mesh_at().bounds
