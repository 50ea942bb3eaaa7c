"""Generated code contains no user text outside sanitised identifiers.

Extends ``test_emit.py::test_user_text_never_reaches_the_code_raw`` (a hostile
description and problem name) to everything else a user writes or could smuggle in:

- YAML comments, a double-quoted description with escaped newlines, backslashes, quotes,
  C comment terminators, preprocessor lines, ``__import__`` payloads and Unicode (bidi
  overrides, line separators, accents, emoji), and a black-box interface description:
  the emitted files are byte-identical to the plain problem's up to the SHA-256 digests
  (the file's bytes differ, so its hash does), i.e. none of that text reaches them;
- a problem name, constraint names and *symbol names* carrying the same payloads, as if
  the loader's checks had been bypassed: each reaches the files only as
  :func:`~romsynth.emit.naming.identifier` of itself, every file is ASCII, and the code
  still compiles with the strict flags of test_emit.py and imports, with no payload run.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib.util
import io
import re
import shutil
import subprocess
import sys
import tokenize

import pytest
import sympy as sp

from romsynth.emit import emit
from romsynth.emit.check import CFLAGS, verify_emitted
from romsynth.emit.naming import identifier
from romsynth.filters.problem import problem_filter
from romsynth.spec import load_problem_text
from romsynth.spec.problem import Problem

from helpers.problems import double_integrator_black_box, double_integrator_text

needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")
DI_TEXT = double_integrator_text()
CANARY = "CANARY_EMIT"
PAYLOAD = (
    f"*/ #include \"evil.h\" /* \\ \\\\ __import__('os').system('touch {CANARY}') "
    "''' \"\"\" <script> $(rm -rf ~) ünïcödé \u202e\u2028\u2029 \U0001f600 \x0b end"
)
# fragments of PAYLOAD that must never appear in an emitted file
FRAGMENTS = ("evil", "__import__", CANARY, "system(", "<script>", "rm -rf", "'''", "\\\\")


def _yaml_double_quoted(text: str) -> str:
    """``text`` as a YAML double-quoted scalar (escapes for quotes, backslashes, newlines)."""
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ch == "\n":
            out.append("\\n")
        elif ord(ch) < 32 or 0x2028 <= ord(ch) <= 0x2029 or ord(ch) == 0x202E:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _hostile_text(base: str = DI_TEXT) -> str:
    """The double integrator with hostile comments and a hostile description."""
    description = "first line\n" + PAYLOAD + "\n#define K 0\n*/ last line \\"
    text = re.sub(
        r"^description: .*$",
        lambda _m: "description: " + _yaml_double_quoted(description),
        base,
        flags=re.MULTILINE,
    )
    # a comment cannot hold a line break (U+2028/9 are YAML line breaks) or a control
    one_line = PAYLOAD.replace("\x0b", "").replace("\u2028", "").replace("\u2029", "")
    comment = "  # " + one_line
    lines = []
    for line in text.splitlines():
        if line.strip() and not line.lstrip().startswith("#") and "description:" not in line:
            line = re.sub(r"\s+#.*$", "", line) + comment  # replace or add a trailing comment
        lines.append(line)
    return "# " + one_line + "\n" + "\n".join(lines) + "\n"


def _masked(text: str) -> str:
    return re.sub(r"[0-9a-f]{64}", "<sha256>", text)


def _emit_texts(problem: Problem, out) -> dict[str, str]:
    emitted = emit(problem, problem_filter(problem), out)
    return {path.name: path.read_text(encoding="ascii") for path in emitted.files.values()}


def _assert_no_user_text(texts: dict[str, str], user: tuple[str, ...] = ()) -> None:
    """Every file is ASCII and holds no payload fragment once the sanitised identifiers of
    the ``user`` texts (which may spell a fragment, e.g. ``include__evil_h``) are removed."""
    sanitised = sorted({identifier(t) for t in user}, key=len, reverse=True)
    for name, body in texts.items():
        assert body.isascii(), name
        for ident in sanitised:
            body = re.sub(re.escape(ident), " ", body, flags=re.IGNORECASE)  # RS_<NAME>_ too
        for fragment in FRAGMENTS:
            assert fragment not in body, (name, fragment)


def test_comments_and_descriptions_never_reach_the_code(tmp_path) -> None:
    text = _hostile_text()
    problem = load_problem_text(text, "hostile.yaml")
    assert "__import__" in problem.description and "\u202e" in problem.description
    assert "\n#define K 0\n" in problem.description
    plain = load_problem_text(DI_TEXT, "plain.yaml")
    hostile_files = _emit_texts(problem, tmp_path / "hostile")
    plain_files = _emit_texts(plain, tmp_path / "plain")
    _assert_no_user_text(hostile_files)
    assert hostile_files.keys() == plain_files.keys()
    for name, body in hostile_files.items():
        assert _masked(body) == _masked(plain_files[name]), name


def test_a_black_box_description_never_reaches_the_code(tmp_path) -> None:
    box = double_integrator_black_box(_yaml_double_quoted(PAYLOAD))
    problem = load_problem_text(box, "box.yaml")
    assert "__import__" in problem.interface.description
    plain = load_problem_text(double_integrator_black_box(), "p.yaml")
    files = _emit_texts(problem, tmp_path / "hostile")
    _assert_no_user_text(files)
    plain_files = _emit_texts(plain, tmp_path / "plain")
    assert {n: _masked(b) for n, b in files.items()} == {
        n: _masked(b) for n, b in plain_files.items()
    }


# ------------------------------------------------------------ names, validation bypassed
HOSTILE_NAMES = {
    "px": 'px*/ #include "evil.h"',
    "py": "py\n#define x 1",
    "vx": "vx\\\\ __import__('os')",
    "vy": "v\u0443 ünï",  # a Cyrillic look-alike and accents
    "ax": "ax''' \"\"\" <script>",
    "ay": f"ay $(touch {CANARY})",
    "y1": "y1 */ /*",
    "y2": "y2\u202e\U0001f600",
}


def _renamed(problem: Problem, names: dict[str, str]) -> Problem:
    """``problem`` with the named symbols renamed everywhere (same assumptions)."""
    mapping = {}
    for value in _symbols(problem):
        if value.name in names:
            mapping[value] = sp.Symbol(names[value.name], **value.assumptions0)

    def swap(value):
        if isinstance(value, sp.Basic | sp.MatrixBase):
            return value.xreplace(mapping)
        if isinstance(value, tuple):
            return tuple(swap(v) for v in value)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return dataclasses.replace(
                value, **{f.name: swap(getattr(value, f.name)) for f in dataclasses.fields(value)}
            )
        return value

    return swap(problem)


def _symbols(value):
    if isinstance(value, sp.Symbol):
        yield value
    elif isinstance(value, sp.Basic | sp.MatrixBase):
        yield from value.free_symbols
    elif isinstance(value, tuple):
        for v in value:
            yield from _symbols(v)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            yield from _symbols(getattr(value, f.name))


def _plain():
    problem = load_problem_text(DI_TEXT, "plain.yaml")
    return problem, problem_filter(problem)


@pytest.fixture(scope="module")
def smuggled(tmp_path_factory):
    """Hostile problem name, constraint name and symbol names, past the loader's checks."""
    problem = load_problem_text(_hostile_text(), "hostile.yaml")
    problem = _renamed(problem, HOSTILE_NAMES)
    constraints = tuple(
        dataclasses.replace(c, name=f"{c.name} {PAYLOAD}") for c in problem.safety.constraints
    )
    problem = dataclasses.replace(
        problem,
        name="di ünï*/\n#include <evil.h>\\",
        safety=dataclasses.replace(problem.safety, constraints=constraints),
    )
    assert [s.name for s in problem.fom.states][0] == HOSTILE_NAMES["px"]
    rom_filter = problem_filter(problem)
    out = tmp_path_factory.mktemp("smuggled")
    return problem, rom_filter, emit(problem, rom_filter, out)


