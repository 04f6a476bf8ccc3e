"""Train the FunArt part predictor (cpu preset) on procedural + PartNet-Mobility GT objects.

Stages (each resumable; a work folder under /tmp holds every intermediate, never the repo)::

    python benchmarks/train_predictor.py prepare  --shard 0/2     # objects -> O-Voxel + GT labels + instances
    python benchmarks/train_predictor.py features --shard 0/2     # backbone features + token selection
    python benchmarks/train_predictor.py train --minutes 30        # Trainer.fit (resumable)
    python benchmarks/train_predictor.py eval --weights W          # Articulate3D protocol on the val objects
    python benchmarks/train_predictor.py coverage                  # FIE token coverage of token selection
    python benchmarks/train_predictor.py --smoke ...               # 2 tiny objects per stage

Data (``object_specs``): procedural objects from the funart-synth-train seed range (seeds
0, 1, ... per category), each at a yaw of 0 deg (half of them) or a random multiple of 90 deg
(object-frame O-Voxel of the rotated rest mesh; labels and kinematics rotated with it, so the
predictor also sees the world-aligned, un-yawed objects of ``funart run``); PartNet-Mobility
objects not held out, at yaw 0 and once more at a random multiple of 90 deg, and with
``--pm-scaled K`` (prepare / features) K more copies of each, stretched along x, y and z by
log-uniform factors in [1/1.3, 1.3] at a random multiple of 90 deg (``funart.train.augment``;
names ``pm_<id>_a<k>_y<yaw>``; ``train --pm-scaled K`` uses copies k < K, 0 none). Validation: the
funart-synth-val objects (seeds 100000 [, 100001] per category) and the PartNet-Mobility objects
the native SC-VAE held out (``PM_VAL_IDS``), all at yaw 0 in the object frame: exactly the
GT-object setting of ``funart.eval.convert.object_eval_scene``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import re
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

log = logging.getLogger("train_predictor")

REPO = Path(__file__).resolve().parents[1]
WORK = Path("/tmp/funart_pred")
PARTNET = Path("/work/shared/data/partnet-mobility")
RESOLUTION = 64
LABEL_DISTANCE_VOXELS = 2.0
# the PartNet-Mobility objects held out of the native SC-VAE's training and of this one: the
# pm-val split (funart.eval.splits.PM_HELDOUT_IDS)
from funart.eval.splits import PM_HELDOUT_IDS as PM_VAL_IDS  # noqa: E402
VAL_SEEDS = (100000, 100001)
PM_MAX_STRETCH = 1.3  # --pm-scaled copies: each axis stretched by a log-uniform factor in [1/1.3, 1.3]


@dataclass(frozen=True)
class Spec:
    name: str
    source: str  # procgen | partnet
    split: str  # train | val_pg | val_pm
    category: str
    seed: int = -1
    pm_id: str = ""
    yaw_quarters: int = 0
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)  # funart.train.augment.scale_object factors


def object_specs(per_category: int, pm_variants: int = 2, val_seeds: tuple[int, ...] = VAL_SEEDS, smoke: bool = False,
                 pm_scaled: int = 0) -> list[Spec]:
    from funart.datasets.partnet_mobility import category_label, read_index
    from funart.procgen import CATEGORIES
    from funart.train.augment import random_scale_factors

    rng = np.random.default_rng(1234)
    specs: list[Spec] = []
    cats = CATEGORIES[:2] if smoke else CATEGORIES
    for s in range(1 if smoke else per_category):
        for c in cats:
            yaw = 0 if rng.random() < 0.5 else int(rng.integers(1, 4))
            specs.append(Spec(f"pg_{c}_s{s}_y{yaw}", "procgen", "train", c, seed=s, yaw_quarters=yaw))
    for s in val_seeds[:1] if smoke else val_seeds:
        for c in cats:
            specs.append(Spec(f"val_{c}_s{s}", "procgen", "val_pg", c, seed=s))
    entries = read_index(PARTNET) if PARTNET.is_dir() else []
    if smoke:
        entries = entries[:1] + [e for e in entries if e.id == PM_VAL_IDS[0]]
    for e in entries:
        cat = category_label(e.category)
        if e.id in PM_VAL_IDS:
            specs.append(Spec(f"pmval_{e.id}", "partnet", "val_pm", cat, pm_id=e.id))
            continue
        for v in range(pm_variants):
            yaw = 0 if v == 0 else int(rng.integers(1, 4))
            specs.append(Spec(f"pm_{e.id}_v{v}_y{yaw}", "partnet", "train", cat, pm_id=e.id, yaw_quarters=yaw))
    # stretched copies of the PM training objects (funart.train.augment); their own generator, so
    # the specs above are the same with or without them (the copies' draws depend on K: prepare
    # refuses a copy on disk whose factors differ)
    aug = np.random.default_rng(4321)
    for e in entries:
        if e.id in PM_VAL_IDS:
            continue
        for k in range(pm_scaled):
            yaw, scale = int(aug.integers(0, 4)), random_scale_factors(aug, PM_MAX_STRETCH)
            specs.append(Spec(f"pm_{e.id}_a{k}_y{yaw}", "partnet", "train", category_label(e.category), pm_id=e.id, yaw_quarters=yaw, scale=scale))
    return specs


def load_object(spec: Spec):
    if spec.source == "procgen":
        from funart.procgen import generate_object

        return generate_object(spec.category, spec.seed, name=spec.category)
    from funart.datasets.partnet_mobility import iter_partnet_mobility

    return next(iter_partnet_mobility(PARTNET, [spec.pm_id]))


def yaw_transform(quarters: int) -> np.ndarray:
    from funart.geometry import make_transform, rotation_about_axis

    return make_transform(rotation=rotation_about_axis(np.array([0.0, 0.0, 1.0]), quarters * math.pi / 2))


# ---------------------------------------------------------------------------------------------
# stage 1: O-Voxel + labels + instances (no backbone needed)
# ---------------------------------------------------------------------------------------------
def prepare_one(spec: Spec, out: Path) -> dict:
    from funart.fsio import write_npz
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel, transfer_labels
    from funart.ovoxel.format import write_ovoxel
    from funart.train.build import instances_from_labels

    obj = load_object(spec)
    if spec.scale != (1.0, 1.0, 1.0):
        from funart.train.augment import scale_object

        obj = scale_object(obj, spec.scale)
    T = yaw_transform(spec.yaw_quarters)
    mesh = obj.mesh_at().copy()
    mesh.apply_transform(T)
    ov = mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=RESOLUTION))
    labels = transfer_labels(ov, obj, LABEL_DISTANCE_VOXELS * ov.voxel_size_m, T_frame_obj=T)
    inst, part_inst, fie_inst = instances_from_labels(obj, labels.part, labels.fie, ov.canonical, T_frame_obj=T)
    write_ovoxel(out / f"{spec.name}.ovoxel.npz", ov)
    write_npz(out / f"{spec.name}.labels.npz", {
        "part": np.asarray(labels.part), "fie": np.asarray(labels.fie), "distance_m": np.asarray(labels.distance_m), "T": T,
        "part_instance": part_inst, "fie_instance": fie_inst,
        "classes": inst.classes, "labels": inst.labels, "axis": inst.axis, "origin": inst.origin, "limits": inst.limits,
    })
    fie_sizes = [int((np.asarray(labels.fie) == k).sum()) for k in range(len(obj.all_fies))]
    return {"name": spec.name, "voxels": len(ov), "instances": int(inst.num_instances), "fie_voxels": fie_sizes,
            "movable": int(sum(p.kind != "fixed" for p in obj.parts))}


def _shard(items: list, shard: str) -> list:
    i, n = (int(x) for x in shard.split("/"))
    return items[i::n]


def cmd_prepare(args) -> int:
    out = args.work / "ovox"
    out.mkdir(parents=True, exist_ok=True)
    specs = _shard(object_specs(args.per_category, smoke=args.smoke, pm_scaled=args.pm_scaled), args.shard)
    t0 = time.perf_counter()
    for k, spec in enumerate(specs):
        meta_path = out / f"{spec.name}.meta.json"
        if meta_path.is_file():
            done_scale = tuple(json.loads(meta_path.read_text()).get("scale", (1.0, 1.0, 1.0)))
            if done_scale != spec.scale:  # a stretched copy prepared with another --pm-scaled K
                raise SystemExit(f"{meta_path}: prepared with scale {done_scale}, this call wants {spec.scale} "
                                 "(the copies' factors depend on --pm-scaled K): remove the pm_*_a* files or keep K")
            continue
        t = time.perf_counter()
        try:
            meta = prepare_one(spec, out)
        except Exception as exc:  # record and go on: one bad object must not stop the data build
            log.warning("prepare %s failed: %s", spec.name, exc)
            meta = {"name": spec.name, "failed": str(exc)}
        meta.update(asdict(spec), seconds=time.perf_counter() - t)
        meta_path.write_text(json.dumps(meta))
        log.info("[%d/%d] %s: %s voxels, %.1f s", k + 1, len(specs), spec.name, meta.get("voxels"), meta["seconds"])
    log.info("prepare done: %d specs in %.0f s", len(specs), time.perf_counter() - t0)
    return 0


# ---------------------------------------------------------------------------------------------
# stage 2: features -> TrainingExample (+ the token selection, done once here)
# ---------------------------------------------------------------------------------------------
def _example(spec_name: str, ov, feats):
    from funart.fsio import read_npz
    from funart.model.adapters import tokens_from_features
    from funart.model.targets import InstanceTargets
    from funart.train.data import TrainingExample

    lab = read_npz(args_work() / "ovox" / f"{spec_name}.labels.npz")
    tokens = tokens_from_features(feats, ov.canonical, meta={"object": spec_name, "resolution": RESOLUTION})
    inst = InstanceTargets(lab["classes"], lab["labels"], lab["axis"].reshape(-1, 3), lab["origin"].reshape(-1, 3), lab["limits"].reshape(-1, 2))
    return TrainingExample(spec_name, tokens, lab["part_instance"], lab["fie_instance"], inst)


_WORK = [WORK]


def args_work() -> Path:
    return _WORK[0]


def _overrides(items: list[str] | None, option: str) -> dict:
    """``FIELD=VALUE`` strings -> {field: value}, VALUE read as JSON where it parses (0.1, false)."""
    fields = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"{option} {item!r}: expected FIELD=VALUE")
        try:
            fields[key] = json.loads(value)
        except json.JSONDecodeError:
            fields[key] = value
    return fields


def model_config(backbone=None, preset: str = "cpu", overrides: list[str] | None = None):
    """The preset, with ``--set FIELD=VALUE`` overrides."""
    import dataclasses

    from funart.errors import ConfigError
    from funart.model.config import ModelConfig, get_preset

    try:
        return get_preset(preset, **_overrides(overrides, "--set"))
    except TypeError as exc:
        raise ConfigError(f"--set: {exc} (fields: {[f.name for f in dataclasses.fields(ModelConfig)]})") from None


def loss_weights(overrides: list[str] | None = None):
    """The default LossWeights, with ``--loss FIELD=VALUE`` overrides."""
    from funart.errors import ConfigError
    from funart.model.losses import LossWeights

    try:
        return LossWeights(**_overrides(overrides, "--loss"))
    except TypeError as exc:
        raise ConfigError(f"--loss: {exc}") from None


def cmd_features(args) -> int:
    import torch

    from funart.backbone import FeatureExtractor, load_backbone
    from funart.ovoxel.format import read_ovoxel
    from funart.train.store import write_example

    torch.set_num_threads(1)
    bb = load_backbone(args.backbone, device="cpu")
    cfg = model_config(bb, args.preset, args.set)  # --set num_surface_tokens=2048: cache (or extend to) 2048-token selections
    if bb.f0_channels != cfg.f0_dim or bb.latent_channels != cfg.z_dim:
        raise SystemExit(f"backbone gives F0 {bb.f0_channels} / Z {bb.latent_channels} channels, preset {cfg.name} expects {cfg.f0_dim} / {cfg.z_dim}")
    fx = FeatureExtractor(bb)
    out = args.work / "examples"
    specs = _shard(object_specs(args.per_category, smoke=args.smoke, pm_scaled=args.pm_scaled), args.shard)
    t0 = time.perf_counter()
    for k, spec in enumerate(specs):
        dst = out / spec.split / f"{spec.name}.npz"
        sel_path = out / spec.split / f"{spec.name}.sel.npz"
        if not (args.work / "ovox" / f"{spec.name}.meta.json").is_file() or not (args.work / "ovox" / f"{spec.name}.ovoxel.npz").is_file():
            continue
        done = out / spec.split / f"{spec.name}.{bb.backbone_id[:12]}.done"
        if done.is_file():
            if not _selection_fits(sel_path, cfg):  # features are current; only a larger N / L is asked for
                from funart.train.store import read_example

                _write_selection(sel_path, read_example(dst), cfg)
            continue
        t = time.perf_counter()
        ov = read_ovoxel(args.work / "ovox" / f"{spec.name}.ovoxel.npz")
        ex = _example(spec.name, ov, fx(ov))
        write_example(dst, ex)
        t1 = time.perf_counter()
        # the selection depends on the F0 positions only (the O-Voxel's dual vertices), not on the
        # backbone's weights: a selection made for this N / L is kept when the features are redone
        if not _selection_fits(sel_path, cfg):
            _write_selection(sel_path, ex, cfg)
        done.write_text(bb.backbone_id)
        log.info("[%d/%d] %s: features %.1f s, selection %.1f s", k + 1, len(specs), spec.name, t1 - t, time.perf_counter() - t1)
    log.info("features done: %d specs in %.0f s (backbone %s)", len(specs), time.perf_counter() - t0, bb.backbone_id[:12])
    (out / "backbone.json").write_text(json.dumps(bb.describe(), default=str))
    return 0


def _selection_fits(path: Path, cfg) -> bool:
    from funart.fsio import read_npz

    if not path.is_file():
        return False
    s = read_npz(path)
    return int(s["num_surface"].reshape(-1)[0]) >= cfg.num_surface_tokens and int(s["num_latent"].reshape(-1)[0]) >= cfg.num_latent_tokens


def _write_selection(path: Path, ex, cfg) -> None:
    from funart.fsio import write_npz
    from funart.model.tokens import select_tokens

    sel = select_tokens(ex.tokens, cfg.num_surface_tokens, cfg.num_latent_tokens)
    write_npz(path, {"surface_index": sel.surface_index, "latent_index": sel.latent_index,
                     "num_surface": np.array(cfg.num_surface_tokens), "num_latent": np.array(cfg.num_latent_tokens)})


def load_split(work: Path, split: str):
    from funart.train.store import read_examples

    folder = work / "examples" / split
    paths = sorted(p for p in folder.glob("*.npz") if not p.name.endswith(".sel.npz"))
    from funart.train.store import read_example

    return [read_example(p) for p in paths]


# ---------------------------------------------------------------------------------------------
# stage 3: training
# ---------------------------------------------------------------------------------------------
def _cached_trainer_class():
    from funart.model.targets import object_targets
    from funart.model.tokens import SelectedTokens
    from funart.train.data import PreparedExample
    from funart.train.loop import Trainer
    from funart.fsio import read_npz

    class CachedSelectionTrainer(Trainer):
        """Trainer whose token selection is read from the features stage (the same deterministic
        ``select_tokens`` result) instead of re-running FPS for every example on every start."""

        work: Path = WORK

        def prepare(self, examples):
            out = []
            for e in examples:
                split = "train" if (self.work / "examples" / "train" / f"{e.name}.sel.npz").is_file() else (
                    "val_pg" if (self.work / "examples" / "val_pg" / f"{e.name}.sel.npz").is_file() else "val_pm")
                s = read_npz(self.work / "examples" / split / f"{e.name}.sel.npz")
                N, L = self.model_cfg.num_surface_tokens, self.model_cfg.num_latent_tokens
                if int(s["num_surface"].reshape(-1)[0]) < N or int(s["num_latent"].reshape(-1)[0]) < L:
                    raise SystemExit(f"{e.name}: cached selection has fewer than N = {N} / L = {L} tokens; rerun the features stage")
                # farthest-point sampling returns its samples in sampling order, so the first N of
                # a cached N' >= N selection are exactly the N-sample FPS (same for L)
                sel = SelectedTokens.take(e.tokens, s["surface_index"].astype(np.int64)[:N], s["latent_index"].astype(np.int64)[:L])
                out.append(PreparedExample(e.name, sel, object_targets(e.instances, e.part_instance, e.fie_instance, sel.surface_index)))
            return out

    return CachedSelectionTrainer


def _recon_scenes_arg(text: str) -> str:
    """argparse type of --recon-scenes: all, none or A:B with 0 <= A < B."""
    if text in ("all", "none"):
        return text
    lo, sep, hi = text.partition(":")
    if not (sep and lo.isdigit() and hi.isdigit() and int(lo) < int(hi)):
        raise argparse.ArgumentTypeError(f"--recon-scenes {text!r}: expected all, none or A:B (integers, 0 <= A < B)")
    return text


def _keep_train_example(name: str, recon_scenes: str, pm_scaled: int = 0) -> bool:
    """GT-mesh examples, except stretched PM copies (``pm_<id>_a<k>_y<yaw>``) with k >= ``pm_scaled``;
    reconstructed ones (``rc_s<scene>_<object>``, written by benchmarks/recon_examples.py) when
    their scene is in ``recon_scenes`` ("all", "none" or "A:B")."""
    stretched = re.fullmatch(r"pm_\d+_a(\d+)_y\d", name)
    if stretched:
        return int(stretched.group(1)) < pm_scaled
    if not name.startswith("rc_") or recon_scenes == "all":
        return True
    if recon_scenes == "none":
        return False
    lo, hi = (int(x) for x in recon_scenes.split(":"))
    return lo <= int(name.split("_")[1][1:]) < hi


def repeat_pm(examples: list, times: int, name=lambda e: e.name) -> list:
    """Every PartNet-Mobility example (``pm_*``, the ``--pm-scaled`` copies included) ``times``
    times, in place: without copies the 88 PM examples are 8 % of the training set, and the
    predictor does not generalise to held-out PM objects."""
    if isinstance(times, bool) or not isinstance(times, int) or times < 1:
        raise SystemExit(f"--repeat-pm: expected an integer >= 1, got {times!r}")
    return [e for e in examples for _ in range(times if name(e).startswith("pm_") else 1)]


def cmd_train(args) -> int:
    import torch

    from funart.train.config import TrainConfig

    torch.set_num_threads(args.threads)
    cfg = model_config(None, args.preset, args.set)
    train = repeat_pm([e for e in load_split(args.work, "train") if _keep_train_example(e.name, args.recon_scenes, args.pm_scaled)], args.repeat_pm)
    val = load_split(args.work, "val_pg") + load_split(args.work, "val_pm")
    tcfg = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, warmup_steps=args.warmup_steps,
                       motion_warmup_epochs=args.motion_warmup_epochs, seed=0, device="cpu", torch_threads=args.threads,
                       eval_every=args.eval_every, plot_every=1, log_every=args.log_every, token_resample=args.token_resample)
    Trainer = _cached_trainer_class()
    Trainer.work = args.work
    log.info("train %d examples, val %d; model %s; %s", len(train), len(val), cfg, tcfg)
    t0 = time.perf_counter()
    weights = loss_weights(args.loss)
    log.info("loss weights %s", weights)
    result = Trainer(cfg, tcfg, weights).fit(train, val, args.work / args.run, resume=True, stop_after=args.stop_after, init_from=args.init_from)
    log.info("fit returned after %.0f s: epochs %d..%d", time.perf_counter() - t0, result.start_epoch, len(result.history) - 1)
    return 0


# ---------------------------------------------------------------------------------------------
# stage 4: evaluation (funart.eval, GT-object setting)
# ---------------------------------------------------------------------------------------------
def cmd_eval(args) -> int:
    import torch

    from funart.backbone import FeatureExtractor, load_backbone
    from funart.eval import evaluate
    from funart.eval.report import write_report
    from funart.eval.convert import object_eval_scene
    from funart.fsio import read_npz
    from funart.model.inference import InferenceConfig, PartPredictor
    from funart.model.pipeline import predict_ovoxel
    from funart.ovoxel.format import read_ovoxel
    from funart.ovoxel.labels import VoxelLabels

    torch.set_num_threads(1)
    predictor = PartPredictor.from_weights(args.weights, device="cpu", config=InferenceConfig(min_score=args.min_score, num_surface_tokens=args.infer_tokens, none_class=args.none_class, mask_threshold=args.mask_threshold))
    fx = FeatureExtractor(load_backbone(args.backbone, device="cpu"))
    from funart.model.ensemble import MergeConfig

    merge = MergeConfig() if args.merge_geometric else None
    results = {}
    for split in ("val_pg", "val_pm"):
        specs = [s for s in object_specs(args.per_category, smoke=args.smoke) if s.split == split]
        scenes = []
        for spec in specs:
            ovp = args.work / "ovox" / f"{spec.name}.ovoxel.npz"
            if args.eval_resolution is not None:  # voxelise the GT object here (labels by transfer_labels in object_eval_scene)
                from funart.eval.convert import gt_object_ovoxel

                if spec.yaw_quarters or spec.scale != (1.0, 1.0, 1.0):
                    raise SystemExit(f"--eval-resolution: {spec.name} is yawed or stretched; only the validation objects (yaw 0, scale 1) are supported")
                gt = load_object(spec)
                ov, labels = gt_object_ovoxel(gt, args.eval_resolution), None
            elif not ovp.is_file():
                continue
            else:
                gt = load_object(spec)
                ov = read_ovoxel(ovp)
                labels = _voxel_labels(read_npz(args.work / "ovox" / f"{spec.name}.labels.npz"), gt)
            pred = predict_ovoxel(predictor, fx, ov, gt.name, gt.category, merge=merge, surface="mesh").obj
            scenes.append(object_eval_scene(gt, ov, pred, name=spec.name, category=spec.category, labels=labels))
        rep = evaluate(scenes, setting=f"gt-objects/{split}")
        write_report(rep, Path(args.out).with_name(f"{Path(args.out).stem}_{split}"), title=f"FunArt predictor ({args.weights.name}{', merged with the geometric rules' if merge else ''}), {split}")
        per_object = {s.name: _object_headline(_report_dict(evaluate([s], setting=f"gt-objects/{split}", per_category=False))) for s in scenes}
        results[split] = {"num_objects": len(scenes), "weights": str(args.weights), "infer_tokens": args.infer_tokens,
                          "inference": asdict(predictor.config), "merge": None if merge is None else asdict(merge),
                          "resolution": args.eval_resolution or 64,
                          "surface_tokens": args.infer_tokens or predictor.cfg.num_surface_tokens, "report": _report_dict(rep),
                          "per_object": per_object, "objects_right": objects_right(per_object)}
        log.info("%s: %d objects, %s", split, len(scenes), results[split]["objects_right"])
    from funart.fsio import atomic_write_text

    atomic_write_text(Path(args.out), json.dumps(results, indent=1, default=_json_default))
    print(json.dumps({k: {**_headline(v["report"]), "objects_right": v["objects_right"]} for k, v in results.items()}, indent=1, default=_json_default))
    return 0


def _voxel_labels(lab: dict, gt):
    """The stored transfer_labels result as a VoxelLabels (names from the regenerated GT object)."""
    from funart.ovoxel.labels import VoxelLabels

    return VoxelLabels(lab["part"], lab["fie"], lab["distance_m"], ("base", *(p.name for p in gt.parts)),
                       tuple(f.name for _, f in gt.all_fies))


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def _report_dict(rep) -> dict:
    return rep.to_dict() if hasattr(rep, "to_dict") else asdict(rep)


def _object_headline(rep: dict) -> dict:
    """The part of ``_headline`` kept per object (what ``objects_right`` counts)."""
    head = _headline(rep)
    return {k: head[k] for k in ("AP50", "AP50 +axis", "interactable AP50")}


def objects_right(per_object: dict[str, dict]) -> dict:
    """How many objects the predictor gets right by the protocol, one object at a time: every GT
    movable part found at IoU >= 0.5 with no better-ranked false positive (AP50 = 1), also with the
    axis (AP50 +axis = 1), and with its interactables (interactable AP50 = 1, objects with
    interactables only). Objects without movable GT (AP50 None) are not counted."""
    def one(x) -> bool:  # AP of a perfect ranking is 1 up to float rounding (0.9999999999999999 for 3 parts)
        return x is not None and math.isclose(x, 1.0, abs_tol=1e-9)

    scored = {k: v for k, v in per_object.items() if v["AP50"] is not None}
    with_fies = [v for v in scored.values() if v["interactable AP50"] is not None]
    return {"objects": len(scored), "parts_right": sum(one(v["AP50"]) for v in scored.values()),
            "parts_and_axes_right": sum(one(v["AP50 +axis"]) for v in scored.values()),
            "objects_with_fies": len(with_fies), "fies_right": sum(one(v["interactable AP50"]) for v in with_fies)}


def _headline(rep: dict) -> dict:
    """The numbers the model card quotes."""
    a = rep["articulation"]
    return {"AP50": a["AP50"]["mean"], "AP50 +axis": a["AP50 +axis"]["mean"], "AP50 +origin": a["AP50 +origin"]["mean"],
            "AP": rep["segmentation"]["mean"]["AP"],
            "interactable AP50": (rep.get("interactable") or {}).get("mean", {}).get("AP50"),
            "motion_range": rep["motion_range"]}


# ---------------------------------------------------------------------------------------------
# export: the shipped weights (fp16 tensors: half the size; they load into the fp32 model)
# ---------------------------------------------------------------------------------------------
def export_weights(src: Path, dst: Path, extra: dict[str, str]) -> Path:
    """Copy a weights file (funart.model.checkpoint format) with fp16 tensors and extra metadata."""
    import torch
    from safetensors.torch import save

    from funart.fsio import atomic_write_bytes
    from funart.model.checkpoint import read_safetensors

    tensors, metadata = read_safetensors(src)
    half = {k: v.to(torch.float16).contiguous() if v.is_floating_point() else v for k, v in tensors.items()}
    atomic_write_bytes(dst, save(half, metadata={**metadata, **extra, "dtype": "float16"}))
    return dst


def cmd_export(args) -> int:
    import hashlib

    from funart.backbone import load_backbone
    from funart.model.checkpoint import load_weights

    bb = load_backbone(args.backbone, device="cpu")
    args.src = args.src or args.work / args.run / "model.safetensors"
    extra = {"backbone_id": bb.backbone_id, "backbone_source": str(args.backbone), "resolution": str(RESOLUTION),
             "trained_from": str(args.src), "sha256_fp32": hashlib.sha256(Path(args.src).read_bytes()).hexdigest()}
    dst = export_weights(Path(args.src), args.weights, extra)
    model = load_weights(dst, args.preset)
    print(f"{dst}: {dst.stat().st_size / 1e6:.2f} MB, {model.num_parameters()} parameters, backbone {bb.backbone_id[:12]}")
    return 0


# ---------------------------------------------------------------------------------------------
# summary: assets/predictor/training.json + curves.png from the run folder and the eval / coverage JSON
# ---------------------------------------------------------------------------------------------
def cmd_summary(args) -> int:
    import collections
    import shutil
    import subprocess

    run = args.work / args.run
    metas = [json.loads(p.read_text()) for p in sorted((args.work / "ovox").glob("*.meta.json"))]
    counts = collections.Counter(f"{m['split']}/{m['source']}/{m['category']}" for m in metas if "failed" not in m)
    config = json.loads((run / "config.json").read_text())
    state = json.loads((run / "checkpoints" / "last" / "state.json").read_text())
    history = state["history"]
    out = {
        "git_sha": subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=REPO).stdout.strip(),
        "resolution": RESOLUTION, "label_distance_voxels": LABEL_DISTANCE_VOXELS,
        "data": {"counts": dict(sorted(counts.items())), "failed": [m["name"] for m in metas if "failed" in m],
                 "pm_val_ids": list(PM_VAL_IDS), "val_seeds": list(VAL_SEEDS), "per_category": args.per_category},
        "backbone": json.loads((args.work / "examples" / "backbone.json").read_text()) if (args.work / "examples" / "backbone.json").is_file() else None,
        "config": config, "epochs_done": len(history), "global_step": state["global_step"],
        "train_wall_s": float(sum(h.get("epoch_s", 0.0) for h in history)), "best_val": state.get("best_val"),
        "history": history,
    }
    for name in ("eval", "coverage"):
        path = args.work / f"{name}.json"
        if path.is_file():
            data = json.loads(path.read_text())
            out[name] = {k: _headline(v["report"]) for k, v in data.items()} if name == "eval" else data["table"]
    dst = REPO / "assets" / "predictor"
    dst.mkdir(parents=True, exist_ok=True)
    (dst / "training.json").write_text(json.dumps(out, indent=1, default=_json_default) + "\n")
    if (run / "curves.png").is_file():
        shutil.copyfile(run / "curves.png", dst / "curves.png")
    print(json.dumps({k: v for k, v in out.items() if k not in ("history", "config", "backbone")}, indent=1, default=_json_default))
    return 0


# ---------------------------------------------------------------------------------------------
# FIE token coverage of the token selection (the FPS / small-FIE problem)
# ---------------------------------------------------------------------------------------------
def cmd_coverage(args) -> int:
    import torch

    from funart.fsio import read_npz
    from funart.model.tokens import farthest_point_sampling
    from funart.ovoxel.format import read_ovoxel

    torch.set_num_threads(1)
    specs = [s for s in object_specs(args.per_category, smoke=args.smoke) if s.split == "val_pg"][: args.limit]
    rows = []
    for spec in specs:
        ovp = args.work / "ovox" / f"{spec.name}.ovoxel.npz"
        if not ovp.is_file():
            continue
        ov = read_ovoxel(ovp)
        fie = read_npz(args.work / "ovox" / f"{spec.name}.labels.npz")["fie"]
        pos = torch.from_numpy(ov.positions_canonical().astype(np.float32))
        ids = np.unique(fie[fie >= 0])
        for N in args.n:
            t = time.perf_counter()
            idx = farthest_point_sampling(pos, N).numpy()
            dt = time.perf_counter() - t
            for g in ids:
                rows.append({"object": spec.name, "voxels": len(ov), "fie": int(g), "fie_voxels": int((fie == g).sum()),
                             "N": N, "tokens": int((fie[idx] == g).sum()), "fps_s": dt})
    table = {}
    for N in args.n:
        r = [x for x in rows if x["N"] == N]
        tok = np.array([x["tokens"] for x in r])
        table[N] = {"fies": len(r), "mean_tokens": float(tok.mean()), "median_tokens": float(np.median(tok)),
                    "frac_ge1": float((tok >= 1).mean()), "frac_ge3": float((tok >= 3).mean()),
                    "median_fie_voxels": float(np.median([x["fie_voxels"] for x in r])),
                    "fps_s_per_object": float(np.mean([x["fps_s"] for x in r]))}
        print(f"N={N:5d}: {table[N]}")
    Path(args.out).write_text(json.dumps({"table": table, "rows": rows}, indent=1))
    return 0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stage", choices=("prepare", "features", "train", "eval", "coverage", "export", "summary", "specs"))
    p.add_argument("--src", type=Path, default=None, help="export: the trained fp32 weights (default WORK/RUN/model.safetensors)")
    p.add_argument("--work", type=Path, default=WORK)
    p.add_argument("--smoke", action="store_true")
    p.add_argument("--per-category", type=int, default=12)
    p.add_argument("--pm-scaled", type=int, default=0, help="prepare / features: also K stretched copies of every PartNet-Mobility training object (funart.train.augment; PM_MAX_STRETCH); train: use copies 0..K-1 (default 0: none)")
    p.add_argument("--shard", default="0/1")
    p.add_argument("--backbone", default="native")
    p.add_argument("--preset", default="cpu")
    p.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE", help="train, features: override a ModelConfig field of the preset (repeatable)")
    p.add_argument("--loss", action="append", default=[], metavar="FIELD=VALUE", help="train: override a LossWeights field (repeatable)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--epochs", type=int, default=8)
    p.add_argument("--stop-after", type=int, default=None)
    p.add_argument("--batch-size", type=int, default=4)
    p.add_argument("--lr", type=float, default=2e-4)
    p.add_argument("--warmup-steps", type=int, default=30)
    p.add_argument("--motion-warmup-epochs", type=float, default=1.0)
    p.add_argument("--eval-every", type=int, default=1)
    p.add_argument("--log-every", type=int, default=20, help="train: log the running loss every this many steps")
    p.add_argument("--run", default="run", help="train: the run folder under --work")
    p.add_argument("--init-from", type=Path, default=None, help="train: warm-start a new run from this training checkpoint (e.g. WORK/run/checkpoints/last) or weights file (e.g. assets/predictor/cpu.safetensors: weights only, fresh AdamW moments)")
    p.add_argument("--recon-scenes", type=_recon_scenes_arg, default="all", help="train: reconstructed examples (rc_s<scene>_*) to use: all, none or A:B (scenes A..B-1)")
    p.add_argument("--token-resample", type=float, default=0.0, help="train: TrainConfig.token_resample (probability of a fresh random token draw per example and epoch)")
    p.add_argument("--repeat-pm", type=int, default=1, help="train: list every PartNet-Mobility example this many times per epoch (with --token-resample the copies draw different tokens)")
    p.add_argument("--weights", type=Path, default=REPO / "assets" / "predictor" / "cpu.safetensors")
    p.add_argument("--min-score", type=float, default=0.05)
    p.add_argument("--infer-tokens", type=int, default=None, help="eval: surface tokens at inference (default: the preset's N)")
    p.add_argument("--eval-resolution", type=int, default=None, metavar="R", help="eval: voxelise each GT object at R (default: the prepared R = 64 O-Voxels)")
    p.add_argument("--merge-geometric", action="store_true", help="eval: merge the geometric rules' parts with the decoder's (funart.model.ensemble; funart predict's default)")
    p.add_argument("--mask-threshold", type=float, default=0.5, help="eval: InferenceConfig.mask_threshold")
    p.add_argument("--none-class", choices=("discard", "rank"), default="discard", help="eval: InferenceConfig.none_class")
    p.add_argument("--out", default="/tmp/funart_pred/eval.json")
    p.add_argument("--n", type=int, nargs="+", default=[1024, 1536, 2048, 4096])
    p.add_argument("--limit", type=int, default=19)
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    _WORK[0] = args.work
    if args.stage == "specs":
        specs = object_specs(args.per_category, smoke=args.smoke, pm_scaled=args.pm_scaled)
        for split in ("train", "val_pg", "val_pm"):
            print(split, sum(s.split == split for s in specs))
        return 0
    return {"prepare": cmd_prepare, "features": cmd_features, "train": cmd_train, "eval": cmd_eval, "coverage": cmd_coverage, "export": cmd_export, "summary": cmd_summary}[args.stage](args)


if __name__ == "__main__":
    sys.exit(main())
