"""``benchmarks/accuracy.py`` for the decoder (alone or merged with the rules) with other inference settings.

    .venv/bin/python benchmarks/decoder_inference.py --inference none_class=rank -- \
        --split pm-val --method funart --setting gt-objects --resolution 64 --quiet --cache CACHE

Everything after ``--`` is accuracy.py's own arguments (``--method funart``: the decoder alone, or
``funart+geometric``: merged with the rules as ``funart predict`` does, ``--merge`` as accuracy.py). Each ``--inference FIELD=VALUE`` sets a ``funart.model.decoding.InferenceConfig`` field
over accuracy.py's (``min_score`` 0 unless given); values are read as Python literals (``None``,
numbers, dicts: ``superpoints=None`` turns superpoint pooling off, ``superpoints={'k': 1e-3}``
sets its fields) or else taken as strings. The weights, backbone and feature cache are accuracy.py's.
A bad field or value is one line on stderr (exit 2), as for ``funart`` commands.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import accuracy  # noqa: E402
from _common import inference_config, one_line_errors  # noqa: E402,F401  (inference_config: also this script's API for tests)

from funart.errors import InputError  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Run accuracy.py with the given InferenceConfig; a FunArtError is one stderr line, exit 2."""
    return one_line_errors("decoder_inference.py", _main, argv)


def _main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ours, rest = (argv[: argv.index("--")], argv[argv.index("--") + 1:]) if "--" in argv else (argv, [])
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--inference", action="append", default=[], metavar="FIELD=VALUE")
    config = inference_config(ap.parse_args(ours).inference)
    method = rest[rest.index("--method") + 1] if "--method" in rest[:-1] else None
    if method not in ("funart", "funart+geometric"):
        raise InputError("pass --method funart or funart+geometric to accuracy.py (after --): these settings are the decoder's")

    def make_method(args):
        from funart.pipeline.methods import DecoderMethod

        return DecoderMethod.load(args.weights, args.backbone, args.preset, args.device, decoder_only=method == "funart",
                                  merge=accuracy._merge_config(args.merge), cache_dir=args.cache / "features", inference=config)

    accuracy.make_method = make_method
    print(f"InferenceConfig: {config}")
    return accuracy.main(rest)


if __name__ == "__main__":
    raise SystemExit(main())
