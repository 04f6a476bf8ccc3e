"""The map cache key follows a sequence's content, not only its file names and sizes."""

from __future__ import annotations

import numpy as np

from funart.pipeline.reconstruction import sequence_fingerprint


def _sequence(root, depth_value: float):
    (root / "depth").mkdir(parents=True)
    (root / "sequence.json").write_text('{"frames": 1}')
    np.save(root / "depth" / "000000.npy", np.full((4, 4), depth_value, dtype=np.float32))
    return root


def test_a_recaptured_sequence_with_the_same_names_and_sizes_gets_a_new_fingerprint(tmp_path):
    first = _sequence(tmp_path / "a", 1.0)
    second = _sequence(tmp_path / "b", 2.0)
    assert (first / "depth" / "000000.npy").stat().st_size == (second / "depth" / "000000.npy").stat().st_size
    assert sequence_fingerprint(first) != sequence_fingerprint(second)


def test_the_fingerprint_ignores_where_the_folder_is(tmp_path):
    assert sequence_fingerprint(_sequence(tmp_path / "a", 1.0)) == sequence_fingerprint(_sequence(tmp_path / "b", 1.0))


def test_a_renamed_frame_changes_the_fingerprint(tmp_path):
    seq = _sequence(tmp_path / "a", 1.0)
    before = sequence_fingerprint(seq)
    (seq / "depth" / "000000.npy").rename(seq / "depth" / "000001.npy")
    assert sequence_fingerprint(seq) != before
