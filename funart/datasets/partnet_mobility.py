"""PartNet-Mobility importer: one dataset folder -> a metric, Z-up ``ArticulatedObject``.

Input folder (as published by SAPIEN): ``mobility.urdf`` (links, joints, visual meshes),
``mobility_v2.json`` (the same joints, degrees), ``result.json`` (part hierarchy whose leaves
name OBJ pieces, e.g. ``handle``), optional ``semantics.txt`` (link -> joint kind -> label) and
``meta.json``, and ``textured_objs/*.obj``. A root folder with ``INDEX.tsv`` holds many objects.

What the importer does (every choice below is recorded in ``obj.source`` / ``part.extras``):

* Bodies. The URDF root ("base") and every link attached to it through fixed joints merge into
  ``obj.base_mesh``. Every revolute / prismatic / continuous joint makes one ``Part`` whose mesh
  holds its link plus the links fixed to it; a joint whose parent is another movable link keeps
  that part as ``Joint.parent``. Continuous joints stay continuous, without limits.
  URDF visuals are the geometry. Primitive visuals (the boxes SAPIEN added as ``handle_link`` on
  two fridges) are not dataset geometry and are skipped; an OBJ file that a link repeats from one
  of its ancestors (fridge 12249 copies its whole door into a ``handle`` link) is dropped from the
  copy, which then falls back to its own collision meshes when those are distinct files.
  Both cases are listed in ``obj.extras["geometry_notes"]``.
* Frame. URDF base frames are Z-up (checked on previews of all 59 development objects). The
  object frame is p_obj = s * R @ p_urdf + t: R a rotation about z by a multiple of 90 degrees
  that turns the object's FRONT to -Y, s the metric scale, t placing the bottom at z = 0 and the
  centre of the footprint (xy bounding box at rest, after re-posing, see below) at the origin.
  The front is read from how parts open: drawers slide out (+q direction of the larger limit),
  doors and flaps swing out (horizontal part of the velocity a x (c - o) of the part centroid c,
  weighted by its share of the velocity, so lids on top barely count), buttons press in. Only
  parts whose rest is one of their limits give a cue: fridge 10905 and box 100189 are modelled
  with the door / lid open at rest, which would point the cue the wrong way. When the cues agree
  (resultant >= 0.6 of their total weight, weight >= 0.5) the front is the URDF axis (+-x, +-y)
  nearest to their mean; otherwise PartNet's canonical front, URDF -x, is used
  (``source["front_from"]`` says which). Knobs, switches, wheels and spouts give no cue. On the
  59 development objects all motion fronts are URDF -x except the kitchen counter 26387 (+x,
  drawers on that side); faucets (no cue) have their spout towards -Y.
* Scale. PartNet-Mobility is normalised (diagonal ~2 units). ``SIZE_TABLE`` gives, per category
  (refined by the INDEX.tsv source folder, e.g. ``Refrigerator/MiniFridge``), a plausible metric
  size of one dimension of the base body at rest (height, width = x extent after R, or largest
  side; faucets measure the whole object, their spout may be a part); s = size_m / measured
  units, stored in ``source["scale_m_per_unit"]`` (with ``source["urdf_to_obj"]`` = R, s, t and
  ``source["R_urdf_native"]``, the rotation of PartNet's native Y-up frame, in which
  mobility_v2.json and the OBJ files are written, into the URDF base frame).
* Joints. Axis and origin are the URDF joint frame at rest, mapped into the object frame
  (axes normalised: a few URDFs have non-unit axes, e.g. 45213 ``0 0 0.1``; travel is read along
  the unit axis as SAPIEN does); revolute limits stay radians, prismatic limits are scaled to m.
  The true opening direction is kept (URDF axis sign and limits as published).
* Rest outside the range. Dishwasher 11826 publishes racks at q = 0 with range [0.076, 0.66]
  units. Such a part is re-posed to the nearest limit q0 (its mesh, FIEs and the joints of its
  sub-tree moved by the joint motion at q0) and its range shifted by -q0, so the observed state
  is a legal one; ``part.extras`` records ``rest_offset`` (q_source = q + rest_offset, source units
  scaled to m / rad) and ``source_limits``.
* FIEs. Leaves of result.json named handle / knob / (control_)button / switch become
  ``FunctionalElement`` s of the body whose mesh holds their OBJ pieces (``base_fies`` for the
  base); pieces are matched through the URDF visual name ``<node name>-<node id>``, falling back
  to the OBJ stem. Links fixed to a movable link whose name contains ``handle`` (SAPIEN's handle
  links) are handles too. A knob / button / switch that is itself a movable link is a Part with
  that label and one FIE covering its whole mesh. FIE names are ``<owner>_<label><k>``
  (``door0_handle0``, ``base_button3``); part names ``<label><k>`` (``door0``, ``knob2``). The
  grasp frame ``T_obj_fie`` (``grasp_frame``) has its origin at the area-weighted centroid of the
  region, z along the normal of the nearest support surface (the owner without the region, or
  the parent body of a knob / button part) pointing out towards the element, x along the
  region's longest extent orthogonal to z (identity rotation when this is degenerate).
* Labels. semantics.txt (else the mobility_v2.json name) maps onto funart PART_LABELS
  (``part_label``): rotation_door / door -> door (a horizontal-hinge door of StorageFurniture
  is a flap; appliance doors stay doors), drawer / drawer_box / slider shelf (dishwasher racks)
  -> drawer, rotation_lid -> lid, knob, button, switch; anything else (spout, wheel, tray) ->
  other. The published label is kept in ``part.extras["source_label"]``.
* Rest states are kept as published when inside the range, even when a part is modelled open
  (fridge 10905's door rests 110 degrees open; its closed state is q = lower).

Errors: a missing or malformed file raises ``InputError`` naming the file and the field.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import re
import time
import xml.etree.ElementTree as ET
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import trimesh

from funart.errors import InputError
from funart.geometry import grasp_frame as geometry_grasp_frame
from funart.geometry import make_transform, rotation_about_axis, triangle_samples
from funart.scene import BASE, ArticulatedObject, FunctionalElement, Joint, Part, sanitize_name

log = logging.getLogger(__name__)

DATASET = "partnet-mobility"
URDF_FILE = "mobility.urdf"
MOBILITY_FILE = "mobility_v2.json"
RESULT_FILE = "result.json"
SEMANTICS_FILE = "semantics.txt"
META_FILE = "meta.json"
INDEX_FILE = "INDEX.tsv"

MOVABLE_JOINT_TYPES = ("revolute", "prismatic", "continuous")


# ------------------------------------------------------------------------------------------------
# size table
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CategorySize:
    """A plausible metric size of one dimension of an object's base body at rest.

    dimension: "height" (z extent), "width" (x extent, i.e. across the front, once the front
    faces -Y) or "max" (largest side). size_m: that dimension in metres. measured_on: "base"
    (the base body, robust to parts modelled open at rest) or "object" (everything at rest, for
    categories whose base body is a small fraction of the object, e.g. faucets with a movable
    spout).
    """

    dimension: Literal["height", "width", "max"]
    size_m: float
    note: str = ""
    measured_on: Literal["base", "object"] = "base"

    def __post_init__(self) -> None:
        if self.dimension not in ("height", "width", "max"):
            raise ValueError(f"CategorySize.dimension: {self.dimension!r}, expected height / width / max")
        if not (math.isfinite(self.size_m) and self.size_m > 0):
            raise ValueError(f"CategorySize.size_m: expected a positive number of metres, got {self.size_m!r}")
        if self.measured_on not in ("base", "object"):
            raise ValueError(f"CategorySize.measured_on: {self.measured_on!r}, expected base / object")


# Keys: "<category>" (meta.json model_cat / INDEX.tsv category) or "<category>/<source folder>"
# (the first component of INDEX.tsv source_folder), the finer key winning. Sizes are typical
# European / US kitchen furniture and appliances.
SIZE_TABLE: dict[str, CategorySize] = {
    "Refrigerator": CategorySize("height", 1.70, "full-size fridge"),
    "Refrigerator/Fridge": CategorySize("height", 1.75, "full-size fridge"),
    "Refrigerator/MiniFridge": CategorySize("height", 0.85, "under-counter fridge"),
    "Microwave": CategorySize("width", 0.50, "countertop microwave"),
    "Oven": CategorySize("height", 0.90, "free-standing range, counter height"),
    "Oven/OvenTop": CategorySize("width", 0.60, "cooktop"),
    "Dishwasher": CategorySize("height", 0.85, "built-in dishwasher"),
    "StorageFurniture": CategorySize("height", 0.88, "base cabinet"),
    "StorageFurniture/CabinetLower": CategorySize("height", 0.88, "base cabinet"),
    "StorageFurniture/SinkBase": CategorySize("height", 0.88, "sink base cabinet"),
    "StorageFurniture/MiniFridgeBase": CategorySize("height", 0.60, "low cabinet"),
    "StorageFurniture/CabinetUpper": CategorySize("height", 0.75, "wall cabinet"),
    "StorageFurniture/CabinetAboeOven": CategorySize("width", 0.76, "cabinet above a range"),
    "StorageFurniture/CabinetTall": CategorySize("height", 1.90, "tall pantry cabinet"),
    "StorageFurniture/Cupboard": CategorySize("height", 1.80, "cupboard"),
    "Table": CategorySize("height", 0.75, "table"),
    "Table/KitchenCounter": CategorySize("height", 0.90, "kitchen counter / island"),
    "Box": CategorySize("max", 0.40, "storage box"),
    "Faucet": CategorySize("max", 0.30, "kitchen faucet (spout length or height)", "object"),
}
DEFAULT_SIZE = CategorySize("max", 1.0, "unknown category: largest side 1 m")


def size_for(category: str, subcategory: str | None = None) -> CategorySize:
    """The ``SIZE_TABLE`` entry for a category (``subcategory`` = INDEX.tsv source folder)."""
    if subcategory and f"{category}/{subcategory}" in SIZE_TABLE:
        return SIZE_TABLE[f"{category}/{subcategory}"]
    return SIZE_TABLE.get(category, DEFAULT_SIZE)


# ------------------------------------------------------------------------------------------------
# labels
# ------------------------------------------------------------------------------------------------
# semantics.txt / mobility_v2.json labels -> funart PART_LABELS (exact matches first, then
# substrings). Dishwasher racks ("shelf" on a slider) pull out like drawers.
_PART_LABEL_EXACT: dict[str, str] = {
    "door": "door",
    "rotation_door": "door",
    "cabinet_door": "door",
    "sliding_door": "sliding_door",
    "drawer": "drawer",
    "drawer_box": "drawer",
    "shelf": "drawer",
    "lid": "lid",
    "rotation_lid": "lid",
    "knob": "knob",
    "button": "button",
    "control_button": "button",
    "switch": "switch",
    "window": "window",
}
_PART_LABEL_SUBSTR: tuple[tuple[str, str], ...] = (
    ("drawer", "drawer"),
    ("door", "door"),
    ("lid", "lid"),
    ("knob", "knob"),
    ("button", "button"),
    ("switch", "switch"),
    ("window", "window"),
)
_FIE_SUBSTR: tuple[tuple[str, str], ...] = (("handle", "handle"), ("knob", "knob"), ("button", "button"), ("switch", "switch"))
_WHOLE_PART_FIE_LABELS = ("knob", "button", "switch")


def part_label(source_label: str) -> str:
    """Map a PartNet-Mobility part label (``rotation_door``, ``drawer_box``) to a funart label."""
    text = source_label.strip().lower()
    if text in _PART_LABEL_EXACT:
        return _PART_LABEL_EXACT[text]
    for key, label in _PART_LABEL_SUBSTR:
        if key in text:
            return label
    return "other"


def fie_label(node_name: str) -> str | None:
    """FIE label of a result.json node name (``handle``, ``control_button`` ...), or None."""
    text = node_name.strip().lower()
    for key, label in _FIE_SUBSTR:
        if key in text:
            return label
    return None


def category_label(category: str) -> str:
    """``StorageFurniture`` -> ``storage_furniture`` (a valid funart category label)."""
    text = re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", category.strip()).lower()
    text = re.sub(r"[^a-z0-9_]", "_", text).strip("_")
    if not text or not text[0].isalpha():
        text = "c_" + text if text else "other"
    return text


# ------------------------------------------------------------------------------------------------
# INDEX.tsv
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class IndexEntry:
    """One row of a root's INDEX.tsv."""

    id: str
    category: str
    movable_joints: int | None
    source_folder: str

    @property
    def subcategory(self) -> str | None:
        """First component of the source folder (``MiniFridge/11178`` -> ``MiniFridge``)."""
        parts = [p for p in self.source_folder.replace("\\", "/").split("/") if p]
        return parts[0] if len(parts) >= 2 else None


