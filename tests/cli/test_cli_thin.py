"""romsynth/cli.py defines no mathematics: it parses, calls romsynth.api and prints.

Checked on its syntax tree: every import (at module level and inside functions) is the
standard library, ``romsynth.api``, the package's ``__version__``, or the parts of
``romsynth.core`` that print, map errors to exit codes and bound the run (errors,
limits, output); and every ``api.<name>`` it uses exists.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

from romsynth import api, cli

CLI = Path(cli.__file__)
ALLOWED = {"romsynth.api", "romsynth.core.errors", "romsynth.core.limits", "romsynth.core.output"}
FROM_PACKAGE = {"api", "__version__"}  # from romsynth import ...


def _tree() -> ast.Module:
    return ast.parse(CLI.read_text(), str(CLI))


def _stdlib(name: str) -> bool:
    return name.split(".")[0] in sys.stdlib_module_names or name == "__future__"


def _imports(tree: ast.Module) -> list[tuple[str, tuple[str, ...], int]]:
    """(module, names imported from it, line) of every import statement, anywhere."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name, (), node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"line {node.lineno}: a relative import"
            names = tuple(alias.name for alias in node.names)
            found.append((node.module or "", names, node.lineno))
    return found


def test_cli_imports_only_the_api_core_and_the_standard_library() -> None:
    imports = _imports(_tree())
    assert imports, "the checker found no import at all"
    wrong = []
    for module, names, line in imports:
        if _stdlib(module) or module in ALLOWED:
            continue
        if module == "romsynth" and set(names) <= FROM_PACKAGE:
            continue
        wrong.append(f"line {line}: {module} {names}")
    assert wrong == [], "cli.py imports beyond romsynth.api and core:\n" + "\n".join(wrong)


def test_the_checker_refuses_a_stage_import() -> None:
    tree = ast.parse("def f():\n    from romsynth.filters.problem import problem_filter\n")
    ((module, names, _),) = _imports(tree)
    assert module == "romsynth.filters.problem" and not _stdlib(module)
    assert module not in ALLOWED and names == ("problem_filter",)


def test_every_api_name_the_cli_uses_exists() -> None:
    used = {
        node.attr
        for node in ast.walk(_tree())
        if isinstance(node, ast.Attribute)
        and isinstance(node.value, ast.Name)
        and node.value.id == "api"
    }
    assert {"certify", "load_problem", "verify", "simulate", "emit"} <= used
    assert sorted(name for name in used if not hasattr(api, name)) == []
