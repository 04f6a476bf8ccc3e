"""The training stage of ``funart train``: one recipe stage -> one resumable run folder.

``SelectionTrainer`` reads each example's token selection from the features stage (the same
deterministic ``select_tokens`` result) instead of re-running FPS on every start; the
selection files are found in the example's own split folder, named explicitly. ``fit_stage``
trains a stage on the recipe's "train" split, validating on every other split, warm-started
from the previous stage when the stage says ``init_from = "previous"``.
"""

from __future__ import annotations

import logging
import re
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from funart.errors import ConfigError
from funart.train.loop import Trainer

log = logging.getLogger(__name__)


class SelectionTrainer(Trainer):
    """A Trainer whose token selections come from ``selections`` (example name -> .sel.npz)."""

    def __init__(self, model_cfg, train_cfg=None, loss_weights=None, inference_cfg=None, *, selections: Mapping[str, Path]):
        kw = {k: v for k, v in (("train_cfg", train_cfg), ("loss_weights", loss_weights), ("inference_cfg", inference_cfg)) if v is not None}
        super().__init__(model_cfg, **kw)
        self.selections = dict(selections)

    def prepare(self, examples):
        from funart.fsio import read_npz
        from funart.model.targets import object_targets
        from funart.model.tokens import SelectedTokens
        from funart.train.data import PreparedExample

        out = []
        N, L = self.model_cfg.num_surface_tokens, self.model_cfg.num_latent_tokens
        for e in examples:
            path = self.selections.get(e.name)
            if path is None:
                raise ConfigError(f"{e.name}: no stored token selection; run funart train features")
            s = read_npz(path)
            if int(s["num_surface"].reshape(-1)[0]) < N or int(s["num_latent"].reshape(-1)[0]) < L:
                raise ConfigError(f"{path}: cached selection has fewer than N = {N} / L = {L} tokens; rerun funart train features")
            # farthest-point sampling returns its samples in sampling order, so the first N of
            # a cached N' >= N selection are exactly the N-sample FPS (same for L)
            sel = SelectedTokens.take(e.tokens, s["surface_index"].astype(np.int64)[:N], s["latent_index"].astype(np.int64)[:L])
            out.append(PreparedExample(e.name, sel, object_targets(e.instances, e.part_instance, e.fie_instance, sel.surface_index)))
        return out


def selections_in(work: Path, splits) -> dict[str, Path]:
    """Example name -> its selection file, over the given split folders."""
    out = {}
    for split in splits:
        for p in sorted((work / "examples" / split).glob("*.sel.npz")):
            out[p.name[: -len(".sel.npz")]] = p
    return out


def keep_train_example(name: str, recon_scenes="all", pm_scaled: int = 0) -> bool:
    """GT-mesh examples, except stretched PM copies (``pm_<id>_a<k>_y<yaw>``, mirrored ``_m`` and
    yaw-jittered ``_j<deg>`` ones too; the extra set's ``pmx_`` copies alike) with k >= ``pm_scaled``;
    reconstructed ones (``rc_s<scene>_<object>``, ``funart train recon``) when their scene is in
    ``recon_scenes`` ("all", "none", "A:B" or a list of integers and "A:B" ranges)."""
    from funart.train.sources import parse_range

    stretched = re.fullmatch(r"pmx?_\d+_a(\d+)_y\d(?:_m)?(?:_j-?\d+)?", name)
    if stretched:
        return int(stretched.group(1)) < pm_scaled
    if not name.startswith("rc_") or recon_scenes == "all":
        return True
    if recon_scenes == "none":
        return False
    return int(name.split("_")[1][1:]) in set(parse_range(recon_scenes, "recon_scenes"))


def repeat_pm(examples: list, times: int, name=lambda e: e.name) -> list:
    """Every PartNet-Mobility example (``pm_*``, stretched copies included) ``times`` times, in
    place: without copies the PM examples are a small share of the training set."""
    if isinstance(times, bool) or not isinstance(times, int) or times < 1:
        raise ConfigError(f"repeat_pm: expected an integer >= 1, got {times!r}")
    return [e for e in examples for _ in range(times if name(e).startswith("pm_") else 1)]


def loss_weights(overrides: dict | None = None):
    """The default LossWeights with a stage's ``loss`` overrides."""
    from funart.model.losses import LossWeights

    try:
        return LossWeights(**(overrides or {}))
    except TypeError as exc:
        raise ConfigError(f"loss: {exc}") from None


def init_path(recipe, stage, work: Path) -> Path | None:
    """Where a stage warm-starts from: the previous stage's last checkpoint, a path, or nothing."""
    if stage.init_from is None:
        return None
    if stage.init_from == "previous":
        prev = recipe.previous(stage)
        if prev is None:
            raise ConfigError(f"{recipe.path}: stage {stage.name!r} has init_from = 'previous' but is the first stage")
        return work / prev.name / "checkpoints" / "last"
    return Path(stage.init_from)


def fit_stage(recipe, stage_name: str, work: Path, init_from: Path | None = None, progress: bool = False):
    """Train one stage (resumable); returns the ``TrainResult``. progress: a bar over its
    optimiser steps (on a terminal only)."""
    import torch

    from funart.train.prepare import check_one_backbone, model_config, split_examples

    stage = recipe.stage(stage_name)
    check_one_backbone(work, ["train", *recipe.val_splits])
    torch.set_num_threads(stage.train.torch_threads or 1)
    cfg = model_config(recipe.preset, stage.model)
    train = repeat_pm([e for e in split_examples(work, "train") if keep_train_example(e.name, stage.recon_scenes, stage.pm_scaled)],
                      stage.repeat_pm)
    val = [e for split in recipe.val_splits for e in split_examples(work, split)]
    if not train:
        raise ConfigError(f"{work / 'examples' / 'train'}: no training examples (run funart train prepare / features / recon)")
    trainer = SelectionTrainer(cfg, stage.train, loss_weights(stage.loss), selections=selections_in(work, ["train", *recipe.val_splits]))
    log.info("stage %s: train %d examples, val %d; model %s; %s; loss %s", stage.name, len(train), len(val), cfg, stage.train, trainer.weights)
    t0 = time.perf_counter()
    start = init_from if init_from is not None else init_path(recipe, stage, work)
    result = trainer.fit(train, val, work / stage.name, resume=True, stop_after=stage.stop_after, init_from=start, progress=progress)
    log.info("fit returned after %.0f s: epochs %d..%d", time.perf_counter() - t0, result.start_epoch, len(result.history) - 1)
    return result