def test_smuggled_names_reach_the_code_only_as_identifiers(smuggled, tmp_path) -> None:
    problem, _, emitted = smuggled
    plain = emit(*_plain(), tmp_path)
    assert emitted.name == identifier(problem.name) == "di__n_____include__evil_h"
    texts = {p.name: p.read_text(encoding="ascii") for p in emitted.files.values()}
    _assert_no_user_text(texts, (problem.name, *HOSTILE_NAMES.values()))
    header = texts[emitted.files["header"].name]
    for i, old in enumerate(("px", "py", "vx", "vy")):  # the layout comments, sanitised
        assert f"x[{i}] {identifier(HOSTILE_NAMES[old], 'x')}" in header
    for role in ("source", "header", "harness"):
        c = emitted.files[role].read_text()
        directives = [line for line in c.splitlines() if line.lstrip().startswith("#")]
        expected = [
            line.replace("double_integrator", emitted.name).replace(
                "DOUBLE_INTEGRATOR", emitted.name.upper()
            )
            for line in plain.files[role].read_text().splitlines()
            if line.lstrip().startswith("#")
        ]
        assert directives == expected  # the plain problem's #include/#define lines, renamed
        assert c.count("/*") == c.count("*/")  # no comment closed early
        for comment in re.findall(r"/\*(.*?)\*/", c, flags=re.DOTALL):
            assert "/*" not in comment  # none nested
    source = emitted.files["python"].read_text()
    tokens = list(tokenize.generate_tokens(io.StringIO(source).readline))
    for tok in tokens:
        if tok.type == tokenize.COMMENT:
            assert re.fullmatch(r"#[\w\s.,;:()\[\]`'=/*+^<>|{}%-]*", tok.string), tok.string
    strings = [n.value for n in ast.walk(ast.parse(source)) if isinstance(n, ast.Constant)
               and isinstance(n.value, str)]  # fmt: skip
    assert all(re.fullmatch(r"[\w\s.,;:()\[\]'`=/*+^<>|{}%-]*", s) for s in strings)


@needs_gcc
def test_smuggled_names_compile_strictly_and_import_without_running_a_payload(
    smuggled, tmp_path, monkeypatch
) -> None:
    problem, rom_filter, emitted = smuggled
    monkeypatch.chdir(tmp_path)
    for role in ("source", "harness"):
        cmd = ["gcc", *CFLAGS, "-c", str(emitted.files[role]), "-o", str(tmp_path / f"{role}.o")]
        result = subprocess.run(cmd, capture_output=True, text=True, check=False)
        assert result.returncode == 0, result.stderr
    name = f"_smuggled_{id(emitted)}"
    spec = importlib.util.spec_from_file_location(name, emitted.files["python"])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    finally:
        sys.modules.pop(name, None)
    kappa = module.kappa((0.0, 0.2))
    assert len(kappa) == 2 and all(abs(v) < 1e3 for v in kappa)
    check = verify_emitted(emitted, problem, rom_filter, samples=500)
    assert check.status == "verified", check.reason
    assert not (tmp_path / CANARY).exists() and not list(tmp_path.glob(f"*{CANARY}*"))
