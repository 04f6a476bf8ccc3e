"""Messages (funart.errors): values shown as plain text, never as Python reprs, and a static
check that raise-messages do not format lists or paths with their repr."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np

from funart.errors import listed

REPO = Path(__file__).resolve().parents[1]
PATH_NAME = re.compile(r"(^|_)(path|paths|file|files|folder|dir|out|src|dst)$")
CONTAINER_CALLS = {"list", "sorted", "tuple", "set", "dict"}


def test_listed_shows_plain_text():
    assert listed([Path("/a/b.urdf"), "door", 3]) == "/a/b.urdf, door, 3"
    assert listed([np.float64(0.5), np.int64(2)]) == "0.5, 2"
    assert listed(sorted({"b", "a"})) == "a, b"
    assert listed([]) == "(none)"


def _reprs_in_raises(tree: ast.AST):
    """(line, expression) of every value a raise-message formats as a repr: ``{x!r}`` of a
    path-like name, or a list / set / dict / comprehension (a shape, ``x.shape``, is fine)."""
    for node in ast.walk(tree):
        if not isinstance(node, ast.Raise) or node.exc is None:
            continue
        for fstring in (n for n in ast.walk(node.exc) if isinstance(n, ast.JoinedStr)):
            for v in (x for x in fstring.values if isinstance(x, ast.FormattedValue)):
                e, text = v.value, ast.unparse(v.value)
                name = e.id if isinstance(e, ast.Name) else e.attr if isinstance(e, ast.Attribute) else None
                if "shape" in text:
                    continue
                if v.conversion == ord("r") and name and PATH_NAME.search(name):
                    yield v.lineno, text
                elif isinstance(e, (ast.List, ast.ListComp, ast.Set, ast.SetComp, ast.Dict, ast.DictComp, ast.Tuple, ast.GeneratorExp)):
                    yield v.lineno, text
                elif isinstance(e, ast.Call) and isinstance(e.func, ast.Name) and e.func.id in CONTAINER_CALLS:
                    yield v.lineno, text


def test_the_scan_finds_list_and_path_reprs():
    found = list(_reprs_in_raises(ast.parse(
        'def f(out, names):\n'
        '    raise ValueError(f"{out!r}: unknown {sorted(names)}, {[n for n in names]}, shape {tuple(x.shape)}, {listed(names)}")\n')))
    assert [text for _, text in found] == ["out", "sorted(names)", "[n for n in names]"]


def test_no_raise_message_formats_a_list_or_a_path_repr():
    found = [f"{p.relative_to(REPO)}:{line}: {text}"
             for pkg in ("funart", "export", "sim_check") for p in sorted((REPO / pkg).rglob("*.py"))
             for line, text in _reprs_in_raises(ast.parse(p.read_text(encoding="utf-8")))]
    assert not found, "use funart.errors.listed(...) / plain {value}:\n" + "\n".join(found)