def read_index(root: str | Path) -> list[IndexEntry]:
    """Rows of ``root/INDEX.tsv`` (columns id, category[, movable_joints, source_folder])."""
    path = Path(root) / INDEX_FILE
    if not path.is_file():
        raise InputError(f"{path}: missing (expected a tab-separated index with columns id, category)")
    try:
        rows = list(csv.DictReader(path.read_text(encoding="utf-8").splitlines(), delimiter="\t"))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}: cannot read: {exc}") from exc
    out: list[IndexEntry] = []
    for i, row in enumerate(rows, start=2):
        oid, cat = (row.get("id") or "").strip(), (row.get("category") or "").strip()
        if not oid or not cat:
            raise InputError(f"{path}: line {i}: expected non-empty 'id' and 'category' columns, got {row!r}")
        nj = (row.get("movable_joints") or "").strip()
        try:
            n_joints = int(nj) if nj else None
        except ValueError as exc:
            raise InputError(f"{path}: line {i}: movable_joints: expected an integer, got {nj!r}") from exc
        out.append(IndexEntry(oid, cat, n_joints, (row.get("source_folder") or "").strip()))
    return out


def _index_entry_for(folder: Path) -> IndexEntry | None:
    """The parent root's INDEX.tsv row for ``folder`` (matched by folder name), if any."""
    index = folder.parent / INDEX_FILE
    if not index.is_file():
        return None
    try:
        entries = read_index(folder.parent)
    except InputError as exc:
        log.warning("ignoring unreadable %s: %s", index, exc)
        return None
    for entry in entries:
        if entry.id == folder.name:
            return entry
    return None


