"""No tracebacks: every case issue #19 listed (items 4 and 6) is a one-line error with exit code 2,
found before any work (options and output paths are checked first), free of Python reprs."""

from __future__ import annotations

import json
import re
import shutil
import socket
from pathlib import Path

import pytest

from funart.cli import main


def _rc(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse's usage errors
        return int(exc.code)


PYTHON_REPR = re.compile(r"Traceback|PosixPath\(|WindowsPath\(|np\.\w+\(|array\(|\[\'|\{\'|\(\'")
"""what a message never shows: a traceback, a path's, numpy value's or list's / dict's / tuple's repr"""


def _one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert not PYTHON_REPR.search(err[0]), err[0]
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


def test_a_busy_port_is_one_line(scene, capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        assert _rc(["view", str(scene), "--port", str(busy.getsockname()[1])]) == 2
    assert "Address already in use" in _one_line(capsys)


def _edited_scene(scene: Path, folder: Path, edit) -> Path:
    shutil.copytree(scene, folder)
    (folder / "funart_output.json").unlink(missing_ok=True)
    data = json.loads((folder / "scene_graph.json").read_text())
    edit(data["objects"][0])
    (folder / "scene_graph.json").write_text(json.dumps(data))
    return folder


def _revolute_20_rad(obj: dict) -> None:
    part = next(p for p in obj["parts"] if p["joint"]["type"] in ("prismatic", "revolute"))
    part["joint"].update(type="revolute", lower=0.0, upper=20.0)
    part["kind"] = "rotational"


@pytest.mark.parametrize("name, edit, message", [
    ("escape", lambda o: o.update(base_mesh="../../../../etc/hostname"), "../../../../etc/hostname is outside the scene folder"),
    ("absolute", lambda o: o.update(base_mesh="/etc/hostname"), "/etc/hostname is outside the scene folder"),
    ("range", _revolute_20_rad, "a revolute range of 20 rad is more than a full turn"),
])
@pytest.mark.parametrize("command", ["check", "export", "predict"])
def test_scene_files_are_confined_and_their_joints_checked(name, edit, message, command, scene, tmp_path, capsys):
    bad = _edited_scene(scene, tmp_path / name, edit)
    assert _rc([command, str(bad), "--out", str(tmp_path / "o")]) == 2
    assert message in _one_line(capsys)
    assert not (tmp_path / "o").exists()


XXE = {
    "xxe.urdf": '<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY host SYSTEM "file:///etc/hostname">]>\n'
                '<robot name="r"><link name="&host;"/></robot>\n',
    "xxe.xml": '<?xml version="1.0"?>\n<!DOCTYPE mujoco [<!ENTITY host SYSTEM "file:///etc/hostname">]>\n'
               '<mujoco model="r"><worldbody><body name="&host;"><geom size="0.1"/></body></worldbody></mujoco>\n',
}


@pytest.mark.parametrize("file_name", sorted(XXE))
@pytest.mark.parametrize("command", [["check", "--out", "{tmp}/o"], ["plan", "r/x=0.1"], ["assets", "import", "--out", "{tmp}/o"]])
def test_xml_with_entities_is_refused(command, file_name, tmp_path, capsys):
    urdf = tmp_path / file_name
    urdf.write_text(XXE[file_name])
    argv = [a.format(tmp=tmp_path) for a in command]
    argv = argv[:2] + [str(urdf)] + argv[2:] if argv[0] == "assets" else argv[:1] + [str(urdf)] + argv[1:]
    assert _rc(argv) == 2
    assert "refused unsafe XML" in _one_line(capsys)
    assert not (tmp_path / "o").exists()
