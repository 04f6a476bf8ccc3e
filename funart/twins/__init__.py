"""Users' own twins: read a URDF, MJCF or USD articulation and check it as given.

- ``load_twin(path)``: a ``.urdf`` (yourdfpy), an MJCF ``.xml`` (MuJoCo), a ``.usd/.usda/.usdc/
  .usdz`` (usd-core UsdPhysics) or a scene folder written by ``funart assets import`` ->
  ``Twin`` (``funart.twins.model``): FunArt objects plus the collision geometry as the file gives
  it, and named warnings (limits, units, unsupported joints);
- ``check_twin(twin)``: the usual MuJoCo sweeps on that geometry plus the model's defects
  (non-convex collision meshes whose hulls swallow other bodies), ``funart.twins.check``;
- ``write_twin(twin, out)``: the twin as a scene folder keeping its collision geometry.

Readers: ``urdf`` (``package://`` resolution in ``paths``), ``mjcf``, ``usd``; ``build`` turns
what they read into the twin; ``convexity`` measures meshes against their hulls.
"""

from __future__ import annotations

from pathlib import Path

from funart.errors import TwinFormatError
from funart.twins.model import WARNING_CODES, SourceFile, SourceGeometry, Twin, TwinWarning

TWIN_SUFFIXES = {".urdf": "urdf", ".xacro": "urdf", ".xml": "xml", ".mjcf": "mjcf", ".usd": "usd", ".usda": "usd", ".usdc": "usd", ".usdz": "usd"}


def twin_format(path: str | Path) -> str | None:
    """"urdf", "mjcf", "usd", "folder" (a scene folder with source collision) or None (not a twin)."""
    from funart.twins.folder import has_source_collision

    path = Path(path)
    if path.is_dir():
        return "folder" if has_source_collision(path) else None
    kind = TWIN_SUFFIXES.get(path.suffix.lower())
    if kind != "xml":
        return kind
    head = path.read_bytes()[:4096].lower()
    if b"<robot" in head:
        return "urdf"
    if b"<mujoco" in head:
        return "mjcf"
    raise TwinFormatError(f"{path}: an .xml file that is neither a URDF (<robot>) nor an MJCF (<mujoco>)")


def read_source(path: str | Path, package_dirs: dict[str, Path] | None = None) -> SourceFile:
    """The models of a URDF / MJCF / USD file (see the readers)."""
    path = Path(path)
    kind = twin_format(path)
    if kind == "urdf":
        from funart.twins.urdf import read_urdf

        return read_urdf(path, package_dirs)
    if kind == "mjcf":
        from funart.twins.mjcf import read_mjcf

        return read_mjcf(path)
    if kind == "usd":
        from funart.twins.usd import read_usd

        return read_usd(path)
    raise TwinFormatError(f"{path}: not a twin (expected a .urdf, an MJCF .xml, a .usd/.usda/.usdc/.usdz or a folder from funart assets import)")


def load_twin(path: str | Path, package_dirs: dict[str, Path] | None = None, category: str = "object", cache_dir=None) -> Twin:
    """A Twin of a file or of a scene folder written by ``write_twin`` (see the module docstring)."""
    path = Path(path)
    if twin_format(path) == "folder":
        from funart.twins.folder import read_twin

        return read_twin(path)
    from funart.twins.build import build_twin

    return build_twin(read_source(path, package_dirs), category=category, cache_dir=cache_dir)


def check_twin(*args, **kwargs):
    """``funart.twins.check.check_twin`` (imported lazily: it pulls in MuJoCo)."""
    from funart.twins.check import check_twin as run

    return run(*args, **kwargs)


def write_twin(*args, **kwargs):
    """``funart.twins.folder.write_twin``."""
    from funart.twins.folder import write_twin as run

    return run(*args, **kwargs)


__all__ = ["TWIN_SUFFIXES", "WARNING_CODES", "SourceFile", "SourceGeometry", "Twin", "TwinFormatError", "TwinWarning",
           "check_twin", "load_twin", "read_source", "twin_format", "write_twin"]
