"""Export of functional scene graphs: CoACD collision hulls, URDF / MJCF / OpenUSD, validation.

Installed as ``funart.export``. Heavy libraries (coacd, mujoco, pxr) are imported inside the
functions that need them, so importing this package is cheap.

A format is one module plus one registry line: ``FORMATS[name]`` gives the sub-folder it is
written to and the dotted names of its writer (``write_<fmt>(scene, collision, out_dir) ->
FormatExport``) and validator (``validate_<fmt>(path) -> ValidationReport``).

    from funart.export.collision import CollisionConfig, decompose_scene
    from funart.export.bundle import export_scene
    collision = decompose_scene(scene, CollisionConfig(), cache_dir=Path("~/.cache/funart/coacd"))
    report = export_scene(scene, collision, Path("out"), formats=("urdf", "mjcf", "usd"))
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

from funart.errors import ExportError, listed


@dataclass(frozen=True)
class ExportFormat:
    """A registered export format: ``folder`` under the output dir, lazily imported functions."""

    name: str
    folder: str
    writer: str  # "module:function"
    validator: str

    @staticmethod
    def _resolve(ref: str) -> Callable:
        module, fn = ref.split(":")
        return getattr(importlib.import_module(module), fn)

    @property
    def write(self) -> Callable:
        return self._resolve(self.writer)

    @property
    def validate(self) -> Callable:
        return self._resolve(self.validator)


FORMATS: dict[str, ExportFormat] = {
    "urdf": ExportFormat("urdf", "urdf", "funart.export.urdf:write_urdf", "funart.export.validate:validate_urdf"),
    "mjcf": ExportFormat("mjcf", "mjcf", "funart.export.mjcf:write_mjcf", "funart.export.validate:validate_mjcf"),
    "usd": ExportFormat("usd", "usd", "funart.export.usd:write_usd", "funart.export.validate:validate_usd"),
}


def get_format(name: str) -> ExportFormat:
    try:
        return FORMATS[name]
    except KeyError:
        raise ExportError(f"unknown export format {name!r}. Available formats: {listed(sorted(FORMATS))}") from None


__all__ = ["FORMATS", "ExportFormat", "get_format"]
