"""One --segmenter vocabulary (auto | masks | geometric) for ``funart map`` and ``funart run``."""

from __future__ import annotations

import json

import pytest

from funart.capture import CaptureConfig, capture_to_disk
from funart.capture.demo import box_room_scene
from funart.cli import build_parser, main
from funart.commands.capture import SEGMENTER_CHOICES
from funart.mapping import load_map
from funart.mapping.segment import SEGMENTER_CHOICES as MAPPING_CHOICES


@pytest.fixture(scope="module")
def sequences(tmp_path_factory):
    """(a captured sequence with instance masks, the same sequence declaring none)."""
    root = tmp_path_factory.mktemp("seg")
    capture_to_disk(box_room_scene(2), root / "masks", CaptureConfig(frames=6, width=40, height=30, seed=1))
    capture_to_disk(box_room_scene(2), root / "plain", CaptureConfig(frames=6, width=40, height=30, seed=1))
    meta_path = root / "plain" / "sequence.json"
    meta = json.loads(meta_path.read_text())
    meta["has_instance"] = False
    meta_path.write_text(json.dumps(meta))
    return root / "masks", root / "plain"


def test_the_cli_and_the_mapping_factory_agree_on_the_names():
    assert SEGMENTER_CHOICES == MAPPING_CHOICES == ("auto", "masks", "geometric")


@pytest.mark.parametrize("command", [["map", "SEQ", "--out", "OUT"], ["run", "SEQ", "--out", "OUT"], ["demo"]])
def test_map_run_and_demo_take_the_same_segmenter_option(command, tmp_path):
    (tmp_path / "SEQ").mkdir()
    argv = [str(tmp_path / a) if a in ("SEQ", "OUT") else a for a in command]
    parser = build_parser()
    assert parser.parse_args(argv).segmenter == "auto"
    for name in SEGMENTER_CHOICES:
        assert parser.parse_args(argv + ["--segmenter", name]).segmenter == name
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(argv + ["--segmenter", "gt"])
    assert exc.value.code == 2


@pytest.mark.parametrize("command", ["map", "run", "demo"])
def test_help_names_the_three_segmenters(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "{auto,masks,geometric}" in out and "'masks' fuses the sequence's 2D instance masks" in out


def test_map_auto_picks_masks_when_present_else_geometric(sequences, tmp_path, capsys):
    with_masks, plain = sequences
    assert main(["map", str(with_masks), "--out", str(tmp_path / "a"), "--voxel-size", "0.04"]) == 0
    assert load_map(tmp_path / "a").source["segmenter"] == "masks"
    assert main(["map", str(plain), "--out", str(tmp_path / "b"), "--voxel-size", "0.04", "--segmenter", "auto"]) == 0
    assert load_map(tmp_path / "b").source["segmenter"] == "geometric"
    assert "(geometric segmenter)" in capsys.readouterr().out


def test_map_masks_without_masks_names_the_sequence(sequences, tmp_path, capsys):
    _, plain = sequences
    assert main(["map", str(plain), "--out", str(tmp_path / "c"), "--segmenter", "masks"]) == 2
    err = capsys.readouterr().err
    assert f"{plain}: --segmenter masks, but the sequence has no instance/ masks" in err and "geometric or auto" in err
    assert not (tmp_path / "c").exists()
