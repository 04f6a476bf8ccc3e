"""Training the native SC-VAE on CPU: losses, schedule, data order, the resumable loop.

Pretraining is O-Voxel reconstruction with the TRELLIS.2 direct terms (dual-vertex regression,
flag BCE, subdivision BCE of every channel-to-space step, a small KL), without its rendering
losses, which need a GPU rasteriser. One object per step.

Resolution schedule: every step runs at ``resolution`` until ``fine_from_step``; from then on a
step runs at ``fine_resolution`` with probability ``fine_fraction`` (a seeded draw per step), else
at ``resolution``, so the model keeps the coarse resolution it is also used at.

Data order and resumption: training data are *segments*. A segment starts at a step and holds
the names of the training items present then; step ``s`` of a segment starting at ``s0`` with
``n`` items trains on the item at position ``(s - s0) mod n`` of a seeded permutation of epoch
``(s - s0) // n`` (seed, segment index, epoch). Everything random in a step (the item, its
resolution, the posterior noise) is a function of (seed, step, segments), so a run resumed from a
checkpoint gives the same weights as an uninterrupted one. When the data folder's training items
change (a build added scans, or PartNet-Mobility-extra objects), a new segment starts at the next
checkpoint (or when a run resumes): past steps are unchanged, later steps sample the new set
uniformly, and the learning-rate schedule does not notice. The segments are kept in the
checkpoint's state.json (the item names of the current one only: earlier ones are never sampled
again).

Schedule: linear warm-up to ``lr``, cosine decay to ``lr * min_lr_ratio`` at ``steps``. A run may be
resumed with more ``steps`` (the cosine is stretched: the rate jumps back up to where the new
schedule is), a new ``max_minutes`` or logging settings; a change of the fine-resolution phase is
accepted only while that phase lies in the future. Any other change of the config is refused.

Outputs under the run folder: ``checkpoint/`` (every ``checkpoint_every`` steps, and on SIGTERM /
SIGINT / ``max_minutes``), ``curves.{csv,json,png}``, ``eval/curves.{csv,json}`` (held-out flag F1 and
vertex error every ``eval_every`` steps on a fixed subset), and ``model/`` (the exported pair in
the official layout, every ``export_every`` steps and at the end; each of those exports is also kept
as ``snapshots/step_<N>/``, so a phase can be evaluated after the run moved on).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
import signal
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from funart.backbone.native import NativeArchitecture
from funart.backbone.scvae import (
    DecoderOutput,
    EncoderOutput,
    FlexiDualGridVaeDecoder,
    FlexiDualGridVaeEncoder,
    build_decoder,
    build_encoder,
    kl_divergence,
)
from funart.backbone.sparse import SparseVoxelTensor
from funart.backbone.vae_checkpoint import export_model, load_checkpoint, load_model_weights, save_checkpoint
from funart.backbone.vae_curves import plot_curves, read_rows, write_rows
from funart.errors import ConfigError, FunArtError, InputError, listed
from funart.progress import progress_bar

log = logging.getLogger(__name__)


# -- configs ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class LossWeights:
    """Weights of the reconstruction terms (one place). Vertex errors are in voxel units."""

    vertex_l1: float = 1.0
    vertex_mse: float = 1.0
    flag_bce: float = 1.0
    subdiv_bce: float = 0.5
    kl: float = 1e-6


RESUMABLE_FIELDS = ("steps", "max_minutes", "checkpoint_every", "log_every", "eval_every", "export_every", "threads")
PHASE_FIELDS = ("fine_resolution", "fine_from_step", "fine_fraction", "max_fine_voxels")


@dataclass(frozen=True)
class TrainConfig:
    """Native SC-VAE training settings (see the module docstring for the schedule).

    steps: optimiser steps (one object per step). max_minutes: stop (checkpointed) after this much
    wall time summed over every run of this folder. threads: torch intra-op threads (1 on the
    shared CPU). max_fine_voxels: a step drawn at ``fine_resolution`` whose object has more voxels
    there runs at ``resolution`` instead (bounds the step's time and memory).
    """

    arch: NativeArchitecture = NativeArchitecture()
    loss: LossWeights = LossWeights()
    resolution: int = 64
    fine_resolution: int | None = None
    fine_from_step: int = 0
    fine_fraction: float = 0.5
    max_fine_voxels: int = 160_000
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
    eval_every: int = 0
    export_every: int = 0
    max_minutes: float | None = None
    threads: int = 1

    def __post_init__(self) -> None:
        if self.steps < 1 or self.checkpoint_every < 1 or self.log_every < 1 or self.eval_every < 0 or self.export_every < 0:
            raise ConfigError(f"TrainConfig: steps, checkpoint_every, log_every must be >= 1 (eval / export_every >= 0), got {self}")
        if not (self.lr > 0 and 0 <= self.min_lr_ratio <= 1 and self.grad_clip > 0):
            raise ConfigError(f"TrainConfig: need lr > 0, 0 <= min_lr_ratio <= 1, grad_clip > 0, got {self}")
        d = self.arch.downsample
        for r in (self.resolution, self.fine_resolution):
            if r is not None and (r < d or r % d):
                raise ConfigError(f"TrainConfig: resolution {r} must be a positive multiple of the architecture's downsampling {d}")
        if not (0 <= self.fine_fraction <= 1) or self.fine_from_step < 0:
            raise ConfigError(f"TrainConfig: fine_fraction must lie in [0, 1] and fine_from_step >= 0, got {self.fine_fraction}, {self.fine_from_step}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "TrainConfig":
        d = dict(d)
        arch = NativeArchitecture(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.pop("arch").items()})
        loss = LossWeights(**d.pop("loss"))
        try:
            return cls(arch=arch, loss=loss, **d)
        except TypeError as exc:
            raise ConfigError(f"TrainConfig: {exc}") from None


def check_resume(saved: TrainConfig, cfg: TrainConfig, step: int, where: Path) -> None:
    """Refuse a config change that would alter steps already taken (see the module docstring)."""
    neutral = {f: getattr(cfg, f) for f in RESUMABLE_FIELDS + PHASE_FIELDS}
    if dataclasses.replace(saved, **neutral) != cfg:
        diff = {f.name: (getattr(saved, f.name), getattr(cfg, f.name)) for f in dataclasses.fields(cfg)
                if f.name not in neutral and getattr(saved, f.name) != getattr(cfg, f.name)}
        raise ConfigError(f"checkpoint {where} was trained with a different config: {diff} (saved, requested)")
    phase_changed = any(getattr(saved, f) != getattr(cfg, f) for f in PHASE_FIELDS)
    if phase_changed:
        started = [c.fine_from_step for c in (saved, cfg) if c.fine_resolution is not None]
        if started and min(started) < step:
            raise ConfigError(f"checkpoint {where} is at step {step}: its fine-resolution phase (from step "
                              f"{saved.fine_from_step}, R = {saved.fine_resolution}) can only change before it starts")


# -- model input / losses ----------------------------------------------------------------------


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


def sample_index(seed: int, step: int, n: int, segment: int = 0) -> int:
    """Item of the ``step``-th step of a segment of ``n`` items: a seeded permutation per epoch."""
    epoch, pos = divmod(step, n)
    key = [seed, 2, epoch] if segment == 0 else [seed, 2, segment, epoch]
    return int(np.random.default_rng(key).permutation(n)[pos])


def step_resolution(cfg: TrainConfig, step: int) -> int:
    if cfg.fine_resolution is None or step < cfg.fine_from_step:
        return cfg.resolution
    return cfg.fine_resolution if np.random.default_rng([cfg.seed, 4, step]).random() < cfg.fine_fraction else cfg.resolution


# -- data -------------------------------------------------------------------------------------


class TrainData:
    """Training O-Voxels by name and resolution: a data folder (its manifest's training items,
    re-read by :meth:`refresh`) or in-memory O-Voxels ``{R: [OVoxel, ...]}`` (tests)."""

    def __init__(self, source: str | os.PathLike | dict[int, Sequence[Any]]):
        self.folder = None if isinstance(source, dict) else Path(source)
        self.memory = source if isinstance(source, dict) else None
        self.items: dict[str, dict[str, Any]] = {}
        self.refresh()

    def refresh(self) -> list[str]:
        """Current training item names (in manifest order)."""
        if self.memory is not None:
            n = {len(v) for v in self.memory.values()}
            if len(n) != 1:
                raise ConfigError(f"in-memory training data: every resolution needs the same objects, got counts {listed(sorted(n))}")
            self.names = [f"mem{i}" for i in range(n.pop())]
        else:
            from funart.backbone.vae_data import split_items

            items = {it["name"]: it for it in split_items(self.folder, "train")}
            self.items.update(items)  # an item dropped from the manifest stays loadable for the current segment
            self.names = list(items)
        return self.names

    def load(self, name: str, resolution: int):
        if self.memory is not None:
            if resolution not in self.memory:
                raise ConfigError(f"in-memory training data has no R = {resolution} O-Voxels (has {listed(sorted(self.memory))})")
            return self.memory[resolution][int(name[3:])]
        from funart.backbone.vae_data import item_path, load_ovoxel

        if name not in self.items:
            raise InputError(f"training item {name} is no longer in {self.folder}/manifest.json")
        return load_ovoxel(item_path(self.folder, self.items[name], resolution))


def _segment_for(segments: list[dict[str, Any]], step: int) -> tuple[int, dict[str, Any]]:
    for i in range(len(segments) - 1, -1, -1):
        if segments[i]["from_step"] <= step:
            return i, segments[i]
    raise FunArtError(f"no data segment covers step {step}")


def _update_segments(segments: list[dict[str, Any]], names: list[str], step: int) -> bool:
    """Start a new segment at ``step`` when ``names`` differ from the current segment's."""
    if segments and segments[-1]["names"] == names:
        return False
    if not names:
        raise InputError("no training items")
    seg: dict[str, Any] = {"from_step": step, "count": len(names)}
    if segments:
        old = set(segments[-1]["names"])
        seg.update(added=len(set(names) - old), removed=len(old - set(names)))
        log.info("data changed at step %d: %d -> %d items (+%d, -%d)", step, len(old), len(names), seg["added"], seg["removed"])
        if segments[-1]["from_step"] == step:
            segments.pop()
        elif segments:
            del segments[-1]["names"]  # a past segment is never sampled again: its count documents it
    segments.append(dict(seg, names=list(names)))
    return True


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
    res = cfg.fine_resolution or cfg.resolution
    return build_encoder(cfg.arch.encoder_config()), build_decoder(cfg.arch.decoder_config(res))


def train(
    cfg: TrainConfig,
    data: str | os.PathLike | dict[int, Sequence[Any]] | Sequence[Any],
    out_dir: str | os.PathLike,
    resume: bool = True,
    max_steps_this_run: int | None = None,
    eval_ovoxels: Sequence[Any] | None = None,
    follow_data: bool = True,
    progress: bool = False,
) -> TrainResult:
    """Train (or resume) the native SC-VAE.

    data: a data folder (``funart backbone data``), ``{R: [OVoxel, ...]}``, or a list of O-Voxels
    at ``cfg.resolution``. Stops at ``cfg.steps``, after ``cfg.max_minutes`` of accumulated wall
    time, on SIGTERM / SIGINT, or after ``max_steps_this_run`` steps in this call, checkpointing
    before it returns. eval_ovoxels: the held-out subset of ``eval/curves.json`` (default: a data
    folder's first eval items of each group). follow_data: re-read a folder's manifest at each
    checkpoint (new segment when it changed). progress: a bar over the optimiser steps (on a
    terminal only, ``funart.progress``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if not isinstance(data, (dict, str, os.PathLike)):
        data = {cfg.resolution: list(data)}
    td = TrainData(data)
    threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    stop = {"flag": False}
    old_handlers = {}

    def on_signal(signum, _frame):
        log.warning("signal %d: checkpointing and stopping", signum)
        stop["flag"] = True

    try:
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                old_handlers[sig] = signal.signal(sig, on_signal)
        return _Trainer(cfg, td, out, eval_ovoxels, follow_data, stop).run(resume, max_steps_this_run, progress)
    finally:
        for sig, h in old_handlers.items():
            signal.signal(sig, h)
        torch.set_num_threads(threads)


def _eval_subset(folder: Path, resolution: int, per_group: int = 3) -> list[Any]:
    from funart.backbone.vae_data import item_path, load_ovoxel, read_manifest

    picked: dict[str, list[Any]] = {}
    for it in read_manifest(folder)["items"]:
        if it["split"] == "eval" and len(picked.setdefault(it["group"], [])) < per_group:
            picked[it["group"]].append(load_ovoxel(item_path(folder, it, resolution)))
    return [ov for g in sorted(picked) for ov in picked[g]]


class _Trainer:
    """One training run's state (models, optimizer, segments, curves) and its loop."""

    def __init__(self, cfg: TrainConfig, data: TrainData, out: Path, eval_ovoxels, follow_data: bool, stop: dict):
        self.cfg, self.data, self.out, self.eval_ovoxels = cfg, data, out, eval_ovoxels
        self.follow = follow_data and data.folder is not None
        self.stop = stop
        self.encoder, self.decoder = build_models(cfg)
        self.params = list(self.encoder.parameters()) + list(self.decoder.parameters())
        self.opt = torch.optim.AdamW(self.params, lr=cfg.lr, weight_decay=cfg.weight_decay, betas=(0.9, 0.99))
        self.ckpt = out / "checkpoint"
        self.step, self.elapsed = 0, 0.0
        self.segments: list[dict[str, Any]] = []
        self.history: list[dict[str, Any]] = []

    def _state(self) -> dict[str, Any]:
        return {"step": self.step, "elapsed_s": self.elapsed_now(), "config": self.cfg.to_dict(), "data_segments": self.segments,
                "history": self.history, "data": str(self.data.folder) if self.data.folder else "in-memory"}

    def elapsed_now(self) -> float:
        return self.elapsed + (time.perf_counter() - self.t_run)

    def _resume(self) -> None:
        state = load_checkpoint(self.ckpt, self.encoder, self.decoder, self.opt)
        saved = TrainConfig.from_dict(state["config"])
        self.step, self.elapsed = int(state["step"]), float(state["elapsed_s"])
        check_resume(saved, self.cfg, self.step, self.ckpt)
        self.segments = state["data_segments"]
        self.history = state.get("history", [])
        if saved != self.cfg:
            changes = {f.name: [getattr(saved, f.name), getattr(self.cfg, f.name)] for f in dataclasses.fields(saved)
                       if getattr(saved, f.name) != getattr(self.cfg, f.name)}
            self.history.append({"step": self.step, "changed": changes})
        log.info("resumed from %s at step %d (%.0f s)", self.ckpt, self.step, self.elapsed)

    def run(self, resume: bool, max_steps_this_run: int | None, progress: bool = False) -> TrainResult:
        cfg = self.cfg
        self.t_run = time.perf_counter()
        if resume and (self.ckpt / "state.json").is_file():
            self._resume()
        _update_segments(self.segments, self.data.names, self.step)
        rows = read_rows(self.out / "curves.json", self.step)
        eval_rows = read_rows(self.out / "eval" / "curves.json", self.step)
        start_step, stopped, last_loss = self.step, False, None
        self.encoder.train()
        self.decoder.train()
        with progress_bar(cfg.steps, "train", enabled=progress, completed=self.step) as advance:
            while self.step < cfg.steps:
                out_of_time = cfg.max_minutes is not None and self.elapsed_now() > 60 * cfg.max_minutes
                if out_of_time or self.stop["flag"] or (max_steps_this_run is not None and self.step - start_step >= max_steps_this_run):
                    stopped = True
                    break
                row = self._one_step()
                last_loss = row["loss"]
                self.step += 1
                advance(f"R{row['resolution']} loss {row['loss']:.4f}")
                if self.step % cfg.log_every == 0 or self.step == cfg.steps:
                    rows.append(row)
                    log.info("step %d R%d loss %.4f (v %.4f flag %.4f sub %.4f) %.2fs", self.step, row["resolution"], row["loss"],
                             row["vertex_l1"], row["flag_bce"], row["subdiv_bce"], row["step_s"])
                if cfg.eval_every and self.step % cfg.eval_every == 0:
                    if not self.eval_ovoxels and self.data.folder is not None:  # the folder may have grown its eval items
                        self.eval_ovoxels = _eval_subset(self.data.folder, cfg.resolution)
                    if self.eval_ovoxels:
                        eval_rows.append(self._eval_row())
                if self.step % cfg.checkpoint_every == 0:
                    self._checkpoint(rows, eval_rows)
                    if self.follow:
                        self._follow_data()
                if cfg.export_every and self.step % cfg.export_every == 0:
                    self._export()
                    plot_curves(rows, self.out / "curves.png", eval_rows)
        self._checkpoint(rows, eval_rows)
        plot_curves(rows, self.out / "curves.png", eval_rows)
        self._export()
        self.elapsed = self.elapsed_now()
        return TrainResult(self.step, self.elapsed, stopped, self.out, last_loss, rows)

    def _follow_data(self) -> None:
        """A new segment when the folder's training items changed; a manifest being rewritten or
        emptied by a build keeps the current segment (a warning, never a stop)."""
        try:
            names = self.data.refresh()
        except FunArtError as exc:
            log.warning("step %d: keeping the current %d training items: %s", self.step, self.segments[-1]["count"], exc)
            return
        _update_segments(self.segments, names, self.step)

    def _one_step(self) -> dict[str, float]:
        cfg, step = self.cfg, self.step
        t0 = time.perf_counter()
        seg_i, seg = _segment_for(self.segments, step)
        name = seg["names"][sample_index(cfg.seed, step - seg["from_step"], seg["count"], seg_i)]
        res = step_resolution(cfg, step)
        ov = self.data.load(name, res)
        if res != cfg.resolution and len(ov.coords) > cfg.max_fine_voxels:
            res = cfg.resolution
            ov = self.data.load(name, res)
        x = model_input([ov])
        gen = torch.Generator().manual_seed(int(np.random.default_rng([cfg.seed, 3, step]).integers(2**62)))
        enc = self.encoder(x, sample_posterior=cfg.sample_posterior, generator=gen)
        dec = self.decoder(enc.z)
        v = torch.from_numpy(np.array(ov.vertices, np.float32))
        fl = torch.from_numpy(np.array(ov.flags, bool))
        terms = reconstruction_losses(enc, dec, v, fl, cfg.loss)
        lr = learning_rate(cfg, step)
        for g in self.opt.param_groups:
            g["lr"] = lr
        self.opt.zero_grad(set_to_none=True)
        terms["loss"].backward()
        torch.nn.utils.clip_grad_norm_(self.params, cfg.grad_clip)
        self.opt.step()
        loss = float(terms["loss"].detach())
        if not math.isfinite(loss):
            raise FunArtError(f"native SC-VAE training diverged at step {step + 1} on {name} (loss {loss})")
        row = {"step": step, "lr": lr, "resolution": res, "voxels": x.num_voxels, "step_s": time.perf_counter() - t0,
               "elapsed_s": self.elapsed_now()}
        row.update({k: float(t.detach()) for k, t in terms.items()})
        return row

    @torch.no_grad()
    def _eval_row(self) -> dict[str, float]:
        from funart.backbone.features import backbone_from_modules
        from funart.backbone.vae_eval import evaluate_reconstruction

        m = evaluate_reconstruction(backbone_from_modules(self.encoder, self.decoder), self.eval_ovoxels, predicted_structure=False)
        self.encoder.train()
        self.decoder.train()
        return {"step": self.step, "flag_f1": m["flags"]["f1"], "vertex_euclid": m["vertex_euclid_voxels"],
                "vertex_centre_euclid": m["vertex_baseline_centre_euclid_voxels"], "subdiv_acc": m["subdivision"]["accuracy"]}

    def _checkpoint(self, rows, eval_rows) -> None:
        save_checkpoint(self.ckpt, self.encoder, self.decoder, self.opt, self._state())
        write_rows(self.out, rows)
        write_rows(self.out / "eval", eval_rows)

    def _export(self) -> None:
        self.encoder.eval()
        self.decoder.eval()
        extra = exported_training(self._state())
        export_model(self.out / "model", self.encoder, self.decoder, extra=extra)
        if self.cfg.export_every and self.step % self.cfg.export_every == 0:
            export_model(self.out / "snapshots" / f"step_{self.step:06d}", self.encoder, self.decoder, extra=extra)
        self.encoder.train()
        self.decoder.train()


def read_state(run_dir: str | os.PathLike) -> dict[str, Any]:
    """A run folder's checkpoint state.json (step, config, data segments, history)."""
    p = Path(run_dir) / "checkpoint" / "state.json"
    try:
        return json.loads(p.read_text())
    except FileNotFoundError as exc:
        raise InputError(f"training run {run_dir}: no checkpoint/state.json") from exc


def exported_training(state: dict[str, Any]) -> dict[str, Any]:
    """An exported model's training.json from a run's state (the segments without item names)."""
    return {"steps": state["step"], "elapsed_s": round(state["elapsed_s"], 1), "config": state["config"], "data": state["data"],
            "data_segments": [{k: v for k, v in s.items() if k != "names"} for s in state["data_segments"]]}


def export_run(run_dir: str | os.PathLike, out_dir: str | os.PathLike) -> int:
    """Export a run's latest checkpoint as a model folder (RUN/model's layout), also while the run
    goes on (the trainer replaces the checkpoint atomically: a read that straddles a replacement
    is retried). Returns the step exported."""
    ckpt = Path(run_dir) / "checkpoint"
    read_state(run_dir)  # a folder that is no run fails here, once
    problem = "the checkpoint kept changing while it was read"
    for attempt in range(3):
        try:
            state = read_state(run_dir)
            encoder, decoder = build_models(TrainConfig.from_dict(state["config"]))
            loaded = load_model_weights(ckpt, encoder, decoder)
            if loaded["step"] == state["step"] == read_state(run_dir)["step"]:
                export_model(out_dir, encoder.eval(), decoder.eval(), extra=exported_training(state))
                return int(state["step"])
        except InputError as exc:  # caught mid-replacement
            problem = str(exc)
        time.sleep(1.0 + attempt)
    raise InputError(f"training run {run_dir}: {problem}; try again")
