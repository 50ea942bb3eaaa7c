"""Hypothesis fuzzing of whole problem files: refused cleanly (exit 2), or simply working.

The shipped problems/double_integrator.yaml is mutated (fields deleted, duplicated,
renamed, retyped; random text, injection payloads and YAML 1.1 surprises spliced into
values; random bytes; truncation; lines deleted, duplicated, swapped or re-indented) and
random YAML structures are generated. Every file goes through ``romsynth certify`` in
this process with ``--out`` in a fresh folder; the work after loading and validation is
stubbed out (``_certify_body``), since the loader and its checks are what is fuzzed.
Each case must either

- exit 2 with a message naming the file and the field (or the line, or the whole file),
  with no traceback and no output folder, or
- when the fuzzed file happens to be valid, reach the certify body and then run
  ``romsynth inspect`` (model, filter) with exit 0 or 1;

and nothing may be executed: the payloads try to create a canary file. A few valid
rewritings of the file (other formatting, key order, equivalent numbers) run the whole
certify and must give the original's certificate.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import signal
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import romsynth.cli as cli
import romsynth.report
from romsynth.core.errors import EXIT_BAD_INPUT, EXIT_NEGATIVE, EXIT_OK

from helpers import PROBLEMS
from helpers.problems import double_integrator_text

BASE = double_integrator_text()
BASE_TREE = yaml.load(BASE, Loader=yaml.BaseLoader)  # every scalar as text, like romsynth
CANARY = "FUZZ_CANARY"
PER_CASE = 30  # seconds: only a hang should reach it
REACHED = 99  # the stubbed certify body's exit code: loading and validation passed

# Messages about the file as a whole (no field to name), each with its marker.
WHOLE_FILE = (
    "not valid YAML",
    "the file is empty",
    "not UTF-8",
    "expected a mapping of problem fields at the top level",
    "file larger than",
    "YAML nesting too deep",
)


def _payloads(folder: Path) -> list[str]:
    target = folder / CANARY
    return [
        f"__import__('os').system('touch {target}')",
        f"open('{target}', 'w')",
        f"!!python/object/apply:os.system ['touch {target}']",
        f"exec(\"open('{target}','w')\")",
        "().__class__.__bases__[0].__subclasses__()",
        f"$(touch {target})",
        f"`touch {target}`",
        "lambda: 0",
        "{{7*7}}",
    ]


SURPRISES = [
    "no", "yes", "on", "off", "y", "n", "~", "null", "Null", "true", "False", ".inf", "-.inf",
    ".nan", "010", "0o10", "0x1F", "1_000", "1e-6", "1E6", "+1", "1:20", "12:30:00",
    "2001-12-14", "0b101", "'quoted'", '"dq"', "!!str 1", "&a 1", "*a", "|", ">", "?", "-",
    "[", "{", "}", "]", "#", "%YAML 1.1", "---", "...", "@", "`", "<<: *a", "!!binary aGk=",
    "inf", "nan", "oo", "zoo", "pi", "E", "I", "1/0", "0/0", "0**-1", "sqrt(-1)", "log(0)",
    "exp(1000)", "1e400", "9**9**9", "10**400", "y1**65", "K**K", "sin", "x" * 300,
]  # fmt: skip

TOKENS = [
    "y1", "y2", "px", "vx", "r1", "K", "+", "-", "*", "/", "**", "@", "(", ")", "[", "]",
    ",", ":", "'", '"', "\\", "\n", "\t", " ", "#", "&", "*", "!", "%", "|", ">", "{", "}",
    "0", "1", "2.5", "1e-3", "sqrt", "exp", "Abs", "__class__", "lambda", "if", "import",
    "\u0443", "\uff59", "\u202e", "\u2028", "\x00", "\x85", "\ufeff", "\U0001f600", "é",
]  # fmt: skip


# ------------------------------------------------------------------------ tree mutations
def _paths(node, path=()):
    yield path
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, path + (key,))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _paths(value, path + (i,))


PATHS = [p for p in _paths(BASE_TREE) if p]


def _get(tree, path):
    for part in path:
        tree = tree[part]
    return tree


def _copy(tree):
    return json.loads(json.dumps(tree))


scalars = st.one_of(
    st.sampled_from(SURPRISES),
    st.text(max_size=30),
    st.integers(-(10**30), 10**30).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)
structures = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(
            st.one_of(st.sampled_from(list(BASE_TREE)), st.text(max_size=8)), inner, max_size=5
        ),
    ),  # fmt: skip
    max_leaves=20,
)


@st.composite
def spliced(draw, text: str, payloads: list[str]) -> str:
    """``text`` with random tokens, a payload or a surprise spliced in somewhere."""
    piece = draw(
        st.one_of(
            st.lists(st.sampled_from(TOKENS), min_size=1, max_size=6).map("".join),
            st.sampled_from(payloads),
            st.sampled_from(SURPRISES),
            st.text(min_size=1, max_size=10),
        )
    )
    at = draw(st.integers(0, len(text)))
    keep = draw(st.integers(at, len(text)))  # replace text[at:keep]
    return text[:at] + piece + text[keep:]


@st.composite
def tree_mutation(draw, payloads: list[str]) -> str:
    tree = _copy(BASE_TREE)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        try:
            parent, key = _get(tree, path[:-1]), path[-1]
            node = parent[key]
        except (KeyError, IndexError, TypeError):
            continue  # an earlier mutation removed or retyped it
        op = draw(st.sampled_from(["delete", "retype", "splice", "rename", "wrap", "grow"]))
        if op == "delete":
            del parent[key]
        elif op == "retype":
            parent[key] = draw(structures)
        elif op == "splice" and isinstance(node, str):
            parent[key] = draw(spliced(node, payloads))
        elif op == "rename" and isinstance(parent, dict):
            parent[draw(st.sampled_from(SURPRISES + [key + "s", key.upper()]))] = parent.pop(key)
        elif op == "wrap":
            parent[key] = [node] if not isinstance(node, list) else {"x": node}
        elif op == "grow" and isinstance(node, list):
            node.append(draw(scalars))
    style = draw(st.sampled_from([None, True, False]))
    return yaml.safe_dump(tree, sort_keys=False, allow_unicode=True, default_flow_style=style)


@st.composite
def text_mutation(draw, payloads: list[str]) -> str | bytes:
    text = BASE
    lines = text.splitlines(keepends=True)
    op = draw(
        st.sampled_from(
            [
                "splice", "surprise", "delete-line", "duplicate-line", "swap-lines", "indent",
                "truncate", "bytes", "duplicate-key", "control-chars",
            ]
        )
    )  # fmt: skip
    i = draw(st.integers(0, len(lines) - 1))
    j = draw(st.integers(0, len(lines) - 1))
    if op == "splice":
        return draw(spliced(text, payloads))
    if op == "surprise":  # a YAML 1.1 surprise as the plain value of a random field
        value_lines = [k for k, line in enumerate(lines) if re.match(r"^\s*[\w-]+: \S", line)]
        k = draw(st.sampled_from(value_lines))
        word = draw(st.sampled_from(SURPRISES + payloads))
        lines[k] = re.sub(r": .*$", ": " + word, lines[k].rstrip("\n")) + "\n"
    elif op == "delete-line":
        del lines[i]
    elif op == "duplicate-line":
        lines.insert(i, lines[i])
    elif op == "swap-lines":
        lines[i], lines[j] = lines[j], lines[i]
    elif op == "indent":
        lines[i] = " " * draw(st.integers(1, 5)) + lines[i]
    elif op == "truncate":
        return text[: draw(st.integers(0, len(text)))]
    elif op == "bytes":
        raw = text.encode()
        at = draw(st.integers(0, len(raw)))
        return raw[:at] + draw(st.binary(min_size=1, max_size=16)) + raw[at:]
    elif op == "duplicate-key":
        keys = [k for k, line in enumerate(lines) if re.match(r"^\s*[\w-]+:", line)]
        k = draw(st.sampled_from(keys))
        lines.insert(k + 1, lines[k])
    elif op == "control-chars":
        at = draw(st.integers(0, len(text)))
        bad = draw(st.sampled_from(["\x00", "\x07", "\x1b[31m", "\ufffe", "\ud800", "\x7f"]))
        return (text[:at] + bad + text[at:]).encode("utf-8", errors="surrogatepass")
    return "".join(lines)


@st.composite
def random_file(draw, payloads: list[str]) -> str:
    if draw(st.booleans()):  # a random structure for the whole file
        return yaml.safe_dump(draw(structures), allow_unicode=True)
    tree = _copy(BASE_TREE)  # or for one section
    tree[draw(st.sampled_from(list(tree)))] = draw(structures)
    return yaml.safe_dump(tree, sort_keys=False, allow_unicode=True)


# ------------------------------------------------------------------------------ running
class _Hang(Exception):
    pass


@contextlib.contextmanager
def _deadline(seconds: int):
    def fire(_signum, _frame):
        raise _Hang(f"romsynth took more than {seconds} s on one fuzzed file")

    previous = signal.signal(signal.SIGALRM, fire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


def _run(argv: list[str]) -> tuple[int, str]:
    stream = io.StringIO()
    with contextlib.redirect_stdout(stream), contextlib.redirect_stderr(stream):
        code = cli.main(argv)
    return code, stream.getvalue()


def _check_file(folder: Path, content: str | bytes) -> str:
    """Run one fuzzed file; returns 'refused' or 'valid' after checking the rules."""
    problem = folder / "problem.yaml"
    if isinstance(content, bytes):
        problem.write_bytes(content)
    else:
        problem.write_bytes(content.encode("utf-8", errors="surrogatepass"))
    out = folder / "out"
    with _deadline(PER_CASE):
        code, output = _run(["certify", str(problem), "--out", str(out), "--quiet",
                             "--no-validate", "--timeout", "0"])  # fmt: skip
        assert not (folder / CANARY).exists(), "a payload was executed"
        assert "Traceback" not in output and "internal error" not in output, output
        assert not out.exists(), "bad input or not, the stubbed body writes nothing"
        if code == EXIT_BAD_INPUT:
            _check_message(str(problem), output)
            assert sorted(p.name for p in folder.iterdir()) == ["problem.yaml"], "nothing written"
            return "refused"
        assert code == REACHED, f"exit {code}: {output}"
        code, output = _run(["inspect", str(problem)])
        assert code in (EXIT_OK, EXIT_NEGATIVE), f"a valid file must simply work: {output}"
        assert "Traceback" not in output
        assert not (folder / CANARY).exists(), "a payload was executed"
    return "valid"


def _check_message(file: str, output: str) -> None:
    line = next((ln for ln in output.splitlines() if ln.startswith("romsynth: error: ")), None)
    assert line is not None, output
    message = line.removeprefix("romsynth: error: ")
    assert message.startswith(file), f"the message names the file: {message}"
    rest = message[len(file) :]
    located = re.match(r"^(:\d+)?: ([A-Za-z_][\w]*(\.[A-Za-z_]\w*|\[\d+\])*): ", rest)
    at_line = re.match(r"^:\d+: ", rest)
    whole = any(marker in rest for marker in WHOLE_FILE)
    assert located or at_line or whole, f"the message names no field, line or file: {message}"


@pytest.fixture
def stub_body(monkeypatch):
    """Stop after loading and validation: the certify body only reports that it was reached."""
    monkeypatch.setattr(cli, "_certify_body", lambda args, problem, out, report: REACHED)


def _fuzz(data, strategy) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        content = data.draw(strategy(_payloads(folder)))
        event(_check_file(folder, content))  # the refused / valid mix, in the statistics


# the stub fixture is the same for every example, so sharing it is intended
HEALTH = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
EXAMPLES = int(os.environ.get("FUZZ_EXAMPLES", 120))  # a longer search: FUZZ_EXAMPLES=1500
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=HEALTH)


@FUZZ
@given(data=st.data())
def test_mutated_trees_are_refused_cleanly_or_work(stub_body, data) -> None:
    _fuzz(data, tree_mutation)


@FUZZ
@given(data=st.data())
def test_mutated_text_and_bytes_are_refused_cleanly_or_work(stub_body, data) -> None:
    _fuzz(data, text_mutation)


@settings(max_examples=EXAMPLES // 2, deadline=None, suppress_health_check=HEALTH)
@given(data=st.data())
def test_random_structures_are_refused_cleanly(stub_body, data) -> None:
    _fuzz(data, random_file)


def test_the_unmutated_file_reaches_the_certify_body(stub_body, tmp_path) -> None:
    assert _check_file(tmp_path, BASE) == "valid"


@pytest.mark.parametrize(
    "content",
    [
        pytest.param(BASE.replace("  alpha: 1\n", "  alpha: no\n"), id="yaml11-no"),
        pytest.param(BASE.replace("  K: 4 ", "  K: 04 "), id="octal"),
        pytest.param(
            BASE.replace("  K: 4 ", f"  K: __import__('os').system('touch {CANARY}') "),
            id="payload",
        ),  # fmt: skip
        pytest.param(BASE[: len(BASE) // 2], id="truncated"),
        pytest.param(b"\xff" + BASE.encode(), id="not-utf8"),
        pytest.param(BASE.replace("fom:\n", "fom:\n  states: [a]\n", 1), id="duplicate-key"),
    ],
)
def test_known_mutations_are_refused(stub_body, tmp_path, content) -> None:
    assert _check_file(tmp_path, content) == "refused"


# ---------------------------------------------------- valid rewritings: the whole certify
def _rewritten_flow() -> str:
    """Re-dumped in flow style with the sections in reverse order (comments dropped)."""
    tree = _copy(BASE_TREE)
    return yaml.safe_dump(dict(reversed(list(tree.items()))), default_flow_style=True)


def _equivalent_numbers() -> str:
    text = BASE.replace("  K: 4 ", "  K: '4.0' ").replace("  ro: 0.5 ", '  ro: "5e-1" ')
    text = text.replace("  kg: 0.5 ", "  kg: 1/2 ").replace("  yg: 0.3", "  yg: 3E-1")
    return text.replace("  alpha: 1\n", "  alpha: +1.000  # YAML 1.1 would still read 1\n")


@pytest.fixture(scope="module")
def reference_constants():
    from romsynth.pipeline.certify import certify
    from romsynth.spec import load_problem

    cert = certify(load_problem(PROBLEMS / "double_integrator.yaml"))
    return {q.name: q.exact for q in cert.constants}


@pytest.mark.parametrize("rewrite", [_rewritten_flow, _equivalent_numbers],
                         ids=["flow-reordered", "equivalent-numbers"])  # fmt: skip
def test_valid_rewritings_certify_like_the_original(
    rewrite, tmp_path, monkeypatch, reference_constants
) -> None:
    # the real certify body, with the code emission and the report stubbed out
    monkeypatch.setattr(cli, "_emit_into", lambda folder, problem, cert: (cert, True))
    monkeypatch.setattr(romsynth.report, "write_report", lambda *a, **k: None)
    problem = tmp_path / "problem.yaml"
    problem.write_text(rewrite())
    out = tmp_path / "out"
    code, output = _run(["certify", str(problem), "--out", str(out), "--quiet",
                         "--no-validate", "--timeout", "0"])  # fmt: skip
    assert code == EXIT_OK, output
    data = json.loads((out / "certificate.json").read_text())
    assert data["status"] == "certified"
    assert {q["name"]: q["exact"] for q in data["constants"]} == reference_constants
