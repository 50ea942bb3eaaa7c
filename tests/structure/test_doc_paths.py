"""Every repository path the docs, the problem comments and the report's text name exists.

The project stands alone (issue 21): its prose points only at files of this checkout.
A *path reference* is a token that starts with one of the repository's top-level names
(:data:`TOP_LEVEL`: ``README.md``, ``pyproject.toml`` or one of the folders ``docs/``,
``romsynth/``, ``problems/``, ``tests/``, ``benchmarks/``, ``reports/``, ``.ci/``) and is
not the tail of a longer path (``../x/docs/...``, ``src/romsynth/...``). Trailing
punctuation, markdown link syntax, a ``#anchor``, a ``:line`` and a ``::test`` suffix are
stripped. Tokens holding ``<``, ``{``, ``*`` or ``DIR`` are templates
(``reports/<name>/``, ``problems/**/*.yaml``) and are skipped; so is everything under
``reports/`` but ``reports/README.md`` (output folders, never committed), and the few
tokens of :data:`NOT_PATHS`.

Sources: README.md, the top level of docs/ and docs/reference/**/report.md, the comment
lines of problems/**/*.yaml, and the string literals of romsynth/report/*.py and
romsynth/certificate/explain.py (the words the report and the certificate show).

A second test: no tracked text file names the outside documents the project used to cite.
"""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

import pytest

from helpers import ROOT

TOP_LEVEL = ("README.md", "pyproject.toml", "docs/", "romsynth/", "problems/", "tests/",
             "benchmarks/", "reports/", ".ci/")  # fmt: skip

# a top-level name, not preceded by a character that would make it the tail of a longer
# path or word; a folder's name runs on until whitespace, a quote, a bracket or a separator
_REST = r"[^\s`'\"()\[\]|,;]*"
_TOKEN = re.compile(
    r"(?<![\w./\\-])(?:"
    + "|".join(re.escape(t) + (_REST if t.endswith("/") else "") for t in TOP_LEVEL)
    + ")"
)
_TEMPLATE_MARKS = ("<", "{", "*", "DIR")
_TRAILING = ".,:;!?>"
# an anchor, a line (or range) or a pytest node id (``tests/x.py::test_y``)
_SUFFIX = re.compile(r"(?:#[\w.-]*|:\d+(?:-\d+)?|::[\w:.-]*)$")
#: Tokens of that shape that are not paths: the benchmark tables' "tool/solver" labels
#: (docs/benchmarks.md, written by benchmarks/run.py).
NOT_PATHS = frozenset({"romsynth/clarabel", "romsynth/scs"})


def path_references(text: str) -> list[tuple[int, str]]:
    """The path references of ``text`` as (line number, path), templates skipped."""
    found = []
    for number, line in enumerate(text.splitlines(), start=1):
        for match in _TOKEN.finditer(line):
            token = match.group(0)
            if any(mark in token for mark in _TEMPLATE_MARKS):
                continue
            token = token.rstrip(_TRAILING)
            token = _SUFFIX.sub("", token).rstrip(_TRAILING)
            if token.startswith("reports/") and token != "reports/README.md":
                continue  # output folders, written by certify
            if token in NOT_PATHS:
                continue
            found.append((number, token))
    return found


def _markdown(root: Path) -> list[Path]:
    docs = root / "docs"
    reports = sorted(docs.glob("reference/**/report.md"))
    return [root / "README.md", *sorted(docs.glob("*.md")), *reports]


def _problems(root: Path) -> list[Path]:
    return sorted((root / "problems").glob("**/*.yaml"))


def _report_modules(root: Path) -> list[Path]:
    return [*sorted((root / "romsynth" / "report").glob("*.py")),
            root / "romsynth" / "certificate" / "explain.py"]  # fmt: skip


def _comment_lines(text: str) -> str:
    """The comment lines of a YAML file, blanked elsewhere (line numbers kept)."""
    return "\n".join(line if line.lstrip().startswith("#") else "" for line in text.splitlines())


def _string_literals(text: str) -> str:
    """The string literals of a module, each at its own line number (other lines blank).

    An f-string keeps its literal parts and shows each replacement field as ``{}``, so a
    path built from a name (``f"reports/{name}/"``) reads as a template.
    """
    lines = [""] * (text.count("\n") + 2)

    def put(lineno: int, value: str) -> None:
        for offset, part in enumerate(value.splitlines() or [""]):
            index = min(lineno - 1 + offset, len(lines) - 1)
            lines[index] = f"{lines[index]} {part}"

    tree = ast.parse(text)
    parts = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr):
            pieces = []
            for value in node.values:
                parts.add(id(value))
                literal = isinstance(value, ast.Constant) and isinstance(value.value, str)
                pieces.append(value.value if literal else "{}")
            put(node.lineno, "".join(pieces))
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in parts:
            put(node.lineno, node.value)
    return "\n".join(lines)


def _text_of(path: Path) -> str:
    """What of ``path`` is prose: a markdown file whole, YAML comments, Python literals."""
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".yaml":
        return _comment_lines(text)
    if path.suffix == ".py":
        return _string_literals(text)
    return text


