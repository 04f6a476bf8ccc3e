"""The training loop: AdamW, warm-up + cosine schedule, gradient accumulation, motion-loss warm-up,
bf16 autocast on CUDA (fp32 on CPU), per-epoch validation, curves, resumable checkpoints.

Run folder layout::

    config.json              model config, train config, loss weights
    checkpoints/last/        resumable checkpoint (funart.train.checkpoint), every checkpoint_every epochs
    checkpoints/best/        the epoch with the lowest validation loss (when there is validation data)
    model.safetensors        final weights (funart.model.checkpoint format)
    curves.csv / .json / .png

Determinism: the epoch's shuffle comes from numpy Generator([seed, epoch]) and torch is seeded
with (seed, epoch) at the start of every epoch, so a run resumed from a checkpoint continues
exactly as the uninterrupted run would (on the same device and library versions).
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from funart.errors import ConfigError
from funart.fsio import atomic_write_text
from funart.model.checkpoint import save_weights
from funart.model.config import ModelConfig, resolve_device
from funart.model.criterion import Criterion
from funart.model.inference import InferenceConfig
from funart.model.losses import LossWeights, motion_warmup
from funart.model.predictor import FunArtPredictor
from funart.progress import progress_bar
from funart.train.checkpoint import load_training_checkpoint, save_training_checkpoint
from funart.train.config import TrainConfig
from funart.train.curves import _clean, write_curves
from funart.train.data import PreparedExample, TrainingExample, collate, prepare_example, resample_example
from funart.train.metrics import MetricAccumulator
from funart.train.schedule import cosine_lr

log = logging.getLogger(__name__)


@dataclass
class TrainResult:
    run_dir: Path
    model: FunArtPredictor
    history: list[dict]
    start_epoch: int
    """first epoch trained by this call (> 0 when resumed)."""


LEGACY_LOSS_FIELDS = {"score_unmatched": False, "origin_parts": "rotational"}
"""LossWeights fields added after runs were saved, with the values those runs trained with."""
LEGACY_TRAIN_FIELDS = {"micro_batch_size": 4}
"""TrainConfig fields added after runs were saved (runs of batch <= 4 computed in one pass)."""


def parameter_groups(model: torch.nn.Module, weight_decay: float) -> list[dict]:
    """Weight decay on matrices only (not on biases, norms or embeddings)."""
    decay, no_decay = [], []
    embeddings = {id(m.weight) for m in model.modules() if isinstance(m, torch.nn.Embedding)}
    for p in model.parameters():
        (no_decay if p.ndim < 2 or id(p) in embeddings else decay).append(p)
    return [{"params": decay, "weight_decay": weight_decay}, {"params": no_decay, "weight_decay": 0.0}]


def _batches(n: int, batch_size: int, rng: np.random.Generator) -> list[np.ndarray]:
    order = rng.permutation(n)
    return [order[i : i + batch_size] for i in range(0, n, batch_size)]


class Trainer:
    def __init__(
        self,
        model_cfg: ModelConfig,
        train_cfg: TrainConfig = TrainConfig(),
        loss_weights: LossWeights = LossWeights(),
        inference_cfg: InferenceConfig = InferenceConfig(),
    ):
        self.model_cfg = model_cfg
        self.cfg = train_cfg
        self.weights = loss_weights
        self.inference_cfg = inference_cfg
        self.device = resolve_device(train_cfg.device)
        self.criterion = Criterion(loss_weights)
        self.amp = train_cfg.amp and self.device.type == "cuda" and torch.cuda.is_bf16_supported()

    def _autocast(self):
        if self.amp:
            return torch.autocast(device_type="cuda", dtype=torch.bfloat16)
        return torch.autocast(device_type=self.device.type, enabled=False)

    def prepare(self, examples: list[TrainingExample]) -> list[PreparedExample]:
        t0 = time.perf_counter()
        out = [prepare_example(e, self.model_cfg) for e in examples]
        log.info("prepared %d examples (token selection) in %.1f s", len(out), time.perf_counter() - t0)
        return out

    def new_model(self) -> tuple[FunArtPredictor, torch.optim.AdamW]:
        torch.manual_seed(self.cfg.seed)
        model = FunArtPredictor(self.model_cfg).to(self.device)
        opt = torch.optim.AdamW(parameter_groups(model, self.cfg.weight_decay), lr=self.cfg.lr)
        return model, opt

    def train_epoch(self, model, opt, data: list[PreparedExample], epoch: int, global_step: int, total_steps: int,
                    raw: list[TrainingExample] | None = None, on_step: Callable[[str], None] | None = None) -> tuple[dict, int]:
        """One epoch over ``data``: one optimiser step per batch of ``cfg.batch_size``, computed in
        micro-batches of ``cfg.micro_batch_size`` whose losses are weighted by their share of the
        batch's examples (gradient accumulation). raw: the TrainingExamples behind ``data`` (same
        order), needed when ``cfg.token_resample`` > 0 to redraw their tokens. on_step: called
        after every optimiser step (a progress bar's ``advance``)."""
        cfg = self.cfg
        model.train()
        torch.manual_seed(cfg.seed * 100_003 + epoch)
        batches = _batches(len(data), cfg.batch_size, np.random.default_rng([cfg.seed, epoch]))
        if cfg.token_resample > 0 and (raw is None or len(raw) != len(data)):
            raise ConfigError("Trainer.train_epoch: token_resample needs the raw training examples, one per prepared example")
        resample_rng = np.random.default_rng([cfg.seed, epoch, 1])
        micro = [[b[i : i + cfg.micro_batch_size] for i in range(0, len(b), cfg.micro_batch_size)] for b in batches]
        n_micro = sum(len(m) for m in micro)
        sums: dict[str, float] = {}
        done = 0
        for group in micro:
            lr = cosine_lr(global_step, total_steps, cfg.lr, cfg.warmup_steps, cfg.min_lr_ratio)
            for g in opt.param_groups:
                g["lr"] = lr
            opt.zero_grad(set_to_none=True)
            n_group = sum(len(idx) for idx in group)
            for idx in group:
                motion = motion_warmup(epoch + done / n_micro, cfg.motion_warmup_epochs)
                chosen = [resample_example(raw[j], self.model_cfg, resample_rng) if cfg.token_resample > 0 and resample_rng.random() < cfg.token_resample
                          else data[j] for j in idx]
                tokens, targets = collate(chosen, self.device)
                with self._autocast():
                    out = model(tokens)
                losses = self.criterion(out, targets, motion_scale=motion)
                (losses.total * (len(idx) / n_group)).backward()
                done += 1
                for k, v in losses.as_floats().items():
                    sums[k] = sums.get(k, 0.0) + v
            if cfg.grad_clip_norm:
                torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip_norm)
            opt.step()
            global_step += 1
            if on_step is not None:
                on_step(f"epoch {epoch + 1}/{cfg.epochs}, loss {sums['total'] / done:.4f}")
            if cfg.log_every and global_step % cfg.log_every == 0:
                log.info("step %d (epoch %d, lr %.2e): train total %.4f, dice %.4f", global_step, epoch, lr, sums["total"] / done, sums["dice"] / done)
        record = {f"train_{k}": v / n_micro for k, v in sums.items()}
        record["lr"] = lr
        record["motion_scale"] = motion
        return record, global_step

    @torch.no_grad()
    def evaluate(self, model, data: list[PreparedExample]) -> dict:
        """Validation loss (motion weights at 1) and metrics, as ``val_*`` keys."""
        model.eval()
        acc = MetricAccumulator()
        sums: dict[str, float] = {}
        n = 0
        for i in range(0, len(data), self.cfg.batch_size):
            tokens, targets = collate(data[i : i + self.cfg.batch_size], self.device)
            with self._autocast():
                out = model(tokens)
            losses = self.criterion(out, targets, motion_scale=1.0)
            for k, v in losses.as_floats().items():
                sums[k] = sums.get(k, 0.0) + v * len(targets)
            n += len(targets)
            acc.add(out.final, targets, losses.matches, self.inference_cfg)
        return {**{f"val_{k}": v / max(n, 1) for k, v in sums.items()}, **{f"val_{k}": v for k, v in acc.summary().items()}}

    def fit(
        self,
        train: list[TrainingExample],
        val: list[TrainingExample] | None,
        run_dir: str | Path,
        resume: bool = True,
        stop_after: int | None = None,
        init_from: str | Path | None = None,
        progress: bool = False,
    ) -> TrainResult:
        """Train for ``cfg.epochs`` epochs (continuing from run_dir/checkpoints/last when ``resume``).

        stop_after: train at most this many epochs in this call and return (the run stays
        resumable: a later call continues where this one stopped, on the same schedule).
        init_from: a training checkpoint folder (another run's checkpoints/last) to warm-start a
        NEW run from: its weights and optimiser moments, this run's own schedule from step 0
        (a warm restart); or a weights file (e.g. the shipped predictor) for its weights alone,
        with fresh AdamW moments. Ignored when run_dir already has a checkpoint to resume.
        progress: a bar over this call's optimiser steps (on a terminal only, ``funart.progress``).
        """
        if not train:
            raise ConfigError("Trainer.fit: no training examples")
        run_dir = Path(run_dir)
        cfg = self.cfg
        if cfg.torch_threads:
            torch.set_num_threads(cfg.torch_threads)
        train_data, val_data = self.prepare(train), self.prepare(val or [])
        model, opt = self.new_model()
        steps_per_epoch = math.ceil(len(train_data) / cfg.batch_size)
        total_steps = cfg.epochs * steps_per_epoch
        start_epoch, global_step, history, best = 0, 0, [], float("inf")
        last = run_dir / "checkpoints" / "last"
        if resume and (last / "state.json").is_file():
            state = load_training_checkpoint(last, model, opt)
            start_epoch, global_step = state["epoch"] + 1, state["global_step"]
            history, best = state.get("history", []), state.get("best_val", float("inf")) or float("inf")
            saved_weights = state.get("loss_weights")
            if saved_weights is not None and {**LossWeights().__dict__, **LEGACY_LOSS_FIELDS, **saved_weights} != self.weights.__dict__:
                raise ConfigError(f"{run_dir}: the run was trained with loss weights {saved_weights}, this call passes {self.weights.__dict__}; "
                                  "resume with the same weights or start a new run (init_from warm-starts one)")
            saved_cfg = state.get("train_config")
            if saved_cfg is not None and {**TrainConfig().to_dict(), **LEGACY_TRAIN_FIELDS, **saved_cfg} != cfg.to_dict():
                log.warning("resuming %s with a different train config: %s (saved) vs %s", run_dir, saved_cfg, cfg.to_dict())
            if state.get("num_train", len(train_data)) != len(train_data):
                raise ConfigError(f"{run_dir}: the run was trained on {state['num_train']} examples per epoch, this call passes {len(train_data)}; "
                                  "the schedule depends on it: resume with the same examples or start a new run (init_from warm-starts one)")
            log.info("resumed %s at epoch %d (step %d)", run_dir, start_epoch, global_step)
            if init_from is not None:
                log.warning("%s has a checkpoint to resume: init_from=%s is ignored", run_dir, init_from)
        elif init_from is not None:
            load_training_checkpoint(init_from, model, opt, warm_start=True)
            for group, fresh in zip(opt.param_groups, parameter_groups(model, cfg.weight_decay)):
                group["weight_decay"] = fresh["weight_decay"]  # this run's settings, not the checkpoint's
            log.info("warm start of %s from %s (new schedule from step 0)", run_dir, init_from)
        atomic_write_text(
            run_dir / "config.json",
            json.dumps({"model": self.model_cfg.to_dict(), "train": cfg.to_dict(), "loss_weights": self.weights.__dict__,
                        "num_train": len(train_data), "num_val": len(val_data), "device": str(self.device), "amp_bf16": self.amp,
                        "init_from": str(init_from) if init_from else None, "train_examples": [e.name for e in train_data]}, indent=1),
        )
        end_epoch = cfg.epochs if stop_after is None else min(cfg.epochs, start_epoch + stop_after)
        with progress_bar(end_epoch * steps_per_epoch, "train", enabled=progress, completed=global_step) as advance:
            for epoch in range(start_epoch, end_epoch):
                t0 = time.perf_counter()
                record, global_step = self.train_epoch(model, opt, train_data, epoch, global_step, total_steps, raw=train, on_step=advance)
                record = {"epoch": epoch, "step": global_step, **record}
                if val_data and ((epoch + 1) % cfg.eval_every == 0 or epoch == cfg.epochs - 1):
                    record.update(self.evaluate(model, val_data))
                record["epoch_s"] = time.perf_counter() - t0
                record = {k: _clean(v) for k, v in record.items()}
                history.append(record)
                log.info("epoch %d: train %.4f%s (%.1f s)", epoch, record["train_total"],
                         f", val {record['val_total']:.4f}" if "val_total" in record else "", record["epoch_s"])
                state = {"epoch": epoch, "global_step": global_step, "history": history, "train_config": cfg.to_dict(), "num_train": len(train_data),
                         "loss_weights": self.weights.__dict__, "scheduler": {"name": "cosine_lr", "step": global_step, "total_steps": total_steps}}
                if "val_total" in record and record["val_total"] < best:
                    best = record["val_total"]
                    save_training_checkpoint(run_dir / "checkpoints" / "best", model, opt, {**state, "best_val": best})
                state["best_val"] = best if math.isfinite(best) else None
                if (epoch + 1) % cfg.checkpoint_every == 0 or epoch in (cfg.epochs - 1, end_epoch - 1):
                    save_training_checkpoint(last, model, opt, state)
                write_curves(history, run_dir, plot=(epoch + 1) % cfg.plot_every == 0 or epoch in (cfg.epochs - 1, end_epoch - 1))
        if end_epoch == cfg.epochs:
            save_weights(model, run_dir / "model.safetensors")
        return TrainResult(run_dir, model, history, start_epoch)
