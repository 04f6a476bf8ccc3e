"""O-Voxel -> frozen SC-VAE features: latent tokens Z and surface features F0.

One interface for both backbones::

    bb = load_backbone("native")                      # assets/native_scvae (ours, CPU-sized)
    bb = load_backbone("/data/TRELLIS.2-4B")          # official checkpoints (GPU path)
    fx = FeatureExtractor(bb, cache_dir="cache/features")
    feats = fx(ovoxel)                                # BackboneFeatures
    feats_list = fx.extract_batch([ov1, ov2])

Z: encoder means (L, 32) at resolution R / 16 (one token per active coarse cell).
F0: the decoder's final layer-norm output (N, 64) at full resolution, decoded through the
encoder's own structure, so row i belongs to the input O-Voxel's voxel i.
Frames: positions are canonical ([-0.5, 0.5]^3, the O-Voxel's frame; map back with the
O-Voxel's ``canonical`` Canonicalization).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from funart.assets_path import asset_path
from funart.backbone.official import (
    CheckpointFiles,
    find_checkpoints,
    load_decoder,
    load_encoder,
    model_json,
    weights_fingerprint,
)
from funart.backbone.scvae import (
    DECODER_NAME,
    ENCODER_NAME,
    FlexiDualGridVaeDecoder,
    FlexiDualGridVaeEncoder,
)
from funart.backbone.sparse import SparseVoxelTensor
from funart.errors import ConfigError, InputError, ModelError
from funart.fsio import read_npz, write_npz
from funart.geometry import grid_to_canonical

log = logging.getLogger(__name__)

FEATURES_VERSION = 1
NATIVE_DIR = Path(os.environ["FUNART_NATIVE_SCVAE"]) if os.environ.get("FUNART_NATIVE_SCVAE") else asset_path("native_scvae")
"""the shipped native SC-VAE: $FUNART_NATIVE_SCVAE, else the installed funart.assets, else the checkout's assets/"""
NATIVE_V2_DIR = asset_path("native_scvae_v2")
"""the v2 native SC-VAE (8x, F0 64 channels; not the default: assets/native_scvae_v2/MODEL_CARD.md)"""
_DTYPES = {"float32": torch.float32, "fp32": torch.float32, "bfloat16": torch.bfloat16, "bf16": torch.bfloat16,
           "float16": torch.float16, "fp16": torch.float16}


class OVoxelLike(Protocol):
    """What the extractor reads from an O-Voxel (``funart.ovoxel.OVoxel`` or any duck type)."""

    coords: np.ndarray  # (N, 3) int, [0, R)
    vertices: np.ndarray  # (N, 3) float in [0, 1]
    flags: np.ndarray  # (N, 3) bool
    resolution: int


def resolve_device(device: str | torch.device | None) -> torch.device:
    """"auto"/None -> CUDA when available, else CPU; anything else as given."""
    if device is None or str(device) == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError(f"device {device!r} requested but CUDA is not available")
    return dev


def resolve_dtype(dtype: str | torch.dtype, device: torch.device) -> torch.dtype:
    if isinstance(dtype, torch.dtype):
        out = dtype
    elif str(dtype) in _DTYPES:
        out = _DTYPES[str(dtype)]
    else:
        raise ConfigError(f"dtype {dtype!r} is unknown; expected one of float32, bfloat16, float16")
    if out == torch.float16 and device.type == "cpu":
        raise ConfigError("float16 is a GPU dtype; use float32 or bfloat16 on CPU")
    return out


# -- backbone ---------------------------------------------------------------------------------


@dataclass
class Backbone:
    """A loaded SC-VAE pair. ``backbone_id`` is content-based (configs + weight fingerprints)."""

    encoder: FlexiDualGridVaeEncoder
    decoder: FlexiDualGridVaeDecoder
    kind: str  # "native" | "official" | "custom"
    source: str
    backbone_id: str
    device: torch.device
    dtype: torch.dtype

    @property
    def downsample(self) -> int:
        return self.encoder.config.downsample_factor

    @property
    def latent_channels(self) -> int:
        return self.encoder.config.latent_channels

    @property
    def f0_channels(self) -> int:
        return self.decoder.config.model_channels[-1]

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "source": self.source,
            "backbone_id": self.backbone_id,
            "device": str(self.device),
            "dtype": str(self.dtype).replace("torch.", ""),
            "downsample": self.downsample,
            "latent_channels": self.latent_channels,
            "f0_channels": self.f0_channels,
            "encoder_parameters": self.encoder.num_parameters(),
            "decoder_parameters": self.decoder.num_parameters(),
            "encoder": self.encoder.config.to_args(),
            "decoder": self.decoder.config.to_args(),
        }


