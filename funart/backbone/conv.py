"""Submanifold 3x3x3 sparse convolution with the official TRELLIS.2 weight layout.

``weight`` is [Co, 3, 3, 3, Ci] (dims: out, dx, dy, dz, in), flattened to (Co, 27, Ci) with
k = 9*(dx+1) + 3*(dy+1) + (dz+1), and ``out_i = bias + sum_k W_k x[i + offset_k]`` over the
active neighbours (a correlation, like ``torch.nn.functional.conv3d(padding=1)`` on a dense
grid whose three spatial dims are x, y, z). Output voxels = input voxels.

Backends behind one interface:

- ``"torch"``: gather-GEMM in pure torch (sorted keys + searchsorted neighbour map, one
  gathered GEMM per kernel offset scattered with ``index_add_``). Any device, any float
  dtype, differentiable (a custom autograd function that keeps only the input and the map).
- ``"spconv"``: spconv 2.x native submanifold conv (same [Co, 3, 3, 3, Ci] weight, index
  pairs cached per level). Forward only on CPU builds (its backward needs CUDA), fp32/fp16.

``"auto"`` (the default; env ``FUNART_CONV_BACKEND`` or :func:`set_conv_backend` override)
picks per call: spconv when it is installed, the call needs no gradient and the dtype is
supported, torch otherwise. On CPU spconv always runs one thread (its CPU path is not thread
safe); measured on the shared 2-core machine (benchmarks/bench_backbone.py, two runs) its
forward takes 0.55-1.25x the time of the 1-thread torch gather-GEMM, and is 4-49x faster than
the torch gather-GEMM with 2 threads on a loaded CPU (its many small parallel regions stall when
the other core is busy), so it is the robust inference choice. Training (gradients) always
uses torch.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
from collections.abc import Iterator
from typing import Literal

import torch
from torch import nn

from funart.backbone.sparse import CENTRE_OFFSET, NeighbourMap, SparseVoxelTensor, neighbour_map
from funart.errors import ConfigError, listed

log = logging.getLogger(__name__)

ConvBackend = Literal["auto", "torch", "spconv"]
_BACKENDS = ("auto", "torch", "spconv")
_backend: str = os.environ.get("FUNART_CONV_BACKEND", "auto")
_spconv_state: dict[str, object] = {}


def set_conv_backend(name: ConvBackend) -> None:
    """Force a conv backend for every subsequent call ("auto" restores automatic choice)."""
    global _backend
    if name not in _BACKENDS:
        raise ConfigError(f"conv backend {name!r} is unknown; expected one of {listed(_BACKENDS)}")
    if name == "spconv" and not spconv_available():
        raise ConfigError("conv backend 'spconv' requested but spconv is not importable (pip install spconv)")
    _backend = name


def get_conv_backend() -> str:
    return _backend


@contextlib.contextmanager
def conv_backend(name: ConvBackend) -> Iterator[None]:
    """Context manager: use conv backend ``name`` inside the block."""
    old = _backend
    set_conv_backend(name)
    try:
        yield
    finally:
        set_conv_backend(old)  # type: ignore[arg-type]


def spconv_available() -> bool:
    if "ok" not in _spconv_state:
        try:
            import spconv.pytorch  # noqa: F401
            from spconv.cppconstants import CPU_ONLY_BUILD

            _spconv_state["ok"] = True
            _spconv_state["cpu_only"] = bool(CPU_ONLY_BUILD)
        except Exception as exc:  # ImportError, or a broken binary wheel
            log.debug("spconv unavailable: %s", exc)
            _spconv_state["ok"] = False
    return bool(_spconv_state["ok"])


def _spconv_supports(x: torch.Tensor, needs_grad: bool) -> bool:
    if not spconv_available():
        return False
    if x.device.type == "cpu":
        return not needs_grad and x.dtype == torch.float32
    if x.device.type == "cuda":
        return not bool(_spconv_state.get("cpu_only")) and x.dtype in (torch.float32, torch.float16)
    return False


def resolve_backend(feats: torch.Tensor, weight: torch.Tensor, name: str | None = None) -> str:
    """The backend a call with these tensors uses: ``name`` or the global setting, with
    "auto" resolved (spconv when it can run the call, else torch)."""
    name = name or _backend
    if name not in _BACKENDS:
        raise ConfigError(f"conv backend {name!r} is unknown; expected one of {listed(_BACKENDS)}")
    needs_grad = torch.is_grad_enabled() and (feats.requires_grad or weight.requires_grad)
    if name == "torch":
        return "torch"
    if name == "spconv":
        if not _spconv_supports(feats, needs_grad):
            raise ConfigError(
                f"conv backend 'spconv' cannot run this call (device {feats.device}, dtype {feats.dtype}, "
                f"needs_grad={needs_grad}): spconv's CPU build is fp32 forward only; use 'auto' or 'torch'"
            )
        return "spconv"
    return "spconv" if _spconv_supports(feats, needs_grad) else "torch"


# -- torch gather-GEMM ------------------------------------------------------------------------


class _GatherGemmConv(torch.autograd.Function):
    """out = x W_13^T + b + sum_{k != 13} scatter_add(out_rows_k, x[in_rows_k] W_k^T)."""

    @staticmethod
    def forward(ctx, feats, weight, bias, nmap: NeighbourMap):  # noqa: D401
        # weight: [Co, 27, Ci]
        out = feats @ weight[:, CENTRE_OFFSET, :].t()  # [N, Co]
        for k, pair in enumerate(nmap.pairs):
            if pair is None or len(pair[0]) == 0:
                continue
            out_rows, in_rows = pair
            out.index_add_(0, out_rows, feats.index_select(0, in_rows) @ weight[:, k, :].t())
        if bias is not None:
            out += bias
        ctx.nmap = nmap
        ctx.has_bias = bias is not None
        ctx.save_for_backward(feats, weight)
        return out

    @staticmethod
    def backward(ctx, grad_out):
        feats, weight = ctx.saved_tensors
        nmap: NeighbourMap = ctx.nmap
        grad_out = grad_out.contiguous()
        need_x, need_w, need_b = ctx.needs_input_grad[:3]
        grad_x = grad_out @ weight[:, CENTRE_OFFSET, :] if need_x else None  # [N, Ci]
        grad_w = torch.zeros_like(weight) if need_w else None  # [Co, 27, Ci]
        if need_w:
            grad_w[:, CENTRE_OFFSET, :] = grad_out.t() @ feats
        for k, pair in enumerate(nmap.pairs):
            if pair is None or len(pair[0]) == 0:
                continue
            out_rows, in_rows = pair
            g = grad_out.index_select(0, out_rows)  # [Mk, Co]
            if need_w:
                grad_w[:, k, :] = g.t() @ feats.index_select(0, in_rows)
            if need_x:
                grad_x.index_add_(0, in_rows, g @ weight[:, k, :])
        grad_b = grad_out.sum(0) if (need_b and ctx.has_bias) else None
        return grad_x, grad_w, grad_b, None


def gather_gemm_conv(x: SparseVoxelTensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """(N, Ci) -> (N, Co) with the torch backend; weight [Co, 3, 3, 3, Ci]."""
    co, ci = weight.shape[0], weight.shape[-1]
    w = weight.reshape(co, 27, ci)
    return _GatherGemmConv.apply(x.feats, w, bias, neighbour_map(x))


# -- spconv -------------------------------------------------------------------------------------


def _spconv_pairs(x: SparseVoxelTensor):
    data = x.cache.get("spconv_pairs", x.stride)
    if data is not None and data[3] == x.num_voxels and data[0].device == x.device:
        return data
    from spconv.core import ConvAlgo
    from spconv.pytorch import ops

    indices = x.coords.to(torch.int32).contiguous()
    outids, pairs, pair_num = ops.get_indice_pairs(
        indices, x.batch_size, list(x.spatial_shape), ConvAlgo.Native, [3, 3, 3], [1, 1, 1], [1, 1, 1],
        [1, 1, 1], [0, 0, 0], True, False,
    )
    data = (pairs, pair_num, outids, x.num_voxels)
    x.cache.set("spconv_pairs", x.stride, data)
    return data


def spconv_conv(x: SparseVoxelTensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """(N, Ci) -> (N, Co) with spconv's native submanifold conv (same weight layout)."""
    from cumm import tensorview as tv
    from spconv.core import ConvAlgo
    from spconv.pytorch import functional as Fsp

    feats = x.feats.contiguous()
    w = weight.contiguous()
    # spconv 2.3.8's CPU gather/scatter is not thread safe: with 2 torch threads about 1 call in
    # 10 corrupts an output row (tests/backbone/test_conv.py::test_spconv_cpu_is_repeatable).
    # Run it (and its index-pair generation) with one intra-op thread.
    threads = torch.get_num_threads()
    single = x.device.type == "cpu" and threads > 1
    if single:
        torch.set_num_threads(1)
    try:
        pairs, pair_num, _, n = _spconv_pairs(x)
        out = Fsp.indice_subm_conv(
            feats, w, pairs, pair_num, n, ConvAlgo.Native, None, None, 0.0, 0.0, tv.gemm.Activation.None_
        )
    finally:
        if single:
            torch.set_num_threads(threads)
    if bias is not None:
        out = out + bias
    return out


