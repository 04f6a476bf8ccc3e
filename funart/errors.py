"""One error hierarchy. Messages name the bad file/field/value and what was expected.

Only ``funart.cli`` turns these into exit codes; library code raises, never exits.
"""


class FunArtError(Exception):
    """Base class of every error FunArt raises on purpose."""


class InputError(FunArtError):
    """Bad user input: a missing or malformed file, frame, image or argument."""


class SceneFormatError(InputError):
    """A scene graph (in memory or on disk) violates the schema."""


class ConfigError(FunArtError):
    """An invalid configuration value or preset."""


class ModelError(FunArtError):
    """A checkpoint or model that cannot be loaded or run (wrong preset, corrupted file)."""


class ExportError(FunArtError):
    """A scene graph that cannot be exported to URDF / MJCF / USD."""


class SimCheckError(FunArtError):
    """A simulation check that cannot be run on the given model."""


class TwinFormatError(InputError):
    """A user's URDF / MJCF / USD twin that cannot be read (bad XML, a missing mesh, a broken tree)."""


class OutputError(InputError):
    """An output path FunArt will not write: it holds data FunArt did not write, overlaps an
    input, or cannot be created."""


def listed(items) -> str:
    """Items as a message shows them: ``a, b, c``, each as plain text (a path as its text, never
    a list's, a path's or a numpy value's Python repr); ``(none)`` when there are none."""
    shown = []
    for x in items:
        item = getattr(x, "item", None)  # numpy scalars: their Python value
        shown.append(str(item() if callable(item) and getattr(x, "ndim", None) == 0 else x))
    return ", ".join(shown) or "(none)"


def shown(value, limit: int = 120) -> str:
    """A value read from a user's file or option as a message shows it: JSON text (a string in
    quotes, a list in brackets, numbers plain, true / false / null; nan and inf as such), a path as
    its text, a numpy value as its Python value; never a Python repr such as ``np.float64(0.5)``.
    Cut at ``limit`` characters."""
    import json
    import re

    def plain(x):
        if x is None or isinstance(x, (str, bool, int, float)):
            return x
        if callable(getattr(x, "tolist", None)):  # numpy scalars and arrays
            return plain(x.tolist())
        if isinstance(x, dict):
            return {str(k): plain(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [plain(v) for v in x]
        return str(x)

    text = json.dumps(plain(value), allow_nan=True)
    non_finite = {"NaN": "nan", "Infinity": "inf", "-Infinity": "-inf"}
    text = re.sub(r'"(?:\\.|[^"\\])*"|-?Infinity|NaN', lambda m: non_finite.get(m.group(0), m.group(0)), text)  # not inside strings
    return text if len(text) <= limit else text[: limit - 3] + "..."
