"""The native small SC-VAE: training data, losses, resumable CPU training, evaluation, export.

Same architecture family as TRELLIS.2's shape SC-VAE (:mod:`funart.backbone.scvae`), sized for
a CPU: R = 64 input, 16x compression (5 levels), channels 32..128, one ConvNeXt block per
level. Pretrained by O-Voxel reconstruction with the TRELLIS.2 direct terms (vertex regression,
flag BCE, subdivision BCE of every channel-to-space step, small KL) - without its rendering
losses, which need a GPU rasteriser.

Data (:func:`build_dataset`): procedural objects (``funart.procgen.generate_object``, random
categories / seeds, random yaw and part openings for training; closed and upright for
evaluation) and PartNet-Mobility objects (``load_partnet_mobility``; a held-out split), each
converted with the mesh -> O-Voxel QEF converter (``funart.ovoxel.mesh_to_ovoxel``). Files:
``<data>/{train,eval}/<name>.npz`` (``funart.ovoxel.write_ovoxel``) + ``manifest.json``.

Training (:func:`train`) is deterministic given the seed: the data order and the posterior
noise of step s are functions of (seed, s) only, so a run resumed from a checkpoint produces
the same weights as an uninterrupted one. Checkpoints (every ``checkpoint_every`` steps and at
the end): ``<out>/checkpoint/{model,optimizer}.safetensors`` + ``state.json`` (no pickle).
Curves: ``<out>/curves.csv``, ``curves.json``, ``curves.png``. The trained pair is exported in
the official checkpoint layout (``<out>/model/{encoder,decoder}.{json,safetensors}``, F16), so
``load_backbone(<out>/model)`` reads it like an official one.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import logging
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from funart.backbone.official import model_json
from funart.backbone.scvae import (
    DECODER_NAME,
    ENCODER_NAME,
    DecoderConfig,
    DecoderOutput,
    EncoderConfig,
    EncoderOutput,
    FlexiDualGridVaeDecoder,
    FlexiDualGridVaeEncoder,
    build_decoder,
    build_encoder,
    kl_divergence,
)
from funart.backbone.sparse import SparseVoxelTensor
from funart.errors import ConfigError, FunArtError, InputError, ModelError
from funart.fsio import atomic_output_dir, atomic_write_bytes, atomic_write_text

log = logging.getLogger(__name__)

STATE_VERSION = 1


# -- configs ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class NativeArchitecture:
    """Widths and depths of the native SC-VAE (5 levels: 16x compression)."""

    encoder_channels: tuple[int, ...] = (32, 32, 64, 64, 128)
    encoder_blocks: tuple[int, ...] = (0, 1, 1, 1, 1)
    decoder_channels: tuple[int, ...] = (128, 64, 64, 32, 32)
    decoder_blocks: tuple[int, ...] = (1, 1, 1, 1, 0)
    latent_channels: int = 32

    def encoder_config(self) -> EncoderConfig:
        n = len(self.encoder_channels)
        return EncoderConfig(
            model_channels=tuple(self.encoder_channels),
            latent_channels=self.latent_channels,
            num_blocks=tuple(self.encoder_blocks),
            block_type=("SparseConvNeXtBlock3d",) * n,
            down_block_type=("SparseResBlockS2C3d",) * (n - 1),
            block_args=tuple({"use_checkpoint": False} for _ in range(n)),
        )

    def decoder_config(self, resolution: int) -> DecoderConfig:
        n = len(self.decoder_channels)
        return DecoderConfig(
            resolution=resolution,
            model_channels=tuple(self.decoder_channels),
            latent_channels=self.latent_channels,
            num_blocks=tuple(self.decoder_blocks),
            block_type=("SparseConvNeXtBlock3d",) * n,
            up_block_type=("SparseResBlockC2S3d",) * (n - 1),
            block_args=tuple({"use_checkpoint": False} for _ in range(n)),
        )


@dataclass(frozen=True)
class LossWeights:
    """Weights of the reconstruction terms (one place). Vertex errors are in voxel units."""

    vertex_l1: float = 1.0
    vertex_mse: float = 1.0
    flag_bce: float = 1.0
    subdiv_bce: float = 0.5
    kl: float = 1e-6


@dataclass(frozen=True)
class TrainConfig:
    """Native SC-VAE training settings.

    steps: optimiser steps (one object per step). max_minutes: stop early (checkpointed) after
    this much wall time in this process + earlier runs. threads: torch intra-op threads (1 on the
    shared CPU). lr: peak AdamW rate, linear warm-up then cosine decay to lr * min_lr_ratio.
    """

    arch: NativeArchitecture = NativeArchitecture()
    loss: LossWeights = LossWeights()
    resolution: int = 64
    steps: int = 2000
    lr: float = 2e-3
    min_lr_ratio: float = 0.05
    warmup_steps: int = 50
    weight_decay: float = 0.0
    grad_clip: float = 1.0
    sample_posterior: bool = True
    seed: int = 0
    checkpoint_every: int = 100
    log_every: int = 10
    max_minutes: float | None = None
    threads: int = 1

    def __post_init__(self) -> None:
        if self.steps < 1 or self.checkpoint_every < 1 or self.log_every < 1:
            raise ConfigError(f"TrainConfig: steps, checkpoint_every and log_every must be >= 1, got {self}")
        if not (self.lr > 0 and 0 <= self.min_lr_ratio <= 1 and self.grad_clip > 0):
            raise ConfigError(f"TrainConfig: need lr > 0, 0 <= min_lr_ratio <= 1, grad_clip > 0, got {self}")
        if self.resolution % 16:
            raise ConfigError(f"TrainConfig: resolution must be a multiple of 16, got {self.resolution}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "TrainConfig":
        d = dict(d)
        arch = NativeArchitecture(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.pop("arch").items()})
        loss = LossWeights(**d.pop("loss"))
        return cls(arch=arch, loss=loss, **d)


@dataclass(frozen=True)
class DataConfig:
    """Which objects go into the native SC-VAE's training / evaluation sets.

    procgen_train / procgen_eval: numbers of procedural objects (categories cycled, seeds
    drawn from ``seed``; eval seeds never overlap training ones); the eval objects are closed
    and upright, ``procgen_eval_augmented`` more held-out ones are posed like the training
    data (random openings and yaw). partnet_dir: the shared
    PartNet-Mobility folder (None: skip); partnet_eval_fraction of its objects are held out.
    open_probability: chance that each movable part of a training object is opened to a random
    value in its range; random_yaw: rotate training objects about Z by a random angle.
    """

    resolution: int = 64
    procgen_train: int = 300
    procgen_eval: int = 24
    procgen_eval_augmented: int = 24
    partnet_dir: str | None = None
    partnet_eval_fraction: float = 0.25
    partnet_train_variants: int = 2
    open_probability: float = 0.5
    random_yaw: bool = True
    seed: int = 0


# -- data -------------------------------------------------------------------------------------


def _random_pose(obj, rng: np.random.Generator, open_probability: float) -> dict[str, float]:
    q: dict[str, float] = {}
    for part in obj.movable_parts:
        j = part.joint
        if rng.random() >= open_probability:
            continue
        if j.type == "continuous" or j.lower is None or j.upper is None:
            q[part.name] = float(rng.uniform(-math.pi, math.pi))
        else:
            q[part.name] = float(rng.uniform(j.lower, j.upper))
    return q


def _object_mesh(obj, rng: np.random.Generator | None, cfg: DataConfig):
    """The object's mesh (object frame), randomly posed / yawed when ``rng`` is given."""
    from funart.geometry import make_transform, rotation_about_axis

    if rng is None:
        return obj.mesh_at()
    mesh = obj.mesh_at(_random_pose(obj, rng, cfg.open_probability))
    if cfg.random_yaw:
        mesh.apply_transform(make_transform(rotation_about_axis(np.array([0.0, 0.0, 1.0]), rng.uniform(0, 2 * math.pi))))
    return mesh


