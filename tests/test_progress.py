"""Progress on long steps (funart.progress): one bar step per frame, silent off a terminal."""

from __future__ import annotations

import io

import numpy as np

from funart.capture import CaptureConfig, capture_sequence
from funart.procgen import generate_object
from funart.progress import sequence_progress
from funart.scene import Room, SceneGraph


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_sequence_progress_counts_frames_and_keeps_them(monkeypatch):
    seq = capture_sequence(SceneGraph("s", [generate_object("nightstand", 0, name="ns")], room=Room(2.5, 2.5)),
                           CaptureConfig(frames=3, width=24, height=16))
    term = _Terminal()
    monkeypatch.setattr("sys.stderr", term)
    with sequence_progress(seq, "capture") as counted:
        frames = list(counted)
    assert len(frames) == 3 and all(np.array_equal(a.depth_m, b.depth_m) for a, b in zip(frames, seq))
    assert "capture" in term.getvalue() and "3/3" in term.getvalue()  # drawn on a terminal
    quiet = _Terminal()
    monkeypatch.setattr("sys.stderr", quiet)
    with sequence_progress(seq, "capture", enabled=False) as counted:
        assert len(list(counted)) == 3
    assert quiet.getvalue() == ""
