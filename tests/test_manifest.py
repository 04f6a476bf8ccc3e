"""The output manifest written by every atomic output folder (funart.manifest, funart.fsio)."""

from __future__ import annotations

import json
import os

import pytest

from funart.cli import main
from funart.errors import OutputError
from funart.fsio import atomic_output_dir, remove_partial_outputs, set_output_status
from funart.manifest import (
    MANIFEST_NAME,
    ManifestError,
    make_spec,
    output_context,
    read_manifest,
    up_to_date,
)


def test_atomic_output_writes_the_manifest_of_the_current_spec(tmp_path):
    src = tmp_path / "input"
    src.mkdir()
    (src / "a.txt").write_text("hello")
    spec = make_spec("capture", [src], {"frames": 3, "where": tmp_path})
    with output_context(spec):
        with atomic_output_dir(tmp_path / "out") as tmp:
            (tmp / "data.txt").write_text("x")
            assert not (tmp / MANIFEST_NAME).exists()  # written last, at the commit
            with atomic_output_dir(tmp / "inner") as inner:  # part of the outer output: no manifest of its own
                (inner / "y.txt").write_text("y")
    m = read_manifest(tmp_path / "out")
    assert m.command == "capture" and m.status == "ok" and m.error is None
    assert m.config == {"frames": 3, "where": str(tmp_path)}
    assert [(r.path, r.kind, r.files, r.bytes) for r in m.inputs] == [(str(src), "dir", 1, 5)]
    assert m.funart_version and m.created.endswith("+00:00")
    assert read_manifest(tmp_path / "out" / "inner") is None
    assert up_to_date(tmp_path / "out", spec) == (True, f"done {m.created}")


def test_without_a_context_the_command_is_api_and_a_failure_is_recorded(tmp_path):
    with atomic_output_dir(tmp_path / "out") as tmp:
        set_output_status(tmp, "failed", "no objects")
    m = read_manifest(tmp_path / "out")
    assert (m.command, m.status, m.error) == ("api", "failed", "no objects")
    ok, why = up_to_date(tmp_path / "out", make_spec("api"))
    assert not ok and why == "previous run failed: no objects"
    with pytest.raises(ValueError, match="not the temp folder"):
        set_output_status(tmp_path / "out", "failed")


def test_an_exception_leaves_neither_folder_nor_manifest(tmp_path):
    with pytest.raises(RuntimeError), atomic_output_dir(tmp_path / "out") as tmp:
        (tmp / "half.txt").write_text("x")
        raise RuntimeError("stop")
    assert list(tmp_path.iterdir()) == []


def test_up_to_date_says_why_not(tmp_path):
    src = tmp_path / "scene.json"
    src.write_text("{}")
    spec = make_spec("capture", [src], {"frames": 3})
    folder = tmp_path / "out"
    assert up_to_date(folder, spec) == (False, "no output")
    folder.mkdir()
    (folder / "user_file.txt").write_text("mine")
    assert up_to_date(folder, spec) == (False, "no manifest")  # existence alone never counts
    with pytest.raises(OutputError, match="FunArt did not write"), atomic_output_dir(folder):
        pass  # a folder FunArt did not write is never replaced
    assert (folder / "user_file.txt").read_text() == "mine"
    (folder / "user_file.txt").unlink()
    with output_context(spec), atomic_output_dir(folder):
        pass
    assert up_to_date(folder, spec)[0]
    assert up_to_date(folder, make_spec("capture", [src], {"frames": 4})) == (False, "configuration changed: frames")
    assert up_to_date(folder, make_spec("run", [src], {"frames": 3}))[1] == "written by 'capture', not 'run'"
    src.write_text('{"changed": true}')
    assert up_to_date(folder, make_spec("capture", [src], {"frames": 3})) == (False, f"input {src} changed since")


@pytest.mark.parametrize(
    "text, message",
    [
        ("not json", "not a readable JSON manifest"),
        ("[]", "expected a JSON object"),
        ('{"schema": "other", "version": 1}', "schema/version"),
        ('{"schema": "funart.output", "version": 1, "command": 3}', "field command is 3"),
    ],
)
def test_a_damaged_manifest_is_one_clear_error(tmp_path, text, message):
    (tmp_path / MANIFEST_NAME).write_text(text)
    with pytest.raises(ManifestError, match=message):
        read_manifest(tmp_path)
    assert up_to_date(tmp_path, make_spec("api"))[0] is False


def test_bad_status_and_inputs_fields(tmp_path):
    with atomic_output_dir(tmp_path / "out"):
        pass
    raw = json.loads((tmp_path / "out" / MANIFEST_NAME).read_text())
    for key, value, message in (("status", "done", "status \"done\""), ("inputs", [{"path": "x"}], r"inputs\[0\]")):
        (tmp_path / "out" / MANIFEST_NAME).write_text(json.dumps({**raw, key: value}))
        with pytest.raises(ManifestError, match=message):
            read_manifest(tmp_path / "out")


def test_remove_partial_outputs_removes_only_the_temps_of_that_path(tmp_path):
    (tmp_path / ".scene.funart-abcd1234.tmp").mkdir()
    (tmp_path / ".scene.funart-abcd1234.tmp" / "half.ply").write_text("x")
    (tmp_path / ".scene.funart-zz_9zz99.tmp").write_text("half a file")
    keep = [tmp_path / ".scene.cache.funart-abcd1234.tmp", tmp_path / ".scene.funart-old-123", tmp_path / "scene",
            tmp_path / ".scenes.funart-abcd1234.tmp", tmp_path / ".scene.abcd1234.tmp"]  # the last: another program's temp
    for k in keep:
        k.mkdir()
    removed = remove_partial_outputs(tmp_path / "scene")
    assert sorted(p.name for p in removed) == [".scene.funart-abcd1234.tmp", ".scene.funart-zz_9zz99.tmp"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(k.name for k in keep)


def test_cli_outputs_record_the_command_inputs_and_options(tmp_path, capsys):
    from funart.procgen import generate_object
    from funart.scene import Room, SceneGraph, save_scene

    save_scene(SceneGraph("s", [generate_object("nightstand", 0, name="ns0")], room=Room(2.5, 2.5)), tmp_path / "scene")
    assert read_manifest(tmp_path / "scene").command == "api"
    assert main(["capture", str(tmp_path / "scene"), "--out", str(tmp_path / "seq"), "--frames", "2", "--width", "24", "--height", "16"]) == 0
    m = read_manifest(tmp_path / "seq")
    assert m.command == "capture" and m.status == "ok"
    assert [r.path for r in m.inputs] == [str((tmp_path / "scene").absolute())]
    assert m.config["frames"] == 2 and "out" not in m.config
    assert os.path.isfile(tmp_path / "seq" / "sequence.json")
    capsys.readouterr()
