"""The O-Voxel format: validation, canonical order, positions, quantisation, npz round trip."""

from __future__ import annotations

import numpy as np
import pytest

from funart.errors import InputError
from funart.fsio import write_npz
from funart.geometry import Canonicalization
from funart.ovoxel import (
    OVoxel,
    dequantize_vertices,
    pack_flags,
    quantize_vertices,
    read_ovoxel,
    unpack_flags,
    write_ovoxel,
)

CANON = Canonicalization(np.array([1.0, -2.0, 0.5]), 2.0)


def _random_ovoxel(rng, n=200, R=32, with_orientation=True) -> OVoxel:
    keys = rng.choice(R**3, size=n, replace=False)
    coords = np.stack([keys // (R * R), (keys // R) % R, keys % R], axis=1)
    op = rng.random((n, 3)) < 0.5 if with_orientation else None
    return OVoxel.from_unsorted(coords, rng.random((n, 3)).astype(np.float32), rng.random((n, 3)) < 0.3, R, CANON, op)


def test_rows_sorted_lexicographically_and_positions(rng):
    ov = _random_ovoxel(rng)
    c = ov.coords.astype(np.int64)
    assert np.all(np.diff((c[:, 0] * 32 + c[:, 1]) * 32 + c[:, 2]) > 0)
    canon = ov.positions_canonical()
    np.testing.assert_allclose(canon, (c + ov.vertices) / 32 - 0.5)
    np.testing.assert_allclose(ov.positions_metric(), canon / 2.0 + np.array([1.0, -2.0, 0.5]))
    assert ov.voxel_size_m == pytest.approx(1.0 / 64.0)
    assert not ov.coords.flags.writeable


def test_from_unsorted_keeps_rows_together(rng):
    coords = np.array([[3, 0, 0], [0, 0, 1], [0, 0, 0]])
    verts = np.array([[0.3, 0, 0], [0.1, 0, 0], [0.0, 0, 0]], dtype=np.float32)
    flags = np.array([[True, False, False], [False, True, False], [False, False, True]])
    ov = OVoxel.from_unsorted(coords, verts, flags, 4, CANON)
    np.testing.assert_array_equal(ov.coords, [[0, 0, 0], [0, 0, 1], [3, 0, 0]])
    np.testing.assert_allclose(ov.vertices[:, 0], [0.0, 0.1, 0.3])
    np.testing.assert_array_equal(ov.flags, flags[[2, 1, 0]])


@pytest.mark.parametrize(
    "coords, verts, match",
    [
        ([[1, 0, 0], [0, 0, 0]], [[0.5] * 3] * 2, "sorted"),
        ([[0, 0, 0], [0, 0, 0]], [[0.5] * 3] * 2, "unique"),
        ([[0, 0, 4]], [[0.5] * 3], r"\[0, 4\)"),
        ([[0, 0, -1]], [[0.5] * 3], r"\[0, 4\)"),
        ([[0, 0, 0]], [[1.5, 0, 0]], r"\[0, 1\]"),
    ],
)
def test_validation_errors(coords, verts, match):
    n = len(coords)
    with pytest.raises(InputError, match=match):
        OVoxel(np.array(coords), np.array(verts, dtype=np.float32), np.zeros((n, 3), bool), 4, CANON)


def test_flags_must_be_bool():
    with pytest.raises(InputError, match="flags"):
        OVoxel(np.zeros((1, 3), int), np.zeros((1, 3), np.float32), np.zeros((1, 3), np.uint8), 4, CANON)


def test_quantisation_matches_the_data_toolkit():
    v = np.array([[0.0, 0.5, 1.0], [0.999, 0.00392, 1.2], [-0.1, 0.2, 0.70001]], dtype=np.float32)
    q = quantize_vertices(v)
    # toolkit: (clamp(v, 0, 1) * 255).type(torch.uint8) truncates
    np.testing.assert_array_equal(q, [[0, 127, 255], [254, 0, 255], [0, 51, 178]])
    np.testing.assert_allclose(dequantize_vertices(q), q / 255.0)
    assert q.dtype == np.uint8


def test_flag_packing_is_x_plus_2y_plus_4z():
    flags = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [0, 0, 0]], dtype=bool)
    np.testing.assert_array_equal(pack_flags(flags), [1, 2, 4, 7, 0])
    np.testing.assert_array_equal(unpack_flags(pack_flags(flags)), flags)


def test_vae_input_layout(rng):
    ov = _random_ovoxel(rng, n=10)
    x = ov.vae_input(quantize=False)
    assert x.shape == (10, 6) and x.dtype == np.float32
    np.testing.assert_allclose(x[:, :3], ov.vertices - 0.5)
    np.testing.assert_allclose(x[:, 3:], ov.flags - 0.5)
    np.testing.assert_allclose(ov.vae_input()[:, :3], ov.quantized().vertices - 0.5)


@pytest.mark.parametrize("quantize", [False, True])
def test_npz_round_trip(tmp_path, rng, quantize):
    ov = _random_ovoxel(rng)
    path = tmp_path / "ov.npz"
    write_ovoxel(path, ov, quantize=quantize)
    back = read_ovoxel(path)
    np.testing.assert_array_equal(back.coords, ov.coords)
    np.testing.assert_array_equal(back.flags, ov.flags)
    np.testing.assert_array_equal(back.outward_positive, ov.outward_positive)
    expected = ov.quantized().vertices if quantize else ov.vertices
    np.testing.assert_array_equal(back.vertices, expected)
    assert back.resolution == ov.resolution
    np.testing.assert_array_equal(back.canonical.centre, CANON.centre)
    assert back.canonical.scale == CANON.scale


def test_npz_is_deterministic_and_orientation_optional(tmp_path, rng):
    ov = _random_ovoxel(rng, with_orientation=False)
    write_ovoxel(tmp_path / "a.npz", ov)
    write_ovoxel(tmp_path / "b.npz", ov)
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    assert read_ovoxel(tmp_path / "a.npz").outward_positive is None


def test_read_errors_name_the_file_and_field(tmp_path, rng):
    with pytest.raises(InputError, match="missing.npz"):
        read_ovoxel(tmp_path / "missing.npz")
    write_npz(tmp_path / "other.npz", {"x": np.zeros(3)})
    with pytest.raises(InputError, match=r"other.npz.*missing arrays"):
        read_ovoxel(tmp_path / "other.npz")
    ov = _random_ovoxel(rng, n=5)
    from funart.ovoxel.format import ovoxel_arrays

    bad = dict(ovoxel_arrays(ov))
    bad["coords"] = bad["coords"][::-1].copy()
    write_npz(tmp_path / "bad.npz", bad)
    with pytest.raises(InputError, match=r"bad.npz.*sorted"):
        read_ovoxel(tmp_path / "bad.npz")
    bad = dict(ovoxel_arrays(ov))
    bad["format_version"] = np.array(99)
    write_npz(tmp_path / "v.npz", bad)
    with pytest.raises(InputError, match="format_version 99"):
        read_ovoxel(tmp_path / "v.npz")
