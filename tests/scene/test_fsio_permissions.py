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


def test_an_atomic_write_replaces_a_hard_link_instead_of_writing_through_it(tmp_path):
    """A work folder copied with hard links (``cp -al``) must not see the copy's rewrites."""
    original = tmp_path / "a" / "backbone.json"
    original.parent.mkdir()
    original.write_text('{"backbone": "v1"}')
    (tmp_path / "b").mkdir()
    copy = tmp_path / "b" / "backbone.json"
    os.link(original, copy)
    atomic_write_text(copy, '{"backbone": "v2"}')
    assert copy.read_text() == '{"backbone": "v2"}'
    assert original.read_text() == '{"backbone": "v1"}'
