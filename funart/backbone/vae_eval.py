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


@torch.no_grad()
def evaluate_reconstruction(backbone, ovoxels: Sequence[Any], predicted_structure: bool = True) -> dict[str, Any]:
    """Reconstruction quality of a backbone on O-Voxels, against trivial baselines.

    Through the encoder's structure (what FunArt uses): flag precision / recall / F1 /
    accuracy, dual-vertex error (voxel units: mean |dv| per axis, mean Euclidean), and the
    accuracy / F1 of every subdivision decision. Baselines: flags all False (the majority
    value) and all True; vertices at the voxel centre and at the mean training-free offset 0.5.
    ``predicted_structure``: also decode from Z alone (structure from ``to_subdiv``) and report
    voxel precision / recall / IoU against the input voxels.
    """
    enc_m, dec_m = backbone.encoder.eval(), backbone.decoder.eval()
    dev = backbone.device
    tp = fp = fn = tn = 0.0
    v_abs = v_euc = v_centre_abs = v_centre_euc = 0.0
    n_vox = 0
    sub_tp = sub_fp = sub_fn = sub_correct = sub_total = 0.0
    s_tp = s_fp = s_fn = 0.0
    s_overflow = 0
    flag_pos = 0.0
    for ov in ovoxels:
        x = model_input([ov], dev)
        enc = enc_m(x)
        dec = dec_m(enc.z)
        vgt = torch.from_numpy(np.array(ov.vertices, np.float32)).to(dev)
        fgt = torch.from_numpy(np.array(ov.flags, bool)).to(dev)
        pred = dec.flag_logits > 0
        tp += float((pred & fgt).sum()); fp += float((pred & ~fgt).sum())
        fn += float((~pred & fgt).sum()); tn += float((~pred & ~fgt).sum())
        flag_pos += float(fgt.sum())
        err = (dec.vertices.clamp(0, 1) - vgt)
        v_abs += float(err.abs().sum()); v_euc += float(err.norm(dim=1).sum())
        c = 0.5 - vgt
        v_centre_abs += float(c.abs().sum()); v_centre_euc += float(c.norm(dim=1).sum())
        n_vox += len(vgt)
        for lg, t in zip(dec.subdiv_logits, dec.subdiv_target):
            if t is None:
                continue
            p = lg > 0
            sub_tp += float((p & t).sum()); sub_fp += float((p & ~t).sum()); sub_fn += float((~p & t).sum())
            sub_correct += float((p == t).sum()); sub_total += t.numel()
        if predicted_structure:
            z = enc.z
            fresh = SparseVoxelTensor(z.coords, z.feats, z.spatial_shape, z.batch_size, z.stride)
            try:
                d2 = dec_m(fresh, reuse_structure=False, max_voxels=max(50 * x.num_voxels, 10_000))
            except ModelError:  # the predicted structure exploded: count every voxel as missed
                s_overflow += 1
                s_fn += x.num_voxels
                continue
            gt_keys = set(map(tuple, x.coords.cpu().tolist()))
            pr_keys = set(map(tuple, d2.voxels.coords.cpu().tolist()))
            inter = len(gt_keys & pr_keys)
            s_tp += inter; s_fp += len(pr_keys) - inter; s_fn += len(gt_keys) - inter
    total = tp + fp + fn + tn
    pos_rate = flag_pos / total if total else 0.0
    out: dict[str, Any] = {
        "objects": len(ovoxels),
        "voxels": n_vox,
        "flags": dict(_f1(tp, fp, fn), accuracy=(tp + tn) / total if total else 0.0, positive_rate=pos_rate),
        "flags_baseline_all_false": {"precision": 0.0, "recall": 0.0, "f1": 0.0, "accuracy": 1 - pos_rate},
        "flags_baseline_all_true": dict(_f1(flag_pos, total - flag_pos, 0.0), accuracy=pos_rate),
        "vertex_abs_per_axis_voxels": v_abs / (3 * n_vox) if n_vox else 0.0,
        "vertex_euclid_voxels": v_euc / n_vox if n_vox else 0.0,
        "vertex_baseline_centre_abs_per_axis_voxels": v_centre_abs / (3 * n_vox) if n_vox else 0.0,
        "vertex_baseline_centre_euclid_voxels": v_centre_euc / n_vox if n_vox else 0.0,
        "subdivision": dict(_f1(sub_tp, sub_fp, sub_fn), accuracy=sub_correct / sub_total if sub_total else 0.0),
    }
    if predicted_structure:
        out["predicted_structure"] = dict(
            _f1(s_tp, s_fp, s_fn), iou=s_tp / (s_tp + s_fp + s_fn) if s_tp + s_fp + s_fn else 0.0, overflowed=s_overflow
        )
    return out


def evaluate_folder(backbone, data_dir, resolution: int, split: str = "eval", predicted_structure: bool = True) -> dict[str, Any]:
    """:func:`evaluate_reconstruction` of every group of a data folder's ``split`` at ``resolution``
    (``{"all": ..., <group>: ...}``)."""
    from funart.backbone.vae_data import item_path, load_ovoxel, split_items

    items = split_items(data_dir, split)
    ovs = {it["name"]: load_ovoxel(item_path(data_dir, it, resolution)) for it in items}
    out: dict[str, Any] = {"all": evaluate_reconstruction(backbone, list(ovs.values()), predicted_structure)}
    for g in sorted({it["group"] for it in items}):
        out[g] = evaluate_reconstruction(backbone, [ovs[it["name"]] for it in items if it["group"] == g], predicted_structure)
    return out
