"""Atomic outputs get ordinary permissions (umask-respecting), not mkstemp / mkdtemp's private ones."""

from __future__ import annotations

import os
import stat

import pytest

from funart.fsio import atomic_output_dir, atomic_write_text


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_atomic_outputs_follow_the_umask(tmp_path, umask):
    old = os.umask(umask)
    try:
        atomic_write_text(tmp_path / "a.json", "{}")
        with atomic_output_dir(tmp_path / "out") as d:
            (d / "x.txt").write_text("x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.json").stat().st_mode) == 0o666 & ~umask
    assert stat.S_IMODE((tmp_path / "out").stat().st_mode) == 0o777 & ~umask
    assert (tmp_path / "out" / "x.txt").read_text() == "x"
