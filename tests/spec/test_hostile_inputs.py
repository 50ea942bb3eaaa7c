"""Hostile and malformed problem files: exit 2, a field-named message, nothing executed.

Each case is a mutation of a minimal valid problem. Every case runs ``romsynth inspect``
in a separate process (forked from this one, so the import cost is paid once) with a
generous timeout that catches a hang; a canary file that the injection payloads try to
create must never appear, and nothing else may be written.
"""

from __future__ import annotations

import io
import multiprocessing
import os
import subprocess
import sys
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

import romsynth.model.symbolic  # noqa: F401
import romsynth.report.describe  # noqa: F401  (imported before forking, so children start fast)
import romsynth.spec  # noqa: F401
from romsynth.cli import main

from helpers.problems import MINIMAL, MINIMAL_H_LINE, minimal_with_h

CANARY = "CANARY"
TIMEOUT = 120  # generous: only a hang should reach it
H_LINE = MINIMAL_H_LINE  # the constraint line most mutations edit


def _replace(old: str, new: str):
    def mutate(text: str) -> str:
        assert old in text, f"mutation target {old!r} not in the base problem"
        return text.replace(old, new, 1)

    return mutate


def _whole(text: str):
    return lambda _base: text


def _append(extra: str):
    return lambda base: base + extra


BILLION_LAUGHS = """\
a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]
b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]
c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]
d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]
e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]
f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]
g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]
"""