def backbone_id_of(enc: CheckpointFiles, dec: CheckpointFiles) -> str:
    h = hashlib.sha256()
    for files in (enc, dec):
        h.update(Path(files.config).read_bytes())
        h.update(weights_fingerprint(files.weights).encode())
    return h.hexdigest()


def native_dir(spec: str = "native") -> Path:
    """The folder of a shipped native SC-VAE: ``native`` (v1, the default) or ``native-v2``."""
    return NATIVE_V2_DIR if spec == "native-v2" else NATIVE_DIR


def load_backbone(
    spec: str | os.PathLike = "native", device: str | torch.device | None = "auto", dtype: str | torch.dtype = "float32"
) -> Backbone:
    """Load ``"native"`` (assets/native_scvae), ``"native-v2"`` (assets/native_scvae_v2) or a folder
    with official / native checkpoints.

    device: "auto" (CUDA if available, else CPU), "cpu", "cuda[:i]".
    dtype: float32 | bfloat16 (| float16 on GPU) for the network trunk; layer norms, the input
    and output linears and every returned feature stay fp32.
    """
    dev = resolve_device(device)
    dt = resolve_dtype(dtype, dev)
    if str(spec) in ("native", "native-v2"):
        path, kind = native_dir(str(spec)), "native"
        if not path.is_dir():
            raise ModelError(f"the {spec} SC-VAE is not installed at {path} (train one: funart backbone train)")
    else:
        path, kind = Path(spec), "official"
    enc_files, dec_files = find_checkpoints(path)
    if kind == "official" and "shape_enc_next_dc" not in enc_files.config.name:
        kind = "custom"
    encoder = load_encoder(enc_files, dev, dt)
    decoder = load_decoder(dec_files, dev, dt)
    if encoder.config.latent_channels != decoder.config.latent_channels:
        raise ModelError(
            f"SC-VAE pair in {path} does not fit: encoder latent_channels {encoder.config.latent_channels} "
            f"!= decoder {decoder.config.latent_channels}"
        )
    if encoder.config.downsample_factor != decoder.config.upsample_factor:
        raise ModelError(
            f"SC-VAE pair in {path} does not fit: encoder downsamples x{encoder.config.downsample_factor}, "
            f"decoder upsamples x{decoder.config.upsample_factor}"
        )
    bb = Backbone(encoder, decoder, kind, str(path), backbone_id_of(enc_files, dec_files), dev, dt)
    log.info("loaded %s SC-VAE from %s (%s, %s, id %s)", kind, path, dev, dt, bb.backbone_id[:12])
    return bb


def backbone_from_modules(
    encoder: FlexiDualGridVaeEncoder, decoder: FlexiDualGridVaeDecoder, source: str = "in-memory"
) -> Backbone:
    """Wrap in-memory modules (e.g. during training); the id hashes configs + parameters."""
    h = hashlib.sha256()
    h.update(model_json(ENCODER_NAME, encoder.config.to_args()).encode())
    h.update(model_json(DECODER_NAME, decoder.config.to_args()).encode())
    for module in (encoder, decoder):
        for k, v in module.state_dict().items():
            h.update(k.encode())
            h.update(v.detach().float().cpu().numpy().tobytes())
    p = next(encoder.parameters())
    return Backbone(encoder.eval(), decoder.eval(), "custom", source, h.hexdigest(), p.device, encoder.compute_dtype)


