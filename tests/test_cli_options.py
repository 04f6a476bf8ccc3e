"""The shared option groups take their defaults from the config dataclasses (RunConfig, CaptureConfig,
TSDFConfig), and building every parser (``funart --help``) imports no heavy library."""

from __future__ import annotations

import argparse
import dataclasses
import subprocess
import sys

import pytest

from funart.cli import build_parser
from funart.pipeline.config import RunConfig


def _sub(name: str):
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return action.choices[name]


def test_run_and_demo_defaults_are_run_configs():
    defaults = {f.name: f.default for f in dataclasses.fields(RunConfig)}
    for name in ("run", "demo"):
        args = _sub(name).parse_args([".", "--out", "o"] if name == "run" else [])
        assert (args.device, args.backbone, args.weights, args.preset, args.resolution, args.min_score) == tuple(
            defaults[k] for k in ("device", "backbone", "weights", "preset", "resolution", "min_score"))
        assert (args.voxel_size, args.min_frames) == (defaults["voxel_size_m"], defaults["min_frames_seen"])


def test_commands_that_differ_say_so_where_they_are_declared():
    predict = _sub("predict").parse_args([".", "--out", "o"])
    assert (predict.preset, predict.resolution, predict.min_score, predict.device) == ("cpu", None, None, RunConfig.device)
    batch = _sub("batch").parse_args(["run", ".", "--out", "o"])
    assert (batch.device, batch.resolution, batch.backbone) == ("cpu", RunConfig.resolution, RunConfig.backbone)


def test_building_the_parsers_imports_no_heavy_library():
    code = ("import sys; from funart.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('torch', 'mujoco', 'pxr', 'open3d', 'trimesh', 'coacd') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "[]"


def test_capture_and_map_defaults_are_their_configs_and_their_help_shows_them():
    from funart.capture import CaptureConfig
    from funart.mapping import TSDFConfig

    cap = _sub("capture").parse_args([".", "--out", "o"])
    c = CaptureConfig()
    assert (cap.frames, cap.width, cap.height, cap.fov, cap.seed) == (c.frames, c.width, c.height, c.horizontal_fov_deg, c.seed)
    m = _sub("map").parse_args([".", "--out", "o"])
    t = TSDFConfig()
    assert (m.voxel_size, m.truncation_voxels, m.max_depth) == (t.voxel_size_m, t.truncation_voxels, t.max_depth_m)
    assert _sub("map").parse_args([".", "--out", "o", "--voxel-size", "0.02"]).voxel_size == 0.02
    assert f"(default {c.frames})" in _sub("capture").format_help()
    assert f"(default {t.voxel_size_m:g})" in _sub("map").format_help()


def test_a_config_default_is_read_from_its_dataclass():
    from funart.cli_options import ConfigDefault, resolve_config_defaults

    d = ConfigDefault("funart.pipeline.config:RunConfig", "min_score")
    assert d.value() == RunConfig.min_score and str(d) == f"{RunConfig.min_score:g}"
    ns = resolve_config_defaults(argparse.Namespace(a=d, b=1))
    assert (ns.a, ns.b) == (RunConfig.min_score, 1)


def test_sequence_options_defaults_are_sequence_options_own():
    from funart.commands.sequence_options import sequence_fields
    from funart.datasets.rgbd import SequenceOptions

    expected = dataclasses.asdict(SequenceOptions())
    for name, argv in (("map", [".", "--out", "o"]), ("run", [".", "--out", "o"]), ("demo", [])):
        assert sequence_fields(_sub(name).parse_args(argv)) == expected, name
    given = sequence_fields(_sub("run").parse_args([".", "--out", "o", "--up=-y", "--max-time-diff", "0.05"]))
    assert (given["up"], given["max_time_diff_s"]) == ("-y", 0.05)


def test_repair_flag_follows_run_config_on_run_demo_and_predict():
    from funart.commands.run import _config

    for name, pos in (("run", [".", "--out", "o"]), ("demo", []), ("predict", [".", "--out", "o"])):
        assert _sub(name).parse_args(pos).repair is RunConfig.repair
        assert _sub(name).parse_args([*pos, "--repair"]).repair is True
        assert _sub(name).parse_args([*pos, "--no-repair"]).repair is False
    assert _config(_sub("run").parse_args([".", "--out", "o", "--no-repair"])).repair is False
    assert _config(_sub("run").parse_args([".", "--out", "o", "--repair"])).repair is True


def test_up_takes_a_negative_axis_as_its_own_value():
    from funart.commands.sequence_options import sequence_fields

    # argparse alone reads "--up -y" as a missing value followed by an unknown option "-y"
    for argv in ([".", "--out", "o", "--up", "-y"], [".", "--up", "-z", "--out", "o"]):
        given = sequence_fields(build_parser().parse_args(["run", *argv]))
        assert given["up"] == argv[argv.index("--up") + 1]
    assert sequence_fields(build_parser().parse_args(["run", ".", "--out", "o", "--up", "y"]))["up"] == "y"
    # only --up's value is joined: a positional "-y" elsewhere is still argparse's to refuse
    with pytest.raises(SystemExit):
        build_parser().parse_args(["run", ".", "--out", "o", "--device", "-y"])
