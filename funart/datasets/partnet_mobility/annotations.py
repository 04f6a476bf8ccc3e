"""The annotation files next to ``mobility.urdf``: result.json, semantics.txt, mobility_v2.json,
meta.json and a root's INDEX.tsv.

Only the URDF is required. Copies of PartNet-Mobility redistributed by robot-learning projects
often carry the URDF and meshes alone; a missing annotation file reads as empty and the caller
records it in the import report (``read_annotations``). A file that exists but is malformed
raises ``InputError`` naming the file and the field.
"""

from __future__ import annotations

import csv
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from funart import fsio
from funart.errors import InputError

log = logging.getLogger(__name__)

MOBILITY_FILE = "mobility_v2.json"
RESULT_FILE = "result.json"
SEMANTICS_FILE = "semantics.txt"
META_FILE = "meta.json"
OBJECT_META_FILE = "object_meta_info.json"
INDEX_FILE = "INDEX.tsv"
ANNOTATION_FILES = (RESULT_FILE, SEMANTICS_FILE, MOBILITY_FILE, META_FILE)


def read_json(path: Path, required: bool = True) -> Any:
    """An annotation file of an object folder (None when it is optional and absent)."""
    if not required and not path.is_file():
        return None
    return fsio.read_json(path, f"a PartNet-Mobility object folder needs {path.name}")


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


def index_entry_for(folder: Path) -> IndexEntry | None:
    """The parent root's INDEX.tsv row for ``folder`` (matched by folder name), if any."""
    if not (folder.parent / INDEX_FILE).is_file():
        return None
    try:
        entries = read_index(folder.parent)
    except InputError as exc:
        log.warning("ignoring unreadable %s: %s", folder.parent / INDEX_FILE, exc)
        return None
    return next((e for e in entries if e.id == folder.name), None)


def object_folder(root: Path, entry: IndexEntry) -> Path:
    """``root/<id>``, else ``root/<source_folder>``."""
    folder = root / entry.id
    if not folder.is_dir() and entry.source_folder:
        folder = root / entry.source_folder
    return folder


# ------------------------------------------------------------------------------------------------
# semantics.txt
# ------------------------------------------------------------------------------------------------
def read_semantics(path: Path) -> dict[str, tuple[str, str]]:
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


# ------------------------------------------------------------------------------------------------
# result.json
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Node:
    """One node of result.json's part hierarchy."""

    id: int
    name: str
    objs: tuple[str, ...]
    is_leaf: bool
    parent: int | None


@dataclass(frozen=True)
class PartTree:
    """result.json flattened: node id -> node; empty when the file is absent."""

    nodes: dict[int, Node] = field(default_factory=dict)

    def get(self, node_id: int | None) -> Node | None:
        return None if node_id is None else self.nodes.get(node_id)

    def lineage(self, node_id: int) -> list[Node]:
        """The node and its ancestors, nearest first."""
        out, nid = [], node_id
        while nid is not None and nid in self.nodes:
            out.append(self.nodes[nid])
            nid = self.nodes[nid].parent
        return out

    def stem_index(self) -> dict[str, int]:
        """OBJ stem -> the deepest node listing it in ``objs``."""
        depth = {nid: len(self.lineage(nid)) for nid in self.nodes}
        out: dict[str, int] = {}
        for n in sorted(self.nodes.values(), key=lambda n: depth[n.id]):
            for o in n.objs:
                out[o] = n.id
        return out


def read_result(path: Path) -> PartTree:
    """result.json's hierarchy (empty when the file is absent)."""
    data = read_json(path, required=False)
    if data is None:
        return PartTree()
    if not isinstance(data, list):
        raise InputError(f"{path}: expected a JSON list of part trees, got {type(data).__name__}")
    nodes: dict[int, Node] = {}

    def walk(node: Any, where: str, parent: int | None) -> None:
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
        nodes[nid] = Node(nid, name, tuple(objs), not children, parent)
        for k, child in enumerate(children):
            walk(child, f"{where}.children[{k}]", nid)

    for k, tree in enumerate(data):
        walk(tree, f"[{k}]", None)
    return PartTree(nodes)


# ------------------------------------------------------------------------------------------------
# mobility_v2.json
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MobilityEntry:
    id: int
    name: str
    joint: str
    direction: np.ndarray | None  # (3,) PartNet native frame
    origin: np.ndarray | None
    limit: tuple[float, float] | None  # (a, b) as published (degrees for hinges), None if absent
    no_limit: bool


def read_mobility(path: Path) -> dict[int, MobilityEntry]:
    """mobility_v2.json by part id (empty when the file is absent)."""
    data = read_json(path, required=False)
    if data is None:
        return {}
    if not isinstance(data, list):
        raise InputError(f"{path}: expected a JSON list of parts, got {type(data).__name__}")
    out: dict[int, MobilityEntry] = {}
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
        out[eid] = MobilityEntry(eid, str(entry.get("name", "")), str(entry.get("joint", "")), direction, origin, limit, no_limit)
    return out


# ------------------------------------------------------------------------------------------------
# everything next to the URDF
# ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Annotations:
    """The annotation files of one object folder; ``missing`` lists the absent ones."""

    tree: PartTree
    semantics: dict[str, tuple[str, str]]
    mobility: dict[int, MobilityEntry]
    meta: dict | None
    object_meta: dict | None
    missing: tuple[str, ...]


def read_annotations(folder: Path) -> Annotations:
    """Every annotation file of ``folder`` (absent ones read as empty, named in ``missing``)."""
    missing = tuple(name for name in ANNOTATION_FILES if not (folder / name).is_file())
    meta = read_json(folder / META_FILE, required=False)
    object_meta = read_json(folder / OBJECT_META_FILE, required=False)
    return Annotations(
        tree=read_result(folder / RESULT_FILE),
        semantics=read_semantics(folder / SEMANTICS_FILE),
        mobility=read_mobility(folder / MOBILITY_FILE),
        meta=meta if isinstance(meta, dict) else None,
        object_meta=object_meta if isinstance(object_meta, dict) else None,
        missing=missing,
    )


__all__ = [
    "ANNOTATION_FILES",
    "INDEX_FILE",
    "META_FILE",
    "MOBILITY_FILE",
    "OBJECT_META_FILE",
    "RESULT_FILE",
    "SEMANTICS_FILE",
    "Annotations",
    "IndexEntry",
    "MobilityEntry",
    "Node",
    "PartTree",
    "index_entry_for",
    "object_folder",
    "read_annotations",
    "read_index",
    "read_json",
    "read_mobility",
    "read_result",
    "read_semantics",
]
