"""`funart backbone` CLI: help, info on an official-layout folder, clear errors."""

from __future__ import annotations

import json

import pytest

from conftest import tiny_decoder_config, tiny_encoder_config
from funart.backbone.scvae import build_decoder, build_encoder
from funart.cli import main
from test_official import write_official


@pytest.mark.parametrize("action", ["info", "data", "train", "eval"])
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
