"""Inference: ``PartPredictor`` runs a loaded decoder on one object's tokens and returns the
predicted ``ArticulatedObject`` (object frame, m).

The steps live in their own modules: ``funart.model.decoding`` (outputs -> kept queries, mask NMS),
``funart.model.masks`` (token -> voxel masks, FIE ownership), ``funart.model.superpoints`` (each
query's voxel probabilities averaged over geometric superpoints before thresholding, unless
``InferenceConfig.superpoints`` is None), ``funart.model.assemble`` (tau^-1, joints, grasp frames,
names; ``funart.model.labelling`` for labels).

Bad input: an object with fewer than ``min_voxels`` voxels or a flat sheet (smallest principal
standard deviation of its canonical positions below ``min_thickness``) gives an empty object
whose ``extras["prediction"]`` says why (``degenerate_reason``); a feature width the model was
not built for raises ModelError.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from funart.errors import ModelError
from funart.model.assemble import assemble_object, empty_object
from funart.model.decoding import InferenceConfig, StageArrays, decode_queries
from funart.model.labelling import HeadLabeller, LabelFrame, Labeller
from funart.model.masks import cell_probabilities, pooled_token_logits
from funart.model.superpoints import pool_cell_probs, superpoints
from funart.scene.objects import ArticulatedObject

log = logging.getLogger(__name__)


def degenerate_reason(positions: np.ndarray, num_latent: int, config: InferenceConfig = InferenceConfig()) -> str | None:
    """Why an object cannot be predicted (None if it can): too few voxels, no latents, a flat sheet."""
    n = len(positions)
    if n < config.min_voxels:
        return f"too few voxels: {n} < {config.min_voxels}"
    if num_latent == 0:
        return "no latent (Z) tokens"
    centred = np.asarray(positions, dtype=np.float64) - np.mean(positions, axis=0)
    sv = np.linalg.svd(centred, compute_uv=False) / np.sqrt(n)
    if sv[-1] < config.min_thickness:
        return f"flat sheet: smallest principal std {sv[-1]:.2e} < {config.min_thickness:g} canonical units"
    return None


@dataclass(frozen=True)
class QueryMasks:
    """One forward pass: the sampled tokens, the final-stage outputs (mask logits pooled over
    superpoints when the config says so) and every query's (K, V) cell probabilities."""

    selection: object
    """the ``TokenSelection`` fed to the model."""
    stage: StageArrays
    cell_probs: np.ndarray
    superpoints: np.ndarray | None
    """(V,) superpoint id per cell, None without pooling."""


class PartPredictor:
    """A loaded model plus the inference settings: ObjectTokens -> predicted ArticulatedObject."""

    def __init__(self, model, device=None, config: InferenceConfig = InferenceConfig(), labeller: Labeller | None = None):
        import torch

        self.device = device if device is not None else next(model.parameters()).device
        self.model = model.to(self.device).eval()
        self.config = config
        self.labeller = labeller or HeadLabeller()
        self._autocast = dict(device_type="cuda", dtype=torch.bfloat16) if torch.device(self.device).type == "cuda" else None

    @classmethod
    def from_weights(cls, path, preset: str | None = None, device: str = "auto", **kwargs) -> "PartPredictor":
        from funart.model.checkpoint import load_weights
        from funart.model.config import resolve_device

        dev = resolve_device(device)
        return cls(load_weights(path, preset, dev), dev, **kwargs)

    @property
    def cfg(self):
        return self.model.cfg

    def predict(
        self,
        tokens,
        name: str = "object0",
        category: str = "object",
        T_world_obj: np.ndarray | None = None,
        frames: list[LabelFrame] | None = None,
    ) -> ArticulatedObject:
        """Predict one object's parts, joints and FIEs (object frame, m)."""
        cfg = self.cfg
        if tokens.f0.shape[1] != cfg.f0_dim or tokens.z.shape[1] != cfg.z_dim:
            raise ModelError(
                f"object {name}: features have {tokens.f0.shape[1]} F0 / {tokens.z.shape[1]} Z channels, "
                f"model preset {cfg.name!r} expects {cfg.f0_dim} / {cfg.z_dim}"
            )
        reason = degenerate_reason(tokens.f0_pos, tokens.num_latent, self.config)
        if reason is not None:
            return empty_object(name, category, reason, T_world_obj, preset=cfg.name)
        qm = self.query_masks(tokens)
        preds = decode_queries(qm.stage, self.config)
        info = {"preset": cfg.name, "surface_tokens": int(len(qm.selection.surface_index)), "queries_kept": [p.query for p in preds]}
        if qm.superpoints is not None:
            info["superpoints"] = int(qm.superpoints.max()) + 1 if len(qm.superpoints) else 0
        return assemble_object(
            preds, qm.selection.f0_pos, tokens.target_pos, tokens.canon, name, category, T_world_obj, self.labeller, frames, self.config,
            info=info, cell_masks=qm.cell_probs > self.config.mask_threshold,
        )

    def query_masks(self, tokens) -> QueryMasks:
        """Run the model on ``tokens`` (token selection of the config / preset) and give every
        query's cell probabilities, pooled over superpoints when ``config.superpoints`` is set."""
        import torch

        from funart.model.tokens import collate_tokens, select_tokens

        cfg = self.cfg
        sel = select_tokens(tokens, self.config.num_surface_tokens or cfg.num_surface_tokens, cfg.num_latent_tokens)
        batch = collate_tokens([sel], self.device)
        with torch.inference_mode():
            if self._autocast:
                with torch.autocast(**self._autocast):
                    out = self.model(batch)
            else:
                out = self.model(batch)
        stage = StageArrays.from_stage(out.final, 0)
        probs = cell_probabilities(sel.f0_pos, stage.mask_logits, tokens.target_pos)
        if self.config.superpoints is None:
            return QueryMasks(sel, stage, probs, None)
        labels = superpoints(tokens.target_pos, self.config.superpoints)
        probs = pool_cell_probs(probs, labels)
        stage = replace(stage, mask_logits=pooled_token_logits(probs, tokens.target_pos, sel.f0_pos))
        return QueryMasks(sel, stage, probs, labels)


__all__ = ["InferenceConfig", "PartPredictor", "QueryMasks", "degenerate_reason"]