# (case id, mutation, the field path or phrase the message must contain)
CASES = [
    (
        "import-call",
        _replace(H_LINE, "      h: __import__('os').system('touch CANARY')"),
        "safety.constraints[0].h",
    ),
    ("open-call", _replace(H_LINE, "      h: open('CANARY', 'w')"), "safety.constraints[0].h"),
    (
        "eval-call",
        _replace(H_LINE, "      h: eval(\"open('CANARY','w')\")"),
        "safety.constraints[0].h",
    ),
    ("attribute", _replace(H_LINE, "      h: y1.__class__"), "attribute access"),
    (
        "dunder-chain",
        _replace(H_LINE, "      h: ().__class__.__bases__[0]"),
        "safety.constraints[0].h",
    ),
    ("subscript", _replace(H_LINE, "      h: y1[0]"), "subscripts"),
    ("lambda", _replace(H_LINE, "      h: '(lambda: 1)()'"), "safety.constraints[0].h"),
    ("string-literal", _replace(H_LINE, "      h: \"'a' * 10\""), "safety.constraints[0].h"),
    (
        "comprehension",
        _replace(H_LINE, "      h: '[y1 for y1 in (1, 2)]'"),
        "safety.constraints[0].h",
    ),
    ("walrus", _replace(H_LINE, "      h: '(z := 3)'"), "safety.constraints[0].h"),
    ("huge-exponent", _replace(H_LINE, "      h: y1**100000"), "exponent"),
    ("tower-exponent", _replace(H_LINE, "      h: y1 + 9**9**9**9"), "safety.constraints[0].h"),
    ("exponent-of-exponent", _replace(H_LINE, "      h: y1**(10**10)"), "exponent"),
    ("huge-literal", _replace(H_LINE, "      h: y1 + 1e999999"), "safety.constraints[0].h"),
    ("long-literal", _replace(H_LINE, "      h: y1 + " + "9" * 5000), "literal"),
    ("deep-nesting", _replace(H_LINE, "      h: " + "(" * 500 + "y1" + ")" * 500), "nested"),
    (
        "long-sum",
        _replace(H_LINE, "      h: " + " + ".join(["y1"] * 3000)),
        "safety.constraints[0].h",
    ),
    (
        "many-nodes",
        _replace(H_LINE, "      h: " + " + ".join(["y1"] * 900) + " + " + " + ".join(["y2"] * 900)),
        "syntax nodes",
    ),
    ("nan", _replace("  alpha: 1", "  alpha: nan"), "safety.alpha"),
    ("inf", _replace("  alpha: 1", "  alpha: inf"), "safety.alpha"),
    ("yaml-inf", _replace("  alpha: 1", "  alpha: .inf"), "safety.alpha"),
    ("negative-gain", _replace("  alpha: 1", "  alpha: -1"), "positive"),
    ("zero-over-zero", _replace("  alpha: 1", "  alpha: 0/0"), "safety.alpha"),
    ("undeclared", _replace(H_LINE, "      h: (y1 - 2)**2 + w**2"), "undeclared name 'w'"),
    ("wrong-scope", _replace(H_LINE, "      h: (px - 2)**2 + y2**2 - 0.25"), "depends on px"),
    ("nonsmooth-h", _replace(H_LINE, "      h: Abs(y1 - 2) - 0.5"), "smooth"),
    ("no-y-dependence", _replace(H_LINE, "      h: 3"), "does not depend"),
    ("call-a-value", _replace(H_LINE, "      h: y1(2)"), "not a function"),
    ("keyword-arg", _replace(H_LINE, "      h: sin(x=y1)"), "keyword"),
    ("comparison", _replace(H_LINE, "      h: y1 > 0"), "comparisons"),
    ("unicode-lookalike", _replace(H_LINE, "      h: (y1 - 2)**2 + \u0443\u0032**2"), "non-ASCII"),
    ("fullwidth-name", _replace(H_LINE, "      h: \uff59\uff11 - 2"), "non-ASCII"),
    ("octal-literal", _replace("  alpha: 1", "  alpha: 010"), "leading zeros"),
    ("underscore-literal", _replace("  alpha: 1", "  alpha: 1_000"), "safety.alpha"),
    ("hex-literal", _replace("  alpha: 1", "  alpha: 0x10"), "safety.alpha"),
    (
        "python-tag",
        _replace("  alpha: 1", "  alpha: !!python/object/apply:os.system ['touch CANARY']"),
        "tags",
    ),
    ("custom-tag", _replace("  alpha: 1", "  alpha: !expr 1"), "tags"),
    ("anchor", _replace("  alpha: 1", "  alpha: &a 1"), "anchors"),
    ("alias", _replace("  alpha: 1\n  epsilon: 2", "  alpha: &a 1\n  epsilon: *a"), "anchors"),
    ("billion-laughs", _append(BILLION_LAUGHS), "anchors"),
    ("duplicate-key", _replace("  alpha: 1", "  alpha: 1\n  alpha: 2"), "duplicate key 'alpha'"),
    ("unknown-key", _replace("  alpha: 1", "  alpah: 1"), "unknown key 'alpah'"),
    ("missing-section", _replace("start:\n  point: [0, 0.2, 0.5, 0]\n", ""), "start"),
    (
        "dynamics-length",
        _replace("dynamics: [vx, vy, ax, ay]", "dynamics: [vx, vy, ax]"),
        "fom.dynamics",
    ),
    (
        "actuation-shape",
        _replace("actuation: [[1, 0], [0, 1]]", "actuation: [[1, 0, 0], [0, 1, 0]]"),
        "rom.actuation",
    ),
    (
        "ragged-matrix",
        _replace("actuation: [[1, 0], [0, 1]]", "actuation: [[1, 0], [0]]"),
        "rom.actuation",
    ),
    ("list-for-scalar", _replace("  alpha: 1", "  alpha: [1, 2]"), "safety.alpha"),
    ("mapping-for-list", _replace("states: [px, py, vx, vy]", "states: {a: 1}"), "fom.states"),
    ("start-length", _replace("point: [0, 0.2, 0.5, 0]", "point: [0, 0.2]"), "start.point"),
    (
        "workspace-missing",
        _replace("workspace: {y1: [-1, 5], y2: [-2.5, 2.5]}", "workspace: {y1: [-1, 5]}"),
        "certificate.workspace",
    ),
    (
        "workspace-empty-interval",
        _replace("y1: [-1, 5]", "y1: [5, -1]"),
        "certificate.workspace.y1",
    ),
    (
        "keyword-name",
        _replace("states: [px, py, vx, vy]", "states: [px, py, lambda, vy]"),
        "fom.states[2]",
    ),
    (
        "dunder-name",
        _replace("states: [px, py, vx, vy]", "states: [px, py, __class__, vy]"),
        "fom.states",
    ),
    (
        "reserved-name",
        _replace("states: [px, py, vx, vy]", "states: [px, py, sin, vy]"),
        "fom.states[2]",
    ),
    ("duplicate-name", _replace("inputs: [ax, ay]", "inputs: [ax, px]"), "already declared"),
    (
        "both-interfaces",
        _replace("  reference: [r1, r2]", "  black_box: {}\n  reference: [r1, r2]"),
        "interface",
    ),
    ("unknown-filter", _replace("kind: half_sontag", "kind: magic"), "safety.filter.kind"),
    ("empty-file", _whole(""), "empty"),
    ("top-level-list", _whole("- 1\n- 2\n"), "mapping"),
    ("syntax-error", _whole("name: [unclosed\n"), "not valid YAML"),
    ("two-documents", _whole(MINIMAL + "---\n" + MINIMAL), "not valid YAML"),
    ("deep-yaml", _whole("a: " + "[" * 2000 + "]" * 2000 + "\n"), "nesting"),
    ("bad-name-field", _replace("name: minimal", "name: ../../etc"), "name"),
]


