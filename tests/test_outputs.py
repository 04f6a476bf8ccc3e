"""Outputs never destroy data (funart.outputs, funart.fsio): occupied --out, --out inside an input,
--overwrite, failed reruns, interrupted (SIGKILLed) writers."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from funart.cli import main
from funart.errors import OutputError
from funart.fsio import FAILED_SUFFIX, atomic_output_dir, committed_path, remove_stale_temps, set_output_status
from funart.manifest import MANIFEST_NAME, make_spec, output_context, read_manifest
from funart.outputs import check_output_dir, check_output_file

REPO = Path(__file__).resolve().parents[1]


def _output(folder: Path, command: str, status: str = "ok", text: str = "x") -> None:
    with output_context(make_spec(command)), atomic_output_dir(folder) as tmp:
        (tmp / "data.txt").write_text(text)
        if status != "ok":
            set_output_status(tmp, status, "it failed")


def _error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err  # one line, no traceback
    assert "Traceback" not in err[0] and "PosixPath" not in err[0]
    return err[0]


# ------------------------------------------------------------------------------------------------
# what may be replaced
# ------------------------------------------------------------------------------------------------
def test_a_folder_funart_did_not_write_is_never_replaced(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("precious")
    for overwrite in (False, True):
        with pytest.raises(OutputError, match="FunArt did not write"):
            check_output_dir(mine, "capture", overwrite=overwrite)
    with pytest.raises(OutputError, match="FunArt did not write"), atomic_output_dir(mine):
        pass  # the Python API refuses too
    assert (mine / "notes.txt").read_text() == "precious"
    (tmp_path / "empty").mkdir()
    check_output_dir(tmp_path / "empty", "capture")
    check_output_dir(tmp_path / "absent" / "deeper", "capture")


def test_another_commands_output_needs_overwrite_and_the_same_commands_is_replaced(tmp_path):
    out = tmp_path / "out"
    _output(out, "map")
    check_output_dir(out, "map")
    with pytest.raises(OutputError, match="holds the output of 'funart map'.*--overwrite"):
        check_output_dir(out, "capture")
    check_output_dir(out, "capture", overwrite=True)
    _output(out, "map", text="second")
    assert (out / "data.txt").read_text() == "second"
    (out / MANIFEST_NAME).write_text("not json")
    with pytest.raises(OutputError, match="damaged"):
        check_output_dir(out, "map")
    check_output_dir(out, "map", overwrite=True)


def test_outputs_overlapping_an_input_are_refused(tmp_path):
    seq = tmp_path / "seq"
    seq.mkdir()
    (seq / "sequence.json").write_text("{}")
    with pytest.raises(OutputError, match="is the input"):
        check_output_dir(seq, "map", [seq])
    with pytest.raises(OutputError, match="inside the input"):
        check_output_dir(seq / "map", "map", [seq])
    with pytest.raises(OutputError, match="holds the input"):
        check_output_dir(tmp_path, "map", [seq])
    with pytest.raises(OutputError, match="is the input"):
        check_output_file(seq / "sequence.json", [seq / "sequence.json"], overwrite=True)
    os.symlink(seq, tmp_path / "link")
    with pytest.raises(OutputError, match="is the input"):
        check_output_dir(tmp_path / "link", "map", [seq])  # through a symlink too


def test_paths_that_cannot_be_written_are_refused_before_any_work(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="is a file, expected a folder"):
        check_output_dir(tmp_path / "file", "map")
    with pytest.raises(OutputError, match="is a file, not a folder"):
        check_output_dir(tmp_path / "file" / "sub", "map")
    with pytest.raises(OutputError, match="cannot create anything in /proc"):
        check_output_dir("/proc/funart-out", "map")
    with pytest.raises(OutputError, match="bytes long"):
        check_output_dir(tmp_path / ("n" * 240), "map")
    with pytest.raises(OutputError, match="exists: pass --overwrite"):
        check_output_file(tmp_path / "file")
    check_output_file(tmp_path / "file", overwrite=True)
    with pytest.raises(OutputError, match="is a folder, expected a file"):
        check_output_file(tmp_path)


# ------------------------------------------------------------------------------------------------
# failed reruns and interrupted writers
# ------------------------------------------------------------------------------------------------
def test_a_failed_rerun_never_replaces_a_good_result(tmp_path):
    out = tmp_path / "out"
    _output(out, "run", text="good")
    with output_context(make_spec("run")), atomic_output_dir(out) as tmp:
        (tmp / "data.txt").write_text("bad")
        set_output_status(tmp, "failed", "no objects")
    assert (out / "data.txt").read_text() == "good" and read_manifest(out).status == "ok"
    failed = tmp_path / ("out" + FAILED_SUFFIX)
    assert committed_path(tmp) == failed and read_manifest(failed).status == "failed"
    _output(out, "run", status="failed")  # a failed run over a failed run replaces it
    with output_context(make_spec("run")), atomic_output_dir(tmp_path / "new") as tmp:
        set_output_status(tmp, "failed", "first run")  # nothing good to keep: committed in place
    assert committed_path(tmp) == tmp_path / "new" and read_manifest(tmp_path / "new").status == "failed"


_WRITER = """
import os, signal, sys, time
from pathlib import Path
from funart.fsio import atomic_output_dir
with atomic_output_dir(Path(sys.argv[1])) as tmp:
    (tmp / "half.bin").write_bytes(b"x" * 1000)
    Path(sys.argv[2]).write_text(str(tmp))
    if sys.argv[3] == "kill":
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(60)
"""


def _writer(tmp_path: Path, mode: str) -> tuple[subprocess.Popen, Path]:
    marker = tmp_path / f"marker-{mode}"
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(tmp_path / "out"), str(marker), mode], cwd=REPO)
    for _ in range(600):
        if marker.exists() or proc.poll() is not None:
            break
        time.sleep(0.05)
    return proc, Path(marker.read_text())


def test_an_interrupted_run_leaves_a_temp_the_next_run_removes_and_a_live_writers_temp_is_kept(tmp_path):
    _output(tmp_path / "out", "api", text="previous")
    killed, stale = _writer(tmp_path, "kill")
    assert killed.wait(30) == -signal.SIGKILL and stale.is_dir()  # SIGKILL: no cleanup ran
    alive, live = _writer(tmp_path, "sleep")  # the next writer removes the dead one's temp first
    try:
        assert not stale.exists() and live.is_dir()
        assert remove_stale_temps(tmp_path) == []  # a running writer's temp is locked: kept
        _output(tmp_path / "other", "api")
        assert live.is_dir()
    finally:
        alive.send_signal(signal.SIGKILL)
        alive.wait(30)
    _output(tmp_path / "out", "api", text="next")  # the next run cleans what the killed writer left
    assert not live.exists()
    assert (tmp_path / "out" / "data.txt").read_text() == "next"
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_a_commit_killed_between_its_renames_is_restored(tmp_path):
    _output(tmp_path / "out", "api", text="previous")
    os.rename(tmp_path / "out", tmp_path / ".out.funart-abcd1234.old")  # the state between the two renames
    remove_stale_temps(tmp_path)
    assert (tmp_path / "out" / "data.txt").read_text() == "previous"


# ------------------------------------------------------------------------------------------------
# from the command line: one line, exit 2, nothing touched, before any work
# ------------------------------------------------------------------------------------------------
@pytest.fixture()
def scene(tmp_path) -> Path:
    from funart.procgen import generate_object
    from funart.scene import Room, SceneGraph, save_scene

    save_scene(SceneGraph("s", [generate_object("nightstand", 0, name="ns0")], room=Room(2.5, 2.5)), tmp_path / "scene")
    return tmp_path / "scene"


def _capture(scene: Path, out: Path, *extra: str) -> int:
    return main(["capture", str(scene), "--out", str(out), "--frames", "2", "--width", "24", "--height", "16", *extra])


def test_cli_occupied_out_is_refused_and_kept(scene, tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "photo.jpg").write_bytes(b"\xff\xd8")
    for extra in ((), ("--overwrite",)):
        assert _capture(scene, mine, *extra) == 2
        assert "FunArt did not write" in _error_line(capsys)
    assert [p.name for p in mine.iterdir()] == ["photo.jpg"]
    (tmp_path / "a_file").write_text("keep")
    assert _capture(scene, tmp_path / "a_file") == 2
    assert "is a file" in _error_line(capsys) and (tmp_path / "a_file").read_text() == "keep"


def test_cli_out_equal_to_or_inside_the_input_is_refused(scene, tmp_path, capsys):
    seq = tmp_path / "seq"
    assert _capture(scene, seq) == 0
    capsys.readouterr()
    before = sorted(p.relative_to(seq) for p in seq.rglob("*"))
    assert main(["map", str(seq), "--out", str(seq)]) == 2
    assert "is the input" in _error_line(capsys)
    assert main(["map", str(seq), "--out", str(seq / "map")]) == 2
    assert "inside the input" in _error_line(capsys)
    assert _capture(scene, scene) == 2
    assert "is the input" in _error_line(capsys)
    assert sorted(p.relative_to(seq) for p in seq.rglob("*")) == before


def test_cli_overwrite_replaces_another_commands_output(scene, tmp_path, capsys):
    out = tmp_path / "out"
    _output(out, "map")
    assert _capture(scene, out) == 2
    assert "holds the output of 'funart map'" in _error_line(capsys)
    assert _capture(scene, out, "--overwrite") == 0
    assert read_manifest(out).command == "capture" and (out / "sequence.json").is_file()
    assert _capture(scene, out) == 0  # its own output: rerun in place without --overwrite
    m = read_manifest(out)
    assert "overwrite" not in m.config


def test_cli_plan_json_that_exists_needs_overwrite(scene, tmp_path, capsys):
    answers = tmp_path / "answers.json"
    answers.write_text(json.dumps(["mine"]))
    assert main(["plan", str(scene), "ns0/nothing=0.1", "--json", str(answers)]) == 2
    assert "exists: pass --overwrite" in _error_line(capsys)
    assert json.loads(answers.read_text()) == ["mine"]


def test_a_checkpoint_written_before_manifests_is_resumed_but_a_foreign_folder_is_not(tmp_path):
    """A training run from before output manifests: its checkpoint/ holds only the checkpoint's
    own files, so the trainer may replace it; one foreign file and it stays refused."""
    import torch

    from funart.backbone.vae_checkpoint import save_checkpoint

    enc, dec = torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)
    opt = torch.optim.AdamW([*enc.parameters(), *dec.parameters()])
    old = tmp_path / "run" / "checkpoint"
    old.mkdir(parents=True)
    for name in ("state.json", "model.safetensors", "optimizer.safetensors"):
        (old / name).write_text("{}")
    save_checkpoint(old, enc, dec, opt, {"step": 7})
    assert json.loads((old / "state.json").read_text())["step"] == 7
    assert read_manifest(old) is not None

    foreign = tmp_path / "other" / "checkpoint"
    foreign.mkdir(parents=True)
    (foreign / "state.json").write_text("{}")
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(OutputError, match="did not write"):
        save_checkpoint(foreign, enc, dec, opt, {"step": 1})
    assert (foreign / "notes.txt").read_text() == "mine"