def submanifold_conv3d(
    x: SparseVoxelTensor, weight: torch.Tensor, bias: torch.Tensor | None = None, backend: str | None = None
) -> SparseVoxelTensor:
    """Submanifold 3x3x3 conv of ``x`` (N, Ci) with weight [Co, 3, 3, 3, Ci], bias (Co,).

    ``backend`` overrides the global setting for this call ("torch" / "spconv" / "auto").
    """
    if weight.ndim != 5 or weight.shape[1:4] != (3, 3, 3) or weight.shape[-1] != x.channels:
        raise ValueError(
            f"submanifold_conv3d: weight must be [Co, 3, 3, 3, {x.channels}], got {tuple(weight.shape)}"
        )
    name = resolve_backend(x.feats, weight, backend)
    fn = spconv_conv if name == "spconv" else gather_gemm_conv
    return x.replace(fn(x, weight, bias))


class SubMConv3d(nn.Module):
    """Submanifold 3x3x3 conv module; parameters ``weight`` [Co, 3, 3, 3, Ci] and ``bias`` [Co]
    (the official state-dict names and shapes). Init as the official flex_gemm layer:
    kaiming-uniform(a=sqrt 5) on the (Co, Ci, 3, 3, 3) view, bias U(+-1/sqrt(fan_in))."""

    def __init__(self, in_channels: int, out_channels: int, bias: bool = True):
        super().__init__()
        self.in_channels = int(in_channels)
        self.out_channels = int(out_channels)
        self.weight = nn.Parameter(torch.empty(out_channels, 3, 3, 3, in_channels))
        self.bias = nn.Parameter(torch.empty(out_channels)) if bias else None
        self.reset_parameters()

    def reset_parameters(self) -> None:
        if self.weight.device.type == "meta":
            return
        fan_in = self.in_channels * 27
        bound = 1.0 / math.sqrt(fan_in)  # kaiming_uniform(a=sqrt(5)) == U(+-1/sqrt(fan_in))
        with torch.no_grad():
            self.weight.uniform_(-bound, bound)
            if self.bias is not None:
                self.bias.uniform_(-bound, bound)

    def forward(self, x: SparseVoxelTensor) -> SparseVoxelTensor:
        return submanifold_conv3d(x, self.weight, self.bias)

    def extra_repr(self) -> str:
        return f"{self.in_channels}, {self.out_channels}, kernel=3x3x3, bias={self.bias is not None}"
