"""The model's input: one object's backbone features in canonical coordinates, and token selection.

``ObjectTokens`` is deliberately our own small type (numpy arrays), so the decoder does not depend
on the backbone's classes; ``funart.model.adapters`` builds it from the backbone's output.
Token selection keeps N surface tokens of F0 and L latent tokens of Z by farthest-point sampling
(deterministic: it starts at the point farthest from the centroid, ties broken by lowest index).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from funart.errors import ModelError
from funart.geometry import Canonicalization

if TYPE_CHECKING:
    import torch

log = logging.getLogger(__name__)


def _float_array(value, shape_tail: tuple[int, ...], what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float32)
    if arr.ndim != 1 + len(shape_tail) or (shape_tail and arr.shape[1:] != shape_tail and -1 not in shape_tail):
        raise ModelError(f"ObjectTokens.{what}: expected shape (n, {', '.join(map(str, shape_tail))}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ModelError(f"ObjectTokens.{what}: contains non-finite values")
    return np.ascontiguousarray(arr)


@dataclass(frozen=True)
class ObjectTokens:
    """Backbone features of one object, canonical frame ([-0.5, 0.5]^3, tau(x) = s (x - t)).

    f0: (N_all, C_f) float32 surface features (SC-VAE decoder F0, one row per O-Voxel).
    f0_pos: (N_all, 3) float32 canonical positions of the F0 rows.
    z: (L_all, C_z) float32 latent tokens; z_pos: (L_all, 3) float32 canonical positions.
    voxel_pos: (V, 3) float32 canonical positions that predicted masks are propagated to (the
    object's O-Voxel cells); None means the F0 rows themselves (they align 1:1 with the voxels).
    canon: tau, object frame (m) -> canonical; None when the input already is metric-free
    (predictions then stay canonical).
    """

    f0: np.ndarray
    f0_pos: np.ndarray
    z: np.ndarray
    z_pos: np.ndarray
    voxel_pos: np.ndarray | None = None
    canon: Canonicalization | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        f0 = _float_array(self.f0, (-1,), "f0")
        f0_pos = _float_array(self.f0_pos, (3,), "f0_pos")
        z = _float_array(self.z, (-1,), "z")
        z_pos = _float_array(self.z_pos, (3,), "z_pos")
        if len(f0) != len(f0_pos):
            raise ModelError(f"ObjectTokens: f0 has {len(f0)} rows but f0_pos has {len(f0_pos)}")
        if len(z) != len(z_pos):
            raise ModelError(f"ObjectTokens: z has {len(z)} rows but z_pos has {len(z_pos)}")
        object.__setattr__(self, "f0", f0)
        object.__setattr__(self, "f0_pos", f0_pos)
        object.__setattr__(self, "z", z)
        object.__setattr__(self, "z_pos", z_pos)
        if self.voxel_pos is not None:
            object.__setattr__(self, "voxel_pos", _float_array(self.voxel_pos, (3,), "voxel_pos"))
        if self.canon is not None and not isinstance(self.canon, Canonicalization):
            raise ModelError(f"ObjectTokens.canon: expected a funart.geometry.Canonicalization, got {type(self.canon).__name__}")

    @property
    def num_surface(self) -> int:
        return len(self.f0)

    @property
    def num_latent(self) -> int:
        return len(self.z)

    @property
    def target_pos(self) -> np.ndarray:
        """(V, 3) canonical positions that masks are propagated to (voxel_pos, else f0_pos)."""
        return self.f0_pos if self.voxel_pos is None else self.voxel_pos


def farthest_point_sampling(points: "torch.Tensor", k: int, start: int | None = None) -> "torch.Tensor":
    """Indices (k,) int64 of ``k`` farthest-point samples of ``points`` (P, 3).

    Deterministic and independent of the point order up to ties: the first sample is the point
    farthest from the centroid, each next one the point farthest from all chosen so far (argmax
    returns the lowest index on ties). Vectorised over points, one loop step per sample.
    When k >= P every point is returned once, in sampling order, then the order repeats to fill
    k (duplicates keep batch shapes fixed; they only re-weight tokens in attention and losses).
    Runs with one intra-op thread: the loop is latency-bound (small element-wise ops and one
    host sync per step), and on CPU a thread pool makes it far slower when cores are busy
    (measured 0.8 s with 1 thread vs 23 s with 2 on a loaded 2-core machine, 1024 of 30 k points).
    ``start`` replaces the first sample (training-time randomisation, ``random_token_selection``).
    """
    import torch

    P = points.shape[0]
    if P == 0:
        raise ModelError("farthest_point_sampling: no points")
    if k < 1:
        raise ModelError(f"farthest_point_sampling: k must be >= 1, got {k}")
    if start is not None and not 0 <= start < P:
        raise ModelError(f"farthest_point_sampling: start must be in 0..{P - 1}, got {start}")
    pts = points.detach().to(torch.float32)
    threads = torch.get_num_threads()
    if pts.device.type == "cpu":
        torch.set_num_threads(1)
    try:
        out = _fps(pts, min(k, P), start)
    finally:
        torch.set_num_threads(threads)
    if len(out) < k:
        out = out.repeat((k + len(out) - 1) // len(out))[:k]
    return out


def _fps(pts: "torch.Tensor", m: int, start: int | None = None) -> "torch.Tensor":
    import torch

    P = pts.shape[0]
    chosen: list[int] = []
    if start is None:
        centroid = pts.mean(0, keepdim=True)
        start = int(torch.argmax(((pts - centroid) ** 2).sum(1)))
    cur = start
    dist = torch.full((P,), float("inf"), dtype=torch.float32, device=pts.device)
    diff, d = torch.empty_like(pts), torch.empty_like(dist)  # reused buffers: no allocation per step
    for _ in range(m):
        chosen.append(cur)
        torch.sub(pts, pts[cur], out=diff)
        diff.square_()
        torch.sum(diff, 1, out=d)
        torch.minimum(dist, d, out=dist)
        cur = int(torch.argmax(dist))
    return torch.tensor(chosen, dtype=torch.long, device=pts.device)


@dataclass(frozen=True)
class SelectedTokens:
    """One object's tokens after selection (numpy, canonical frame).

    surface_index: (N,) int64 rows of ObjectTokens.f0 that became tokens; latent_index: (L,) rows of z.
    """

    f0: np.ndarray
    f0_pos: np.ndarray
    z: np.ndarray
    z_pos: np.ndarray
    surface_index: np.ndarray
    latent_index: np.ndarray

    @classmethod
    def take(cls, tokens: ObjectTokens, surface_index: np.ndarray, latent_index: np.ndarray) -> "SelectedTokens":
        """The rows ``surface_index`` of F0 and ``latent_index`` of Z."""
        si, li = surface_index, latent_index
        return cls(tokens.f0[si], tokens.f0_pos[si], tokens.z[li], tokens.z_pos[li], si, li)


def _require_tokens(tokens: ObjectTokens, who: str) -> None:
    if tokens.num_surface == 0:
        raise ModelError(f"{who}: the object has no surface (F0) tokens")
    if tokens.num_latent == 0:
        raise ModelError(f"{who}: the object has no latent (Z) tokens")


def select_tokens(tokens: ObjectTokens, num_surface: int, num_latent: int) -> SelectedTokens:
    """Keep ``num_surface`` F0 rows and ``num_latent`` Z rows by farthest-point sampling."""
    import torch

    _require_tokens(tokens, "select_tokens")
    si = farthest_point_sampling(torch.from_numpy(tokens.f0_pos), num_surface).numpy()
    li = farthest_point_sampling(torch.from_numpy(tokens.z_pos), num_latent).numpy()
    return SelectedTokens.take(tokens, si, li)


def random_token_selection(tokens: ObjectTokens, num_surface: int, num_latent: int, rng: np.random.Generator,
                           pool_factor: int = 4) -> SelectedTokens:
    """A randomised ``select_tokens`` for training: FPS from a random start over a random pool of
    ``pool_factor`` x N surface rows (and ``pool_factor`` x L latent rows; all rows when there
    are fewer).

    Why: with the fixed selection a model sees the same N tokens of an object in every epoch and
    can memorise them; a fresh, still evenly spread draw per epoch is free augmentation (the F0 /
    Z features are per row, so no backbone pass is needed). The pool keeps the cost at about
    50 ms per object instead of FPS over all rows (0.8 s for 30 k rows).
    """
    import torch

    _require_tokens(tokens, "random_token_selection")
    if isinstance(pool_factor, bool) or not isinstance(pool_factor, int) or pool_factor < 1:
        raise ModelError(f"random_token_selection: pool_factor must be an integer >= 1, got {pool_factor!r}")

    def draw(pos: np.ndarray, k: int) -> np.ndarray:
        P = len(pos)
        pool = np.sort(rng.choice(P, size=pool_factor * k, replace=False)) if P > pool_factor * k else np.arange(P)
        picked = farthest_point_sampling(torch.from_numpy(pos[pool]), k, start=int(rng.integers(len(pool)))).numpy()
        return pool[picked]

    return SelectedTokens.take(tokens, draw(tokens.f0_pos, num_surface), draw(tokens.z_pos, num_latent))


@dataclass
class TokenBatch:
    """A batch of selected tokens as tensors. f0 (B, N, C_f), f0_pos (B, N, 3), z (B, L, C_z), z_pos (B, L, 3)."""

    f0: "torch.Tensor"
    f0_pos: "torch.Tensor"
    z: "torch.Tensor"
    z_pos: "torch.Tensor"

    @property
    def batch_size(self) -> int:
        return int(self.f0.shape[0])

    def to(self, device) -> "TokenBatch":
        return TokenBatch(self.f0.to(device), self.f0_pos.to(device), self.z.to(device), self.z_pos.to(device))


def collate_tokens(selected: list[SelectedTokens], device=None) -> TokenBatch:
    """Stack selected tokens of equal N and L into a TokenBatch (on ``device``)."""
    import torch

    if not selected:
        raise ModelError("collate_tokens: empty batch")
    shapes = {(s.f0.shape, s.z.shape) for s in selected}
    if len(shapes) != 1:
        raise ModelError(f"collate_tokens: objects have different token shapes {sorted(shapes)}; select them with one config")

    def stack(name: str) -> "torch.Tensor":
        return torch.from_numpy(np.stack([getattr(s, name) for s in selected])).to(device=device, dtype=torch.float32)

    return TokenBatch(stack("f0"), stack("f0_pos"), stack("z"), stack("z_pos"))
