"""Official-layout checkpoints: synthetic files at tiny widths, strict checks, clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from safetensors.torch import save_file

from backbone_fixtures import tiny_decoder_config, tiny_encoder_config
from funart.backbone.official import (
    OFFICIAL_DECODER_STEM,
    OFFICIAL_ENCODER_STEM,
    CheckpointFiles,
    find_checkpoints,
    load_decoder,
    load_encoder,
    read_safetensors_header,
)
from funart.backbone.scvae import build_decoder, build_encoder
from funart.backbone.sparse import SparseVoxelTensor
from funart.backbone.scvae import FlexiDualGridVaeEncoder
from funart.errors import ModelError


def write_official(folder: Path, enc, dec, dtype=torch.float16) -> None:
    """Write both networks exactly as the released files: {name, args} JSON + F16 safetensors."""
    folder.mkdir(parents=True, exist_ok=True)
    for stem, model, name in ((OFFICIAL_ENCODER_STEM, enc, "FlexiDualGridVaeEncoder"), (OFFICIAL_DECODER_STEM, dec, "FlexiDualGridVaeDecoder")):
        (folder / f"{stem}.json").write_text(json.dumps({"name": name, "args": model.config.to_args()}))
        save_file({k: v.detach().to(dtype).contiguous() for k, v in model.state_dict().items()}, str(folder / f"{stem}.safetensors"))


def to_input(ov):
    x = FlexiDualGridVaeEncoder.input_features(torch.from_numpy(ov.vertices), torch.from_numpy(ov.flags))
    return SparseVoxelTensor.from_batch([torch.from_numpy(ov.coords)], [x], ov.resolution)


@pytest.fixture
def ckpt_dir(tmp_path):
    enc, dec = build_encoder(tiny_encoder_config()), build_decoder(tiny_decoder_config())
    write_official(tmp_path / "TRELLIS.2-4B" / "ckpts", enc, dec)
    return tmp_path / "TRELLIS.2-4B", enc, dec


def test_load_matches_in_memory_model(ckpt_dir, sphere16):
    root, enc, dec = ckpt_dir
    enc_files, dec_files = find_checkpoints(root)  # finds ckpts/ under the model folder
    assert enc_files.config.name == f"{OFFICIAL_ENCODER_STEM}.json"
    enc2, dec2 = load_encoder(enc_files), load_decoder(dec_files)
    assert enc2.config == enc.config and dec2.config == dec.config
    # Same weights after the F16 round trip -> same outputs as the fp16-rounded originals.
    with torch.no_grad():
        for m in (enc, dec):
            for p in m.parameters():
                p.copy_(p.half().float())
        want = dec(enc(to_input(sphere16)).z).f0
        got = dec2(enc2(to_input(sphere16)).z).f0
    torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-5)
    assert all(p.dtype == torch.float32 for p in enc2.parameters())


def test_load_bf16(ckpt_dir):
    root, *_ = ckpt_dir
    enc_files, _ = find_checkpoints(root)
    enc = load_encoder(enc_files, dtype=torch.bfloat16)
    assert enc.blocks[1][0].conv.weight.dtype == torch.bfloat16
    assert enc.input_layer.weight.dtype == torch.float32 and enc.blocks[1][0].norm.weight.dtype == torch.float32


def _rewrite(path: Path, edit) -> None:
    from safetensors.torch import load_file

    sd = load_file(str(path))
    edit(sd)
    save_file(sd, str(path))


def test_missing_unexpected_misshaped_keys_are_listed(ckpt_dir):
    root, *_ = ckpt_dir
    w = root / "ckpts" / f"{OFFICIAL_ENCODER_STEM}.safetensors"

    def edit(sd):
        del sd["to_latent.bias"]
        sd["blocks.9.0.conv.weight"] = torch.zeros(2)
        sd["blocks.1.0.conv.weight"] = torch.zeros(16, 3, 3, 3, 8, dtype=torch.float16)

    _rewrite(w, edit)
    with pytest.raises(ModelError) as err:
        load_encoder(find_checkpoints(root)[0])
    msg = str(err.value)
    assert str(w) in msg
    assert "1 missing: to_latent.bias [8]" in msg
    assert "1 unexpected: blocks.9.0.conv.weight [2]" in msg
    assert "blocks.1.0.conv.weight file [16, 3, 3, 3, 8] vs model [16, 3, 3, 3, 16]" in msg


def test_truncated_and_corrupted_files(ckpt_dir):
    root, *_ = ckpt_dir
    w = root / "ckpts" / f"{OFFICIAL_DECODER_STEM}.safetensors"
    data = w.read_bytes()
    w.write_bytes(data[:-100])
    with pytest.raises(ModelError, match="truncated"):
        load_decoder(find_checkpoints(root)[1])
    w.write_bytes(data[:5])
    with pytest.raises(ModelError, match="too short"):
        read_safetensors_header(w)
    w.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json at all" + data[24:])
    with pytest.raises(ModelError, match="not valid JSON"):
        read_safetensors_header(w)
    w.write_bytes(b"\xff" * 64)
    with pytest.raises(ModelError, match="header length"):
        read_safetensors_header(w)


def test_non_finite_weights_rejected(ckpt_dir):
    root, *_ = ckpt_dir
    w = root / "ckpts" / f"{OFFICIAL_ENCODER_STEM}.safetensors"
    _rewrite(w, lambda sd: sd["input_layer.weight"].fill_(float("nan")))
    with pytest.raises(ModelError, match="input_layer.weight. has non-finite"):
        load_encoder(find_checkpoints(root)[0])


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: d.update(name="SparseUnetVaeEncoder"), "expected 'FlexiDualGridVaeEncoder'"),
        (lambda d: d["args"].update(num_blocks=[0, 1]), "num_blocks has 2 entries"),
        (lambda d: d["args"].update(hidden=3), "unknown args"),
        (lambda d: d["args"].pop("latent_channels"), "missing args"),
        (lambda d: d["args"].update(model_channels=[8, 16, 64]), "mis-shaped"),  # valid config, wrong weights
    ],
)
def test_wrong_configs(ckpt_dir, mutate, match):
    root, *_ = ckpt_dir
    js = root / "ckpts" / f"{OFFICIAL_ENCODER_STEM}.json"
    d = json.loads(js.read_text())
    mutate(d)
    js.write_text(json.dumps(d))
    with pytest.raises(ModelError, match=match):
        load_encoder(CheckpointFiles(js, js.with_suffix(".safetensors")))


def test_bad_json_and_missing_files(tmp_path, ckpt_dir):
    root, *_ = ckpt_dir
    js = root / "ckpts" / f"{OFFICIAL_ENCODER_STEM}.json"
    js.write_text("{oops")
    with pytest.raises(ModelError, match="not valid JSON"):
        load_encoder(CheckpointFiles(js, js.with_suffix(".safetensors")))
    with pytest.raises(ModelError, match="does not exist"):
        find_checkpoints(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ModelError, match="no FlexiDualGridVaeEncoder checkpoint"):
        find_checkpoints(tmp_path / "empty")


def test_find_checkpoints_by_model_name(tmp_path):
    enc, dec = build_encoder(tiny_encoder_config()), build_decoder(tiny_decoder_config())
    for stem, m, name in (("encoder", enc, "FlexiDualGridVaeEncoder"), ("decoder", dec, "FlexiDualGridVaeDecoder")):
        (tmp_path / f"{stem}.json").write_text(json.dumps({"name": name, "args": m.config.to_args()}))
        save_file({k: v.contiguous() for k, v in m.state_dict().items()}, str(tmp_path / f"{stem}.safetensors"))
    e, d = find_checkpoints(tmp_path)
    assert e.config.name == "encoder.json" and d.weights.name == "decoder.safetensors"
    (tmp_path / "encoder2.json").write_text((tmp_path / "encoder.json").read_text())
    with pytest.raises(ModelError, match="no weights file encoder2.safetensors"):
        find_checkpoints(tmp_path)