# ------------------------------------------------------------------------------------------------
# file readers
# ------------------------------------------------------------------------------------------------
def _read_json(path: Path, required: bool = True) -> Any:
    if not path.is_file():
        if required:
            raise InputError(f"{path}: missing (a PartNet-Mobility object folder needs {path.name})")
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: malformed JSON: {exc}") from exc


def _floats(text: str | None, n: int, where: str, default: tuple[float, ...] | None = None) -> np.ndarray:
    if text is None:
        if default is None:
            raise InputError(f"{where}: missing, expected {n} numbers")
        return np.array(default, dtype=np.float64)
    try:
        values = np.array([float(v) for v in text.split()], dtype=np.float64)
    except ValueError as exc:
        raise InputError(f"{where}: expected {n} numbers, got {text!r}") from exc
    if values.shape != (n,) or not np.all(np.isfinite(values)):
        raise InputError(f"{where}: expected {n} finite numbers, got {text!r}")
    return values


def _rpy_matrix(rpy: np.ndarray) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    return rotation_about_axis([0, 0, 1], y) @ rotation_about_axis([0, 1, 0], p) @ rotation_about_axis([1, 0, 0], r)


def _origin(elem: ET.Element | None, where: str) -> np.ndarray:
    if elem is None:
        return np.eye(4)
    xyz = _floats(elem.get("xyz"), 3, f"{where}.origin.xyz", (0.0, 0.0, 0.0))
    rpy = _floats(elem.get("rpy"), 3, f"{where}.origin.rpy", (0.0, 0.0, 0.0))
    return make_transform(_rpy_matrix(rpy), xyz)


@dataclass(frozen=True)
class _Geometry:
    """One URDF visual or collision element."""

    name: str  # PartNet visual names are "<result.json node name>-<node id>"
    filename: str | None  # mesh file relative to the object folder; None for primitives
    primitive: str | None  # "box" / "cylinder" / "sphere" when not a mesh
    T_link_geom: np.ndarray  # (4, 4) rigid
    scale: np.ndarray  # (3,) mesh scale


@dataclass(frozen=True)
class _Link:
    name: str
    visuals: tuple[_Geometry, ...]
    collisions: tuple[_Geometry, ...]


@dataclass(frozen=True)
class _UJoint:
    name: str
    type: str
    parent: str
    child: str
    T_parent_joint: np.ndarray  # (4, 4) joint frame in the parent link frame
    axis: np.ndarray  # (3,) as published (not necessarily unit)
    lower: float | None
    upper: float | None


@dataclass(frozen=True)
class _Urdf:
    path: Path
    links: dict[str, _Link]
    joints: dict[str, _UJoint]  # by child link name
    root: str
    order: tuple[str, ...]  # links in URDF order


def _geometry(elem: ET.Element, where: str) -> _Geometry:
    geom = elem.find("geometry")
    if geom is None or len(geom) == 0:
        raise InputError(f"{where}.geometry: missing")
    shape = geom[0]
    T = _origin(elem.find("origin"), where)
    if shape.tag == "mesh":
        filename = shape.get("filename")
        if not filename:
            raise InputError(f"{where}.geometry.mesh.filename: missing")
        scale = _floats(shape.get("scale"), 3, f"{where}.geometry.mesh.scale", (1.0, 1.0, 1.0))
        return _Geometry(elem.get("name") or "", filename, None, T, scale)
    return _Geometry(elem.get("name") or "", None, shape.tag, T, np.ones(3))


