"""``benchmarks/decoder_inference.py``: a bad ``--inference`` field or value is one line on stderr
(exit 2), never a traceback."""

from __future__ import annotations

import pytest

from _helpers import benchmark_script


def _script():
    return benchmark_script("decoder_inference")


@pytest.mark.parametrize("item, says", [
    ("nonsense=3", 'nonsense=3": expected FIELD=VALUE with FIELD one of fie_part_overlap'),
    ("min_score", '"min_score": expected FIELD=VALUE'),
    ("min_score=abc", 'InferenceConfig.min_score: expected a value in [0, 1], got "abc"'),
    ("none_class=foo", 'InferenceConfig.none_class: expected discard or rank, got "foo"'),
    ("nms_iou=2", "InferenceConfig.nms_iou: expected a value in (0, 1] or None, got 2"),
    ("min_mask_tokens=1.5", "InferenceConfig.min_mask_tokens: expected an integer >= 1, got 1.5"),
    ("superpoints=yes", "InferenceConfig.superpoints: expected a SuperpointConfig, a dict of its fields or None"),
    ("superpoints={'k': 2}", "SuperpointConfig.k: expected a number in [0, 1), got 2"),
])
def test_a_bad_inference_field_is_one_line(item, says, capsys):
    assert _script().main(["--inference", item, "--", "--split", "pm-val", "--method", "funart"]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.strip().splitlines()) == 1
    assert captured.err.startswith("decoder_inference.py: ") and says in captured.err and "Traceback" not in captured.err


def test_only_the_decoder_methods(capsys):
    assert _script().main(["--inference", "none_class=rank", "--", "--split", "pm-val", "--method", "geometric"]) == 2
    assert capsys.readouterr().err.strip() == ("decoder_inference.py: pass --method funart or funart+geometric to accuracy.py "
                                              "(after --): these settings are the decoder's")


def test_good_fields_make_the_config():
    from funart.model.superpoints import SuperpointConfig

    cfg = _script().inference_config(["none_class=rank", "nms_iou=None", "min_mask_tokens=1", "superpoints={'k': 1e-4}"])
    assert (cfg.none_class, cfg.nms_iou, cfg.min_mask_tokens, cfg.min_score) == ("rank", None, 1, 0.0)
    assert cfg.superpoints == SuperpointConfig(k=1e-4)
    assert _script().inference_config(["superpoints=None"]).superpoints is None