# -- features ----------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class BackboneFeatures:
    """Frozen SC-VAE features of one O-Voxel (canonical frame, float32 unless noted).

    z: (L, Cz) latent tokens (encoder means).
    z_coords: (L, 3) int32 token cells of the grid at resolution ``resolution // downsample``.
    z_positions: (L, 3) token cell centres, canonical: (z_coords + 0.5) * downsample / R - 0.5.
    f0: (N, C0) surface features, row i = input voxel i.
    f0_coords: (N, 3) int32 the input voxel coords.
    f0_positions: (N, 3) dual vertices, canonical: (coords + vertices) / R - 0.5.
    """

    z: np.ndarray
    z_coords: np.ndarray
    z_positions: np.ndarray
    f0: np.ndarray
    f0_coords: np.ndarray
    f0_positions: np.ndarray
    resolution: int
    downsample: int
    backbone_id: str

    @property
    def num_tokens(self) -> int:
        return int(self.z.shape[0])

    @property
    def num_voxels(self) -> int:
        return int(self.f0.shape[0])

    def to_arrays(self) -> dict[str, np.ndarray]:
        meta = {"version": FEATURES_VERSION, "resolution": self.resolution, "downsample": self.downsample,
                "backbone_id": self.backbone_id}
        return {
            "z": self.z, "z_coords": self.z_coords, "z_positions": self.z_positions, "f0": self.f0,
            "f0_coords": self.f0_coords, "f0_positions": self.f0_positions,
            "meta": np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8),
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], source: str = "<arrays>") -> "BackboneFeatures":
        try:
            meta = json.loads(bytes(arrays["meta"]).decode())
            if meta.get("version") != FEATURES_VERSION:
                raise InputError(f"features {source}: version {meta.get('version')}, expected {FEATURES_VERSION}")
            return cls(
                z=arrays["z"], z_coords=arrays["z_coords"], z_positions=arrays["z_positions"], f0=arrays["f0"],
                f0_coords=arrays["f0_coords"], f0_positions=arrays["f0_positions"],
                resolution=int(meta["resolution"]), downsample=int(meta["downsample"]),
                backbone_id=str(meta["backbone_id"]),
            )
        except (KeyError, ValueError, UnicodeDecodeError) as exc:
            raise InputError(f"features {source}: missing or malformed field ({exc})") from exc

    def save(self, path: str | os.PathLike) -> None:
        write_npz(path, self.to_arrays())

    @classmethod
    def load(cls, path: str | os.PathLike) -> "BackboneFeatures":
        try:
            arrays = read_npz(path)
        except (OSError, ValueError) as exc:
            raise InputError(f"features file {path} cannot be read: {exc}") from exc
        return cls.from_arrays(arrays, str(path))


