"""Shared command-line option groups; every default comes from a config dataclass's field.

``add_predictor_options`` declares --device, --backbone, --weights, --preset, --min-score and
--resolution once for ``funart run`` / ``demo`` / ``predict`` / ``batch run`` / ``train``
and the benchmarks, with ``RunConfig``'s defaults. A command that needs another default (a
benchmark ranks every query: ``min_score=0.0``) passes it here, so the difference is written
where it is made. Light imports only (``funart --help`` builds every parser): an option whose
config lives in a heavy module (``CaptureConfig``, ``TSDFConfig``) gets a ``ConfigDefault``,
read from the dataclass when the options are parsed or the command's help is shown.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib

from funart.cli import device_name, fraction, power_of_two
from funart.errors import listed
from funart.pipeline.config import RunConfig

_FROM_CONFIG = object()
"""sentinel: take the default from RunConfig"""

HELP = {
    "device": "auto (CUDA when available), cpu, cuda or cuda:N",
    "backbone": "'native' (the shipped SC-VAE, assets/native_scvae) or a folder of official TRELLIS.2 SC-VAE checkpoints",
    "weights": "predictor weights (.safetensors); default: the shipped ones (assets/predictor/<preset>.safetensors)",
    "preset": "model preset the weights must have: paper, cpu or tiny (default: what the weights declare)",
    "min_score": "discard predicted parts / FIEs scoring below this (p(class) x IoU estimate)",
    "resolution": "O-Voxel resolution R (the paper uses 512; the native backbone is trained at 64)",
}


def config_default(name: str):
    """The default of the RunConfig field ``name``."""
    return {f.name: f.default for f in dataclasses.fields(RunConfig)}[name]


def _add(p, flag: str, name: str, value, help_extra: str = "", **kw) -> None:
    default = config_default(name) if value is _FROM_CONFIG else value
    text = HELP[name] + (f"; {help_extra}" if help_extra else "")
    if default is not None:
        text += f" (default {default})"
    p.add_argument(flag, default=default, help=text, **kw)


OPTIONS = ("device", "backbone", "weights", "preset", "min_score", "resolution")
_KIND = {"device": {"type": device_name}, "backbone": {"metavar": "SPEC"}, "weights": {"metavar": "PATH"},
         "min_score": {"type": fraction, "metavar": "S"}, "resolution": {"type": power_of_two, "metavar": "R"}}


def add_repair_option(p: argparse.ArgumentParser) -> None:
    """--repair / --no-repair: the simulation-backed joint repair of predicted parts (RunConfig.repair)."""
    p.add_argument("--repair", action=argparse.BooleanOptionalAction, default=config_default("repair"),
                   help="sweep each predicted part's competing joint hypotheses (each front edge as the hinge, door / flap / lid, "
                   "drawer along the front normal, both directions) on its O-Voxel cells; one replaces the prediction only where the "
                   "simulation judges it wrong and the alternative is verified and fits the handle and seam "
                   f"(funart.sim_check.repair; default {'on' if config_default('repair') else 'off'})")


def add_predictor_options(p: argparse.ArgumentParser, only: tuple[str, ...] = OPTIONS, resolution_help: str = "",
                          min_score_help: str = "", **defaults) -> None:
    """--device --backbone --weights --preset --min-score --resolution (those in ``only``).

    defaults: FIELD=VALUE for a command whose default differs from RunConfig's (e.g.
    ``min_score=0.0``); every other default is RunConfig's."""
    unknown = set(defaults) - set(OPTIONS)
    if unknown:
        raise TypeError(f"add_predictor_options: unknown options {listed(sorted(unknown))}; expected some of {OPTIONS}")
    extra = {"min_score": min_score_help, "resolution": resolution_help}
    for name in OPTIONS:
        if name in only:
            _add(p, "--" + name.replace("_", "-"), name, defaults.get(name, _FROM_CONFIG), extra.get(name, ""), **_KIND.get(name, {}))


class ConfigDefault:
    """The default of field ``name`` of the dataclass ``config`` ("module:Class"), read when first
    needed: parsing replaces it by the value (``resolve_config_defaults``), and help text shows it
    through ``%(default)s``."""

    def __init__(self, config: str, name: str):
        self.config, self.name = config, name

    def value(self):
        module, _, cls = self.config.partition(":")
        field = {f.name: f for f in dataclasses.fields(getattr(importlib.import_module(module), cls))}[self.name]
        return field.default_factory() if field.default is dataclasses.MISSING else field.default

    def __str__(self) -> str:
        v = self.value()
        return format(v, "g") if isinstance(v, float) else str(v)

    def __repr__(self) -> str:
        return f"ConfigDefault({self.config!r}, {self.name!r})"


def resolve_config_defaults(namespace: argparse.Namespace) -> argparse.Namespace:
    """Replace every ``ConfigDefault`` left in the parsed options by its value."""
    for key, value in vars(namespace).items():
        if isinstance(value, ConfigDefault):
            setattr(namespace, key, value.value())
    return namespace