def _convert(mesh, resolution: int):
    from funart.ovoxel import MeshToOVoxelConfig, mesh_to_ovoxel

    return mesh_to_ovoxel(mesh, config=MeshToOVoxelConfig(resolution=resolution))


def _partnet_ids(partnet_dir: Path) -> list[str]:
    index = partnet_dir / "INDEX.tsv"
    if not index.is_file():
        raise InputError(f"PartNet-Mobility folder {partnet_dir} has no INDEX.tsv")
    with open(index, newline="") as fh:
        return sorted(r["id"] for r in csv.DictReader(fh, delimiter="\t"))


def dataset_items(cfg: DataConfig) -> list[dict[str, Any]]:
    """The planned (split, name, source) items of a data set, deterministic given ``cfg``."""
    from funart.procgen import CATEGORIES

    items: list[dict[str, Any]] = []
    root = np.random.SeedSequence(cfg.seed)
    train_rng = np.random.default_rng(root.spawn(1)[0])
    for i in range(cfg.procgen_train):
        cat = CATEGORIES[i % len(CATEGORIES)]
        items.append({"split": "train", "name": f"pg_{i:05d}_{cat}", "kind": "procgen", "category": cat,
                      "seed": int(train_rng.integers(0, 2**31 - 1)), "augment": i})
    for i in range(cfg.procgen_eval):
        cat = CATEGORIES[i % len(CATEGORIES)]
        # Eval seeds live above 2**31: never drawn for training.
        items.append({"split": "eval", "name": f"pg_eval_{i:04d}_{cat}", "kind": "procgen", "category": cat,
                      "seed": 2**31 + cfg.seed * 100_000 + i, "augment": None, "group": "procgen"})
    for i in range(cfg.procgen_eval_augmented):
        cat = CATEGORIES[(i + 5) % len(CATEGORIES)]
        items.append({"split": "eval", "name": f"pg_evalaug_{i:04d}_{cat}", "kind": "procgen", "category": cat,
                      "seed": 2**31 + cfg.seed * 100_000 + 50_000 + i, "augment": 1_000_000 + i,
                      "group": "procgen_posed"})
    if cfg.partnet_dir is not None:
        ids = _partnet_ids(Path(cfg.partnet_dir))
        perm = np.random.default_rng([cfg.seed, 7]).permutation(len(ids))
        n_eval = int(round(cfg.partnet_eval_fraction * len(ids)))
        for rank, k in enumerate(perm):
            pid = ids[k]
            if rank < n_eval:
                items.append({"split": "eval", "name": f"pm_{pid}", "kind": "partnet", "id": pid, "augment": None,
                              "group": "partnet"})
            else:
                for v in range(cfg.partnet_train_variants):
                    items.append({"split": "train", "name": f"pm_{pid}_v{v}", "kind": "partnet", "id": pid,
                                  "augment": 10_000 + 100 * rank + v})
    return items


