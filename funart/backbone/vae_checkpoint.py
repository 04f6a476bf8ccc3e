"""Native SC-VAE checkpoints: resumable training state and the exported model.

A training checkpoint is a folder ``{model,optimizer}.safetensors`` + ``state.json`` (no
pickle), written atomically. The exported model is the official checkpoint layout
(``{encoder,decoder}.json`` = ``{name, args}`` and F16 ``.safetensors``), so
``load_backbone(<folder>)`` reads it like an official one.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import torch

from funart.backbone.official import model_json
from funart.backbone.scvae import DECODER_NAME, ENCODER_NAME
from funart.errors import InputError
from funart.fsio import atomic_output_dir
from funart.outputs import adopt_pre_manifest_output

STATE_VERSION = 2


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


def save_checkpoint(folder: Path, encoder, decoder, opt, state: dict[str, Any]) -> None:
    """Atomically write model + optimizer (safetensors) and ``state`` (JSON: step, config, data
    segments...; the optimizer's param groups are added) at ``folder``."""
    from safetensors.torch import save

    model = {f"encoder.{k}": v.detach().cpu().contiguous() for k, v in encoder.state_dict().items()}
    model.update({f"decoder.{k}": v.detach().cpu().contiguous() for k, v in decoder.state_dict().items()})
    opt_tensors, opt_meta = _optimizer_tensors(opt)
    state = dict(state, version=STATE_VERSION, optimizer=opt_meta)
    adopt_pre_manifest_output(folder, ("state.json", "model.safetensors", "optimizer.safetensors"), "an SC-VAE training checkpoint")
    with atomic_output_dir(folder) as tmp:
        (tmp / "model.safetensors").write_bytes(save(model))
        (tmp / "optimizer.safetensors").write_bytes(save(opt_tensors))
        (tmp / "state.json").write_text(json.dumps(state, indent=2, sort_keys=True) + "\n")


def load_model_weights(folder: Path, encoder, decoder) -> dict[str, Any]:
    """Restore the model of :func:`save_checkpoint`'s folder in place (strict); returns state."""
    from safetensors.torch import load_file

    try:
        state = json.loads((folder / "state.json").read_text())
        model = load_file(str(folder / "model.safetensors"))
    except (OSError, ValueError) as exc:
        raise InputError(f"checkpoint {folder} cannot be read: {exc}") from exc
    if state.get("version") != STATE_VERSION:
        raise InputError(f"checkpoint {folder}: state version {state.get('version')}, expected {STATE_VERSION}")
    encoder.load_state_dict({k[8:]: v for k, v in model.items() if k.startswith("encoder.")}, strict=True)
    decoder.load_state_dict({k[8:]: v for k, v in model.items() if k.startswith("decoder.")}, strict=True)
    return state


def load_checkpoint(folder: Path, encoder, decoder, opt) -> dict[str, Any]:
    """Restore model + optimizer in place from :func:`save_checkpoint`'s folder; returns state."""
    from safetensors.torch import load_file

    state = load_model_weights(folder, encoder, decoder)
    try:
        opt_tensors = load_file(str(folder / "optimizer.safetensors"))
    except (OSError, ValueError) as exc:
        raise InputError(f"checkpoint {folder} cannot be read: {exc}") from exc
    opt.load_state_dict(_optimizer_state(opt_tensors, state["optimizer"]))
    return state


def export_random_tiny(folder: str | os.PathLike, seed: int = 0) -> Path:
    """A seeded random :func:`~funart.backbone.scvae_config.tiny_configs` pair exported (F32) at
    ``folder``: a backbone for smoke runs and the random-backbone ablation."""
    from funart.backbone.scvae import build_decoder, build_encoder
    from funart.backbone.scvae_config import tiny_configs

    enc_cfg, dec_cfg = tiny_configs()
    torch.manual_seed(seed)
    encoder = build_encoder(enc_cfg)
    export_model(folder, encoder, build_decoder(dec_cfg), dtype=torch.float32)
    return Path(folder)


def export_model(folder: str | os.PathLike, encoder, decoder, dtype: torch.dtype = torch.float16, extra: dict | None = None) -> None:
    """Write the pair in the official layout: {encoder,decoder}.json ({name, args}) + F16
    safetensors (as the released checkpoints), and ``extra`` as training.json."""
    from safetensors.torch import save

    own = ("encoder.json", "encoder.safetensors", "decoder.json", "decoder.safetensors", "training.json")
    adopt_pre_manifest_output(folder, own, "an SC-VAE model export")
    with atomic_output_dir(folder) as tmp:
        for stem, model, name in (("encoder", encoder, ENCODER_NAME), ("decoder", decoder, DECODER_NAME)):
            args = dict(model.config.to_args(), use_fp16=dtype == torch.float16)
            (tmp / f"{stem}.json").write_text(model_json(name, args))
            sd = {k: v.detach().cpu().to(dtype).contiguous() for k, v in model.state_dict().items()}
            (tmp / f"{stem}.safetensors").write_bytes(save(sd))
        if extra is not None:
            (tmp / "training.json").write_text(json.dumps(extra, indent=2, sort_keys=True) + "\n")
