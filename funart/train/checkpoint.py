"""Resumable training checkpoints: a folder written atomically.

    model.safetensors      weights + model config (funart.model.checkpoint format; loadable alone)
    optimizer.safetensors  optimiser tensors, keys "state/<param index>/<name>"
    state.json             epoch, global step, optimiser param groups and scalar state,
                           scheduler state, train config, loss weights, curve history

Nothing is pickled; loading validates every piece and raises ModelError naming the file.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import torch

from funart.errors import ModelError
from funart.fsio import atomic_output_dir, atomic_write_bytes
from funart.model.checkpoint import load_state_into, read_safetensors, read_weights_config, save_weights, state_dict_bytes
from funart.model.predictor import FunArtPredictor
from funart.outputs import adopt_pre_manifest_output

log = logging.getLogger(__name__)

STATE_FILE = "state.json"
MODEL_FILE = "model.safetensors"
OPTIMIZER_FILE = "optimizer.safetensors"


def optimizer_to_files(optimizer: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict]:
    """Split an optimiser state_dict into tensors and a JSON-able remainder."""
    sd = optimizer.state_dict()
    tensors: dict[str, torch.Tensor] = {}
    scalars: dict[str, dict] = {}
    for idx, per_param in sd["state"].items():
        for name, value in per_param.items():
            if torch.is_tensor(value):
                tensors[f"state/{idx}/{name}"] = value
            else:
                scalars.setdefault(str(idx), {})[name] = value
    groups = [{k: (list(v) if isinstance(v, tuple) else v) for k, v in g.items()} for g in sd["param_groups"]]
    return tensors, {"param_groups": groups, "scalar_state": scalars}


def optimizer_from_files(optimizer: torch.optim.Optimizer, tensors: dict[str, torch.Tensor], meta: dict, where: str) -> None:
    state: dict[int, dict] = {}
    try:
        for key, value in tensors.items():
            _, idx, name = key.split("/", 2)
            state.setdefault(int(idx), {})[name] = value
        for idx, values in meta["scalar_state"].items():
            state.setdefault(int(idx), {}).update(values)
        groups = [{k: (tuple(v) if k == "betas" else v) for k, v in g.items()} for g in meta["param_groups"]]
        optimizer.load_state_dict({"state": state, "param_groups": groups})
    except (KeyError, ValueError, TypeError) as exc:
        raise ModelError(f"{where}: optimiser state does not match this optimiser: {exc}") from None


def save_training_checkpoint(folder: str | Path, model: FunArtPredictor, optimizer: torch.optim.Optimizer, state: dict) -> Path:
    """Write the checkpoint folder atomically; ``state`` must be JSON-serialisable."""
    folder = Path(folder)
    tensors, opt_meta = optimizer_to_files(optimizer)
    text = json.dumps({**state, "optimizer": opt_meta}, indent=1, sort_keys=True)
    adopt_pre_manifest_output(folder, (STATE_FILE, MODEL_FILE, OPTIMIZER_FILE), "a training checkpoint")
    with atomic_output_dir(folder) as tmp:
        save_weights(model, tmp / MODEL_FILE)
        atomic_write_bytes(tmp / OPTIMIZER_FILE, state_dict_bytes(tensors, {"format": "funart.optimizer"}))
        atomic_write_bytes(tmp / STATE_FILE, text.encode())
    return folder


# ModelConfig fields a warm start may change: they change what the layers compute or see, not
# which tensors exist (the model has no fixed token count: attention and the mask head act per
# token), so the checkpoint's weights are a valid start for, e.g., a denser token sampling.
WARM_START_MUTABLE_FIELDS = ("position_in_tokens", "dropout", "num_surface_tokens", "num_latent_tokens")


def load_training_checkpoint(
    folder: str | Path, model: FunArtPredictor, optimizer: torch.optim.Optimizer | None = None, warm_start: bool = False
) -> dict:
    """Restore ``model`` (and ``optimizer``) from ``folder``; returns the saved state dict.

    With ``warm_start``, ``folder`` may also be a weights file (``funart.model.checkpoint``
    format, e.g. the shipped ``assets/predictor/cpu.safetensors``): the weights load, the
    optimiser keeps fresh moments, and the returned state is empty. The checkpoint's model config must equal ``model.cfg`` (ModelError otherwise); with
    ``warm_start`` it may differ in ``WARM_START_MUTABLE_FIELDS`` (e.g. fine-tuning weights
    trained without positions in the tokens into a model with them).
    """
    folder = Path(folder)
    if not folder.exists():
        raise ModelError(f"{folder}: does not exist (expected a training checkpoint folder{' or a weights file' if warm_start else ''})")
    if warm_start and folder.is_file():  # a weights file (e.g. the shipped cpu.safetensors): weights only
        _load_model_file(folder, model, warm_start)
        return {}
    if not (folder / STATE_FILE).is_file():
        raise ModelError(f"{folder}: not a training checkpoint ({STATE_FILE} missing)")
    try:
        state = json.loads((folder / STATE_FILE).read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ModelError(f"{folder / STATE_FILE}: not valid JSON (corrupted?): {exc}") from None
    _load_model_file(folder / MODEL_FILE, model, warm_start)
    if optimizer is not None:
        opt_tensors, _ = read_safetensors(folder / OPTIMIZER_FILE)
        if "optimizer" not in state:
            raise ModelError(f"{folder / STATE_FILE}: no optimiser state")
        optimizer_from_files(optimizer, opt_tensors, state["optimizer"], str(folder / OPTIMIZER_FILE))
    return state


def _load_model_file(path: Path, model: FunArtPredictor, warm_start: bool) -> None:
    tensors, metadata = read_safetensors(path)
    folder = path.parent if path.name == MODEL_FILE else path
    saved = read_weights_config(path, metadata).to_dict()
    wanted = model.cfg.to_dict()
    differ = {k: (v, wanted.get(k)) for k, v in saved.items() if wanted.get(k) != v}
    allowed = {k: v for k, v in differ.items() if warm_start and k in WARM_START_MUTABLE_FIELDS}
    if len(differ) > len(allowed):
        fixed = {k: v for k, v in differ.items() if k not in allowed}
        raise ModelError(
            f"{folder}: checkpoint was made with model preset {saved['name']!r}, the run uses {wanted['name']!r}; "
            f"differing fields (checkpoint, run): {fixed}" + ("" if warm_start else " (a warm start may change only " + ", ".join(WARM_START_MUTABLE_FIELDS) + ")")
        )
    if allowed:
        log.warning("warm start from %s changes model fields (checkpoint -> run): %s", folder, allowed)
    load_state_into(model, {k: v.to(next(model.parameters()).device) for k, v in tensors.items()}, str(path))  # load_state_dict casts fp16 files
