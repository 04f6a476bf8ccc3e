"""Submanifold conv: both backends against dense conv3d(padding=1), gradients, backend choice."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from funart.backbone.conv import (
    SubMConv3d,
    conv_backend,
    resolve_backend,
    spconv_available,
    submanifold_conv3d,
)
from funart.backbone.sparse import SparseVoxelTensor
from funart.errors import ConfigError

BACKENDS = ["torch"] + (["spconv"] if spconv_available() else [])


def sparse_input(seed: int, shape=(7, 5, 6), batch=2, ci=3, density=0.4, dtype=torch.float32):
    g = torch.Generator().manual_seed(seed)
    mask = torch.rand((batch, *shape), generator=g) < density
    coords = torch.nonzero(mask)
    coords = coords[torch.randperm(len(coords), generator=g)]
    feats = torch.randn(len(coords), ci, generator=g, dtype=dtype)
    return SparseVoxelTensor(coords, feats, shape, batch)


def dense_reference(x: SparseVoxelTensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """conv3d on the dense grid; official weight [Co, dx, dy, dz, Ci] -> torch [Co, Ci, dx, dy, dz]."""
    out = F.conv3d(x.dense(), weight.permute(0, 4, 1, 2, 3), bias, padding=1)
    c = x.coords
    return out[c[:, 0], :, c[:, 1], c[:, 2], c[:, 3]]


@pytest.mark.parametrize("backend", BACKENDS)
def test_matches_dense_conv3d(backend):
    x = sparse_input(0)
    g = torch.Generator().manual_seed(1)
    w = torch.randn(4, 3, 3, 3, 3, generator=g)
    b = torch.randn(4, generator=g)
    with torch.no_grad():
        out = submanifold_conv3d(x, w, b, backend=backend)
    assert out.coords is x.coords and out.feats.shape == (x.num_voxels, 4)
    torch.testing.assert_close(out.feats, dense_reference(x, w, b), atol=1e-5, rtol=1e-5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_single_tap_reads_the_official_offset(backend):
    # Only W[:, dx=+1, dy=0, dz=0, :] = 1: out_i = x[i + e_x] (a correlation, x-major order).
    coords = torch.tensor([[0, 1, 1, 1], [0, 2, 1, 1], [0, 1, 2, 1], [0, 1, 1, 2]])
    feats = torch.tensor([[1.0], [2.0], [3.0], [4.0]])
    x = SparseVoxelTensor(coords, feats, (4, 4, 4), 1)
    for (dx, dy, dz), expect in {(1, 0, 0): 2.0, (0, 1, 0): 3.0, (0, 0, 1): 4.0}.items():
        w = torch.zeros(1, 3, 3, 3, 1)
        w[0, dx + 1, dy + 1, dz + 1, 0] = 1.0
        with torch.no_grad():
            out = submanifold_conv3d(x, w, None, backend=backend)
        assert out.feats[0, 0].item() == expect
        assert out.feats[1:, 0].tolist() == [0.0, 0.0, 0.0]


def test_torch_backend_gradients_match_dense():
    x = sparse_input(2, ci=5)
    g = torch.Generator().manual_seed(3)
    w0 = torch.randn(6, 3, 3, 3, 5, generator=g)
    b0 = torch.randn(6, generator=g)
    target = torch.randn(x.num_voxels, 6, generator=g)

    feats = x.feats.clone().requires_grad_()
    w, b = w0.clone().requires_grad_(), b0.clone().requires_grad_()
    out = submanifold_conv3d(x.replace(feats), w, b, backend="torch")
    (out.feats * target).sum().backward()

    feats_d = x.feats.clone().requires_grad_()
    wd, bd = w0.clone().requires_grad_(), b0.clone().requires_grad_()
    ref = dense_reference(x.replace(feats_d), wd, bd)
    (ref * target).sum().backward()
    for got, want in ((feats.grad, feats_d.grad), (w.grad, wd.grad), (b.grad, bd.grad)):
        torch.testing.assert_close(got, want, atol=1e-4, rtol=1e-4)


def test_torch_backend_gradcheck_double():
    x = sparse_input(4, shape=(3, 3, 3), batch=1, ci=2, density=0.6, dtype=torch.float64)
    g = torch.Generator().manual_seed(5)
    w = torch.randn(2, 3, 3, 3, 2, generator=g, dtype=torch.float64, requires_grad=True)
    b = torch.randn(2, generator=g, dtype=torch.float64, requires_grad=True)
    f = x.feats.clone().requires_grad_()
    assert torch.autograd.gradcheck(lambda f_, w_, b_: submanifold_conv3d(x.replace(f_), w_, b_, "torch").feats, (f, w, b))


def test_bfloat16_forward_close_to_fp32():
    x = sparse_input(6, ci=8)
    w = torch.randn(8, 3, 3, 3, 8) * 0.1
    with torch.no_grad():
        ref = submanifold_conv3d(x, w, None, backend="torch").feats
        out = submanifold_conv3d(x.replace(x.feats.bfloat16()), w.bfloat16(), None, backend="auto").feats
    assert out.dtype == torch.bfloat16
    torch.testing.assert_close(out.float(), ref, atol=0.05, rtol=0.05)


def test_backend_choice():
    x = sparse_input(7)
    w = torch.randn(2, 3, 3, 3, 3, requires_grad=True)
    assert resolve_backend(x.feats, w, "auto") == "torch"  # gradient needed: only torch trains on CPU
    with torch.no_grad():
        assert resolve_backend(x.feats, w, "auto") == ("spconv" if spconv_available() else "torch")
        assert resolve_backend(x.feats.bfloat16(), w.bfloat16(), "auto") == "torch"  # spconv CPU: fp32 only
        assert resolve_backend(x.feats, w, "torch") == "torch"
    with pytest.raises(ConfigError, match="unknown"):
        resolve_backend(x.feats, w, "cudnn")
    if spconv_available():
        with pytest.raises(ConfigError, match="fp32 forward only"):
            resolve_backend(x.feats, w, "spconv")
        with conv_backend("spconv"), torch.no_grad():
            assert resolve_backend(x.feats, w) == "spconv"


def test_module_parameters_and_shape_errors():
    conv = SubMConv3d(3, 5)
    assert tuple(conv.weight.shape) == (5, 3, 3, 3, 3) and tuple(conv.bias.shape) == (5,)
    assert set(conv.state_dict()) == {"weight", "bias"}
    bound = 1 / (27 * 3) ** 0.5
    assert float(conv.weight.detach().abs().max()) <= bound
    with pytest.raises(ValueError, match=r"\[Co, 3, 3, 3, 4\]"):
        submanifold_conv3d(sparse_input(8, ci=4), conv.weight)


@pytest.mark.skipif(not spconv_available(), reason="spconv not installed")
def test_spconv_cpu_is_repeatable():
    # spconv's CPU scatter races with several torch threads; our wrapper runs it single-threaded.
    x = sparse_input(0)
    g = torch.Generator().manual_seed(1)
    w, b = torch.randn(4, 3, 3, 3, 3, generator=g), torch.randn(4, generator=g)
    ref = dense_reference(x, w, b)
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        with torch.no_grad():
            for _ in range(100):
                torch.testing.assert_close(submanifold_conv3d(x, w, b, backend="spconv").feats, ref, atol=1e-5, rtol=1e-5)
    finally:
        torch.set_num_threads(threads)
    assert torch.get_num_threads() == threads