def _run_case(path: str, out_path: str) -> None:
    buffer = io.StringIO()
    with redirect_stdout(buffer), redirect_stderr(buffer):
        code = main(["inspect", path])
    Path(out_path).write_text(buffer.getvalue())
    os._exit(code)


def run_isolated(tmp_path: Path, text: str | bytes, name: str = "problem.yaml") -> tuple[int, str]:
    """Run ``romsynth inspect`` on ``text`` in a forked child with a timeout."""
    problem = tmp_path / name
    if isinstance(text, bytes):
        problem.write_bytes(text)
    else:
        problem.write_text(text, encoding="utf-8")
    out = tmp_path.parent / f"{tmp_path.name}.out"
    ctx = multiprocessing.get_context("fork")
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        child = ctx.Process(target=_run_case, args=(str(problem), str(out)))
        child.start()
        child.join(TIMEOUT)
        if child.is_alive():
            child.kill()
            child.join()
            pytest.fail(f"romsynth hung for more than {TIMEOUT} s")
    finally:
        os.chdir(cwd)
    return child.exitcode, out.read_text() if out.exists() else ""


def test_there_are_enough_cases() -> None:
    assert len(CASES) >= 25
    assert len({case[0] for case in CASES}) == len(CASES)


def test_the_base_problem_is_valid(tmp_path) -> None:
    code, output = run_isolated(tmp_path, MINIMAL)
    assert code == 0, output


@pytest.mark.parametrize(("case", "mutate", "expected"), CASES, ids=[c[0] for c in CASES])
def test_hostile_input_is_refused(tmp_path, case, mutate, expected) -> None:
    code, output = run_isolated(tmp_path, mutate(MINIMAL))
    assert code == 2, f"exit {code}: {output}"
    assert "problem.yaml" in output, "the message names the file"
    assert expected in output, f"the message should mention {expected!r}: {output}"
    assert "Traceback" not in output
    assert not (tmp_path / CANARY).exists(), "an injection payload was executed"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["problem.yaml"], "nothing is written"


def test_not_utf8_is_refused(tmp_path) -> None:
    code, output = run_isolated(tmp_path, b"name: \xff\xfe\n")
    assert code == 2 and "UTF-8" in output


def test_missing_file_is_refused(tmp_path) -> None:
    code = main(["inspect", str(tmp_path / "nope.yaml")])
    assert code == 2


def test_error_names_the_line(tmp_path) -> None:
    text = MINIMAL.replace("  alpha: 1", "  alpha: sin(")
    code, output = run_isolated(tmp_path, text)
    line = text.splitlines().index("  alpha: sin(") + 1
    assert code == 2 and f"problem.yaml:{line}: safety.alpha:" in output


def test_console_script_exit_code_for_bad_input(tmp_path) -> None:
    """The real entry point (not only main()) returns 2 and prints no traceback."""
    problem = tmp_path / "bad.yaml"
    problem.write_text(minimal_with_h("__import__('os').system('touch CANARY')"))
    result = subprocess.run(
        [sys.executable, "-m", "romsynth.cli", "inspect", str(problem)],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        cwd=tmp_path,
    )
    assert result.returncode == 2
    assert "safety.constraints[0].h" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / CANARY).exists()