def build_dataset(out_dir: str | os.PathLike, cfg: DataConfig, progress: Callable[[int, int], None] | None = None) -> dict:
    """Convert every planned object to an O-Voxel under ``out_dir`` (existing files are kept, so
    an interrupted build resumes). Returns the manifest (also written as manifest.json)."""
    from funart.ovoxel import write_ovoxel
    from funart.procgen import generate_object

    out = Path(out_dir)
    items = dataset_items(cfg)
    done: list[dict[str, Any]] = []
    failed: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    for n, item in enumerate(items):
        path = out / item["split"] / f"{item['name']}.npz"
        rec = dict(item, file=str(path.relative_to(out)))
        if not path.is_file():
            try:
                rng = None if item["augment"] is None else np.random.default_rng([cfg.seed, 1, item["augment"]])
                if item["kind"] == "procgen":
                    obj = generate_object(item["category"], item["seed"])
                else:
                    from funart.datasets.partnet_mobility import load_partnet_mobility

                    obj = load_partnet_mobility(Path(cfg.partnet_dir) / item["id"])
                ov = _convert(_object_mesh(obj, rng, cfg), cfg.resolution)
                write_ovoxel(path, ov)
            except FunArtError as exc:
                log.warning("skipping %s: %s", item["name"], exc)
                failed.append(dict(rec, error=str(exc)))
                continue
        done.append(rec)
        if progress is not None:
            progress(n + 1, len(items))
    manifest = {"config": dataclasses.asdict(cfg), "items": done, "failed": failed,
                "build_seconds": round(time.perf_counter() - t0, 1)}
    atomic_write_text(out / "manifest.json", json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return manifest


def read_manifest(data_dir: str | os.PathLike) -> dict:
    p = Path(data_dir) / "manifest.json"
    try:
        return json.loads(p.read_text())
    except FileNotFoundError as exc:
        raise InputError(f"training data {data_dir}: no manifest.json (build it with funart backbone data)") from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"training data {p}: not valid JSON ({exc})") from exc


def split_files(data_dir: str | os.PathLike, split: str) -> list[Path]:
    root = Path(data_dir)
    files = [root / it["file"] for it in read_manifest(root)["items"] if it["split"] == split]
    if not files:
        raise InputError(f"training data {data_dir}: no '{split}' objects in manifest.json")
    return files


def load_ovoxel(path: Path):
    from funart.ovoxel import read_ovoxel

    return read_ovoxel(path)


# -- model / losses ---------------------------------------------------------------------------


