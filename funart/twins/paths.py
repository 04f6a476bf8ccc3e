"""Where a mesh named in a URDF lives: ``package://``, ``file://`` and relative references.

``package://NAME/rest`` is resolved, in this order, through

1. ``--package-dir NAME=PATH`` (``PackageResolver(package_dirs=...)``);
2. a ``package.xml`` whose ``<name>`` is NAME in the URDF's folder or one of its ancestors (up
   to ``ANCESTOR_LEVELS`` levels), or in an immediate sub-folder of one of those (a workspace's
   ``src/`` holding several packages);
3. ``ROS_PACKAGE_PATH`` (each entry a package, or a folder holding packages up to two levels
   down) and ``AMENT_PREFIX_PATH`` (``PREFIX/share/NAME``, ROS 2);
4. last, an ancestor folder of the URDF named NAME (a description copied without its
   ``package.xml``; ``PackageResolver.guessed`` records it for a ``package_guess`` warning).

``model://NAME/rest`` (Gazebo) is ``--package-dir NAME=PATH``, else a folder NAME holding a
``model.config`` next to the URDF (or one level up) or under ``GZ_SIM_RESOURCE_PATH``,
``IGN_GAZEBO_RESOURCE_PATH`` or ``GAZEBO_MODEL_PATH``.

The package root is the folder of its ``package.xml``. ``file:///abs/path`` is an absolute path
(percent-escapes decoded), anything else a path relative to the URDF's folder. ``package.xml``
is parsed with defusedxml (it is the user's XML). A reference that is not found but matches a
file up to letter case (``meshes/Base.STL`` for ``meshes/base.stl``) says so.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urlparse

from funart.errors import TwinFormatError, listed

ANCESTOR_LEVELS = 6
MODEL_PATH_VARS = ("GZ_SIM_RESOURCE_PATH", "IGN_GAZEBO_RESOURCE_PATH", "GAZEBO_MODEL_PATH")


def parse_package_dirs(items: list[str] | tuple[str, ...]) -> dict[str, Path]:
    """``["NAME=PATH", ...]`` (the ``--package-dir`` values) -> {NAME: PATH}; PATH must be a folder."""
    out: dict[str, Path] = {}
    for text in items:
        name, sep, path = str(text).partition("=")
        if not sep or not name or not path:
            raise TwinFormatError(f"--package-dir {text!r}: expected NAME=PATH, e.g. my_robot_description=/path/to/it")
        if not Path(path).is_dir():
            raise TwinFormatError(f"--package-dir {text!r}: {path} is not a folder")
        out[name] = Path(path)
    return out


def package_name(package_xml: Path) -> str | None:
    """The ``<name>`` of a ROS ``package.xml`` (None when it has none or cannot be parsed)."""
    from defusedxml import ElementTree as SafeET

    try:
        root = SafeET.parse(str(package_xml)).getroot()
    except Exception:  # an unreadable package.xml is not this package
        return None
    el = root.find("name")
    return el.text.strip() if el is not None and el.text else None


@dataclass
class PackageResolver:
    """Resolves mesh references of one URDF (``base``: the URDF's folder); caches package roots."""

    base: Path
    package_dirs: dict[str, Path] = field(default_factory=dict)
    environ: dict[str, str] = field(default_factory=lambda: dict(os.environ))
    _found: dict[str, Path | None] = field(default_factory=dict, repr=False)
    guessed: dict[str, Path] = field(default_factory=dict)
    """packages found only by a folder's name (no package.xml): NAME -> folder, for a warning"""

    def package_root(self, name: str) -> Path | None:
        """The folder of package ``name`` (see the module docstring), None when not found."""
        if name not in self._found:
            self._found[name] = self._search(name)
        return self._found[name]

    def _search(self, name: str) -> Path | None:
        if name in self.package_dirs:
            return self.package_dirs[name]
        folder = self.base.resolve()
        for _ in range(ANCESTOR_LEVELS + 1):
            hit = _package_in(folder, name, depth=1)
            if hit is not None:
                return hit
            if folder.parent == folder:
                break
            folder = folder.parent
        for entry in filter(None, self.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep)):
            hit = _package_in(Path(entry), name, depth=2)
            if hit is not None:
                return hit
        for prefix in filter(None, self.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
            share = Path(prefix) / "share" / name
            if (share / "package.xml").is_file():
                return share
        folder = self.base.resolve()
        for _ in range(ANCESTOR_LEVELS + 1):  # a description folder copied without its package.xml
            if folder.name == name:
                self.guessed[name] = folder
                return folder
            if folder.parent == folder:
                break
            folder = folder.parent
        return None

    def model_root(self, name: str) -> Path | None:
        """The folder of Gazebo model ``name``: ``--package-dir``, else a ``NAME/model.config`` in the
        URDF's folder or its parent, or under an entry of a Gazebo resource path variable."""
        if name in self.package_dirs:
            return self.package_dirs[name]
        entries = [self.base, self.base.parent]
        for var in MODEL_PATH_VARS:
            entries += [Path(e) for e in self.environ.get(var, "").split(os.pathsep) if e]
        for entry in entries:
            if (entry / name / "model.config").is_file():
                return entry / name
        return None

    def where_looked(self, name: str) -> str:
        ros = self.environ.get("ROS_PACKAGE_PATH")
        return (f"no package.xml named {name!r} in {self.base} or its parents"
                f"{', ROS_PACKAGE_PATH=' + ros if ros else ', ROS_PACKAGE_PATH unset'}; give --package-dir {name}=PATH")

    def resolve(self, reference: str, where: str) -> Path:
        """The file a mesh reference names; raises TwinFormatError naming ``where`` and the path tried."""
        ref = str(reference).strip()
        if ref.startswith("package://"):
            rest = ref[len("package://"):]
            name, _, rel = rest.partition("/")
            if not name or not rel:
                raise TwinFormatError(f"{where}: mesh {ref!r}: expected package://NAME/PATH")
            root = self.package_root(name)
            if root is None:
                raise TwinFormatError(f"{where}: mesh {ref!r}: package {name!r} not found ({self.where_looked(name)})")
            path = root / rel
        elif ref.startswith("file://"):
            parsed = urlparse(ref)
            path = Path(unquote(parsed.netloc + parsed.path))
            if not path.is_absolute():
                path = self.base / path
        elif ref.startswith("model://"):
            name, _, rel = ref[len("model://"):].partition("/")
            root = self.model_root(name) if name and rel else None
            if root is None:
                raise TwinFormatError(f"{where}: mesh {ref!r}: Gazebo model {name!r} not found (no folder {name!r} with a model.config in "
                                      f"{listed(MODEL_PATH_VARS)} or next to the URDF; give --package-dir {name or 'NAME'}=PATH)")
            path = root / rel
        elif "://" in ref:
            raise TwinFormatError(f"{where}: mesh {ref!r}: unsupported URI scheme (expected package://, model://, file:// or a path)")
        else:
            path = Path(ref)
            if not path.is_absolute():
                path = self.base / path
        if not path.is_file():
            near = case_variant(path)
            hint = f"; {near} exists: file names are case-sensitive here (a URDF made on Windows or macOS?)" if near else ""
            raise TwinFormatError(f"{where}: mesh {ref!r} not found (tried {path}){hint}")
        return path


def case_variant(path: Path) -> Path | None:
    """The existing file whose path differs from ``path`` only in letter case below its deepest
    existing folder (None when there is none or several)."""
    current, rest = path, []
    while not current.exists() and current.parent != current:
        rest.insert(0, current.name)
        current = current.parent
    for name in rest:
        try:
            hits = [c for c in current.iterdir() if c.name.lower() == name.lower()]
        except OSError:
            return None
        if len(hits) != 1:
            return None
        current = hits[0]
    return current if rest and current.is_file() else None


def _package_in(folder: Path, name: str, depth: int) -> Path | None:
    """``folder`` itself or a sub-folder up to ``depth`` levels down whose package.xml names ``name``."""
    if not folder.is_dir():
        return None
    level = [folder]
    for d in range(depth + 1):
        for f in sorted(level):
            xml = f / "package.xml"
            if xml.is_file() and package_name(xml) == name:
                return f
        if d == depth:
            break
        nxt: list[Path] = []
        for f in level:
            try:
                nxt.extend(c for c in f.iterdir() if c.is_dir() and not c.name.startswith("."))
            except OSError:
                continue
        level = nxt
    return None
