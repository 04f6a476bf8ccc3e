"""Model weights on disk: one safetensors file whose metadata carries the model config.

    metadata: {"format": "funart.predictor", "version": "1", "config": <ModelConfig JSON>}

Loading checks the format, the config against the requested preset and every tensor name and
shape; any mismatch or a corrupted file raises ModelError naming the file and what was expected.
Nothing is unpickled.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import torch

from funart.errors import ConfigError, ModelError, listed, shown
from funart.fsio import atomic_write_bytes
from funart.model.config import TRAINING_ONLY_FIELDS, ModelConfig, get_preset
from funart.model.predictor import FunArtPredictor

log = logging.getLogger(__name__)

WEIGHTS_FORMAT = "funart.predictor"
WEIGHTS_VERSION = "1"


def state_dict_bytes(tensors: dict[str, torch.Tensor], metadata: dict[str, str]) -> bytes:
    """safetensors bytes of CPU, contiguous copies of ``tensors``."""
    from safetensors.torch import save

    return save({k: v.detach().to("cpu").contiguous().clone() for k, v in tensors.items()}, metadata=metadata)


def save_weights(model: FunArtPredictor, path: str | Path, extra_metadata: dict[str, str] | None = None) -> Path:
    """Write the model's weights and config to ``path`` (.safetensors), atomically."""
    path = Path(path)
    metadata = {"format": WEIGHTS_FORMAT, "version": WEIGHTS_VERSION, "config": json.dumps(model.cfg.to_dict(), sort_keys=True)}
    metadata.update(extra_metadata or {})
    atomic_write_bytes(path, state_dict_bytes(model.state_dict(), metadata))
    return path


def read_safetensors(path: str | Path) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    """(tensors on CPU, metadata) of a safetensors file; ModelError when missing or unreadable."""
    from safetensors import safe_open

    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: checkpoint file does not exist")
    try:
        with safe_open(str(path), framework="pt", device="cpu") as fh:
            metadata = dict(fh.metadata() or {})
            tensors = {k: fh.get_tensor(k) for k in fh.keys()}
    except Exception as exc:  # safetensors raises SafetensorError, OSError, ValueError on damaged files
        raise ModelError(f"{path}: not a readable safetensors checkpoint (corrupted or truncated?): {exc}") from None
    return tensors, metadata


def read_weights_config(path: str | Path, metadata: dict[str, str]) -> ModelConfig:
    if metadata.get("format") != WEIGHTS_FORMAT:
        raise ModelError(f"{path}: metadata format is {shown(metadata.get('format'))}, expected {shown(WEIGHTS_FORMAT)} (not a FunArt predictor checkpoint)")
    if metadata.get("version") != WEIGHTS_VERSION:
        raise ModelError(f"{path}: checkpoint version {shown(metadata.get('version'))}, this FunArt reads version {shown(WEIGHTS_VERSION)}")
    try:
        return ModelConfig.from_dict(json.loads(metadata["config"]))
    except (KeyError, json.JSONDecodeError, ConfigError) as exc:
        raise ModelError(f"{path}: the model config in the checkpoint metadata is missing or invalid: {exc}") from None


def load_state_into(model: torch.nn.Module, tensors: dict[str, torch.Tensor], where: str) -> None:
    """Copy ``tensors`` into ``model``, requiring exactly its parameter names and shapes."""
    expected = model.state_dict()
    missing = sorted(set(expected) - set(tensors))
    unexpected = sorted(set(tensors) - set(expected))
    if missing or unexpected:
        raise ModelError(f"{where}: tensors do not match the model: missing {listed(missing[:5])}{'...' if len(missing) > 5 else ''}, unexpected {listed(unexpected[:5])}{'...' if len(unexpected) > 5 else ''}")
    for name, value in tensors.items():
        if tuple(value.shape) != tuple(expected[name].shape):
            raise ModelError(f"{where}: tensor {name!r} has shape {tuple(value.shape)}, the model expects {tuple(expected[name].shape)}")
        if not torch.isfinite(value).all():
            raise ModelError(f"{where}: tensor {name!r} contains non-finite values")
    model.load_state_dict(tensors, strict=True)


def load_weights(path: str | Path, preset: str | ModelConfig | None = None, device="cpu") -> FunArtPredictor:
    """A FunArtPredictor (eval mode, on ``device``) from a weights file.

    preset: when given (a preset name or a config), the checkpoint's config must equal it up to
    ``TRAINING_ONLY_FIELDS`` (the model keeps the checkpoint's values of those; dropout has no
    effect in eval mode); a mismatch raises ModelError naming both presets and the differing fields.
    """
    tensors, metadata = read_safetensors(path)
    cfg = read_weights_config(path, metadata)
    if preset is not None:
        want = get_preset(preset) if isinstance(preset, str) else preset
        # training-only fields (dropout) do not change the network a checkpoint loads into
        diff = {k: (cfg.to_dict()[k], v) for k, v in want.to_dict().items() if cfg.to_dict().get(k) != v and k not in TRAINING_ONLY_FIELDS}
        if diff:
            raise ModelError(
                f"{path}: checkpoint was made with model preset {cfg.name!r}, but preset {want.name!r} was requested "
                f"(differing fields, checkpoint vs requested: {diff}); pass --preset {cfg.name} or other weights"
            )
    model = FunArtPredictor(cfg)
    load_state_into(model, tensors, str(path))
    log.info("loaded %s (preset %s, %d parameters)", path, cfg.name, model.num_parameters())
    return model.to(device).eval()