def model_input(ovoxels: Sequence[Any], device: torch.device | str = "cpu") -> SparseVoxelTensor:
    """Batch O-Voxels (duck-typed coords / vertices / flags / resolution) into encoder input."""
    coords = [torch.from_numpy(np.array(o.coords, dtype=np.int64)).to(device) for o in ovoxels]
    feats = [
        FlexiDualGridVaeEncoder.input_features(torch.from_numpy(np.array(o.vertices, np.float32)),
                                               torch.from_numpy(np.array(o.flags, bool))).to(device)
        for o in ovoxels
    ]
    return SparseVoxelTensor.from_batch(coords, feats, int(ovoxels[0].resolution))


def reconstruction_losses(
    enc: EncoderOutput, dec: DecoderOutput, vertices: torch.Tensor, flags: torch.Tensor, w: LossWeights
) -> dict[str, torch.Tensor]:
    """Named loss terms and their weighted sum ``"loss"``.

    vertices (N, 3) in [0, 1] and flags (N, 3) of the input voxels (the decoder reused the
    encoder's structure, so its rows are the same voxels).
    """
    err = dec.vertices - vertices
    terms = {
        "vertex_l1": err.abs().mean(),
        "vertex_mse": err.square().mean(),
        "flag_bce": F.binary_cross_entropy_with_logits(dec.flag_logits, flags.float()),
        "kl": kl_divergence(enc.mean, enc.logvar),
    }
    subs = [F.binary_cross_entropy_with_logits(lg, t.float()) for lg, t in zip(dec.subdiv_logits, dec.subdiv_target) if t is not None]
    terms["subdiv_bce"] = torch.stack(subs).mean() if subs else vertices.new_zeros(())
    terms["loss"] = (
        w.vertex_l1 * terms["vertex_l1"] + w.vertex_mse * terms["vertex_mse"] + w.flag_bce * terms["flag_bce"]
        + w.subdiv_bce * terms["subdiv_bce"] + w.kl * terms["kl"]
    )
    return terms


def learning_rate(cfg: TrainConfig, step: int) -> float:
    """Linear warm-up to ``lr``, cosine decay to ``lr * min_lr_ratio`` at ``steps``."""
    if step < cfg.warmup_steps:
        return cfg.lr * (step + 1) / cfg.warmup_steps
    t = (step - cfg.warmup_steps) / max(cfg.steps - cfg.warmup_steps, 1)
    return cfg.lr * (cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * min(t, 1.0))))


def sample_index(seed: int, step: int, n: int) -> int:
    """Object of step ``step``: a seeded permutation per epoch (independent of process state)."""
    epoch, pos = divmod(step, n)
    return int(np.random.default_rng([seed, 2, epoch]).permutation(n)[pos])


# -- checkpoints ------------------------------------------------------------------------------