def _read_urdf(path: Path) -> _Urdf:
    if not path.is_file():
        raise InputError(f"{path}: missing (a PartNet-Mobility object folder needs {URDF_FILE})")
    try:
        robot = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"{path}: malformed XML: {exc}") from exc
    if robot.tag != "robot":
        raise InputError(f"{path}: root element is <{robot.tag}>, expected <robot>")
    links: dict[str, _Link] = {}
    order: list[str] = []
    for i, le in enumerate(robot.findall("link")):
        name = le.get("name")
        where = f"{path}: link[{i}]"
        if not name:
            raise InputError(f"{where}.name: missing")
        if name in links:
            raise InputError(f"{path}: duplicate link name {name!r}")
        vis = tuple(_geometry(v, f"{path}: link[{name}].visual[{k}]") for k, v in enumerate(le.findall("visual")))
        col = tuple(_geometry(c, f"{path}: link[{name}].collision[{k}]") for k, c in enumerate(le.findall("collision")))
        links[name] = _Link(name, vis, col)
        order.append(name)
    if not links:
        raise InputError(f"{path}: no <link> elements")
    joints: dict[str, _UJoint] = {}
    for i, je in enumerate(robot.findall("joint")):
        name = je.get("name") or f"joint[{i}]"
        where = f"{path}: joint[{name}]"
        jtype = je.get("type")
        if jtype not in (*MOVABLE_JOINT_TYPES, "fixed"):
            raise InputError(f"{where}.type: {jtype!r}, expected one of revolute / prismatic / continuous / fixed")
        pe, ce = je.find("parent"), je.find("child")
        parent = pe.get("link") if pe is not None else None
        child = ce.get("link") if ce is not None else None
        for role, link in (("parent", parent), ("child", child)):
            if not link or link not in links:
                raise InputError(f"{where}.{role}.link: {link!r} is not a link of the URDF (available: {order})")
        if child in joints:
            raise InputError(f"{where}.child.link: link {child!r} is the child of two joints")
        axis = _floats(je.find("axis").get("xyz") if je.find("axis") is not None else None, 3, f"{where}.axis.xyz", (1.0, 0.0, 0.0))
        lower = upper = None
        if jtype in ("revolute", "prismatic"):
            le = je.find("limit")
            if le is None:
                raise InputError(f"{where}.limit: a {jtype} joint needs <limit lower=.. upper=..>")
            lower = float(_floats(le.get("lower"), 1, f"{where}.limit.lower", (0.0,))[0])
            upper = float(_floats(le.get("upper"), 1, f"{where}.limit.upper", (0.0,))[0])
            if lower > upper:
                raise InputError(f"{where}.limit: lower {lower} > upper {upper}")
        if jtype != "fixed" and not np.linalg.norm(axis) > 1e-9:
            raise InputError(f"{where}.axis.xyz: zero axis {axis.tolist()}")
        joints[child] = _UJoint(name, jtype, parent, child, _origin(je.find("origin"), where), axis, lower, upper)  # type: ignore[arg-type]
    roots = [n for n in order if n not in joints]
    if len(roots) != 1:
        raise InputError(f"{path}: expected one root link (a link that is no joint's child), got {roots}")
    # every link must reach the root without a cycle
    for name in order:
        node, steps = name, 0
        while node in joints:
            node, steps = joints[node].parent, steps + 1
            if steps > len(order):
                raise InputError(f"{path}: the joints above link {name!r} form a cycle")
    return _Urdf(path, links, joints, roots[0], tuple(order))


def _read_semantics(path: Path) -> dict[str, tuple[str, str]]:
    """link name -> (joint kind, label) from semantics.txt (empty when the file is absent)."""
    if not path.is_file():
        return {}
    out: dict[str, tuple[str, str]] = {}
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read: {exc}") from exc
    for i, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        fields = line.split()
        if len(fields) != 3:
            raise InputError(f"{path}: line {i}: expected 'link_name joint_kind label', got {line!r}")
        out[fields[0]] = (fields[1], fields[2])
    return out


@dataclass(frozen=True)
class _Node:
    id: int
    name: str
    objs: tuple[str, ...]
    is_leaf: bool


def _read_result(path: Path) -> dict[int, _Node]:
    """result.json part hierarchy flattened: node id -> node."""
    data = _read_json(path)
    if not isinstance(data, list):
        raise InputError(f"{path}: expected a JSON list of part trees, got {type(data).__name__}")
    nodes: dict[int, _Node] = {}

    def walk(node: Any, where: str) -> None:
        if not isinstance(node, dict):
            raise InputError(f"{path}: {where}: expected an object, got {type(node).__name__}")
        nid, name = node.get("id"), node.get("name")
        if isinstance(nid, bool) or not isinstance(nid, int):
            raise InputError(f"{path}: {where}.id: expected an integer, got {nid!r}")
        if not isinstance(name, str):
            raise InputError(f"{path}: {where}.name: expected a string, got {name!r}")
        objs = node.get("objs", [])
        if not isinstance(objs, list) or not all(isinstance(o, str) for o in objs):
            raise InputError(f"{path}: {where}.objs: expected a list of OBJ stems, got {objs!r}")
        children = node.get("children", [])
        if not isinstance(children, list):
            raise InputError(f"{path}: {where}.children: expected a list, got {type(children).__name__}")
        nodes[nid] = _Node(nid, name, tuple(objs), not children)
        for k, child in enumerate(children):
            walk(child, f"{where}.children[{k}]")

    for k, tree in enumerate(data):
        walk(tree, f"[{k}]")
    return nodes


@dataclass(frozen=True)
class _MobilityEntry:
    id: int
    name: str
    joint: str
    direction: np.ndarray | None  # (3,) PartNet native frame
    origin: np.ndarray | None
    limit: tuple[float, float] | None  # (a, b) as published (degrees for hinges), None if absent
    no_limit: bool


def _read_mobility(path: Path) -> dict[int, _MobilityEntry]:
    data = _read_json(path)
    if not isinstance(data, list):
        raise InputError(f"{path}: expected a JSON list of parts, got {type(data).__name__}")
    out: dict[int, _MobilityEntry] = {}
    for k, entry in enumerate(data):
        if not isinstance(entry, dict):
            raise InputError(f"{path}: [{k}]: expected an object, got {type(entry).__name__}")
        eid = entry.get("id")
        if isinstance(eid, bool) or not isinstance(eid, int):
            raise InputError(f"{path}: [{k}].id: expected an integer, got {eid!r}")
        jd = entry.get("jointData") or {}
        if not isinstance(jd, dict):
            raise InputError(f"{path}: [{k}].jointData: expected an object, got {jd!r}")
        direction = origin = None
        axis = jd.get("axis")
        if isinstance(axis, dict):
            try:
                direction = np.asarray(axis.get("direction"), dtype=np.float64).reshape(3)
                origin = np.asarray(axis.get("origin"), dtype=np.float64).reshape(3)
            except (TypeError, ValueError) as exc:
                raise InputError(f"{path}: [{k}].jointData.axis: expected 3-vectors 'origin' and 'direction', got {axis!r}") from exc
        limit, no_limit = None, False
        lim = jd.get("limit")
        if isinstance(lim, dict):
            no_limit = bool(lim.get("noLimit", False))
            a, b = lim.get("a"), lim.get("b")
            if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool) and not isinstance(b, bool):
                limit = (float(a), float(b))
        out[eid] = _MobilityEntry(eid, str(entry.get("name", "")), str(entry.get("joint", "")), direction, origin, limit, no_limit)
    return out


# ------------------------------------------------------------------------------------------------
# geometry assembly (URDF base frame, source units)
# ------------------------------------------------------------------------------------------------
_OBJ_SUFFIX_RE = re.compile(r"-(fixed|new|sharp|left|right|top|bottom|back|front)$")
_VISUAL_NAME_RE = re.compile(r"^(.*)-(\d+)$")


