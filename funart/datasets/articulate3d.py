"""Reader for Articulate3D annotations on ScanNet++ scans, into evaluation points and a scene graph.

The benchmark data are gated (they need the ScanNet++ meshes), so this reader follows the layout
the official USDNet preprocessing reads, and is tested on small files written in that layout::

    <scan>/ <scan>.usda                    part hierarchy: UsdGeom.Mesh prims whose names end in
                                           "_<id>" (the part id), nested by path; bool attributes
                                           ``movable`` / ``interactable`` on the meshes
            <scan>_artic.json              {"data": {"articulations": [{"pid", "type":
            (or *_articulation.json)        "rotation"|"translation", "axis", "origin", ...}]}}
            <scan>_parts.json (optional)   {"data": {"parts": [{"pid", "label"}]}}: part labels only
            mesh_aligned_0.05.ply          the ScanNet++ scan mesh; its vertices are the points
                                           (or scans/mesh_aligned_0.05.ply, the ScanNet++ layout)

The exact schema of ``_parts.json`` is not public here: only ``pid`` and ``label`` are read, and
only for part names; segmentation comes from the USD hierarchy, as in the official preprocessing.

Rules of the benchmark kept here: evaluation points are the scan's vertices voxel-downsampled at
2 cm; a part's points are found by downsampling its USD mesh points at 1 cm and taking the nearest
scan point within 2 cm; a movable part counts only when an interactable lies below it in the
hierarchy (the interactable and the prims on the path up to the movable part are its points);
curtains and blinds are excluded; every other point is void.
"""

from __future__ import annotations

import re
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from funart.errors import InputError, listed
from funart.eval.data import KIND_TO_CLASS, EvalScene, GTInstance
from funart.fsio import read_json

TYPE_TO_CLASS = {"rotation": 1, "translation": 2}
EXCLUDED_WORDS = ("curtain", "blind")


@dataclass
class Articulate3DPart:
    pid: int
    cls: int  # 1 rotation, 2 translation
    axis: np.ndarray
    origin: np.ndarray
    point_indices: np.ndarray  # into Articulate3DScene.points
    interact_indices: np.ndarray
    label: str = "other"
    usd_path: str = ""


@dataclass
class Articulate3DScene:
    scan_id: str
    points: np.ndarray  # (P, 3) float64, scan frame, m
    parts: list[Articulate3DPart] = field(default_factory=list)

    def gt_labels(self) -> np.ndarray:
        """(P,) benchmark labels: sem * 1000 + pid + 1 on movable points, 0 on void."""
        labels = np.zeros(len(self.points), dtype=np.int64)
        for part in self.parts:
            labels[part.point_indices] = part.cls * 1000 + part.pid + 1
        return labels

    def gt_interact(self) -> np.ndarray:
        """(P,) the movable part's label on its interactable points, 0 elsewhere."""
        out = np.zeros(len(self.points), dtype=np.int64)
        for part in self.parts:
            out[part.interact_indices] = part.cls * 1000 + part.pid + 1
        return out

    def gt_instances(self) -> dict[int, GTInstance]:
        return {p.cls * 1000 + p.pid + 1: GTInstance(p.cls, p.origin, p.axis) for p in self.parts}

    def eval_scene(self, pred_masks, pred_scores, pred_classes, pred_origins, pred_axes, pred_interact_masks=None) -> EvalScene:
        """Combine this ground truth with predictions on the same points into an EvalScene."""
        return EvalScene(
            name=self.scan_id,
            gt_labels=self.gt_labels(),
            gt_instances=self.gt_instances(),
            pred_masks=pred_masks,
            pred_scores=pred_scores,
            pred_classes=pred_classes,
            pred_origins=pred_origins,
            pred_axes=pred_axes,
            gt_interact=self.gt_interact(),
            pred_interact_masks=pred_interact_masks,
            category="articulate3d",
        )


def _find_one(folder: Path, patterns: list[str], what: str, required: bool = True) -> Path | None:
    for pattern in patterns:
        hits = sorted(folder.glob(pattern))
        if len(hits) == 1:
            return hits[0]
        if len(hits) > 1:
            raise InputError(f"{folder}: several {what} files match {pattern!r}: {listed([h.name for h in hits])}")
    if required:
        raise InputError(f"{folder}: no {what} file found (looked for {patterns})")
    return None


def _read_articulations(path: Path) -> dict[int, dict]:
    data = read_json(path, "the scan's articulation annotations")
    try:
        items = data["data"]["articulations"]
    except (KeyError, TypeError):
        raise InputError(f"{path}: expected {{'data': {{'articulations': [...]}}}}") from None
    out: dict[int, dict] = {}
    for i, item in enumerate(items):
        where = f"{path}: data.articulations[{i}]"
        if not isinstance(item, dict) or not {"pid", "type", "axis", "origin"} <= set(item):
            raise InputError(f"{where}: expected fields pid, type, axis, origin")
        if item["type"] not in TYPE_TO_CLASS:
            raise InputError(f"{where}.type: {item['type']!r}, expected one of {listed(sorted(TYPE_TO_CLASS))}")
        axis = np.asarray(item["axis"], dtype=np.float64).reshape(-1)
        origin = np.asarray(item["origin"], dtype=np.float64).reshape(-1)
        if axis.shape != (3,) or origin.shape != (3,) or not (np.all(np.isfinite(axis)) and np.all(np.isfinite(origin))):
            raise InputError(f"{where}: axis and origin must be finite 3-vectors, got {item['axis']!r}, {item['origin']!r}")
        if np.linalg.norm(axis) < 1e-9:
            raise InputError(f"{where}.axis: zero-length axis")
        out[int(item["pid"])] = {"cls": TYPE_TO_CLASS[item["type"]], "axis": axis / np.linalg.norm(axis), "origin": origin}
    return out


