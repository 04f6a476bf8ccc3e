"""Load SC-VAE checkpoints in the official TRELLIS.2 layout (and our native ones, same layout).

A checkpoint is a pair of files per network: ``<stem>.json`` = ``{"name":
"FlexiDualGridVaeEncoder" | "FlexiDualGridVaeDecoder", "args": {...}}`` and
``<stem>.safetensors`` with the state dict (official: F16, stems
``shape_enc_next_dc_f16c32_fp16`` / ``shape_dec_next_dc_f16c32_fp16`` under ``ckpts/`` of
``microsoft/TRELLIS.2-4B``). Loading is safetensors only (no pickle), with strict key AND
shape checks against the architecture built from the JSON args; every problem becomes a
:class:`funart.errors.ModelError` naming the file and listing the missing / unexpected /
mis-shaped keys.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from funart.backbone.scvae import (
    DECODER_NAME,
    ENCODER_NAME,
    DecoderConfig,
    EncoderConfig,
    FlexiDualGridVaeDecoder,
    FlexiDualGridVaeEncoder,
    build_decoder,
    build_encoder,
)
from funart.errors import ConfigError, ModelError, listed

log = logging.getLogger(__name__)

OFFICIAL_ENCODER_STEM = "shape_enc_next_dc_f16c32_fp16"
OFFICIAL_DECODER_STEM = "shape_dec_next_dc_f16c32_fp16"
_ST_DTYPES = {
    "F16": torch.float16, "BF16": torch.bfloat16, "F32": torch.float32, "F64": torch.float64,
    "I64": torch.int64, "I32": torch.int32, "I16": torch.int16, "I8": torch.int8, "U8": torch.uint8,
    "BOOL": torch.bool,
}
_ST_ITEMSIZE = {"F16": 2, "BF16": 2, "F32": 4, "F64": 8, "I64": 8, "I32": 4, "I16": 2, "I8": 1, "U8": 1, "BOOL": 1}
_MAX_HEADER = 100 * 1024 * 1024


@dataclass(frozen=True)
class CheckpointFiles:
    """One network's checkpoint: the JSON config and the safetensors weights."""

    config: Path
    weights: Path


@dataclass(frozen=True)
class TensorInfo:
    dtype: str
    shape: tuple[int, ...]


# -- files ------------------------------------------------------------------------------------


def read_model_json(path: str | os.PathLike) -> tuple[str, dict]:
    """(name, args) of a ``{"name": ..., "args": {...}}`` model JSON."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise ModelError(f"model config {path} does not exist") from exc
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelError(f"model config {path} is not valid JSON: {exc}") from exc
    if not isinstance(data, dict) or "name" not in data or "args" not in data or not isinstance(data["args"], dict):
        raise ModelError(f'model config {path}: expected an object {{"name": ..., "args": {{...}}}}, got {str(data)[:200]}')
    return str(data["name"]), data["args"]


def encoder_config_from_json(path: str | os.PathLike) -> EncoderConfig:
    return _config_from_json(path, ENCODER_NAME, EncoderConfig)


def decoder_config_from_json(path: str | os.PathLike) -> DecoderConfig:
    return _config_from_json(path, DECODER_NAME, DecoderConfig)


def _config_from_json(path: str | os.PathLike, expected_name: str, config_cls):
    """``config_cls`` from the model JSON at ``path``, which must name ``expected_name``."""
    name, args = read_model_json(path)
    if name != expected_name:
        raise ModelError(f"model config {path}: name is {name!r}, expected {expected_name!r}")
    try:
        return config_cls.from_args(args)
    except ConfigError as exc:
        raise ModelError(f"model config {path}: {exc}") from exc


def model_json(name: str, args: Mapping) -> str:
    """The JSON text of a model config (sorted keys, stable)."""
    return json.dumps({"name": name, "args": dict(args)}, indent=2, sort_keys=True) + "\n"


def read_safetensors_header(path: str | os.PathLike) -> dict[str, TensorInfo]:
    """Keys, dtypes and shapes of a safetensors file without reading its data.

    Checks that the header is well formed and that the data section matches the file size
    (a truncated or padded file is an error)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(8)
            if len(head) < 8:
                raise ModelError(f"weights {path}: file is {size} bytes, too short for a safetensors header")
            (n,) = struct.unpack("<Q", head)
            if n > min(_MAX_HEADER, size - 8):
                raise ModelError(f"weights {path}: header length {n} exceeds the file ({size} bytes): not safetensors or truncated")
            raw = fh.read(n)
    except FileNotFoundError as exc:
        raise ModelError(f"weights {path} does not exist") from exc
    except OSError as exc:
        raise ModelError(f"weights {path} cannot be read: {exc}") from exc
    try:
        header = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ModelError(f"weights {path}: safetensors header is not valid JSON ({exc}): corrupted file?") from exc
    if not isinstance(header, dict):
        raise ModelError(f"weights {path}: safetensors header is not an object")
    out: dict[str, TensorInfo] = {}
    end = 0
    for key, spec in header.items():
        if key == "__metadata__":
            continue
        try:
            dtype, shape, (a, b) = spec["dtype"], tuple(int(s) for s in spec["shape"]), spec["data_offsets"]
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(f"weights {path}: bad header entry for {key!r}: {spec!r}") from exc
        if dtype not in _ST_ITEMSIZE:
            raise ModelError(f"weights {path}: tensor {key!r} has unsupported dtype {dtype}")
        numel = 1
        for s in shape:
            numel *= s
        if b - a != numel * _ST_ITEMSIZE[dtype]:
            raise ModelError(f"weights {path}: tensor {key!r} {dtype}{list(shape)} has {b - a} bytes, expected {numel * _ST_ITEMSIZE[dtype]}")
        end = max(end, int(b))
        out[key] = TensorInfo(dtype, shape)
    data_bytes = size - 8 - n
    if end != data_bytes:
        raise ModelError(
            f"weights {path}: header describes {end} data bytes but the file holds {data_bytes}: "
            f"{'truncated' if end > data_bytes else 'trailing bytes'}"
        )
    return out