def sources(root: Path) -> list[Path]:
    return [*_markdown(root), *_problems(root), *_report_modules(root)]


def broken_references(root: Path, path: Path) -> list[str]:
    """``file:line: path`` for every path reference in ``path`` that does not exist."""
    where = path.relative_to(root)
    return [
        f"{where}:{line}: {ref}"
        for line, ref in path_references(_text_of(path))
        if not (root / ref).exists()
    ]


SOURCES = sources(ROOT)


@pytest.mark.parametrize("path", SOURCES, ids=[str(p.relative_to(ROOT)) for p in SOURCES])
def test_every_path_reference_exists(path: Path) -> None:
    broken = broken_references(ROOT, path)
    assert not broken, "references to paths that do not exist:\n" + "\n".join(broken)


def test_the_sources_are_found() -> None:
    names = {str(p.relative_to(ROOT)) for p in SOURCES}
    assert {"README.md", "docs/certificate.md", "problems/double_integrator.yaml",
            "romsynth/certificate/explain.py"} <= names  # fmt: skip
    assert any(n.startswith("docs/reference/") and n.endswith("report.md") for n in names)
    assert any(n.startswith("romsynth/report/") for n in names)


# ------------------------------------------------------------------ the checker itself
def test_the_extraction_finds_references_and_skips_templates() -> None:
    text = (
        "See [the method](docs/method.md#section-3), `romsynth/cli.py:12` and README.md.\n"
        "Output: reports/<name>/certificate.json, `DIR/code/`, reports/di/report.md,\n"
        "problems/**/*.yaml, but reports/README.md; not ../other/docs/x.md or src/tests/y.\n"
        "(tests/structure/), pyproject.toml; .ci/run; tests/core/test_limits.py::test_x."
    )
    assert path_references(text) == [
        (1, "docs/method.md"),
        (1, "romsynth/cli.py"),
        (1, "README.md"),
        (3, "reports/README.md"),
        (4, "tests/structure/"),
        (4, "pyproject.toml"),
        (4, ".ci/run"),
        (4, "tests/core/test_limits.py"),
    ]


def test_a_broken_reference_fails(tmp_path: Path) -> None:
    (tmp_path / "docs").mkdir()
    (tmp_path / "README.md").write_text("Read docs/here.md and docs/gone.md.\n")
    (tmp_path / "docs" / "here.md").write_text("x\n")
    assert broken_references(tmp_path, tmp_path / "README.md") == ["README.md:1: docs/gone.md"]


def test_yaml_data_and_code_are_not_prose() -> None:
    yaml = "name: x  \n# see problems/none.yaml\nfile: problems/data_only.yaml\n"
    assert path_references(_comment_lines(yaml)) == [(2, "problems/none.yaml")]
    module = (
        'import x\nPATH = "docs/a.md"\nF = f"reports/{name}/b"\n'
        'G = f"docs/{n}.md and tests/t.py"\n'
    )
    assert path_references(_string_literals(module)) == [(2, "docs/a.md"), (4, "tests/t.py")]


# --------------------------------------------------------------- the outside documents
# Written apart, so that this file does not hold the words it searches for. A reference may
# wrap across lines (in a docstring, or a comment whose next line starts with '#'), and
# the abbreviation "cert. doc" names the same document.
_GAP = r"(?:[\s#\"']|\\n)*"
FORBIDDEN = re.compile(
    r"\.\./" + "shared" + "|certification" + r"\.md" + r"|\bcert(?:ification|\.)" + _GAP + "doc",
    re.IGNORECASE,
)


def forbidden_words(text: str) -> list[tuple[int, str]]:
    """(line, words) for every reference to the outside documents in ``text``."""
    return [
        (text.count("\n", 0, m.start()) + 1, " ".join(m.group(0).split()))
        for m in FORBIDDEN.finditer(text)
    ]


def _tracked_files(root: Path) -> list[Path]:
    out = subprocess.run(
        ["git", "-C", str(root), "ls-files", "-z"], capture_output=True, check=True
    ).stdout
    return [root / name for name in out.decode("utf-8").split("\0") if name]


def test_no_tracked_file_names_the_outside_documents() -> None:
    found = []
    for path in _tracked_files(ROOT):
        if path == Path(__file__).resolve():
            continue  # the test that searches for the words
        if not path.is_file():
            continue  # deleted in the work tree, not yet committed
        data = path.read_bytes()
        if b"\0" in data:
            continue  # binary
        text = data.decode("utf-8", "replace")
        found += [f"{path.relative_to(ROOT)}:{n}: {w!r}" for n, w in forbidden_words(text)]
    assert not found, "the project cites an outside document:\n" + "\n".join(found)


def test_the_search_finds_wrapped_and_abbreviated_references() -> None:
    text = (
        "see the Certification\ndoc, section 2\n# as in the certification\n# doc\n"
        "(cert. doc, sec. 3) and ../" + "shared/docs/certification" + ".md\n"
        "certification pipeline, a document; the doc\n"
    )
    assert [n for n, _ in forbidden_words(text)] == [1, 3, 5, 5, 5]