def _read_usd_parts(path: Path) -> tuple[dict[int, str], dict[int, np.ndarray], dict[int, int], set[int], set[int]]:
    """Mesh prims of the USD: id -> path, id -> points, child id -> parent id, movable, interactable."""
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    if stage is None:
        raise InputError(f"{path}: cannot open USD stage")
    paths: dict[int, str] = {}
    points: dict[int, np.ndarray] = {}
    parent: dict[int, int] = {}
    movable: set[int] = set()
    interactable: set[int] = set()
    for prim in stage.Traverse():
        if not prim.IsA(UsdGeom.Mesh):
            continue
        prim_path = str(prim.GetPath())
        match = re.search(r"_(\d+)$", prim.GetName())
        if match is None:
            raise InputError(f"{path}: mesh prim {prim_path} does not end in _<id>")
        pid = int(match.group(1))
        paths[pid] = prim_path
        pts = UsdGeom.Mesh(prim).GetPointsAttr().Get()
        points[pid] = np.asarray(pts if pts is not None else [], dtype=np.float64).reshape(-1, 3)
        ids = [int(m) for name in prim_path.split("/") for m in re.findall(r"_(\d+)$", name)]
        for a, b in zip(ids, ids[1:]):
            parent[b] = a
        for attr, bucket in (("movable", movable), ("interactable", interactable)):
            if prim.HasAttribute(attr) and bool(prim.GetAttribute(attr).Get()):
                bucket.add(pid)
    return paths, points, parent, movable, interactable


def _subset_indices(tree, part_points: np.ndarray, voxel_m: float = 0.01, tol_m: float = 0.02) -> np.ndarray:
    import open3d as o3d

    if len(part_points) == 0:
        return np.zeros(0, dtype=np.int64)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(part_points))
    down = np.asarray(pcd.voxel_down_sample(voxel_m).points)
    dist, idx = tree.query(down)
    return np.unique(idx[dist < tol_m]).astype(np.int64)


def read_articulate3d_scene(folder: str | Path, voxel_size_m: float = 0.02) -> Articulate3DScene:
    """Read one Articulate3D scan folder into evaluation points and movable parts."""
    import open3d as o3d
    from scipy.spatial import cKDTree

    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder")
    usd = _find_one(folder, ["*.usda", "*.usd", "*.usdc"], "USD")
    artic = _find_one(folder, ["*_artic.json", "*_articulation.json"], "articulation JSON")
    parts_json = _find_one(folder, ["*_parts.json"], "parts JSON", required=False)
    # the annotation folder itself, or a ScanNet++ scene folder (<scene>/scans/mesh_aligned_0.05.ply)
    candidates = [folder / "mesh_aligned_0.05.ply", folder / "scans" / "mesh_aligned_0.05.ply"]
    mesh_path = next((c for c in candidates if c.is_file()), None)
    if mesh_path is None:
        raise InputError(f"{folder}: scan mesh not found (looked for {listed([str(c) for c in candidates])})")
    pcd = o3d.io.read_point_cloud(str(mesh_path))
    if len(pcd.points) == 0:
        raise InputError(f"{mesh_path}: no vertices")
    points = np.asarray(pcd.voxel_down_sample(voxel_size_m).points, dtype=np.float64)
    tree = cKDTree(points)

    params = _read_articulations(artic)
    paths, mesh_points, parent, movable, interactable = _read_usd_parts(usd)
    labels: dict[int, str] = {}
    if parts_json is not None:
        for item in read_json(parts_json, "the scan's part labels").get("data", {}).get("parts", []):
            if isinstance(item, dict) and "pid" in item and isinstance(item.get("label"), str):
                labels[int(item["pid"])] = item["label"]

    # every interactable traces up the hierarchy to its movable ancestor
    trace_points: dict[int, set[int]] = defaultdict(set)
    interact_points: dict[int, set[int]] = defaultdict(set)
    for inter in sorted(interactable):
        if any(w in paths[inter].lower() for w in EXCLUDED_WORDS):
            continue
        trace, node = [inter], parent.get(inter)
        mov = None
        while node is not None:
            trace.append(node)
            if node in movable:
                mov = node
                break
            node = parent.get(node)
        if mov is None or mov not in params:
            continue
        inter_idx = _subset_indices(tree, mesh_points[inter])
        interact_points[mov].update(inter_idx.tolist())
        for pid in trace:
            trace_points[mov].update(_subset_indices(tree, mesh_points[pid]).tolist())
    parts = []
    for mov in sorted(trace_points):
        p = params[mov]
        parts.append(
            Articulate3DPart(
                pid=mov,
                cls=p["cls"],
                axis=p["axis"],
                origin=p["origin"],
                point_indices=np.array(sorted(trace_points[mov]), dtype=np.int64),
                interact_indices=np.array(sorted(interact_points[mov]), dtype=np.int64),
                label=labels.get(mov, "other"),
                usd_path=paths[mov],
            )
        )
    return Articulate3DScene(scan_id=folder.name, points=points, parts=parts)


def iter_articulate3d(root: str | Path, split_file: str | Path | None = None):
    """Scenes of an Articulate3D root (``scans/<id>/``), optionally restricted to a split list."""
    root = Path(root)
    scans = root / "scans" if (root / "scans").is_dir() else root
    if split_file is not None:
        ids = [line.strip() for line in Path(split_file).read_text().splitlines() if line.strip()]
    else:
        ids = sorted(p.name for p in scans.iterdir() if p.is_dir())
    for scan_id in ids:
        yield read_articulate3d_scene(scans / scan_id)


__all__ = ["Articulate3DPart", "Articulate3DScene", "iter_articulate3d", "read_articulate3d_scene", "KIND_TO_CLASS"]
