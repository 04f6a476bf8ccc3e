"""Training configuration (frozen; saved next to every run).

The defaults are the seed paper's optimisation: AdamW, lr 1e-3, weight decay 0.05, cosine decay,
batch 64, 60 epochs, motion-loss warm-up over 10 epochs, no learning-rate warm-up, no clipping
(assets/predictor/MODEL_CARD.md, "Recipe", says where a shipped run differs and why).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from funart.errors import ConfigError, shown


@dataclass(frozen=True)
class TrainConfig:
    epochs: int = 60
    batch_size: int = 64
    """examples per optimiser step (the learning-rate schedule counts optimiser steps)."""
    micro_batch_size: int = 4
    """examples per forward / backward pass: a batch is computed in chunks of this many and their
    gradients averaged (gradient accumulation), so the paper's batch of 64 fits a CPU."""
    lr: float = 1e-3
    """peak AdamW learning rate."""
    weight_decay: float = 0.05
    warmup_steps: int = 0
    """linear learning-rate warm-up steps before the cosine decay (0: none, the paper)."""
    min_lr_ratio: float = 0.0
    """the cosine decays to lr * min_lr_ratio at the last step."""
    motion_warmup_epochs: float = 10.0
    """motion-loss weights ramp linearly 0 -> 1 over these (fractional) epochs."""
    grad_clip_norm: float | None = None
    """clip the gradient's global norm to this (None: no clipping, the paper)."""
    seed: int = 0
    device: str = "auto"
    amp: bool = True
    """bf16 autocast where supported (CUDA); CPU always runs fp32."""
    eval_every: int = 1
    """validate every this many epochs (and after the last)."""
    checkpoint_every: int = 1
    """save checkpoints/last every this many epochs (and after the last)."""
    torch_threads: int | None = None
    """intra-op CPU threads for the run (None = torch's default); 1 is much faster on a busy
    shared machine (the thread pool's barriers stall when other processes hold the cores)."""
    log_every: int = 0
    """log the running epoch-mean train loss every this many steps (0 = once per epoch only)."""
    plot_every: int = 5
    """redraw curves.png every this many epochs (and after the last); CSV / JSON every epoch."""
    token_resample: float = 0.0
    """probability that a training example's tokens are redrawn for an epoch (FPS from a random
    start over a random row pool, ``funart.train.data.resample_example``) instead of its fixed FPS
    selection: augmentation against memorising one token set per object. 0 = off (the seed)."""

    def __post_init__(self) -> None:
        for name in ("epochs", "batch_size", "micro_batch_size", "eval_every", "checkpoint_every", "plot_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"TrainConfig.{name}: expected a positive integer, got {shown(v)}")
        if isinstance(self.log_every, bool) or not isinstance(self.log_every, int) or self.log_every < 0:
            raise ConfigError(f"TrainConfig.log_every: expected an integer >= 0, got {self.log_every!r}")
        if not self.lr > 0 or self.weight_decay < 0 or not 0 <= self.min_lr_ratio <= 1 or self.warmup_steps < 0:
            raise ConfigError(f"TrainConfig: invalid optimiser settings lr={self.lr}, weight_decay={self.weight_decay}, min_lr_ratio={self.min_lr_ratio}, warmup_steps={self.warmup_steps}")

        if isinstance(self.token_resample, bool) or not isinstance(self.token_resample, (int, float)) or not 0 <= self.token_resample <= 1:
            raise ConfigError(f"TrainConfig.token_resample: expected a probability in [0, 1], got {self.token_resample!r}")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)
