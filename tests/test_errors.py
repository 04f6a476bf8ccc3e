"""Messages (funart.errors): values shown as plain text, never as Python reprs, and a static
check that raise-messages do not format lists or paths with their repr."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np

from funart.errors import listed, shown

REPO = Path(__file__).resolve().parents[1]
PATH_NAME = re.compile(r"(^|_)(path|paths|file|files|folder|dir|out|src|dst)$")
VALUE_NAME = re.compile(r"^(v|val|value)$")
"""a value read from a file or option: shown(...) writes it as JSON, never as a Python repr"""
CONTAINER_CALLS = {"list", "sorted", "tuple", "set", "dict"}


def test_listed_shows_plain_text():
    assert listed([Path("/a/b.urdf"), "door", 3]) == "/a/b.urdf, door, 3"
    assert listed([np.float64(0.5), np.int64(2)]) == "0.5, 2"
    assert listed(sorted({"b", "a"})) == "a, b"
    assert listed([]) == "(none)"


def test_shown_writes_values_as_json():
    assert shown(np.float64(0.5)) == "0.5" and shown(float("nan")) == "nan" and shown([float("-inf"), "NaN"]) == '[-inf, "NaN"]'
    assert shown({"a": [1, np.int64(2)]}) == '{"a": [1, 2]}' and shown("door") == '"door"' and shown(None) == "null"
    assert shown(Path("/a/b")) == '"/a/b"' and shown(np.array([1.0, 2.0])) == "[1.0, 2.0]"
    assert shown(list(range(100)), limit=20).endswith("...") and len(shown(list(range(100)), limit=20)) == 20


def _reprs_in_raises(tree: ast.AST):
    """(line, expression) of every value a raise-message formats as a repr: ``{x!r}`` of a
    path-like name or of a value read from a file (``v``, ``value``, ``d.get(k)``), or a list /
    set / dict / comprehension (a shape, ``x.shape``, is fine)."""
    for node in ast.walk(tree):
        if not isinstance(node, ast.Raise) or node.exc is None:
            continue
        for fstring in (n for n in ast.walk(node.exc) if isinstance(n, ast.JoinedStr)):
            for v in (x for x in fstring.values if isinstance(x, ast.FormattedValue)):
                e, text = v.value, ast.unparse(v.value)
                name = e.id if isinstance(e, ast.Name) else e.attr if isinstance(e, ast.Attribute) else None
                if "shape" in text:
                    continue
                is_get = isinstance(e, ast.Call) and isinstance(e.func, ast.Attribute) and e.func.attr == "get"
                if v.conversion == ord("r") and (is_get or name and (PATH_NAME.search(name) or VALUE_NAME.match(name))):
                    yield v.lineno, text
                elif isinstance(e, (ast.List, ast.ListComp, ast.Set, ast.SetComp, ast.Dict, ast.DictComp, ast.Tuple, ast.GeneratorExp)):
                    yield v.lineno, text
                elif isinstance(e, ast.Call) and isinstance(e.func, ast.Name) and e.func.id in CONTAINER_CALLS:
                    yield v.lineno, text


def test_the_scan_finds_list_and_path_reprs():
    found = list(_reprs_in_raises(ast.parse(
        'def f(out, names, value, d):\n'
        '    raise ValueError(f"{out!r}: unknown {sorted(names)}, {[n for n in names]}, shape {tuple(x.shape)}, {listed(names)}, "\n'
        '                     f"{value!r} {d.get(1)!r} {shown(value)} {out}")\n')))
    assert [text for _, text in found] == ["out", "sorted(names)", "[n for n in names]", "value", "d.get(1)"]


def test_no_raise_message_formats_a_list_or_a_path_repr():
    found = [f"{p.relative_to(REPO)}:{line}: {text}"
             for pkg in ("funart", "export", "sim_check") for p in sorted((REPO / pkg).rglob("*.py"))
             for line, text in _reprs_in_raises(ast.parse(p.read_text(encoding="utf-8")))]
    assert not found, "use funart.errors.listed(...) / plain {value}:\n" + "\n".join(found)
