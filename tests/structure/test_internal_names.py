"""romsynth's own symbols and generated code cannot meet a user name (issue #21, 1a).

Parsed with :mod:`ast` (nothing imported):

- every sympy symbol romsynth creates from a literal name (``Symbol("...")``,
  ``symbols("...")``, an f-string) has a name that starts with ``_``, which no user name
  can (``check_identifier``); names taken from the user's own symbols (``Symbol(name)``
  where name is a variable) are the user's and allowed;
- every ``lambdify`` call passes ``dummify=True``: without it the user's symbol names
  become the generated function's argument names, and a state called ``numpy`` or
  ``scipy`` shadows the module the generated code calls.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from romsynth.core.symbols import INTERNAL
from romsynth.spec.expressions import ExpressionError, check_identifier

import helpers

FILES = sorted((helpers.ROOT / "romsynth").rglob("*.py"))
CREATORS = {"Symbol", "symbols", "Dummy"}


def _calls(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            name = getattr(node.func, "attr", None) or getattr(node.func, "id", None)
            yield name, node


def _literal_prefix(node: ast.expr) -> str | None:
    """The literal start of a name argument: a string constant, or an f-string's head."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        head = node.values[0] if node.values else None
        return head.value if isinstance(head, ast.Constant) else ""
    return None


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(helpers.ROOT)))
def test_internal_symbols_start_with_an_underscore(path):
    bad = []
    for name, call in _calls(path):
        if name not in {"Symbol", "symbols"} or not call.args:
            continue
        prefix = _literal_prefix(call.args[0])
        if prefix is not None and not prefix.startswith(INTERNAL):
            bad.append(f"line {call.lineno}: {ast.unparse(call)}")
    assert not bad, "internal symbols must be named _...: " + "; ".join(bad)


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(helpers.ROOT)))
def test_every_lambdify_dummifies(path):
    bad = []
    for name, call in _calls(path):
        if name != "lambdify":
            continue
        dummify = [k for k in call.keywords if k.arg == "dummify"]
        if not dummify or not (
            isinstance(dummify[0].value, ast.Constant) and dummify[0].value.value
        ):
            bad.append(f"line {call.lineno}")
    assert not bad, "lambdify without dummify=True: " + ", ".join(bad)


@pytest.mark.parametrize("name", ["_rate_r1", "_y0", "_z0_e1", "_s", "_N"])
def test_the_internal_namespace_is_closed_to_users(name):
    with pytest.raises(ExpressionError, match="not a valid name"):
        check_identifier(name)
