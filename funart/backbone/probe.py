"""What a frozen backbone knows about parts: linear probes and FIE token coverage on pm-val.

Linear probe: a per-voxel logistic regression from frozen features to "this voxel lies on a
movable part" and "this voxel lies on a functional element (FIE)", trained on the voxels of the
PartNet-Mobility *training* objects of an SC-VAE data folder (closed GT objects and their virtual
scans) and scored on the pm-val objects (GT objects and scans), which no network here trains on.
Feature sources: ``raw`` = the O-Voxel input itself ([v - 0.5, flags - 0.5, canonical position],
9 numbers: the floor a backbone must beat), or a backbone's F0. Labels come from the GT object
(:func:`funart.ovoxel.transfer_labels`, gate ``max(3 cm, 2 voxels)``); voxels beyond the gate are
left out. Scores: average precision (AP), ROC AUC and balanced accuracy at p = 0.5, pooled over
the evaluation voxels (the positive rate is reported: AP's chance level).

FIE token coverage: the share of pm-val FIEs that get >= 3 of the tokens the part decoder reads
(``funart.model.tokens.select_tokens``: N surface tokens = FPS over the F0 rows, L latent tokens
= FPS over the Z cells; a Z token counts for an FIE when one of its cell's voxels is labelled
with it), at the budgets of the ``cpu`` and ``paper`` presets and with every Z token.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from funart.errors import InputError, listed

log = logging.getLogger(__name__)

PROBE_TRAIN_GROUPS = ("partnet", "partnet_extra", "scan_partnet", "scan_partnet_extra")
PROBE_EVAL_GROUPS = ("pm_val", "pm_val_scan")
TASKS = ("movable", "fie")


@dataclass
class LabelledObject:
    """One O-Voxel with its per-voxel labels. movable / fie: (N,) bool; valid: (N,) bool (within
    the label gate); fie_id: (N,) int32 FIE index (-1 none)."""

    name: str
    group: str
    ovoxel: Any
    movable: np.ndarray
    fie: np.ndarray
    fie_id: np.ndarray
    valid: np.ndarray


def labelled_items(data_dir: str | Path, resolution: int, groups: Sequence[str], closed_only: bool = True) -> list[LabelledObject]:
    """The data folder's PartNet-Mobility items of ``groups`` at rest, labelled from their GT object."""
    from funart.backbone.vae_data import item_path, load_ovoxel, read_manifest
    from funart.datasets.partnet_mobility import load_partnet_mobility
    from funart.ovoxel import transfer_labels

    out: list[LabelledObject] = []
    objects: dict[str, Any] = {}
    for it in read_manifest(data_dir)["items"]:
        if it["group"] not in groups or "pm_id" not in it["source"] or (closed_only and it.get("T_frame_obj") is None):
            continue
        src = it["source"]
        if src["folder"] not in objects:
            objects[src["folder"]] = load_partnet_mobility(Path(src["folder"]))
        obj = objects[src["folder"]]
        ov = load_ovoxel(item_path(data_dir, it, resolution))
        lab = transfer_labels(ov, obj, max(0.03, 2 * ov.voxel_size_m), T_frame_obj=np.asarray(it["T_frame_obj"]))
        movable_ids = np.array([0] + [1 if p.kind != "fixed" else 0 for p in obj.parts], dtype=bool)
        part = np.asarray(lab.part)
        valid = part >= 0
        out.append(LabelledObject(it["name"], it["group"], ov, valid & movable_ids[np.clip(part, 0, None)],
                                  np.asarray(lab.fie) >= 0, np.asarray(lab.fie, dtype=np.int32), valid))
    if not out:
        raise InputError(f"{data_dir}: no labelled PartNet-Mobility items in groups {listed(groups)} at R = {resolution}")
    return out


# -- features ---------------------------------------------------------------------------------


def raw_features(ov) -> np.ndarray:
    """(N, 9) [v - 0.5, flags - 0.5, canonical position] of an O-Voxel."""
    return np.concatenate([np.asarray(ov.vertices, np.float32) - 0.5, np.asarray(ov.flags, np.float32) - 0.5,
                           np.asarray(ov.positions_canonical(), np.float32)], 1)


