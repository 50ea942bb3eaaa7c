"""Small functions: no function or method of romsynth/ is longer than MAX_LINES lines.

A function's length is ``end_lineno - lineno + 1`` of its ``def`` (decorators not counted,
its docstring counted). A longer function is allowed only where the line just above its
``def`` (or its first decorator) is a comment starting ``# long:`` that says why.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator

from helpers import ROOT

PACKAGE = ROOT / "romsynth"
MAX_LINES = 60
EXEMPT_MARK = "# long:"

# Too long, in files other engineers are rewriting: "file::qualified name". The test fails
# on anything else that is too long, and on an entry here that is no longer too long or no
# longer exists, so this set only shrinks: remove an entry when its function is split.
# Empty now: the pipeline, routes, verify, CLI and API offenders listed when this test was
# written have all been split.
PENDING: frozenset[str] = frozenset()

Function = ast.FunctionDef | ast.AsyncFunctionDef


def functions(tree: ast.AST, prefix: str = "") -> Iterator[tuple[str, Function]]:
    """(qualified name, node) of every function in ``tree``, methods and nested ones too."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            name = prefix + node.name
            if not isinstance(node, ast.ClassDef):
                yield name, node
            yield from functions(node, name + ".")
        else:
            yield from functions(node, prefix)


def length(node: Function) -> int:
    return node.end_lineno - node.lineno + 1


def exempt(node: Function, lines: list[str]) -> bool:
    """Whether the line above the def (or its first decorator) is a ``# long:`` comment."""
    first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
    return first >= 2 and lines[first - 2].strip().startswith(EXEMPT_MARK)


def too_long(source: str, file: str) -> dict[str, int]:
    """``file::name`` -> length of every function of ``source`` that is too long."""
    lines = source.splitlines()
    found = {}
    for name, node in functions(ast.parse(source)):
        if length(node) > MAX_LINES and not exempt(node, lines):
            found[f"{file}::{name}"] = length(node)
    return found


def all_too_long() -> dict[str, int]:
    found: dict[str, int] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        file = str(path.relative_to(PACKAGE.parent))
        found.update(too_long(path.read_text(encoding="utf-8"), file))
    return found


def test_the_check_can_fail() -> None:
    body = "".join(f"    x{i} = {i}\n" for i in range(MAX_LINES))
    long_source = f"class C:\n    def f(self):\n    {body.replace(chr(10), chr(10) + '    ')}\n"
    assert too_long(long_source, "m.py") == {"m.py::C.f": MAX_LINES + 1}
    marked = long_source.replace("    def f", "    # long: a table\n    def f")
    assert too_long(marked, "m.py") == {}
    short = f"def g():\n{body[: body.rindex(chr(10), 0, -1) + 1]}"
    assert too_long(short, "m.py") == {}


def test_no_function_is_too_long() -> None:
    new = {k: n for k, n in all_too_long().items() if k not in PENDING}
    listing = "\n".join(f"{k}: {n} lines" for k, n in sorted(new.items()))
    assert not new, (
        f"functions longer than {MAX_LINES} lines (split them, or put a '{EXEMPT_MARK} why' "
        f"comment above the def):\n{listing}"
    )


def test_pending_is_still_accurate() -> None:
    stale = sorted(PENDING - set(all_too_long()))
    assert not stale, "no longer too long or no longer there: remove from PENDING:\n" + "\n".join(
        stale
    )
