"""The package graph of romsynth: one package per pipeline stage, imports only point down.

Every module under ``romsynth/`` is parsed with :mod:`ast` (nothing is imported) and every
import is collected: module-level, function-local and ``TYPE_CHECKING`` ones alike, and
``from romsynth import x`` (an import of the stage ``x``). Each module belongs to a stage:
its top-level package (``romsynth/emit/check.py`` is ``emit``), or for the top-level
modules ``cli.py`` -> ``cli``, ``api.py`` -> ``api``, ``__init__.py``/``__main__.py`` ->
``root``.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

import helpers

PACKAGE = helpers.ROOT / "romsynth"

# The stage order, earliest first. A module may import its own stage, any earlier stage, and
# core (first anyway). `verify` is not in this list: it stands beside `pipeline`, checks a
# certificate with its own interval arithmetic and may import only VERIFY_MAY_IMPORT; the
# stages after pipeline (api, cli) may import it. The package root (`romsynth/__init__.py`)
# may import anything (the lazy API); a stage may take from it only the names the root
# assigns itself (metadata such as __version__), never a re-export.
STAGE_ORDER = (
    "core",
    "bounds",
    "sos",
    "certificate",
    "spec",
    "model",
    "filters",
    "simulation",
    "interface",
    "theorem",
    "routes",
    "validation",
    "emit",
    "report",
    "pipeline",
    "api",
    "cli",
)
VERIFY = "verify"
ROOT = "root"
VERIFY_MAY_IMPORT = frozenset({"core", "certificate", "spec", "model", "filters"})
VERIFY_MUST_NOT_IMPORT = ("romsynth.interface", "romsynth.routes", "romsynth.theorem")
VERIFY_MUST_NOT_IMPORT += ("romsynth.pipeline", "romsynth.sos", "romsynth.bounds")
VERIFY_MUST_NOT_IMPORT += ("romsynth.api",)
SOLVER_LIBRARIES = ("cvxpy", "clarabel", "scs", "osqp", "control", "scipy.optimize")
_TOP_LEVEL = {"cli.py": "cli", "api.py": "api", "__init__.py": ROOT, "__main__.py": ROOT}


@dataclass(frozen=True)
class Import:
    """One imported module, where it is imported, and the stage of each end."""

    file: str
    line: int
    module: str
    source: str
    target: str | None

    def __str__(self) -> str:
        return f"{self.file}:{self.line} ({self.source} -> {self.target}: {self.module})"


def stage_of(path: Path) -> str:
    """The stage a file of romsynth/ belongs to."""
    parts = path.relative_to(PACKAGE).parts
    if len(parts) == 1:
        return _TOP_LEVEL.get(parts[0], parts[0].removesuffix(".py"))
    return parts[0]


def _stage_names() -> frozenset[str]:
    packages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    modules = {_TOP_LEVEL.get(p.name, p.stem) for p in PACKAGE.glob("*.py")}
    return frozenset(packages | modules)


def _root_own_names() -> frozenset[str]:
    """The names romsynth/__init__.py assigns a constant to (not imports, not re-exports)."""
    tree = ast.parse((PACKAGE / "__init__.py").read_text(encoding="utf-8"))
    names = set()
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant):
            names.update(t.id for t in node.targets if isinstance(t, ast.Name))
    return frozenset(names)


def _absolute(node: ast.ImportFrom, path: Path) -> str:
    """The absolute module of ``from ... import`` (relative imports resolved)."""
    if not node.level:
        return node.module or ""
    package = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    base = package[: len(package) - node.level]
    return ".".join(base + ([node.module] if node.module else []))


def imported_modules(tree: ast.AST, path: Path) -> Iterator[tuple[int, str]]:
    """(line, module) for every import in ``tree``; ``from m import n`` yields ``m.n``."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            module = _absolute(node, path)
            for alias in node.names:
                yield node.lineno, f"{module}.{alias.name}" if module else alias.name


def _target(module: str, stages: frozenset[str], root_names: frozenset[str]) -> str | None:
    """The stage a romsynth module belongs to; None for a module outside romsynth."""
    parts = module.split(".")
    if parts[0] != "romsynth":
        return None
    if len(parts) == 1:
        return ROOT
    if parts[1] in stages:
        return _TOP_LEVEL.get(parts[1] + ".py", parts[1])
    return None if len(parts) == 2 and parts[1] in root_names else ROOT


def all_imports() -> list[Import]:
    """Every import of every module of romsynth, with the stages it connects."""
    stages, root_names = _stage_names(), _root_own_names()
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        file = str(path.relative_to(PACKAGE.parent))
        for line, module in imported_modules(tree, path):
            target = _target(module, stages, root_names)
            found.append(Import(file, line, module, stage_of(path), target))
    return found


IMPORTS = all_imports()


def allowed(source: str, target: str) -> bool:
    """Whether stage ``source`` may import stage ``target``."""
    if source in (target, ROOT) or target == "core":
        return True
    if source == VERIFY:
        return target in VERIFY_MAY_IMPORT
    if target == VERIFY:
        return STAGE_ORDER.index(source) > STAGE_ORDER.index("pipeline")
    if target == ROOT or source not in STAGE_ORDER or target not in STAGE_ORDER:
        return False
    return STAGE_ORDER.index(target) < STAGE_ORDER.index(source)


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the directed graph as a path [a, b, ..., a], or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state and (cycle := visit(nxt)) is not None:
                return cycle
        state[node] = 2
        path.pop()
        return None

    for start in sorted(graph):
        if start not in state and (cycle := visit(start)) is not None:
            return cycle
    return None