@dataclass
class _Piece:
    """One visual mesh placed in a body: its face range in the body mesh and its provenance."""

    link: str
    visual: str
    stem: str
    node_id: int | None
    start: int
    stop: int


@dataclass
class _Body:
    """A rigid body: the base or one movable link plus the links fixed to it (URDF base frame)."""

    key: str  # BASE or the movable link's name
    links: list[str]
    vertices: list[np.ndarray] = field(default_factory=list)
    faces: list[np.ndarray] = field(default_factory=list)
    pieces: list[_Piece] = field(default_factory=list)
    n_vertices: int = 0
    n_faces: int = 0

    def add(self, mesh: trimesh.Trimesh, T: np.ndarray, piece: _Piece) -> None:
        v = np.asarray(mesh.vertices, dtype=np.float64) @ T[:3, :3].T + T[:3, 3]
        f = np.asarray(mesh.faces, dtype=np.int64)
        if np.linalg.det(T[:3, :3]) < 0:  # a mirroring mesh scale flips the winding
            f = f[:, ::-1]
        piece.start, piece.stop = self.n_faces, self.n_faces + len(f)
        self.vertices.append(v)
        self.faces.append(f + self.n_vertices)
        self.pieces.append(piece)
        self.n_vertices += len(v)
        self.n_faces += len(f)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        if not self.faces:
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
        return np.concatenate(self.vertices), np.concatenate(self.faces)