def _optimizer_tensors(opt: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    sd = opt.state_dict()
    tensors: dict[str, torch.Tensor] = {}
    for idx, st in sd["state"].items():
        for name, v in st.items():
            t = v if torch.is_tensor(v) else torch.tensor(v)
            tensors[f"{idx}.{name}"] = t.detach().cpu().contiguous()
    return tensors, {"param_groups": sd["param_groups"]}


def _optimizer_state(tensors: dict[str, torch.Tensor], meta: dict[str, Any]) -> dict[str, Any]:
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, t in tensors.items():
        idx, name = key.split(".", 1)
        state.setdefault(int(idx), {})[name] = t
    return {"state": state, "param_groups": meta["param_groups"]}


def save_checkpoint(
    folder: Path, encoder, decoder, opt, step: int, elapsed_s: float, cfg: TrainConfig
) -> None:
    """Atomically write model + optimizer (safetensors) and state.json at ``folder``."""
    from safetensors.torch import save

    model = {f"encoder.{k}": v.detach().cpu().contiguous() for k, v in encoder.state_dict().items()}
    model.update({f"decoder.{k}": v.detach().cpu().contiguous() for k, v in decoder.state_dict().items()})
    opt_tensors, opt_meta = _optimizer_tensors(opt)
    state = {"version": STATE_VERSION, "step": step, "elapsed_s": elapsed_s, "config": cfg.to_dict(), "optimizer": opt_meta}
    with atomic_output_dir(folder) as tmp:
        (tmp / "model.safetensors").write_bytes(save(model))
        (tmp / "optimizer.safetensors").write_bytes(save(opt_tensors))
        (tmp / "state.json").write_text(json.dumps(state, indent=2, sort_keys=True) + "\n")


def load_checkpoint(folder: Path, encoder, decoder, opt) -> dict[str, Any]:
    """Restore model + optimizer in place from :func:`save_checkpoint`'s folder; returns state."""
    from safetensors.torch import load_file

    try:
        state = json.loads((folder / "state.json").read_text())
        model = load_file(str(folder / "model.safetensors"))
        opt_tensors = load_file(str(folder / "optimizer.safetensors"))
    except (OSError, ValueError) as exc:
        raise InputError(f"checkpoint {folder} cannot be read: {exc}") from exc
    if state.get("version") != STATE_VERSION:
        raise InputError(f"checkpoint {folder}: state version {state.get('version')}, expected {STATE_VERSION}")
    encoder.load_state_dict({k[8:]: v for k, v in model.items() if k.startswith("encoder.")}, strict=True)
    decoder.load_state_dict({k[8:]: v for k, v in model.items() if k.startswith("decoder.")}, strict=True)
    opt.load_state_dict(_optimizer_state(opt_tensors, state["optimizer"]))
    return state


def export_model(folder: str | os.PathLike, encoder, decoder, dtype: torch.dtype = torch.float16, extra: dict | None = None) -> None:
    """Write the pair in the official layout: {encoder,decoder}.json ({name, args}) + F16
    safetensors (as the released checkpoints), and ``extra`` as training.json."""
    from safetensors.torch import save

    with atomic_output_dir(folder) as tmp:
        for stem, model, name in (("encoder", encoder, ENCODER_NAME), ("decoder", decoder, DECODER_NAME)):
            args = dict(model.config.to_args(), use_fp16=dtype == torch.float16)
            (tmp / f"{stem}.json").write_text(model_json(name, args))
            sd = {k: v.detach().cpu().to(dtype).contiguous() for k, v in model.state_dict().items()}
            (tmp / f"{stem}.safetensors").write_bytes(save(sd))
        if extra is not None:
            (tmp / "training.json").write_text(json.dumps(extra, indent=2, sort_keys=True) + "\n")


# -- curves -----------------------------------------------------------------------------------

CURVE_FIELDS = ("step", "lr", "loss", "vertex_l1", "vertex_mse", "flag_bce", "subdiv_bce", "kl", "voxels", "step_s", "elapsed_s")


def _write_curves(out: Path, rows: list[dict[str, float]]) -> None:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=CURVE_FIELDS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{r[k]:.6g}" if isinstance(r[k], float) else r[k]) for k in CURVE_FIELDS})
    atomic_write_text(out / "curves.csv", buf.getvalue())
    atomic_write_text(out / "curves.json", json.dumps(rows) + "\n")


def _read_curves(out: Path, upto_step: int) -> list[dict[str, float]]:
    p = out / "curves.json"
    if not p.is_file():
        return []
    return [r for r in json.loads(p.read_text()) if r["step"] < upto_step]


def plot_curves(rows: list[dict[str, float]], path: Path, window: int = 25) -> None:
    """PNG of the loss terms (running mean over ``window`` logged points)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not rows:
        return
    steps = np.array([r["step"] for r in rows])
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for key in ("loss", "vertex_l1", "flag_bce", "subdiv_bce"):
        v = np.array([r[key] for r in rows], dtype=np.float64)
        k = min(window, len(v))
        smooth = np.convolve(v, np.ones(k) / k, mode="valid")
        axes[0].plot(steps[k - 1 :], smooth, label=key)
    axes[0].set_yscale("log")
    axes[0].set_xlabel("step")
    axes[0].set_title(f"native SC-VAE training losses (running mean of {window})")
    axes[0].legend()
    axes[1].plot(steps, [r["lr"] for r in rows])
    axes[1].set_xlabel("step")
    axes[1].set_title("learning rate")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


# -- training ---------------------------------------------------------------------------------


@dataclass
class TrainResult:
    steps_done: int
    elapsed_s: float
    stopped_early: bool
    out_dir: Path
    final_loss: float | None = None
    curves: list[dict[str, float]] = field(default_factory=list)


def build_models(cfg: TrainConfig) -> tuple[FlexiDualGridVaeEncoder, FlexiDualGridVaeDecoder]:
    torch.manual_seed(cfg.seed)
    return build_encoder(cfg.arch.encoder_config()), build_decoder(cfg.arch.decoder_config(cfg.resolution))


def train(
    cfg: TrainConfig,
    data_files: Sequence[Path] | Sequence[Any],
    out_dir: str | os.PathLike,
    resume: bool = True,
    max_steps_this_run: int | None = None,
) -> TrainResult:
    """Train (or resume) the native SC-VAE on O-Voxel files (or in-memory O-Voxels).

    Stops at ``cfg.steps``, after ``cfg.max_minutes`` of accumulated wall time, or after
    ``max_steps_this_run`` steps in this call (for tests), checkpointing before it returns.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    try:
        return _train(cfg, list(data_files), out, resume, max_steps_this_run)
    finally:
        torch.set_num_threads(threads)


def _train(cfg: TrainConfig, data: list, out: Path, resume: bool, max_steps_this_run: int | None) -> TrainResult:
    encoder, decoder = build_models(cfg)
    params = list(encoder.parameters()) + list(decoder.parameters())
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay, betas=(0.9, 0.99))
    ckpt = out / "checkpoint"
    step, elapsed = 0, 0.0
    if resume and (ckpt / "state.json").is_file():
        state = load_checkpoint(ckpt, encoder, decoder, opt)
        saved = TrainConfig.from_dict(state["config"])
        if dataclasses.replace(saved, max_minutes=None, steps=1) != dataclasses.replace(cfg, max_minutes=None, steps=1):
            raise ConfigError(f"checkpoint {ckpt} was trained with a different config: {saved} vs {cfg}")
        step, elapsed = int(state["step"]), float(state["elapsed_s"])
        log.info("resumed from %s at step %d (%.0f s)", ckpt, step, elapsed)
    rows = _read_curves(out, step)
    encoder.train()
    decoder.train()
    t_run = time.perf_counter()
    start_step = step
    stopped_early = False
    last_loss = None

    def out_of_time() -> bool:
        return cfg.max_minutes is not None and elapsed + (time.perf_counter() - t_run) > 60 * cfg.max_minutes

    while step < cfg.steps:
        if (max_steps_this_run is not None and step - start_step >= max_steps_this_run) or out_of_time():
            stopped_early = True
            break
        t0 = time.perf_counter()
        item = data[sample_index(cfg.seed, step, len(data))]
        ov = load_ovoxel(item) if isinstance(item, (str, Path)) else item
        x = model_input([ov])
        gen = torch.Generator().manual_seed(int(np.random.default_rng([cfg.seed, 3, step]).integers(2**62)))
        enc = encoder(x, sample_posterior=cfg.sample_posterior, generator=gen)
        dec = decoder(enc.z)
        v = torch.from_numpy(np.array(ov.vertices, np.float32))
        fl = torch.from_numpy(np.array(ov.flags, bool))
        terms = reconstruction_losses(enc, dec, v, fl, cfg.loss)
        lr = learning_rate(cfg, step)
        for g in opt.param_groups:
            g["lr"] = lr
        opt.zero_grad(set_to_none=True)
        terms["loss"].backward()
        torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip)
        opt.step()
        step += 1
        dt = time.perf_counter() - t0
        last_loss = float(terms["loss"].detach())
        if not math.isfinite(last_loss):
            raise FunArtError(f"native SC-VAE training diverged at step {step} (loss {last_loss})")
        if step % cfg.log_every == 0 or step == cfg.steps:
            row = {"step": step - 1, "lr": lr, "voxels": x.num_voxels, "step_s": dt,
                   "elapsed_s": elapsed + time.perf_counter() - t_run}
            row.update({k: float(v.detach()) for k, v in terms.items()})
            rows.append(row)
            log.info("step %d loss %.4f (v %.4f flag %.4f sub %.4f) %.2fs", step, last_loss,
                     row["vertex_l1"], row["flag_bce"], row["subdiv_bce"], dt)
        if step % cfg.checkpoint_every == 0:
            save_checkpoint(ckpt, encoder, decoder, opt, step, elapsed + time.perf_counter() - t_run, cfg)
            _write_curves(out, rows)
    elapsed += time.perf_counter() - t_run
    save_checkpoint(ckpt, encoder, decoder, opt, step, elapsed, cfg)
    _write_curves(out, rows)
    plot_curves(rows, out / "curves.png")
    encoder.eval()
    decoder.eval()
    export_model(out / "model", encoder, decoder,
                 extra={"steps": step, "elapsed_s": round(elapsed, 1), "config": cfg.to_dict(), "objects": len(data)})
    return TrainResult(step, elapsed, stopped_early, out, last_loss, rows)


# -- evaluation -------------------------------------------------------------------------------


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
