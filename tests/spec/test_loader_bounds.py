"""The loader's work is bounded: reading, building, and the domain of every expression.

Hostile cases run ``romsynth inspect``, ``certify`` and ``verify CERT PROBLEM`` in a separate
process under a 2 GB address-space limit and a timeout, and must exit 2 within a CPU budget with a
message naming the file and the field, writing nothing and printing no traceback:

- problem "files" that are not regular files (a FIFO nobody writes, ``/dev/zero``, a
  directory) and a 50 MB file: refused without blocking and without being read whole;
- expressions that grow while they are built: definitions doubling at each step (degree
  and tree size), nested symbolic inverses, nested powers, huge numbers formed by
  arithmetic on literals;
- values that are complex or undefined on the workspace: sqrt of a negative quantity, log
  of a non-positive one, an identically zero denominator, a denominator vanishing in Y.

For ``verify`` the certificate (the double integrator's, certified once per module) is
copied with the hostile file's SHA-256, so that verify reaches the problem's content.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import pytest

from romsynth.core.errors import ProblemError
from romsynth.spec import load_problem, load_problem_text
from romsynth.spec.expressions import MAX_DEGREE, MAX_SIZE

from helpers import PROBLEMS, ROOT
from helpers.problems import MINIMAL, MINIMAL_H_LINE, minimal_with_h

SHIPPED_ALL = sorted(PROBLEMS.glob("**/*.yaml"))
MEMORY = 2 * 1024**3
TIMEOUT = 60  # only a hang reaches it
# The work is bounded: the child's CPU seconds (its own and its worker's), a resource
# budget like MEMORY, not a wall-clock time (another process's load barely changes it).
# Refusing takes ~2-4 s of imports and parsing; a construction that grows takes minutes.
CPU_BUDGET = 20.0
COMMANDS = ("inspect", "certify", "verify")


def _limit_memory() -> None:  # preexec_fn: the child's address space is capped
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def _cpu_of_children() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _romsynth(*args: str, cwd: Path) -> tuple[int, str, float]:
    """(exit code, output, CPU seconds of the command and the worker it waited for)."""
    start = _cpu_of_children()
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from romsynth.cli import main; sys.exit(main())",
            *args,
        ],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
        preexec_fn=_limit_memory,
    )
    return done.returncode, done.stdout + done.stderr, _cpu_of_children() - start


@pytest.fixture(scope="module")
def certificate(tmp_path_factory) -> Path:
    """The double integrator certified once (no validation): DIR/certificate.json."""
    out = tmp_path_factory.mktemp("cert") / "di"
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys; from romsynth.cli import main; sys.exit(main())",
            "certify",
            str(PROBLEMS / "double_integrator.yaml"),
            "--no-validate",
            "--quiet",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return out / "certificate.json"


def _command(command: str, problem: Path, tmp: Path, certificate: Path) -> list[str]:
    if command == "inspect":
        return ["inspect", str(problem)]
    if command == "certify":
        return ["certify", str(problem), "--no-validate", "--quiet", "--out", str(tmp / "out")]
    # verify: a copy of the certificate that claims this problem file's bytes
    claimed = tmp / "cert" / "certificate.json"
    claimed.parent.mkdir(exist_ok=True)
    data = json.loads(certificate.read_text())
    if problem.is_file() and problem.stat().st_size < 10**7:
        data["problem_sha256"] = hashlib.sha256(problem.read_bytes()).hexdigest()
    claimed.write_text(json.dumps(data))
    return ["verify", str(claimed), str(problem)]


def _check_refused(code: int, output: str, cpu: float, problem: Path, phrase: str) -> None:
    assert code == 2, output
    assert "Traceback" not in output, output
    assert str(problem) in output, output
    assert phrase in output, output
    assert cpu < CPU_BUDGET, f"refusing took {cpu:.1f} CPU seconds (budget {CPU_BUDGET:g})"


# ---------------------------------------------------------------------------- reading
def _fifo(tmp: Path) -> Path:
    path = tmp / "problem.yaml"
    os.mkfifo(path)  # nobody ever writes: an open or read that blocks would hang
    return path


def _big(tmp: Path) -> Path:
    path = tmp / "big.yaml"
    with path.open("wb") as f:
        f.write(MINIMAL.encode())
        block = b"# " + b"x" * ((1 << 20) - 3) + b"\n"
        for _ in range(50):
            f.write(block)
    return path


READERS = {
    "fifo": (_fifo, "FIFO"),
    "dev-zero": (lambda _tmp: Path("/dev/zero"), "character device"),
    "directory": (lambda tmp: tmp, "directory"),
    "50MB": (_big, "larger than 1000000 bytes"),
}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("kind", sorted(READERS))
def test_not_a_regular_file_or_too_large(kind, command, tmp_path, certificate) -> None:
    make, phrase = READERS[kind]
    problem = make(tmp_path)
    code, output, cpu = _romsynth(
        *_command(command, problem, tmp_path, certificate), cwd=tmp_path
    )
    _check_refused(code, output, cpu, problem, phrase)
    assert not (tmp_path / "out").exists()


def test_reader_refuses_without_reading(tmp_path) -> None:
    big = _big(tmp_path)
    with pytest.raises(ProblemError, match="larger than"):
        load_problem(big)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(ProblemError, match="FIFO"):
        load_problem(fifo)
    with pytest.raises(ProblemError, match="cannot read"):
        load_problem(tmp_path / "missing.yaml")


# --------------------------------------------------------------------------- building
def _definitions(lines: list[str], h: str) -> str:
    block = "definitions:\n" + "".join(f"  {line}\n" for line in lines)
    text = MINIMAL.replace("parameters:\n  K: 4\n", "parameters:\n  K: 4\n" + block)
    return text.replace(MINIMAL_H_LINE, f"      h: {h}")


GROWTH = {
    # each definition squares the previous one: degree 2**k
    "doubling-degree": (
        _definitions(
            ["d1: y1 + y1"] + [f"d{i}: d{i - 1}*d{i - 1}" for i in range(2, 40)], "d39 - 1"
        ),
        "definitions.d8",
        f"limit of {MAX_DEGREE}",
    ),
    # each definition uses the previous one twice: 2**k nodes as a tree
    "doubling-size": (
        _definitions(
            ["d1: y1 + y2"] + [f"d{i}: d{i - 1} + sin(d{i - 1})" for i in range(2, 60)], "d59"
        ),
        "definitions.d14",
        f"limit of {MAX_SIZE}",
    ),
    "nested-inverse": (
        _definitions(["M: [[y1, 1], [1, y2]]", "N: inv(inv(inv(M)))"], "entry(N, 0, 0) + y1**2"),
        "definitions.N",
        "symbolic inverse",
    ),
    "nested-inverse-definitions": (
        _definitions(
            ["M: [[y1, 1], [1, y2]]", "A: inv(M)", "B: inv(A)", "C: inv(B)"],
            "entry(C, 0, 0) + y1**2",
        ),
        "definitions.B",
        "symbolic inverse",
    ),
    "nested-powers": (
        minimal_with_h("((y1**64)**64)**64 - 1"),
        "safety.constraints[0].h",
        f"limit of {MAX_DEGREE}",
    ),
    "huge-product": (
        minimal_with_h("y1 + 1e300 * 1e300"),
        "safety.constraints[0].h",
        "more than 400 digits",
    ),
    "past-int-str-limit": (
        minimal_with_h("y1 + " + " * ".join(["1e300"] * 20)),
        "safety.constraints[0].h",
        "more than 400 digits",
    ),
    "huge-by-definitions": (
        _definitions(["a0: 1e300"] + [f"a{i}: a{i - 1}*1e300" for i in range(1, 30)], "y1 + a29"),
        "definitions.a1",
        "more than 400 digits",
    ),
}

DOMAIN = {
    "sqrt-negative": (
        minimal_with_h("sqrt(y1 - 1) - 0.5"),
        "safety.constraints[0].h",
        "the argument of sqrt",
    ),
    "log-nonpositive": (
        minimal_with_h("log(y1 + 1) + y2**2"),
        "safety.constraints[0].h",
        "the argument of log",
    ),
    "zero-denominator": (
        minimal_with_h("y1**2 + 1/(sin(y2)**2 + cos(y2)**2 - 1)"),
        "safety.constraints[0].h",
        "identically zero",
    ),
    "denominator-zero-in-Y": (
        MINIMAL.replace("desired: [0.5*(4 - y1), -0.5*y2]", "desired: [1/(y1 - 0.3), -0.5*y2]"),
        "safety.desired[0]",
        "a division by zero",
    ),
}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("case", sorted(GROWTH) + sorted(DOMAIN))
def test_hostile_content_is_refused_quickly(case, command, tmp_path, certificate) -> None:
    text, field, phrase = GROWTH.get(case) or DOMAIN[case]
    problem = tmp_path / "problem.yaml"
    problem.write_text(text)
    code, output, cpu = _romsynth(
        *_command(command, problem, tmp_path, certificate), cwd=tmp_path
    )
    _check_refused(code, output, cpu, problem, phrase)
    assert field in output, output
    assert not (tmp_path / "out").exists()


LIBRARY_ONLY = {
    # negative only near (0, 0), between the fixed samples: the bounder's minimiser
    "sqrt-negative-in-a-small-disc": (
        minimal_with_h("sqrt(y1**2 + y2**2 - 0.01) - 0.5"),
        "safety.constraints[0].h",
        "is negative at (y1, y2) = (0, 0)",
    ),
    # a pole at (7/10, 3/10): no sign change; the rounded minimiser is exactly a zero
    "pole-inside-Y": (
        minimal_with_h("y1 + 1/((y1 - 0.7)**2 + (y2 - 0.3)**2)"),
        "safety.constraints[0].h",
        "exactly zero at (y1, y2) = (7/10, 3/10)",
    ),
    "sqrt-negative-everywhere": (
        minimal_with_h("y1 + sqrt(-y1**2 - 1)"),
        "safety.constraints[0].h",
        "negative for every real value",
    ),
    "zero-denominator-fom": (
        MINIMAL.replace(
            "dynamics: [vx, vy, ax, ay]", "dynamics: [vx, vy, ax/(1 - cos(px)**2 - sin(px)**2), ay]"
        ),
        "fom.dynamics[2]",
        "identically zero",
    ),
    "eight-symbolic-inverses-at-most": (
        _definitions(
            ["M: [[y1, 1], [1, y2 + 3]]"] + [f"N{i}: inv(M)" for i in range(9)],
            "y1 + entry(N0, 0, 0)",
        ),
        "definitions.N8",
        "more than 8 inverses",
    ),
}


@pytest.mark.parametrize("case", sorted(GROWTH) + sorted(DOMAIN) + sorted(LIBRARY_ONLY))
def test_library_refuses_the_same(case) -> None:
    text, field, phrase = GROWTH.get(case) or DOMAIN.get(case) or LIBRARY_ONLY[case]
    with pytest.raises(ProblemError) as caught:
        load_problem_text(text, "p.yaml")
    assert caught.value.path == field and phrase in caught.value.message


@pytest.mark.parametrize(
    "h",
    [
        "sqrt(y1 + 2) - 0.5",  # y1 >= -1 on Y
        "sqrt((y1 - 2)**2 + y2**2) - 0.5",
        "log(y1 + 1.5) + y2**2",
        "y1**2 + 1/(y2**2 + 1e-30)",
        "y1**2 + y2**2 + 1/(y1 + 3)",
        "(y1 + 1)**64 - 1",  # the degree limit itself is allowed
    ],
)
def test_valid_expressions_still_load(h) -> None:
    load_problem_text(minimal_with_h(h), "p.yaml")


# ----------------------------------------------------------------------------- shipped
@pytest.mark.parametrize("path", SHIPPED_ALL, ids=lambda p: p.stem)
def test_shipped_problem_loads(path) -> None:
    load_problem(path)


def test_shipped_problems_inspect_as_before() -> None:
    """romsynth inspect exits 0 (as before) on the shipped problems that have a symbolic
    inverse (manipulator_2link) and radicands and denominators on the ROM side
    (hopper_linear); tests/pipeline/test_problems.py inspects every shipped problem in process."""
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", "import sys; from romsynth.cli import main; sys.exit(main())"]
            + ["inspect", str(PROBLEMS / name)],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in ("manipulator_2link.yaml", "hopper_linear.yaml")
    ]
    for proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err
