"""No tracebacks: every case issue #19 listed is a one-line error with exit code 2, found before
any work (options and output paths are checked first)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from funart.cli import main


def _rc(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's usage errors
        return int(exc.code)


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and "PosixPath(" not in err[0]
    return err[0]


@pytest.fixture(scope="module")
def scene(tmp_path_factory) -> Path:
    from funart.procgen import generate_object
    from funart.scene import Room, SceneGraph, save_scene

    folder = tmp_path_factory.mktemp("cli") / "scene"
    save_scene(SceneGraph("s", [generate_object("base_cabinet", 0, name="cab")], room=Room(2.5, 2.5)), folder)
    return folder


@pytest.fixture(scope="module")
def seq(scene) -> Path:
    out = scene.parent / "seq"
    assert main(["capture", str(scene), "--out", str(out), "--frames", "2", "--width", "24", "--height", "16"]) == 0
    return out


@pytest.mark.parametrize("command", ["map", "run", "capture"])
def test_an_unwritable_or_invalid_out_is_refused_before_any_work(command, scene, seq, tmp_path, capsys):
    src = str(scene if command == "capture" else seq)
    (tmp_path / "file").write_text("x")
    for out, message in (("/proc/funart-out", "cannot create anything in /proc"), (str(tmp_path / "file" / "o"), "is a file, not a folder"),
                         ("", "empty path")):
        assert _rc([command, src, "--out", out]) == 2
        assert message in _one_line(capsys)


def test_plan_json_unwritable(scene, capsys):
    assert _rc(["plan", str(scene), "cab/x=0.1", "--json", "/proc/answers.json"]) == 2
    assert "cannot create anything in /proc" in _one_line(capsys)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "{seq}", "--out", "{tmp}/o", "--device", "tpu"], "expected auto, cpu, cuda or cuda:N, got tpu"),
        (["predict", "{scene}", "--out", "{tmp}/o", "--device", "tpu"], "expected auto, cpu, cuda or cuda:N, got tpu"),
        (["predict", "{scene}", "--out", "{tmp}/o", "--resolution", "100"], "power of two"),
        (["run", "{seq}", "--out", "{tmp}/o", "--min-score", "1.5"], "in [0, 1]"),
        (["check", "{scene}", "--out", "{tmp}/o", "--tolerance-mm", "-5"], "expected a finite number >= 0, got -5"),
        (["check", "{scene}", "--out", "{tmp}/o", "--probe-mm", "nan"], "finite"),
        (["view", "{scene}", "--port", "99999"], "0 to 65535"),
    ],
)
def test_bad_options_are_one_line_usage_errors(argv, message, scene, seq, tmp_path, capsys):
    argv = [a.format(seq=seq, scene=scene, tmp=tmp_path) for a in argv]
    assert _rc(argv) == 2
    assert message in _one_line(capsys)
    assert not (tmp_path / "o").exists()


def test_plan_names_and_values_are_checked_before_the_decomposition(scene, tmp_path, capsys):
    from funart.scene import load_scene

    part = load_scene(scene).object("cab").movable_parts[0]
    lo, hi = part.joint.limits
    cases = [
        ("nope/door=0.1", "the scene has no object nope; its objects: cab"),
        ("cab/nothing=0.1", f"object cab has no part nothing; its parts: {part.name}"),
        (f"cab/{part.name}=40", "far outside the joint's range" if part.joint.type == "prismatic" else "more than a full turn"),
        (f"cab/{part.name}={hi + 2.5 * (hi - lo)}", "far outside the joint's range"),  # < one turn for a door
    ]
    for motion, message in cases:
        assert _rc(["plan", str(scene), motion, "--cache", str(tmp_path / "cache")]) == 2
        assert message in _one_line(capsys)
        assert not (tmp_path / "cache").exists()  # nothing decomposed
        assert _rc(["check", str(scene), "--out", str(tmp_path / "o"), "--plan", motion, "--cache", str(tmp_path / "cache")]) == 2
        assert message in _one_line(capsys)
        assert not (tmp_path / "cache").exists() and not (tmp_path / "o").exists()


def test_check_fusion_with_unknown_keys_is_refused(scene, tmp_path, capsys):
    fusion = tmp_path / "fusion.json"
    fusion.write_text(json.dumps({"a": 0.0, "bb": 1.0}))
    assert _rc(["check", str(scene), "--out", str(tmp_path / "o"), "--fusion", str(fusion)]) == 2
    assert "unknown fusion keys bb" in _one_line(capsys)
