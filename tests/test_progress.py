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


def _funart(argv: list[str], tty: bool) -> str:
    """stderr (and stdout) of ``funart argv`` run in a pseudo-terminal (``tty``) or through pipes."""
    import os
    import subprocess
    import sys

    cmd = [sys.executable, "-c", "import sys; from funart.cli import main; sys.exit(main())", *argv]
    env = {**os.environ, "COLUMNS": "120", "OMP_NUM_THREADS": "1"}
    if not tty:
        done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
        assert done.returncode == 0, done.stderr
        return done.stdout + done.stderr
    import pty

    master, slave = pty.openpty()
    proc = subprocess.Popen(cmd, stdin=slave, stdout=slave, stderr=slave, env=env, close_fds=True)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:  # EIO: the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    assert proc.wait(timeout=600) == 0, b"".join(chunks)
    return b"".join(chunks).decode("utf-8", "replace")


def test_a_terminal_gets_progress_a_pipe_or_quiet_gets_none(tmp_path):
    """``funart capture`` in a real pseudo-terminal draws its per-frame bar; through pipes, or with
    --quiet on the terminal, neither a bar nor an info line is printed."""
    from funart.scene import save_scene

    save_scene(SceneGraph("s", [generate_object("nightstand", 0, name="ns")], room=Room(2.5, 2.5)), tmp_path / "scene")
    argv = ["capture", str(tmp_path / "scene"), "--frames", "3", "--width", "24", "--height", "16", "--out"]
    shown = _funart([*argv, str(tmp_path / "a")], tty=True)
    assert "capture" in shown and "3/3" in shown and "━" in shown
    piped = _funart([*argv, str(tmp_path / "b")], tty=False)
    assert "━" not in piped and "3/3" not in piped and "INFO" in piped  # info lines stay off a terminal
    quiet = _funart([*argv, str(tmp_path / "c"), "--quiet"], tty=True)
    assert "━" not in quiet and "INFO" not in quiet and "wrote 3 frames" in quiet  # the result line stays


def test_log_lines_print_above_the_bar_not_into_it(terminal):
    import logging

    from funart.progress import progress_bar

    handler = logging.StreamHandler(terminal)
    handler.setFormatter(logging.Formatter("%(levelname)s %(message)s"))
    root = logging.getLogger()
    root.addHandler(handler)
    try:
        with progress_bar(2, "work") as advance:
            advance("one")
            logging.getLogger("funart.test").warning("a warning while the bar is drawn")
            advance("two")
    finally:
        root.removeHandler(handler)
    assert "\x1b[2KWARNING a warning while the bar is drawn" in terminal.text()  # the bar's line cleared first
    assert handler.stream is terminal  # given back


def test_assets_generate_steps_a_bar_per_item_unless_quiet(tmp_path, terminal):
    from funart.cli import main

    assert main(["assets", "generate", "--category", "nightstand", "--count", "2", "--no-preview", "--out", str(tmp_path / "a")]) == 0
    assert "generate nightstand" in terminal.text() and "2/2" in terminal.text()
    drawn = terminal.text()
    assert main(["assets", "generate", "--category", "nightstand", "--count", "2", "--no-preview", "--quiet", "--out", str(tmp_path / "b")]) == 0
    assert terminal.text() == drawn and len(list((tmp_path / "b").iterdir())) == 2
