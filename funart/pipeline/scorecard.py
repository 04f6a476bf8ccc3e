"""The scorecard of a run against a known ground truth (``funart demo`` knows its scene): how
many ground-truth movable parts were found, how many with the right axis, how many verified.

Each predicted object is paired with the ground-truth object it was reconstructed from (its
``gt_name``, from the capture's instance masks). Within a pair, ground-truth and predicted
movable parts of the same motion kind are matched greedily by axis angle and, for hinges, by
the distance between the hinge lines (both in units of their tolerances; sign-free: the
simulation check resolves the direction), so the left door is not matched to the right one;
a match is *found*. Its axis is *right* when the
angle is at most ``AXIS_TOL_DEG`` and, for a hinge, the hinge lines pass within ``HINGE_TOL_M``
of each other near the part (the Articulate3D protocol's thresholds). It is *verified* when the
predicted joint's sweep raised no flag (``report.joint_verdict``). Predicted movable parts left
unmatched are *spurious* (a light switch predicted as two doors).
"""

from __future__ import annotations

import numpy as np

from funart.scene import SceneGraph

AXIS_TOL_DEG = 15.0
HINGE_TOL_M = 0.10


def _world_axis(obj, part) -> tuple[np.ndarray, np.ndarray]:
    T = np.asarray(obj.T_world_obj, dtype=np.float64)
    return T[:3, :3] @ np.asarray(part.joint.axis, dtype=np.float64), T[:3, :3] @ np.asarray(part.joint.origin, dtype=np.float64) + T[:3, 3]


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(abs(float(a @ b)), 0.0, 1.0))))


def _line_distance(p0: np.ndarray, d0: np.ndarray, p1: np.ndarray, d1: np.ndarray) -> float:
    """Distance of hinge line 1 from the point of line 0 nearest it (lines nearly parallel: the
    distance between them)."""
    w = p1 - p0
    n = np.cross(d0, d1)
    if np.linalg.norm(n) < 1e-6:
        return float(np.linalg.norm(w - (w @ d0) * d0))
    return float(abs(w @ n) / np.linalg.norm(n))


def scorecard(ground_truth: SceneGraph, predicted: SceneGraph) -> dict:
    """{gt_parts, found, axis_right, verified, per_object: [...]}: counts over the ground truth's
    movable parts (module docstring)."""
    from funart.pipeline.report import joint_verdict

    by_gt = {}
    for obj in predicted.objects:
        by_gt.setdefault(obj.extras.get("gt_name"), []).append(obj)
    rows, totals = [], {"gt_parts": 0, "found": 0, "axis_right": 0, "verified": 0, "spurious": 0}
    for gt in ground_truth.objects:
        gt_parts = gt.movable_parts
        found = right = verified = 0
        candidates = [(o, p) for o in by_gt.get(gt.name, []) for p in o.movable_parts]
        for gp in gt_parts:
            ga, go = _world_axis(gt, gp)
            best = None
            for k, (o, p) in enumerate(candidates):
                if p.kind != gp.kind:
                    continue
                pa, po = _world_axis(o, p)
                angle = _angle_deg(ga, pa)
                distance = _line_distance(go, ga, po, pa) if gp.kind == "rotational" else 0.0
                cost = angle / AXIS_TOL_DEG + distance / HINGE_TOL_M
                if best is None or cost < best[0]:
                    best = (cost, angle, distance, k)
            if best is None:
                continue
            _, angle, distance, k = best
            o, p = candidates.pop(k)
            found += 1
            ok = angle <= AXIS_TOL_DEG and distance <= HINGE_TOL_M
            right += ok
            sim = p.extras.get("sim_check")
            verified += joint_verdict({"simulation": {} if sim is None else {"flags": sim.get("flags") or [], "confidence": sim.get("confidence")}}) == "verified"
        rows.append({"object": gt.name, "category": gt.category, "gt_parts": len(gt_parts), "found": found, "axis_right": int(right),
                     "verified": verified, "spurious": len(candidates), "predicted_as": [o.name for o in by_gt.get(gt.name, [])]})
        for key, n in (("gt_parts", len(gt_parts)), ("found", found), ("axis_right", int(right)), ("verified", verified), ("spurious", len(candidates))):
            totals[key] += n
    gt_names = {o.name for o in ground_truth.objects}
    totals["spurious"] += sum(len(o.movable_parts) for o in predicted.objects if o.extras.get("gt_name") not in gt_names)
    return {**totals, "axis_tol_deg": AXIS_TOL_DEG, "hinge_tol_m": HINGE_TOL_M, "per_object": rows}


def scorecard_line(card: dict) -> str:
    n = card["gt_parts"]
    return (f"against the ground truth: {card['found']} of {n} movable parts found, {card['axis_right']} with the right axis, "
            f"{card['verified']} verified; {card['spurious']} spurious predicted parts")