def feature_rows(objs: Sequence[LabelledObject], source: str, cache_dir: str | Path | None = None) -> list[np.ndarray]:
    """Per object (N, C) features: ``raw`` or a backbone spec (``native`` or a checkpoint folder) for its F0."""
    if source == "raw":
        return [raw_features(o.ovoxel) for o in objs]
    return [f.f0 for f in backbone_features(objs, source, cache_dir)]


def backbone_features(objs: Sequence[LabelledObject], spec: str, cache_dir: str | Path | None = None) -> list[Any]:
    """Frozen features (:class:`funart.backbone.BackboneFeatures`) of each object, one thread."""
    import torch

    from funart.backbone.features import FeatureExtractor, load_backbone

    torch.set_num_threads(1)
    fx = FeatureExtractor(load_backbone(spec, device="cpu"), cache_dir=cache_dir, threads=1, max_batch_objects=1)
    return fx.extract_batch([o.ovoxel for o in objs])


# -- logistic regression ------------------------------------------------------------------------


def fit_logistic(x: np.ndarray, y: np.ndarray, l2: float = 1e-4, iters: int = 200) -> tuple[np.ndarray, np.ndarray, float]:
    """Class-balanced L2 logistic regression on standardised features (torch L-BFGS, float64).

    Returns (mean, scale, weights (C + 1,)): p = sigmoid([(x - mean) / scale, 1] @ weights)."""
    import torch

    mean = x.mean(0)
    scale = x.std(0) + 1e-6
    X = torch.from_numpy(np.concatenate([(x - mean) / scale, np.ones((len(x), 1))], 1).astype(np.float64))
    Y = torch.from_numpy(y.astype(np.float64))
    pos = float(Y.mean())
    if pos in (0.0, 1.0):
        raise InputError(f"linear probe: the training labels are all {int(pos)}; nothing to fit")
    sw = torch.where(Y > 0, 0.5 / pos, 0.5 / (1 - pos))
    w = torch.zeros(X.shape[1], dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([w], max_iter=iters, line_search_fn="strong_wolfe", tolerance_grad=1e-9)

    def closure():
        opt.zero_grad()
        z = X @ w
        loss = (sw * torch.nn.functional.binary_cross_entropy_with_logits(z, Y, reduction="none")).mean() + l2 * w[:-1].square().sum()
        loss.backward()
        return loss

    opt.step(closure)
    return mean, scale, w.detach().numpy()


def predict_logistic(model: tuple[np.ndarray, np.ndarray, np.ndarray], x: np.ndarray) -> np.ndarray:
    mean, scale, w = model
    z = ((x - mean) / scale) @ w[:-1] + w[-1]
    return 1.0 / (1.0 + np.exp(-np.clip(z, -50, 50)))


def average_precision(y: np.ndarray, p: np.ndarray) -> float:
    """Area under the precision-recall curve (step-wise, as sklearn's average_precision_score)."""
    order = np.argsort(-p, kind="stable")
    y = y[order].astype(np.float64)
    tp = np.cumsum(y)
    n_pos = tp[-1] if len(tp) else 0.0
    if n_pos == 0:
        return float("nan")
    # one point per distinct score: the last index of each tie group
    last = np.r_[np.nonzero(np.diff(p[order]))[0], len(p) - 1]
    precision = tp[last] / (last + 1)
    recall = tp[last] / n_pos
    return float(np.sum(np.diff(np.r_[0.0, recall]) * precision))


def roc_auc(y: np.ndarray, p: np.ndarray) -> float:
    """Probability that a random positive scores above a random negative (ties count half)."""
    y = y.astype(bool)
    n_pos, n_neg = int(y.sum()), int((~y).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    ranks = _average_ranks(p)
    return float((ranks[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def _average_ranks(p: np.ndarray) -> np.ndarray:
    order = np.argsort(p, kind="stable")
    sp = p[order]
    ranks = np.empty(len(p), dtype=np.float64)
    starts = np.r_[0, np.nonzero(np.diff(sp))[0] + 1]
    ends = np.r_[starts[1:], len(p)]
    for s, e in zip(starts, ends):
        ranks[order[s:e]] = (s + e + 1) / 2.0
    return ranks


def probe_scores(y: np.ndarray, p: np.ndarray) -> dict[str, float]:
    yb = y.astype(bool)
    pred = p >= 0.5
    tpr = float((pred & yb).sum() / max(yb.sum(), 1))
    tnr = float((~pred & ~yb).sum() / max((~yb).sum(), 1))
    return {"ap": average_precision(yb, p), "auc": roc_auc(yb, p), "balanced_accuracy": 0.5 * (tpr + tnr),
            "positive_rate": float(yb.mean()), "voxels": int(len(yb))}


def run_probe(
    train: Sequence[LabelledObject], evals: dict[str, Sequence[LabelledObject]], sources: dict[str, str],
    max_train_voxels_per_object: int = 4000, seed: int = 0, cache_dir: str | Path | None = None,
) -> dict[str, Any]:
    """{source label: {task: {eval set: scores}}} for every feature source (see the module docstring)."""
    rng = np.random.default_rng(seed)
    picks = []
    for o in train:
        idx = np.nonzero(o.valid)[0]
        picks.append(idx if len(idx) <= max_train_voxels_per_object else np.sort(rng.choice(idx, max_train_voxels_per_object, replace=False)))
    results: dict[str, Any] = {}
    for label, source in sources.items():
        log.info("probe: features %s (%s)", label, source)
        ftr = feature_rows(train, source, cache_dir)
        fev = {k: feature_rows(v, source, cache_dir) for k, v in evals.items()}
        x = np.concatenate([f[i] for f, i in zip(ftr, picks)]).astype(np.float64)
        res: dict[str, Any] = {"channels": int(x.shape[1])}
        for task in TASKS:
            y = np.concatenate([getattr(o, task)[i] for o, i in zip(train, picks)])
            model = fit_logistic(x, y)
            res[task] = {"train": probe_scores(y, predict_logistic(model, x))}
            for k, objs in evals.items():
                xe = np.concatenate([f[o.valid] for f, o in zip(fev[k], objs)]).astype(np.float64)
                ye = np.concatenate([getattr(o, task)[o.valid] for o in objs])
                res[task][k] = probe_scores(ye, predict_logistic(model, xe))
        results[label] = res
    return results


# -- FIE token coverage -------------------------------------------------------------------------


def fie_token_coverage(objs: Sequence[LabelledObject], backbone_spec: str, surface_budgets: Sequence[int] = (1024, 4096),
                       latent_budgets: Sequence[int | None] = (64, 256, None), cache_dir: str | Path | None = None) -> dict[str, Any]:
    """Share of FIEs with >= 1 / >= 3 selected tokens, per token kind and budget (None: every token)."""
    import torch

    from funart.model.tokens import farthest_point_sampling

    feats = backbone_features(objs, backbone_spec, cache_dir)
    counts: dict[str, list[int]] = {}
    z_tokens = []
    for o, f in zip(objs, feats):
        ids = np.unique(o.fie_id[o.fie_id >= 0])
        if not len(ids):
            continue
        pos = torch.from_numpy(np.asarray(f.f0_positions, np.float32))
        for n in surface_budgets:
            sel = o.fie_id[farthest_point_sampling(pos, min(n, len(pos))).numpy()]
            counts.setdefault(f"surface_N{n}", []).extend(int((sel == g).sum()) for g in ids)
        # FIE ids per Z cell: a token counts for each FIE with a voxel in its cell
        cell = np.asarray(o.ovoxel.coords) // f.downsample
        zc = {tuple(c): i for i, c in enumerate(np.asarray(f.z_coords))}
        tok_fies = [set() for _ in range(len(zc))]
        for c, g in zip(cell[o.fie_id >= 0], o.fie_id[o.fie_id >= 0]):
            tok_fies[zc[tuple(c)]].add(int(g))
        z_tokens.append(len(zc))
        zpos = torch.from_numpy(np.asarray(f.z_positions, np.float32))
        for n in latent_budgets:
            sel = np.arange(len(zc)) if n is None else farthest_point_sampling(zpos, min(n, len(zc))).numpy()
            counts.setdefault(f"latent_{'all' if n is None else f'L{n}'}", []).extend(
                sum(1 for t in sel if g in tok_fies[t]) for g in ids)
    table = {k: {"fies": len(v), "frac_ge1": float(np.mean(np.array(v) >= 1)), "frac_ge3": float(np.mean(np.array(v) >= 3)),
                 "median_tokens": float(np.median(v))} for k, v in counts.items()}
    return {"table": table, "objects_with_fies": len(z_tokens), "z_tokens_per_object_median": float(np.median(z_tokens)) if z_tokens else 0.0}

