"""``benchmarks/decoder_masks.py``: a bad ``--inference`` item is one line on stderr (exit 2)."""

from __future__ import annotations

from _helpers import benchmark_script


def test_a_bad_inference_item_is_one_line(tmp_path, capsys):
    script = benchmark_script("decoder_masks")
    argv = ["--weights", str(tmp_path / "w.safetensors"), "--examples", str(tmp_path), "--inference", "superpoints={'grid': 1}"]
    assert script.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err == "decoder_masks.py: SuperpointConfig.grid: expected an integer >= 3, got 1"
