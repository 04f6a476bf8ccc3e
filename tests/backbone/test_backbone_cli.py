"""`funart backbone` CLI: help, info on an official-layout folder, clear errors."""

from __future__ import annotations

import json

import pytest

from backbone_fixtures import tiny_decoder_config, tiny_encoder_config
from funart.backbone.scvae import build_decoder, build_encoder
from funart.cli import main
from test_official import write_official


@pytest.mark.parametrize("action", ["info", "data", "train", "export", "eval", "probe", "compare"])
def test_help(action, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["backbone", action, "--help"])
    assert exc.value.code == 0
    assert "usage: funart backbone" in capsys.readouterr().out


def test_info_checks_keys_without_loading(tmp_path, capsys):
    write_official(tmp_path / "ckpts", build_encoder(tiny_encoder_config()), build_decoder(tiny_decoder_config()))
    assert main(["backbone", "info", str(tmp_path), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["encoder"]["tensors"] == len(build_encoder(tiny_encoder_config()).state_dict())
    assert rep["encoder"]["file_dtypes"] == ["F16"] and rep["decoder"]["model_channels"] == [32, 16, 8]
    assert main(["backbone", "info", str(tmp_path), "--load"]) == 0
    assert "keys and shapes OK" in capsys.readouterr().out


def test_info_errors_are_one_line(tmp_path, capsys):
    assert main(["backbone", "info", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("funart backbone: error: SC-VAE checkpoint folder") and "Traceback" not in err
    assert main(["backbone"]) == 2
    assert "choose an action" in capsys.readouterr().err


def test_data_train_eval_on_a_tiny_folder(tmp_path, capsys):
    data, run = tmp_path / "data", tmp_path / "run"
    common = ["--resolutions", "16", "--procgen-eval-posed", "0", "--partnet-scans", "0", "--procgen-scan-scenes", "0"]
    assert main(["backbone", "data", "--out", str(data), "--procgen", "2", "--procgen-eval", "1", *common]) == 0
    assert "2 training and 1 held-out items at R = [16] (0 units failed, 0 pending)" in capsys.readouterr().out
    assert main(["backbone", "train", "--data", str(data), "--out", str(run), "--steps", "2", "--resolution", "16",
                 "--warmup", "1", "--eval-every", "1"]) == 0
    assert "2/2 steps" in capsys.readouterr().out
    assert json.loads((run / "model" / "training.json").read_text())["config"]["arch"]["encoder_channels"] == [64, 64, 128, 128]
    assert len(json.loads((run / "eval" / "curves.json").read_text())) == 2
    # the latest checkpoint exported is the model the run exported at the same step
    assert main(["backbone", "export", str(run), "--out", str(tmp_path / "exported")]) == 0
    assert "at step 2" in capsys.readouterr().out
    from funart.backbone.features import load_backbone

    assert load_backbone(tmp_path / "exported", device="cpu").backbone_id == load_backbone(run / "model", device="cpu").backbone_id
    exported, final = (json.loads((f / "training.json").read_text()) for f in (tmp_path / "exported", run / "model"))
    assert exported.pop("elapsed_s") <= final.pop("elapsed_s") and exported == final  # the run exports after its last checkpoint
    assert main(["backbone", "export", str(data), "--out", str(tmp_path / "x")]) == 2
    assert "no checkpoint/state.json" in capsys.readouterr().err and not (tmp_path / "x").exists()
    assert main(["backbone", "eval", str(run / "model"), "--data", str(data), "--resolution", "16"]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["procgen"]["objects"] == 1 and m["backbone"]["resolution"] == 16
    # wrong resolution, architecture and a probe without PartNet-Mobility items: one line each
    assert main(["backbone", "eval", str(run / "model"), "--data", str(data), "--resolution", "64"]) == 2
    assert "has no R = 64 file" in capsys.readouterr().err
    assert main(["backbone", "train", "--data", str(data), "--out", str(run), "--arch", "v7"]) == 2
    assert "unknown native SC-VAE architecture 'v7'" in capsys.readouterr().err
    assert main(["backbone", "probe", str(run / "model"), "--data", str(data), "--resolution", "16"]) == 2
    assert "no labelled PartNet-Mobility items" in capsys.readouterr().err