def _validated(ov: Any, index: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    for attr in ("coords", "vertices", "flags", "resolution"):
        if not hasattr(ov, attr):
            raise InputError(f"O-Voxel #{index}: has no field {attr!r} (need coords, vertices, flags, resolution)")
    coords = np.asarray(ov.coords)
    vertices = np.array(ov.vertices, dtype=np.float32)
    flags = np.asarray(ov.flags).astype(bool)
    res = int(ov.resolution)
    n = coords.shape[0] if coords.ndim == 2 else -1
    if coords.shape != (n, 3) or vertices.shape != (n, 3) or flags.shape != (n, 3) or n < 1:
        raise InputError(
            f"O-Voxel #{index}: need coords/vertices/flags of shape (N, 3) with N >= 1, got "
            f"{coords.shape} / {vertices.shape} / {flags.shape}"
        )
    if res < 1 or coords.min() < 0 or coords.max() >= res:
        raise InputError(f"O-Voxel #{index}: coords must lie in [0, {res}), got [{coords.min()}, {coords.max()}]")
    if not np.all(np.isfinite(vertices)):
        raise InputError(f"O-Voxel #{index}: vertices contain non-finite values")
    return coords.astype(np.int64), vertices, flags, res


def _quantized(v: np.ndarray) -> np.ndarray:
    """The data toolkit's uint8 round trip: uint8(clamp(v, 0, 1) * 255) / 255 (truncating)."""
    return (np.clip(v, 0.0, 1.0) * np.float32(255.0)).astype(np.uint8).astype(np.float32) / np.float32(255.0)


def ovoxel_hash(ov: Any) -> str:
    """sha256 of an O-Voxel's geometry (coords, vertices, flags, resolution)."""
    coords, vertices, flags, res = _validated(ov, 0)
    h = hashlib.sha256()
    h.update(f"R={res};N={len(coords)};".encode())
    for a in (coords.astype("<i4"), vertices.astype("<f4"), flags.astype(np.uint8)):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


class FeatureCache:
    """On-disk cache: ``root/<backbone id[:16]>-<dtype>/<input hash>.npz`` (atomic writes)."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)

    def path(self, backbone_key: str, input_hash: str) -> Path:
        return self.root / backbone_key / f"{input_hash}.npz"

    def get(self, backbone_key: str, input_hash: str) -> BackboneFeatures | None:
        p = self.path(backbone_key, input_hash)
        if not p.is_file():
            return None
        try:
            return BackboneFeatures.load(p)
        except InputError as exc:
            log.warning("ignoring unreadable cached features %s: %s", p, exc)
            return None

    def put(self, backbone_key: str, input_hash: str, feats: BackboneFeatures) -> None:
        feats.save(self.path(backbone_key, input_hash))


@dataclass
class FeatureExtractor:
    """Batched O-Voxel -> :class:`BackboneFeatures` with an optional on-disk cache.

    max_batch_voxels: objects are grouped greedily so a batch holds at most this many voxels
    (an object larger than that runs alone).
    threads: torch intra-op threads while extracting (None: leave as is). On a loaded shared
    CPU use 1: with 2 threads a busy second core can slow the many small parallel regions of the
    sparse conv by orders of magnitude (benchmarks/bench_backbone.py).
    quantize_vertices: feed the encoder ``uint8(v * 255) / 255`` as the TRELLIS.2 data toolkit
    does (None: True for official checkpoints, which were trained on quantized vertices; False
    for native / custom ones). Positions in the output always use the exact vertices.
    """

    backbone: Backbone
    cache_dir: str | os.PathLike | None = None
    max_batch_voxels: int = 200_000
    max_batch_objects: int = 8
    threads: int | None = None
    quantize_vertices: bool | None = None
    _cache: FeatureCache | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        if self.cache_dir is not None:
            self._cache = FeatureCache(self.cache_dir)

    @property
    def cache_key(self) -> str:
        q = self.quantize_vertices if self.quantize_vertices is not None else self.backbone.kind == "official"
        return f"{self.backbone.backbone_id[:16]}-{str(self.backbone.dtype).replace('torch.', '')}{'-q8' if q else ''}"

    def __call__(self, ovoxel: OVoxelLike) -> BackboneFeatures:
        return self.extract_batch([ovoxel])[0]

    def extract_batch(self, ovoxels: Sequence[OVoxelLike]) -> list[BackboneFeatures]:
        """Features of each O-Voxel, in order (cached ones read from disk)."""
        items = [_validated(ov, i) for i, ov in enumerate(ovoxels)]
        out: list[BackboneFeatures | None] = [None] * len(items)
        hashes = [ovoxel_hash(ov) for ov in ovoxels] if self._cache is not None else [None] * len(items)
        todo: list[int] = []
        for i, h in enumerate(hashes):
            if self._cache is not None:
                out[i] = self._cache.get(self.cache_key, h)
            if out[i] is None:
                todo.append(i)
        threads = torch.get_num_threads()
        if self.threads is not None:
            torch.set_num_threads(self.threads)
        try:
            for batch in self._batches(todo, items):
                for i, feats in zip(batch, self._run([items[i] for i in batch])):
                    out[i] = feats
                    if self._cache is not None:
                        self._cache.put(self.cache_key, hashes[i], feats)
        finally:
            torch.set_num_threads(threads)
        return out  # type: ignore[return-value]

    def _batches(self, todo: list[int], items) -> list[list[int]]:
        """Greedy batches of one resolution each, at most max_batch_voxels / max_batch_objects."""
        batches: list[list[int]] = []
        for r in sorted({items[i][3] for i in todo}):
            cur: list[int] = []
            n = 0
            for i in (i for i in todo if items[i][3] == r):
                ni = len(items[i][0])
                if cur and (n + ni > self.max_batch_voxels or len(cur) >= self.max_batch_objects):
                    batches.append(cur)
                    cur, n = [], 0
                cur.append(i)
                n += ni
            if cur:
                batches.append(cur)
        return batches

    @torch.no_grad()
    def _run(self, items: list[tuple[np.ndarray, np.ndarray, np.ndarray, int]]) -> list[BackboneFeatures]:
        """One forward pass over objects of one resolution."""
        bb = self.backbone
        r = items[0][3]
        dev = bb.device
        quantize = self.quantize_vertices if self.quantize_vertices is not None else bb.kind == "official"
        coords = [torch.from_numpy(c).to(dev) for c, *_ in items]
        feats = [
            FlexiDualGridVaeEncoder.input_features(torch.from_numpy(_quantized(v) if quantize else v), torch.from_numpy(f)).to(dev)
            for _, v, f, _ in items
        ]
        x = SparseVoxelTensor.from_batch(coords, feats, r)
        enc = bb.encoder(x)
        dec = bb.decoder(enc.z, reuse_structure=True)
        if not dec.structure_reused or dec.voxels.num_voxels != x.num_voxels:
            raise ModelError("SC-VAE decoder did not follow the encoder's structure: F0 would not align with the input")
        z_coords = enc.z.coords.cpu().numpy()
        z = enc.mean.float().cpu().numpy()
        f0 = dec.f0.float().cpu().numpy()
        ds = bb.downsample
        results = []
        start = 0
        for b, (c, v, _, _) in enumerate(items):
            n = len(c)
            rows = z_coords[:, 0] == b
            zc = z_coords[rows, 1:].astype(np.int32)
            results.append(
                BackboneFeatures(
                    z=np.ascontiguousarray(z[rows]),
                    z_coords=zc,
                    z_positions=grid_to_canonical((zc + 0.5) * ds, r).astype(np.float32),
                    f0=np.ascontiguousarray(f0[start : start + n]),
                    f0_coords=c.astype(np.int32),
                    f0_positions=grid_to_canonical(c + v, r).astype(np.float32),
                    resolution=r,
                    downsample=ds,
                    backbone_id=bb.backbone_id,
                )
            )
            start += n
        return results