def stage_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for imp in IMPORTS:
        if imp.target is not None and imp.target != imp.source:
            graph.setdefault(imp.source, set()).add(imp.target)
    return graph


def _witnesses(cycle: list[str]) -> list[str]:
    return [
        str(next(i for i in IMPORTS if (i.source, i.target) == (a, b)))
        for a, b in zip(cycle, cycle[1:], strict=False)
    ]


# ------------------------------------------------------------------------------ the tests
def test_every_module_has_a_known_stage() -> None:
    known = set(STAGE_ORDER) | {VERIFY, ROOT}
    unknown = sorted({i.source for i in IMPORTS} - known)
    assert not unknown, f"modules of no stage in STAGE_ORDER: {unknown}"
    assert any(i.target == "pipeline" for i in IMPORTS), "the import scan finds nothing"


def test_the_checks_can_fail() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}}) is None
    assert not allowed("bounds", "pipeline") and allowed("pipeline", "bounds")
    assert not allowed("verify", "bounds") and allowed("verify", "spec")
    assert not allowed("report", "verify") and allowed("cli", "verify")
    tree = ast.parse("def f():\n    from romsynth import emit\n    from . import x\n")
    found = list(imported_modules(tree, PACKAGE / "model" / "symbolic.py"))
    assert found == [(2, "romsynth.emit"), (3, "romsynth.model.x")]


def test_the_stage_graph_has_no_cycle() -> None:
    cycle = find_cycle(stage_graph())
    assert cycle is None, f"cycle {' -> '.join(cycle)}, through: {_witnesses(cycle)}"


@pytest.mark.parametrize("stage", (*STAGE_ORDER, VERIFY))
def test_no_upward_import(stage: str) -> None:
    bad = [
        str(i)
        for i in IMPORTS
        if i.source == stage and i.target is not None and not allowed(i.source, i.target)
    ]
    assert not bad, "imports of a later stage (or the package root's re-exports):\n" + "\n".join(
        bad
    )


def test_verify_imports_no_synthesis_and_no_solver() -> None:
    bad = [str(i) for i in IMPORTS if i.source == VERIFY and _verify_forbidden(i.module)]
    assert not bad, "verify must check with its own arithmetic:\n" + "\n".join(bad)


def _module_file(module: str) -> str | None:
    """The file of romsynth/ that defines ``module`` (or the package holding a name of it)."""
    parts = module.split(".")
    while len(parts) > 1:
        path = PACKAGE.parent.joinpath(*parts)
        for candidate in (path.with_suffix(".py"), path / "__init__.py"):
            if candidate.is_file():
                return str(candidate.relative_to(PACKAGE.parent))
        parts = parts[:-1]
    return None


def reached_from(stage: str) -> dict[str, list[str]]:
    """Every module reached from ``stage``'s files through any chain of imports.

    Maps each imported module name to one chain of ``file:line`` that leads to it.
    """
    by_file: dict[str, list[Import]] = {}
    for imp in IMPORTS:
        by_file.setdefault(imp.file, []).append(imp)
    chains = {f: [] for f in by_file if f.startswith(f"romsynth/{stage}/")}
    queue, reached = list(chains), {}
    while queue:
        file = queue.pop(0)
        for imp in by_file.get(file, ()):
            chain = [*chains[file], f"{file}:{imp.line}"]
            reached.setdefault(imp.module, chain)
            nxt = _module_file(imp.module) if imp.module.startswith("romsynth.") else None
            if nxt is not None and nxt not in chains:
                chains[nxt] = chain
                queue.append(nxt)
    return reached


def _verify_forbidden(module: str) -> str | None:
    """The forbidden package or library ``module`` belongs to, if any."""
    for name in VERIFY_MUST_NOT_IMPORT + SOLVER_LIBRARIES:
        if module == name or module.startswith(name + "."):
            return name
    return None


@pytest.mark.xfail(
    strict=True,
    reason="verify loads the problem file with romsynth.spec.build, whose domain check "
    "(spec/domain.py, function-local) runs romsynth.bounds (and scipy.optimize through "
    "bounds/_sampling.py); verify imports romsynth.filters.problem, and filters/rom.py "
    "imports scipy.optimize (least_squares, minimize)",
)
def test_verify_reaches_no_synthesis_and_no_solver_indirectly() -> None:
    first: dict[str, list[str]] = {}
    for module, chain in reached_from(VERIFY).items():
        name = _verify_forbidden(module)
        if name is not None and (name not in first or len(chain) < len(first[name])):
            first[name] = [*chain, module]
    bad = [f"{name}: {' -> '.join(chain)}" for name, chain in sorted(first.items())]
    assert not bad, "verify reaches, through other stages:\n" + "\n".join(bad)


def test_the_root_may_import_anything() -> None:
    assert all(allowed(ROOT, stage) for stage in (*STAGE_ORDER, VERIFY))
    assert not allowed("core", ROOT), "a stage must not take the root's re-exports"
