"""Reconstruction quality of an SC-VAE on held-out O-Voxels, against trivial baselines.

Through the encoder's own structure (how FunArt uses the model: F0 rows = input voxels): edge
flag precision / recall / F1 / accuracy against "all False" (the majority value) and "all True";
dual-vertex error in voxel units against the voxel centre (the O-Voxel converters put most
vertices of flat faces exactly there); the accuracy of every subdivision decision; and, decoding
from Z alone, the voxel IoU of the predicted structure.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch

from funart.backbone.sparse import SparseVoxelTensor
from funart.backbone.train_vae import model_input
from funart.errors import ModelError


def _f1(tp: float, fp: float, fn: float) -> dict[str, float]:
    p = tp / (tp + fp) if tp + fp else 0.0
    r = tp / (tp + fn) if tp + fn else 0.0
    return {"precision": p, "recall": r, "f1": 2 * p * r / (p + r) if p + r else 0.0}


SUM_KEYS = ("tp", "fp", "fn", "tn", "flag_pos", "v_abs", "v_euc", "c_abs", "c_euc", "voxels",
            "sub_tp", "sub_fp", "sub_fn", "sub_correct", "sub_total", "s_tp", "s_fp", "s_fn", "s_overflow")


@torch.no_grad()
def object_sums(backbone, ov, predicted_structure: bool = True) -> dict[str, float]:
    """The counts and error sums of one O-Voxel (:data:`SUM_KEYS`), summed over objects by
    :func:`summarise`. ``predicted_structure``: also decode from Z alone."""
    enc_m, dec_m = backbone.encoder.eval(), backbone.decoder.eval()
    dev = backbone.device
    s = dict.fromkeys(SUM_KEYS, 0.0)
    x = model_input([ov], dev)
    enc = enc_m(x)
    dec = dec_m(enc.z)
    vgt = torch.from_numpy(np.array(ov.vertices, np.float32)).to(dev)
    fgt = torch.from_numpy(np.array(ov.flags, bool)).to(dev)
    pred = dec.flag_logits > 0
    s["tp"], s["fp"] = float((pred & fgt).sum()), float((pred & ~fgt).sum())
    s["fn"], s["tn"] = float((~pred & fgt).sum()), float((~pred & ~fgt).sum())
    s["flag_pos"] = float(fgt.sum())
    err = dec.vertices.clamp(0, 1) - vgt
    s["v_abs"], s["v_euc"] = float(err.abs().sum()), float(err.norm(dim=1).sum())
    c = 0.5 - vgt
    s["c_abs"], s["c_euc"] = float(c.abs().sum()), float(c.norm(dim=1).sum())
    s["voxels"] = float(len(vgt))
    for lg, t in zip(dec.subdiv_logits, dec.subdiv_target):
        if t is None:
            continue
        p = lg > 0
        s["sub_tp"] += float((p & t).sum()); s["sub_fp"] += float((p & ~t).sum()); s["sub_fn"] += float((~p & t).sum())
        s["sub_correct"] += float((p == t).sum()); s["sub_total"] += t.numel()
    if predicted_structure:
        z = enc.z
        fresh = SparseVoxelTensor(z.coords, z.feats, z.spatial_shape, z.batch_size, z.stride)
        try:
            d2 = dec_m(fresh, reuse_structure=False, max_voxels=max(50 * x.num_voxels, 10_000))
        except ModelError:  # the predicted structure exploded: count every voxel as missed
            s["s_overflow"], s["s_fn"] = 1.0, float(x.num_voxels)
            return s
        gt_keys = set(map(tuple, x.coords.cpu().tolist()))
        pr_keys = set(map(tuple, d2.voxels.coords.cpu().tolist()))
        inter = len(gt_keys & pr_keys)
        s["s_tp"], s["s_fp"], s["s_fn"] = float(inter), float(len(pr_keys) - inter), float(len(gt_keys) - inter)
    return s


def summarise(sums: Sequence[dict[str, float]], predicted_structure: bool = True) -> dict[str, Any]:
    """Pooled metrics of several objects' :func:`object_sums`."""
    t = {k: sum(s[k] for s in sums) for k in SUM_KEYS}
    total = t["tp"] + t["fp"] + t["fn"] + t["tn"]
    pos_rate = t["flag_pos"] / total if total else 0.0
    n = t["voxels"]
    out: dict[str, Any] = {
        "objects": len(sums),
        "voxels": int(n),
        "flags": dict(_f1(t["tp"], t["fp"], t["fn"]), accuracy=(t["tp"] + t["tn"]) / total if total else 0.0, positive_rate=pos_rate),
        "flags_baseline_all_false": {"precision": 0.0, "recall": 0.0, "f1": 0.0, "accuracy": 1 - pos_rate},
        "flags_baseline_all_true": dict(_f1(t["flag_pos"], total - t["flag_pos"], 0.0), accuracy=pos_rate),
        "vertex_abs_per_axis_voxels": t["v_abs"] / (3 * n) if n else 0.0,
        "vertex_euclid_voxels": t["v_euc"] / n if n else 0.0,
        "vertex_baseline_centre_abs_per_axis_voxels": t["c_abs"] / (3 * n) if n else 0.0,
        "vertex_baseline_centre_euclid_voxels": t["c_euc"] / n if n else 0.0,
        "subdivision": dict(_f1(t["sub_tp"], t["sub_fp"], t["sub_fn"]),
                            accuracy=t["sub_correct"] / t["sub_total"] if t["sub_total"] else 0.0),
    }
    if predicted_structure:
        u = t["s_tp"] + t["s_fp"] + t["s_fn"]
        out["predicted_structure"] = dict(_f1(t["s_tp"], t["s_fp"], t["s_fn"]), iou=t["s_tp"] / u if u else 0.0,
                                          overflowed=int(t["s_overflow"]))
    return out


def evaluate_reconstruction(backbone, ovoxels: Sequence[Any], predicted_structure: bool = True) -> dict[str, Any]:
    """Reconstruction quality of a backbone on O-Voxels, against trivial baselines (pooled over voxels).

    Through the encoder's structure (what FunArt uses): flag precision / recall / F1 /
    accuracy, dual-vertex error (voxel units: mean |dv| per axis, mean Euclidean), and the
    accuracy / F1 of every subdivision decision. Baselines: flags all False (the majority
    value) and all True; vertices at the voxel centre.
    ``predicted_structure``: also decode from Z alone (structure from ``to_subdiv``) and report
    voxel precision / recall / IoU against the input voxels.
    """
    return summarise([object_sums(backbone, ov, predicted_structure) for ov in ovoxels], predicted_structure)


def evaluate_folder(backbone, data_dir, resolution: int, split: str = "eval", predicted_structure: bool = True) -> dict[str, Any]:
    """Reconstruction metrics of a data folder's ``split`` at ``resolution``, pooled over every
    item (``"all"``) and per group; each object runs once."""
    from funart.backbone.vae_data import item_path, load_ovoxel, split_items

    items = split_items(data_dir, split)
    sums = {it["name"]: object_sums(backbone, load_ovoxel(item_path(data_dir, it, resolution)), predicted_structure) for it in items}
    out: dict[str, Any] = {"all": summarise(list(sums.values()), predicted_structure)}
    for g in sorted({it["group"] for it in items}):
        out[g] = summarise([sums[it["name"]] for it in items if it["group"] == g], predicted_structure)
    return out