def weights_fingerprint(path: str | os.PathLike, chunk: int = 1 << 16, samples: int = 64) -> str:
    """sha256 of a weights file: whole file when < 64 MiB, else header + size + ``samples``
    evenly spaced 64 KiB chunks (content-based and fast on 1 GB checkpoints)."""
    path = Path(path)
    size = path.stat().st_size
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        if size < 64 * 1024 * 1024:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
        else:
            h.update(str(size).encode())
            (n,) = struct.unpack("<Q", fh.read(8))
            h.update(fh.read(n))
            for i in range(samples):
                fh.seek((size - chunk) * i // max(samples - 1, 1))
                h.update(fh.read(chunk))
    return h.hexdigest()


# -- checks -----------------------------------------------------------------------------------


def expected_tensors(model: nn.Module) -> dict[str, tuple[int, ...]]:
    """Key -> shape of a model's state dict (works on the meta device)."""
    return {k: tuple(v.shape) for k, v in model.state_dict().items()}


def check_state_dict(
    expected: Mapping[str, tuple[int, ...]], found: Mapping[str, tuple[int, ...]], source: str, limit: int = 12
) -> None:
    """Raise ModelError listing missing, unexpected and mis-shaped keys (first ``limit`` each)."""
    missing = sorted(set(expected) - set(found))
    unexpected = sorted(set(found) - set(expected))
    misshaped = sorted(k for k in set(expected) & set(found) if tuple(expected[k]) != tuple(found[k]))
    if not (missing or unexpected or misshaped):
        return

    def show(keys: list[str], fmt) -> str:
        more = f" ... (+{len(keys) - limit} more)" if len(keys) > limit else ""
        return ", ".join(fmt(k) for k in keys[:limit]) + more

    parts = []
    if missing:
        parts.append(f"{len(missing)} missing: " + show(missing, lambda k: f"{k} {list(expected[k])}"))
    if unexpected:
        parts.append(f"{len(unexpected)} unexpected: " + show(unexpected, lambda k: f"{k} {list(found[k])}"))
    if misshaped:
        parts.append(
            f"{len(misshaped)} mis-shaped: "
            + show(misshaped, lambda k: f"{k} file {list(found[k])} vs model {list(expected[k])}")
        )
    raise ModelError(
        f"weights {source} do not match the architecture of its config "
        f"({len(expected)} tensors expected, {len(found)} in file): " + "; ".join(parts)
    )


# -- loading -----------------------------------------------------------------------------------


def load_weights_into(
    model: nn.Module, weights: str | os.PathLike, device: torch.device | str = "cpu", check_finite: bool = True
) -> None:
    """Load a safetensors state dict into ``model`` (which may live on ``meta``) as fp32 on
    ``device``, after strict key/shape checks. The caller sets the compute dtype after."""
    from safetensors import SafetensorError, safe_open

    weights = Path(weights)
    header = read_safetensors_header(weights)
    check_state_dict(expected_tensors(model), {k: v.shape for k, v in header.items()}, str(weights))
    state: dict[str, torch.Tensor] = {}
    try:
        with safe_open(str(weights), framework="pt", device="cpu") as fh:
            for key in header:
                t = fh.get_tensor(key)
                if not t.is_floating_point():
                    raise ModelError(f"weights {weights}: tensor {key!r} has non-float dtype {t.dtype}")
                t = t.to(device=device, dtype=torch.float32)
                if check_finite and not bool(torch.isfinite(t).all()):
                    raise ModelError(f"weights {weights}: tensor {key!r} has non-finite values (corrupted file?)")
                state[key] = t
    except SafetensorError as exc:
        raise ModelError(f"weights {weights} cannot be read as safetensors: {exc}") from exc
    model.load_state_dict(state, strict=True, assign=True)


def load_encoder(
    files: CheckpointFiles, device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32
) -> FlexiDualGridVaeEncoder:
    """Build the encoder from its JSON and load its weights (strictly checked)."""
    return _load_checkpoint(build_encoder(encoder_config_from_json(files.config), device="meta"), files, device, dtype)


def load_decoder(
    files: CheckpointFiles, device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32
) -> FlexiDualGridVaeDecoder:
    """Build the decoder from its JSON and load its weights (strictly checked)."""
    return _load_checkpoint(build_decoder(decoder_config_from_json(files.config), device="meta"), files, device, dtype)


def _load_checkpoint(model, files: CheckpointFiles, device: torch.device | str, dtype: torch.dtype):
    """``model`` (built on the meta device) with ``files.weights`` loaded, in ``dtype``, in eval mode."""
    load_weights_into(model, files.weights, device)
    model.set_compute_dtype(dtype)
    return model.eval()


def _pair(folder: Path, stem: str) -> CheckpointFiles | None:
    cfg, w = folder / f"{stem}.json", folder / f"{stem}.safetensors"
    return CheckpointFiles(cfg, w) if cfg.is_file() and w.is_file() else None


def find_checkpoints(path: str | os.PathLike) -> tuple[CheckpointFiles, CheckpointFiles]:
    """(encoder, decoder) checkpoint files in ``path``, ``path/ckpts`` (a TRELLIS.2-4B folder)
    or a native folder: the official stems first, else the only JSON of each model name."""
    root = Path(path)
    if not root.is_dir():
        raise ModelError(f"SC-VAE checkpoint folder {root} does not exist or is not a folder")
    folders = [root] + ([root / "ckpts"] if (root / "ckpts").is_dir() else [])
    for folder in folders:
        enc, dec = _pair(folder, OFFICIAL_ENCODER_STEM), _pair(folder, OFFICIAL_DECODER_STEM)
        if enc and dec:
            return enc, dec
    found: dict[str, list[CheckpointFiles]] = {ENCODER_NAME: [], DECODER_NAME: []}
    for folder in folders:
        for js in sorted(folder.glob("*.json")):
            try:
                name, _ = read_model_json(js)
            except ModelError:
                continue
            if name in found:
                w = js.with_suffix(".safetensors")
                if not w.is_file():
                    raise ModelError(f"SC-VAE config {js} has no weights file {w.name} next to it")
                found[name].append(CheckpointFiles(js, w))
    for name, lst in found.items():
        if not lst:
            raise ModelError(
                f"no {name} checkpoint in {root}: expected {OFFICIAL_ENCODER_STEM if name == ENCODER_NAME else OFFICIAL_DECODER_STEM}"
                f".json + .safetensors (optionally under ckpts/), or one <stem>.json naming {name} with its <stem>.safetensors"
            )
        if len(lst) > 1:
            raise ModelError(f"several {name} checkpoints in {root}: {listed([str(c.config.name) for c in lst])}; keep one")
    return found[ENCODER_NAME][0], found[DECODER_NAME][0]


def official_key_report(encoder_cfg: EncoderConfig, decoder_cfg: DecoderConfig) -> dict[str, dict]:
    """Tensor counts, parameter counts and key -> shape of both networks, built on ``meta``."""
    out = {}
    for name, model in (("encoder", build_encoder(encoder_cfg, "meta")), ("decoder", build_decoder(decoder_cfg, "meta"))):
        shapes = expected_tensors(model)
        out[name] = {
            "tensors": len(shapes),
            "parameters": int(sum(p.numel() for p in model.parameters())),
            "shapes": shapes,
        }
    return out