def _load_obj(path: Path, cache: dict[Path, trimesh.Trimesh | None]) -> trimesh.Trimesh | None:
    if path in cache:
        return cache[path]
    if not path.is_file():
        raise InputError(f"{path}: missing (referenced by {URDF_FILE})")
    try:
        mesh = trimesh.load(path, file_type=path.suffix.lstrip(".").lower() or None, force="mesh", process=False, skip_materials=True)
    except Exception as exc:  # trimesh raises many types on corrupt files
        raise InputError(f"{path}: cannot read mesh: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        log.warning("%s: no triangles, skipped", path)
        mesh = None
    elif not np.all(np.isfinite(mesh.vertices)):
        raise InputError(f"{path}: mesh has non-finite vertex coordinates")
    cache[path] = mesh
    return mesh


def _rest_transforms(urdf: _Urdf) -> dict[str, np.ndarray]:
    """T_base_link (4, 4) of every link at q = 0 (base = the URDF root link)."""
    out = {urdf.root: np.eye(4)}

    def get(name: str) -> np.ndarray:
        if name not in out:
            j = urdf.joints[name]
            out[name] = get(j.parent) @ j.T_parent_joint
        return out[name]

    for name in urdf.order:
        get(name)
    return out


def _body_key(urdf: _Urdf, link: str) -> str:
    """The movable link whose rigid body holds ``link`` (BASE when fixed to the root)."""
    node = link
    while node in urdf.joints:
        if urdf.joints[node].type != "fixed":
            return node
        node = urdf.joints[node].parent
    return BASE


def _ancestors(urdf: _Urdf, link: str) -> list[str]:
    out, node = [], link
    while node in urdf.joints:
        node = urdf.joints[node].parent
        out.append(node)
    return out


def _link_geometry(urdf: _Urdf, notes: list[str]) -> dict[str, list[_Geometry]]:
    """The mesh geometry each link contributes (see the module docstring for the rules)."""
    visual_files = {g.filename for link in urdf.links.values() for g in link.visuals if g.filename}
    out: dict[str, list[_Geometry]] = {}
    for name in urdf.order:
        link = urdf.links[name]
        prims = [g for g in link.visuals if g.filename is None]
        if prims:
            notes.append(f"link {name}: skipped primitive visual(s) {[g.primitive for g in prims]} (not dataset geometry)")
        ancestor_files = {g.filename for a in _ancestors(urdf, name) for g in urdf.links[a].visuals if g.filename}
        meshes = [g for g in link.visuals if g.filename and g.filename not in ancestor_files]
        dropped = [g.filename for g in link.visuals if g.filename and g.filename in ancestor_files]
        if dropped:
            notes.append(f"link {name}: dropped visual(s) {dropped} repeated from an ancestor link")
            if not meshes:
                fallback = [g for g in link.collisions if g.filename and g.filename not in visual_files]
                if fallback:
                    notes.append(f"link {name}: used its collision mesh(es) {[g.filename for g in fallback]} instead")
                    meshes = fallback
        out[name] = meshes
    return out


def _node_of(geom: _Geometry, stem: str, nodes: dict[int, _Node], stem_to_node: dict[str, int]) -> int | None:
    m = _VISUAL_NAME_RE.match(geom.name)
    if m and int(m.group(2)) in nodes:
        return int(m.group(2))
    for candidate in (stem, _OBJ_SUFFIX_RE.sub("", stem)):
        if candidate in stem_to_node:
            return stem_to_node[candidate]
    return None


def _assemble_bodies(folder: Path, urdf: _Urdf, nodes: dict[int, _Node], notes: list[str]) -> dict[str, _Body]:
    T_rest = _rest_transforms(urdf)
    stem_to_node = {o: n.id for n in nodes.values() for o in n.objs}
    geometry = _link_geometry(urdf, notes)
    bodies: dict[str, _Body] = {BASE: _Body(BASE, [])}
    for name in urdf.order:
        key = _body_key(urdf, name)
        bodies.setdefault(key, _Body(key, []))
    cache: dict[Path, trimesh.Trimesh | None] = {}
    for name in urdf.order:
        body = bodies[_body_key(urdf, name)]
        body.links.append(name)
        for geom in geometry[name]:
            path = (folder / geom.filename).resolve() if geom.filename else None
            mesh = _load_obj(path, cache) if path else None
            if mesh is None:
                continue
            T = T_rest[name] @ geom.T_link_geom @ np.diag([*geom.scale, 1.0])
            stem = Path(geom.filename).stem  # type: ignore[arg-type]
            body.add(mesh, T, _Piece(name, geom.name, stem, _node_of(geom, stem, nodes, stem_to_node), 0, 0))
    return bodies


# ------------------------------------------------------------------------------------------------
# joints, front direction, scale
# ------------------------------------------------------------------------------------------------
@dataclass
class _JointSpec:
    """A movable joint in the URDF base frame at rest (source units) or, later, the object frame."""

    link: str
    urdf_joint: str
    type: str
    axis: np.ndarray  # (3,) unit
    origin: np.ndarray  # (3,) point on the axis
    lower: float | None
    upper: float | None
    parent_body: str  # BASE or a movable link name
    axis_norm: float  # norm of the published axis


def _joint_specs(urdf: _Urdf) -> dict[str, _JointSpec]:
    T_rest = _rest_transforms(urdf)
    out: dict[str, _JointSpec] = {}
    for name in urdf.order:
        j = urdf.joints.get(name)
        if j is None or j.type == "fixed":
            continue
        T_base_joint = T_rest[j.parent] @ j.T_parent_joint
        norm = float(np.linalg.norm(j.axis))
        axis = T_base_joint[:3, :3] @ (j.axis / norm)
        axis = axis / np.linalg.norm(axis)
        out[name] = _JointSpec(name, j.name, j.type, axis, T_base_joint[:3, 3].copy(), j.lower, j.upper, _body_key(urdf, j.parent), norm)
    return out


def _limits_agree(j: _UJoint, mv: _MobilityEntry) -> bool:
    """URDF limits equal mobility_v2.json's (degrees for hinges, modulo 360; sign flipped with the axis)."""
    if j.type == "continuous":
        return mv.no_limit or mv.limit is None
    if mv.limit is None or mv.direction is None:
        return True
    lo, hi = sorted(mv.limit)
    if j.type == "revolute":
        lo, hi = math.radians(lo), math.radians(hi)
    if float(j.axis @ mv.direction) < 0:
        lo, hi = -hi, -lo
    d = np.array([j.lower, j.upper]) - np.array([lo, hi])
    if j.type == "revolute":
        turns = d / (2 * math.pi)
        return bool(np.allclose(turns, np.round(turns), atol=1e-4) and abs(turns[0] - turns[1]) < 1e-4)
    return bool(np.allclose(d, 0.0, atol=1e-6))


def _centroid(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted centroid of a triangle soup; (3,)."""
    tri = vertices[faces]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if area.sum() <= 0:
        return vertices.mean(0)
    return (tri.mean(1) * area[:, None]).sum(0) / area.sum()


def _front_cue(spec: _JointSpec, label: str, centroid: np.ndarray | None) -> tuple[np.ndarray, float] | None:
    """(unit horizontal direction, weight) in which the part opens out of the object, or None."""
    if spec.type == "continuous" or label not in ("door", "flap", "drawer", "lid", "button", "sliding_door", "window"):
        return None
    lo, hi = spec.lower or 0.0, spec.upper or 0.0
    sign = 1.0 if abs(hi) >= abs(lo) else -1.0
    if min(abs(lo), abs(hi)) > 1e-3 * max(abs(lo), abs(hi), 1e-9):
        return None  # rest is not at a limit: the part may be modelled open (fridge 10905, box 100189)
    if spec.type == "prismatic":
        d = sign * spec.axis * (-1.0 if label == "button" else 1.0)
    else:
        if centroid is None:
            return None
        d = sign * np.cross(spec.axis, centroid - spec.origin)
    norm = float(np.linalg.norm(d))
    h = np.array([d[0], d[1], 0.0])
    hn = float(np.linalg.norm(h))
    if norm < 1e-9 or hn < 1e-9:
        return None
    return h / hn, hn / norm


# PartNet-Mobility's canonical front is -x of the URDF base frame (drawers of most cabinets and
# tables slide along -x; the native frame has the front at +z, and the base joint's rpy maps it).
CANONICAL_FRONT_URDF = np.array([-1.0, 0.0, 0.0])
_AXES = {"+x": np.array([1.0, 0, 0]), "-x": np.array([-1.0, 0, 0]), "+y": np.array([0, 1.0, 0]), "-y": np.array([0, -1.0, 0])}


def _front_rotation(cues: list[tuple[np.ndarray, float]]) -> tuple[np.ndarray, str, str, dict]:
    """R (3, 3) about z turning the front to -Y, the front axis name, how it was decided, stats."""
    total = sum(w for _, w in cues)
    resultant = np.sum([d * w for d, w in cues], axis=0) if cues else np.zeros(3)
    agreement = float(np.linalg.norm(resultant) / total) if total > 0 else 0.0
    stats = {"n_cues": len(cues), "weight": round(total, 4), "agreement": round(agreement, 4)}
    if total >= 0.5 and agreement >= 0.6:
        front_from = "motion"
        direction = resultant
    else:
        front_from = "canonical"
        direction = CANONICAL_FRONT_URDF
    name = max(_AXES, key=lambda k: float(_AXES[k] @ direction))
    f = _AXES[name]
    angle = -math.pi / 2 - math.atan2(f[1], f[0])
    R = np.round(rotation_about_axis([0, 0, 1], angle), 12)
    R[np.abs(R) < 1e-9] = 0.0
    return R, name, front_from, stats


# ------------------------------------------------------------------------------------------------
# FIEs
# ------------------------------------------------------------------------------------------------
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
    region, or the parent body of a knob / button part); None or empty: identity rotation.
    outward_hint (3,): a direction out of the object, deciding the sign of z for elements whose
    centroid lies within 20% of their middle extent from the support (flush or sunk in), unless
    ``standing_off`` (a separate knob / button body always sits outside its support).
    The frame is ``funart.geometry.grasp_frame`` of the region with z = the support's normal
    nearest the centroid, pointing towards the element (identity rotation when there is none).
    """
    rf = faces[region]
    z = None
    if support is not None and len(support):
        middle = float(np.median(np.ptp(vertices[rf].reshape(-1, 3), axis=0)))
        z = _support_normal(support, _centroid(vertices, rf), outward_hint, flush_m=1e-9 if standing_off else 0.2 * middle)
    points, weights = triangle_samples(vertices[rf])
    return geometry_grasp_frame(points, z, weights)


# ------------------------------------------------------------------------------------------------
# the importer
# ------------------------------------------------------------------------------------------------
def _category_of(folder: Path, meta: Any, entry: IndexEntry | None) -> tuple[str, str | None]:
    if entry is not None:
        return entry.category, entry.subcategory
    if isinstance(meta, dict) and isinstance(meta.get("model_cat"), str) and meta["model_cat"].strip():
        return meta["model_cat"].strip(), None
    log.warning("%s: no INDEX.tsv row and no meta.json model_cat: category 'other'", folder)
    return "other", None


def _measure(vertices: np.ndarray, dimension: str) -> float:
    ext = vertices.max(0) - vertices.min(0)
    return float({"height": ext[2], "width": ext[0], "max": ext.max()}[dimension])


def load_partnet_mobility(
    folder: str | Path,
    name: str | None = None,
    *,
    category: str | None = None,
    subcategory: str | None = None,
) -> ArticulatedObject:
    """Import one PartNet-Mobility object folder as a metric, Z-up ``ArticulatedObject``.

    folder: the object folder (``mobility.urdf`` ...). name: object name (default ``pm_<id>``).
    category / subcategory: override the category (default: the parent's INDEX.tsv row, else
    meta.json ``model_cat``) and the INDEX.tsv source folder used to pick the ``SIZE_TABLE`` row.
    See the module docstring for frames, scale, labels and FIEs.
    """
    t0 = time.perf_counter()
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder (expected a PartNet-Mobility object folder with {URDF_FILE})")
    urdf = _read_urdf(folder / URDF_FILE)
    mobility = _read_mobility(folder / MOBILITY_FILE)
    nodes = _read_result(folder / RESULT_FILE)
    semantics = _read_semantics(folder / SEMANTICS_FILE)
    meta = _read_json(folder / META_FILE, required=False)
    entry = _index_entry_for(folder)
    cat, subcat = _category_of(folder, meta, entry)
    category = category or cat
    subcategory = subcategory if subcategory is not None else subcat
    oid = folder.name
    name = name or sanitize_name(f"pm_{oid}")

    notes: list[str] = []
    bodies = _assemble_bodies(folder, urdf, nodes, notes)
    specs = _joint_specs(urdf)

    # labels
    labels: dict[str, str] = {}
    source_labels: dict[str, str] = {}
    for link, spec in specs.items():
        src = semantics.get(link, ("", ""))[1]
        m = re.match(r"^link_(\d+)$", link)
        if not src and m and int(m.group(1)) in mobility:
            src = mobility[int(m.group(1))].name
        source_labels[link] = src or "unknown"
        labels[link] = part_label(src) if src else "other"
    for link, spec in specs.items():  # cross-check the URDF against mobility_v2.json
        m = re.match(r"^link_(\d+)$", link)
        mv = mobility.get(int(m.group(1))) if m else None
        j = urdf.joints[link]
        if mv is not None and mv.direction is not None and np.linalg.norm(mv.direction) > 0:
            cos = abs(float(j.axis @ mv.direction) / (np.linalg.norm(j.axis) * np.linalg.norm(mv.direction)))
            if cos < 0.999:
                notes.append(f"joint {j.name}: URDF axis {j.axis.tolist()} is not parallel to {MOBILITY_FILE} direction {mv.direction.tolist()}")
            elif not _limits_agree(j, mv):
                notes.append(f"joint {j.name}: URDF limits [{j.lower}, {j.upper}] differ from {MOBILITY_FILE} limit {mv.limit} (the URDF is used)")

    # front: cues in the URDF base frame
    centroids: dict[str, np.ndarray | None] = {}
    for link in specs:
        v, f = bodies[link].arrays()
        centroids[link] = _centroid(v, f) if len(f) else None
    cues = [c for link, spec in specs.items() if (c := _front_cue(spec, labels[link], centroids[link])) is not None]
    R, front_axis, front_from, front_stats = _front_rotation(cues)

    # scale and translation: p_obj = s * R @ p + t
    base_v, base_f = bodies[BASE].arrays()
    all_v = np.concatenate([b.arrays()[0] for b in bodies.values()])
    if len(all_v) == 0:
        raise InputError(f"{folder / URDF_FILE}: no mesh geometry in any link")
    size = size_for(category, subcategory)
    ref_v = (base_v if len(base_v) and size.measured_on == "base" else all_v) @ R.T
    measured = _measure(ref_v, size.dimension)
    if not measured > 0:
        raise InputError(f"{folder}: the base body has zero {size.dimension}; cannot scale to {size.size_m} m")
    s = size.size_m / measured

    def rotate_scale(points: np.ndarray) -> np.ndarray:
        return points @ R.T * s

    # rotated, scaled joints (the translation t follows once the rest geometry is final)
    for spec in specs.values():
        spec.axis = R @ spec.axis
        spec.origin = rotate_scale(spec.origin[None])[0]
        if spec.type == "prismatic":
            spec.lower, spec.upper = spec.lower * s, spec.upper * s  # type: ignore[operator]

    # object-frame body meshes
    verts: dict[str, np.ndarray] = {}
    faces: dict[str, np.ndarray] = {}
    for key, body in bodies.items():
        v, f = body.arrays()
        verts[key], faces[key] = rotate_scale(v), f

    # rest outside the range: re-pose the part (and its sub-tree) to the nearest limit
    rest_offsets: dict[str, float] = {}
    children: dict[str, list[str]] = {}
    for link, spec in specs.items():
        children.setdefault(spec.parent_body, []).append(link)

    def subtree(link: str) -> list[str]:
        out = [link]
        for c in children.get(link, []):
            out += subtree(c)
        return out

    for link, spec in specs.items():
        if spec.lower is None or spec.lower <= 0.0 <= spec.upper:  # type: ignore[operator]
            continue
        q0 = spec.lower if spec.lower > 0.0 else spec.upper
        M = Joint(spec.type, tuple(spec.axis), tuple(spec.origin), min(q0, 0.0), max(q0, 0.0)).motion(float(q0))  # type: ignore[arg-type]
        for member in subtree(link):
            verts[member] = verts[member] @ M[:3, :3].T + M[:3, 3]
            if member != link:
                sub = specs[member]
                sub.axis = M[:3, :3] @ sub.axis
                sub.origin = M[:3, :3] @ sub.origin + M[:3, 3]
        rest_offsets[link] = float(q0)
        spec.lower, spec.upper = spec.lower - q0, spec.upper - q0  # type: ignore[operator]
        log.info("%s: %s rest q=0 lies outside its range; re-posed to the nearest limit (offset %.4g)", name, link, q0)

    # translation: bottom at z = 0, footprint (xy bounds at rest) centred
    every = np.concatenate([v for v in verts.values() if len(v)])
    lo, hi = every.min(0), every.max(0)
    t = -np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    for key in verts:
        verts[key] = verts[key] + t
    for spec in specs.values():
        spec.origin = spec.origin + t

    # part names and labels (horizontal-hinge cabinet doors are flaps)
    part_names: dict[str, str] = {}
    counters: dict[str, int] = {}
    for link, spec in specs.items():
        label = labels[link]
        if label == "door" and spec.type == "revolute" and abs(spec.axis[2]) < 0.5 and category == "StorageFurniture":
            label = labels[link] = "flap"
        part_names[link] = f"{label}{counters.get(label, 0)}"
        counters[label] = counters.get(label, 0) + 1

    # FIEs
    fies: dict[str, list[FunctionalElement]] = {key: [] for key in bodies}
    obj_centre = (lo + hi) / 2 + t  # bounding-box centre, object frame

    def support_triangles(key: str, exclude: np.ndarray | None) -> np.ndarray:
        """(T, 3, 3) triangles of body ``key`` without the faces ``exclude``."""
        f = faces[key]
        if exclude is not None:
            keep = np.ones(len(f), bool)
            keep[exclude] = False
            f = f[keep]
        return verts[key][f]

    for key, body in bodies.items():
        owner = "base" if key == BASE else part_names[key]
        groups: dict[tuple, tuple[str, list[np.ndarray], dict]] = {}
        whole = key != BASE and labels[key] in _WHOLE_PART_FIE_LABELS
        for piece in body.pieces:
            node = nodes.get(piece.node_id) if piece.node_id is not None else None
            label = fie_label(node.name) if node is not None and node.is_leaf else None
            if label is not None:
                gkey: tuple = ("node", node.id)  # type: ignore[union-attr]
                info = {"source_node": node.id, "source_name": node.name}  # type: ignore[union-attr]
            elif key != BASE and piece.link != key and "handle" in piece.link.lower():
                label, gkey, info = "handle", ("link", piece.link), {"source_link": piece.link}
            else:
                continue
            if whole and label != "handle":
                continue  # the element is the whole part: one FIE below covers it
            g = groups.setdefault(gkey, (label, [], info))
            g[1].append(np.arange(piece.start, piece.stop))
        items = list(groups.values())
        if whole and len(faces[key]):
            items.insert(0, (labels[key], [np.arange(len(faces[key]))], {"whole_part": True}))
        counts: dict[str, int] = {}
        for label, ranges, info in items:
            region = np.unique(np.concatenate(ranges))
            if region.size == 0:
                continue
            centre = _centroid(verts[key], faces[key][region])
            if info.get("whole_part"):  # a knob / button link sits on its parent body
                support = support_triangles(specs[key].parent_body, None)
            else:
                support = support_triangles(key, region)
            T = grasp_frame(verts[key], faces[key], region, support, outward_hint=centre - obj_centre, standing_off=bool(info.get("whole_part")))
            fname = f"{owner}_{label}{counts.get(label, 0)}"
            counts[label] = counts.get(label, 0) + 1
            fies[key].append(FunctionalElement(fname, label, face_indices=region, T_obj_fie=T, extras=info))

    # build the object
    def mesh_of(key: str) -> trimesh.Trimesh | None:
        if len(faces[key]) == 0:
            return None
        return trimesh.Trimesh(verts[key], faces[key], process=False)

    parts: list[Part] = []
    for link, spec in specs.items():
        extras: dict[str, Any] = {
            "source_link": link,
            "source_joint": spec.urdf_joint,
            "source_label": source_labels[link],
            "source_links": bodies[link].links,
        }
        if abs(spec.axis_norm - 1.0) > 1e-6:
            extras["source_axis_norm"] = spec.axis_norm
        if link in rest_offsets:
            q0 = rest_offsets[link]
            extras["rest_offset"] = q0
            extras["source_limits"] = [spec.lower + q0, spec.upper + q0]  # type: ignore[operator]
            extras["source_rest_outside_range"] = True
        lower, upper = (None, None) if spec.type == "continuous" else (spec.lower, spec.upper)
        joint = Joint(
            spec.type,  # type: ignore[arg-type]
            tuple(float(a) for a in spec.axis / np.linalg.norm(spec.axis)),  # type: ignore[arg-type]
            tuple(float(o) for o in spec.origin),  # type: ignore[arg-type]
            lower,
            upper,
            BASE if spec.parent_body == BASE else part_names[spec.parent_body],
        )
        mesh = mesh_of(link)
        if mesh is None:
            notes.append(f"part {part_names[link]} ({link}): no mesh geometry")
        parts.append(Part(part_names[link], labels[link], joint, mesh=mesh, fies=fies[link] if mesh is not None else [], extras=extras))

    root_child = [c for c, j in urdf.joints.items() if j.parent == urdf.root]
    T_rest = _rest_transforms(urdf)
    R_urdf_native = T_rest[root_child[0]][:3, :3] if len(root_child) == 1 else np.eye(3)
    source = {
        "dataset": DATASET,
        "id": oid,
        "category": category,
        "subcategory": subcategory,
        "folder": str(folder.resolve()),
        "scale_m_per_unit": s,
        "urdf_to_obj": {"rotation": R.tolist(), "scale": s, "translation_m": t.tolist()},
        "R_urdf_native": np.round(R_urdf_native, 12).tolist(),
        "front_axis_urdf": front_axis,
        "front_from": front_from,
        "front_cues": front_stats,
        "size_reference": {"dimension": size.dimension, "size_m": size.size_m, "measured_units": measured, "on": size.measured_on},
    }
    if isinstance(meta, dict) and meta.get("model_id"):
        source["model_id"] = str(meta["model_id"])
    for note in notes:
        log.debug("%s: %s", name, note)
    obj = ArticulatedObject(
        name=name,
        category=category_label(category),
        base_mesh=mesh_of(BASE),
        parts=parts,
        base_fies=fies[BASE] if len(faces[BASE]) else [],
        source=source,
        extras={"geometry_notes": notes} if notes else {},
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
            raise InputError(f"{root / INDEX_FILE}: no rows for ids {missing} (available: {sorted(known)[:20]}...)")
        entries = [e for e in entries if e.id in set(wanted)]
    for entry in entries:
        folder = root / entry.id
        if not folder.is_dir() and entry.source_folder:
            folder = root / entry.source_folder
        if not folder.is_dir():
            raise InputError(f"{root / INDEX_FILE}: object {entry.id}: folder {root / entry.id} does not exist")
        yield load_partnet_mobility(folder, category=entry.category, subcategory=entry.subcategory)


__all__ = [
    "CategorySize",
    "DEFAULT_SIZE",
    "IndexEntry",
    "SIZE_TABLE",
    "category_label",
    "fie_label",
    "grasp_frame",
    "iter_partnet_mobility",
    "load_partnet_mobility",
    "part_label",
    "read_index",
    "size_for",
]
