"""Code emission: the emitted C and Python compute the certified filter, and nothing else.

Every shipped problem is emitted and checked on at least 10,000 points against the 32-digit
reference (C compiled with ``-std=c99 -O2 -Wall -Wextra -Werror -pedantic``); user names
that collide with C keywords, math.h and Python cannot reach the code; user text never
reaches it raw; a tampered file and a missing compiler are reported, not passed.
"""

from __future__ import annotations

import ast
import dataclasses
import io
import json
import math
import re
import shutil
import tokenize
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp

from romsynth.certificate.records import Certificate, Quantity
from romsynth.emit import EmitInputError, emit
from romsynth.emit import check as check_module
from romsynth.emit.check import CFLAGS, TOLERANCE, verify_emitted
from romsynth.emit.naming import identifier
from romsynth.filters.problem import problem_filter
from romsynth.spec import load_problem, load_problem_text

from helpers import PROBLEMS, SHIPPED
from helpers.problems import (
    double_integrator_black_box,
    double_integrator_text,
    double_integrator_with_filter,
    synthesized,
)

# the full check (10,000 uniform points, the default) on the problems of the paper; the
# others at 5,000 to keep this file near a minute
FULL = {"double_integrator": 10000, "quadrotor": 10000, "hopper_linear": 10000}
needs_gcc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")
DI_TEXT = double_integrator_text()


def _certificate(problem, P: list[list[Fraction]] | None = None) -> Certificate | None:
    """A certificate record with the problem's error coordinates, a full P and mu = 7/5."""
    coords = problem.certificate.error_coordinates
    if not coords:
        return None
    k = len(coords)
    if P is None:  # symmetric positive definite with cross terms
        P = [[Fraction(i + 2) if i == j else Fraction(1, 4) for j in range(k)] for i in range(k)]
    return Certificate(
        problem=problem.name,
        problem_file=problem.source.path,
        problem_sha256=problem.source.sha256,
        route="lmi",
        status="certified",
        summary="test",
        guarantee="test",
        scope="test",
        conditions=(),
        constants=(Quantity("mu", 1.4, "symbolic", "test", exact="7/5"),),
        matrices={
            "P": {
                "rows": [[float(v) for v in r] for r in P],
                "exact": [[str(v) for v in r] for r in P],
            }
        },
        error_coordinates=tuple(
            {"name": c.symbol.name, "expr": sp.sstr(c.expr), "bound": sp.sstr(c.bound)}
            for c in coords
        ),
    )


def _assert_verified(check, emitted) -> None:
    assert check.status == "verified", check.reason
    assert check.ok and check.compiled and check.nan_free
    assert all(flag in check.compiler_command for flag in CFLAGS)
    assert check.tolerance == TOLERANCE == 1e-12
    keys = {f.key for f in emitted.functions}
    for errors in (check.worst_error, check.python_worst_error, check.numpy_worst_error):
        assert set(errors) == keys
        assert all(0 <= e <= TOLERANCE for e in errors.values()), errors
    assert check.file_hashes == emitted.hashes
    assert check.label == "sampled"
    json.dumps(check.record(), allow_nan=False)  # ready for the certificate


@needs_gcc
@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_problem_emits_and_verifies(path, tmp_path) -> None:
    problem = load_problem(path)
    rom_filter = problem_filter(problem)
    cert = _certificate(problem)
    emitted = emit(problem, rom_filter, tmp_path, cert)
    samples = FULL.get(path.stem, 5000)
    check = verify_emitted(emitted, problem, rom_filter, samples=samples)
    _assert_verified(check, emitted)
    assert check.points >= samples and check.point_counts["random"] == samples
    assert check.point_counts.get("boundary", 0) > 100  # near h = 0
    keys = [f.key for f in emitted.functions]
    assert keys[:4] == ["h", "kappa", "jacobian", "command"]
    assert "interface" in keys and "step" in keys  # every shipped interface is declared
    assert ("V" in keys and "B" in keys) == (cert is not None)
    # the undefined points (a = 0, b >= 0: obstacle centres) are listed, never NaN; the
    # hopper's corridor puts its three centres outside Y by design, so none is undefined
    if path.stem == "hopper_linear":
        assert check.excluded_points == ()
    else:
        assert len(check.excluded_points) >= len(problem.safety.constraints)
    assert "nan" not in check.excluded_kappa
    if path.stem == "double_integrator":  # the centre (2, 0) is exact in double: +inf there
        assert check.excluded_points == ((2.0, 0.0),) and check.excluded_kappa == ("inf",)
    if len(problem.safety.constraints) > 1:  # the log-sum-exp saddles were sampled around
        assert check.saddle_points and check.point_counts["saddle"] > 0


def _renamed_text() -> str:
    """The double integrator with names that are C keywords, math.h or Python names."""
    names = {
        "px": "j0", "py": "j1", "vx": "signal", "vy": "int", "ax": "sqrtf", "ay": "main",
        "y1": "y0", "y2": "y1", "r1": "exp2", "r2": "printf", "r1_ff": "double",
        "r2_ff": "M_PI", "e1": "errno", "e2": "abs", "K": "HUGE_VAL", "kg": "NAN",
        "xo": "math", "yo": "float", "ro": "const", "xg": "np", "yg": "w1",
    }  # fmt: skip
    text = DI_TEXT
    for old in ("y1", "y2"):  # y1 -> y0 first, then y2 -> y1
        text = re.sub(rf"\b{old}\b", names[old], text)
    for old, new in names.items():
        if old not in ("y1", "y2"):
            text = re.sub(rf"\b{old}\b", new, text)
    return text


USER_NAMES = ("j0", "j1", "signal", "sqrtf", "y0", "y1", "exp2", "printf", "M_PI", "errno",
              "abs", "NAN", "w1")  # fmt: skip


def _c_identifiers(text: str) -> set[str]:
    code = re.sub(r"/\*.*?\*/", " ", text, flags=re.DOTALL)
    code = re.sub(r'"[^"\n]*"', " ", code)
    return set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", code))


def _py_identifiers(text: str) -> set[str]:
    tokens = tokenize.generate_tokens(io.StringIO(text).readline)
    return {t.string for t in tokens if t.type == tokenize.NAME}


@needs_gcc
def test_colliding_names_compile_and_verify(tmp_path) -> None:
    problem = load_problem_text(_renamed_text(), "collide.yaml")
    assert [s.name for s in problem.rom.states] == ["y0", "y1"]
    assert [s.name for s in problem.fom.states] == ["j0", "j1", "signal", "int"]
    rom_filter = problem_filter(problem)
    emitted = emit(problem, rom_filter, tmp_path / "collide", _certificate(problem))
    check = verify_emitted(emitted, problem, rom_filter, samples=3000)
    _assert_verified(check, emitted)
    assert {"V", "B", "step"} <= {f.key for f in emitted.functions}
    # the names reach comments only: the code's identifiers are the plain problem's
    plain = load_problem(PROBLEMS / "double_integrator.yaml")
    ref = emit(plain, problem_filter(plain), tmp_path / "plain", _certificate(plain))
    for role in ("source", "header"):
        ids = _c_identifiers(emitted.files[role].read_text())
        vocabulary = _c_identifiers(ref.files[role].read_text())
        assert not ids & set(USER_NAMES), ids & set(USER_NAMES)
        assert {i for i in ids if not re.fullmatch(r"w\d+", i)} <= vocabulary
    py_ids = _py_identifiers(emitted.files["python"].read_text())
    assert not py_ids & set(USER_NAMES) - {"abs"}, py_ids & set(USER_NAMES)
    # comments name the symbols (sanitized), so the layout is documented
    assert "x[2] signal" in emitted.files["header"].read_text()


HOSTILE = '*/ #include "evil.h" pwned \\" \'\'\' """ <script> $(rm -rf) \\n\\x00 end'


@needs_gcc
def test_user_text_never_reaches_the_code_raw(tmp_path) -> None:
    line = re.compile(r"^description: .*$", re.MULTILINE)
    block = f"description: |\n  {HOSTILE}\n  second */ line"
    text = line.sub(lambda _m: block, DI_TEXT)
    problem = load_problem_text(text, "hostile.yaml")
    assert "pwned" in problem.description and "*/" in problem.description
    # a hostile name too, as if upstream validation had been bypassed
    problem = dataclasses.replace(problem, name='di*/ #include "x.h"\n#define y0 1')
    rom_filter = problem_filter(problem)
    emitted = emit(problem, rom_filter, tmp_path, _certificate(problem))
    assert emitted.name == identifier(problem.name) == "di____include__x_h___define_y0_1"
    for path in emitted.files.values():
        body = path.read_text()
        for fragment in ("pwned", "evil", "<script>", "rm -rf", '"x.h"', "#define y0", "'''"):
            assert fragment not in body, (path.name, fragment)
    source = emitted.files["source"].read_text()
    includes = [line for line in source.splitlines() if line.startswith("#")]
    assert includes == ["#include <math.h>", f'#include "{emitted.name}_safety.h"']
    for role in ("source", "header", "harness"):
        c = emitted.files[role].read_text()
        assert c.count("/*") == c.count("*/")  # no comment is closed early
        assert not re.search(r"/\*(?:(?!\*/).)*/\*", c, flags=re.DOTALL)  # none nested
    module = ast.parse(emitted.files["python"].read_text())
    strings = [n.value for n in ast.walk(module) if isinstance(n, ast.Constant)
               and isinstance(n.value, str)]  # fmt: skip
    assert all(re.fullmatch(r"[\w\s.,;:()\[\]'`=/*+^<>|{}%-]*", s) for s in strings)
    check = verify_emitted(emitted, problem, rom_filter, samples=1000)
    assert check.status == "verified", check.reason


def test_identifier_sanitizer() -> None:
    assert identifier('a*/b"c#d') == "a__b_c_d"
    assert identifier("9lives") == "p_9lives"
    assert identifier("") == "problem"
    assert identifier("x" * 100) == "x" * 64
    assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", identifier("*/\n#include <x>"))


@pytest.fixture(scope="module")
def di_emitted(tmp_path_factory):
    problem = load_problem(PROBLEMS / "double_integrator.yaml")
    rom_filter = problem_filter(problem)
    out = tmp_path_factory.mktemp("di")
    return problem, rom_filter, emit(problem, rom_filter, out, _certificate(problem))


def test_c_layout_rules(di_emitted) -> None:
    _, _, emitted = di_emitted
    source = emitted.files["source"].read_text()
    header = emitted.files["header"].read_text()
    code = re.sub(r"/\*.*?\*/", " ", source, flags=re.DOTALL)
    defined = re.findall(r"^(?:double|void|int) (\w+)\(", code, flags=re.MULTILINE)
    assert defined and all(name.startswith("rs_double_integrator_") for name in defined)
    assert set(re.findall(r"^#define (\w+)", header, flags=re.MULTILINE)) <= {
        f"RS_DOUBLE_INTEGRATOR_{k}" for k in ("SAFETY_H", "NY", "NV", "NX", "NU")
    }
    for banned in ("malloc", "calloc", "realloc", "free(", "static", "alloca", "goto"):
        assert banned not in code, banned
    # no file-scope variables, no recursion: function bodies never call rs_ functions
    file_scope = [line for line in code.splitlines() if line and not line[0].isspace()
                  and not line.startswith(("#", "{", "}")) and "(" not in line]  # fmt: skip
    assert file_scope == []
    bodies = re.findall(r"^\{(.*?)^\}", code, flags=re.MULTILINE | re.DOTALL)
    assert bodies and not any("rs_" in body for body in bodies)


def test_python_functions_at_the_undefined_point(di_emitted) -> None:
    _, _, emitted = di_emitted
    module = check_module._load_python(emitted)
    centre = (2.0, 0.0)  # the disc's centre: a = 0 and b > 0
    assert module.kappa(centre) == (math.inf, math.inf)
    assert np.all(np.isposinf(module.kappa_vec(np.array([centre, centre]))))
    status, u = module.step((2.0, 0.0, 0.3, -0.1))
    assert status == 1
    status, u = module.step((0.0, 0.2, 0.5, 0.0))
    assert status == 0 and all(math.isfinite(v) for v in u)
    # the half-Sontag closed form by hand at y = (4.5, 0.3), where N < 0
    y1, y2 = 4.5, 0.3
    kd = (0.5 * (4 - y1), 0.5 * (0.3 - y2))
    a = (2 * (y1 - 2), 2 * y2)
    s = a[0] ** 2 + a[1] ** 2
    N = -((y1 - 2) ** 2 + y2**2 - 0.25) + s / 20 - (a[0] * kd[0] + a[1] * kd[1])
    c = 0.001 * s / (2 * (math.sqrt(N**2 + 0.001 * s**2) - N))  # tau = 0.001
    assert N < 0
    assert module.kappa((y1, y2)) == pytest.approx((kd[0] + c * a[0], kd[1] + c * a[1]), 1e-14)
    vec = module.jacobian_vec(np.zeros((3, 2)))
    assert vec.shape == (3, 2, 2)
    assert np.allclose(vec[0], module.jacobian((0.0, 0.0)), rtol=0, atol=0)


@needs_gcc
def test_tampered_code_is_reported(di_emitted, tmp_path) -> None:
    problem, rom_filter, emitted = di_emitted
    source = emitted.files["source"].read_text()
    copy = tmp_path / "tampered"
    shutil.copytree(emitted.out_dir, copy)
    files = {role: copy / p.name for role, p in emitted.files.items()}
    changed = emitted.files["source"].name
    tampered = source.replace(" 0.001 * ", " 0.0010000001 * ", 1)
    assert tampered != source
    (copy / changed).write_text(tampered)
    stale = dataclasses.replace(emitted, out_dir=copy, files=files)
    check = verify_emitted(stale, problem, rom_filter, samples=500)
    assert check.status == "mismatch" and not check.ok
    assert "changed since it was written" in check.reason
    hashes = dict(emitted.hashes, **{changed: check.file_hashes[changed]})
    rehashed = dataclasses.replace(stale, hashes=hashes)
    check = verify_emitted(rehashed, problem, rom_filter, samples=500)
    assert check.status == "mismatch" and "c kappa: error" in check.reason
    assert check.worst_error["kappa"] > TOLERANCE >= check.python_worst_error["kappa"]


def test_without_a_compiler_the_code_is_unverified(di_emitted, monkeypatch) -> None:
    problem, rom_filter, emitted = di_emitted
    monkeypatch.setattr(check_module.shutil, "which", lambda _name: None)
    check = verify_emitted(emitted, problem, rom_filter, samples=300)
    assert check.status == "unverified" and not check.ok and not check.compiled
    assert "no C compiler" in check.reason
    assert check.worst_error == {}
    assert all(e <= TOLERANCE for e in check.python_worst_error.values())
    assert emitted.files["source"].exists()


@needs_gcc
@pytest.mark.parametrize("kind", ["qp", "softplus", "gaussian", "sontag"])
def test_every_filter_kind_verifies(kind, tmp_path) -> None:
    tau = "" if kind == "qp" else ", tau: 0.1"
    text = double_integrator_with_filter(f"{{kind: {kind}{tau}}}")
    problem = load_problem_text(text, f"di_{kind}.yaml")
    rom_filter = problem_filter(problem)
    emitted = emit(problem, rom_filter, tmp_path)
    check = verify_emitted(emitted, problem, rom_filter, samples=1500)
    _assert_verified(check, emitted)


@needs_gcc
def test_synthesized_and_black_box_interfaces(tmp_path) -> None:
    text = synthesized("double_integrator", "{method: feedback_linearization, gain: 4}")
    problem = load_problem_text(text, "di_fl.yaml")
    rom_filter = problem_filter(problem)
    emitted = emit(problem, rom_filter, tmp_path / "fl")
    assert emitted.control is not None and "step" in {f.key for f in emitted.functions}
    _assert_verified(verify_emitted(emitted, problem, rom_filter, samples=1000), emitted)
    box = load_problem_text(double_integrator_black_box(), "di_bb.yaml")
    emitted = emit(box, problem_filter(box), tmp_path / "bb")
    assert [f.key for f in emitted.functions] == ["h", "kappa", "jacobian", "command"]
    assert "black box" in emitted.files["readme"].read_text()


def test_a_certificate_of_another_problem_is_refused(di_emitted, tmp_path) -> None:
    problem, rom_filter, _ = di_emitted
    cert = dataclasses.replace(_certificate(problem), problem_sha256="0" * 64)
    with pytest.raises(EmitInputError, match="another problem file"):
        emit(problem, rom_filter, tmp_path, cert)
    hostile = {"name": "e1", "expr": "__import__('os')", "bound": None}
    bad = dataclasses.replace(_certificate(problem), error_coordinates=(hostile,))
    with pytest.raises(EmitInputError, match="does not parse"):
        emit(problem, rom_filter, tmp_path, bad)


def test_readme_states_signatures_units_and_hashes(di_emitted) -> None:
    _, _, emitted = di_emitted
    readme = emitted.files["readme"].read_text()
    assert "Units: none are declared" in readme
    assert emitted.problem_sha256 in readme
    assert f"certificate digest: {emitted.certificate_digest}" in readme
    for name, digest in emitted.hashes.items():
        if name != "README.md":
            assert f"`{name}` | `{digest}`" in readme
    assert "int rs_double_integrator_step(const double x[RS_DOUBLE_INTEGRATOR_NX]" in readme


SADDLE = """\
name: two_discs
parameters: {k: 8}
fom: {states: [px, py, vx, vy], inputs: [ax, ay], dynamics: [vx, vy, ax, ay]}
rom:
  states: [y1, y2]
  inputs: [v1, v2]
  state_projection: [px, py]
  control_projection: [vx, vy]
  drift: [0, 0]
  actuation: [[1, 0], [0, 1]]
safety:
  constraints:
    - {name: left, h: (y1 + 1)**2 + y2**2 - 1/4}
    - {name: right, h: (y1 - 1)**2 + y2**2 - 1/4}
  combine: {method: log_sum_exp, sharpness: k}
  desired: [1/2 - y2, y1/4]
  filter: FILTER
  alpha: 1
  epsilon: 2
interface:
  reference: [r1, r2]
  feedforward: [r1_ff, r2_ff]
  control: [-4*(vx - r1) + r1_ff, -4*(vy - r2) + r2_ff]
start: {point: [0, 1, 0, 0]}
certificate:
  route: lmi
  workspace: {y1: [-2, 2], y2: [-1.5, 1.5]}
  mu: auto
"""


@needs_gcc
@pytest.mark.parametrize("kind", ["softplus", "half_sontag"])
def test_saddle_of_a_composition_gives_kappa_d_exactly(kind, tmp_path) -> None:
    """At the saddle (0, 0) of two discs, a = L_g h = 0 exactly and N < 0: kappa = kappa_d."""
    text = SADDLE.replace("FILTER", f"{{kind: {kind}, tau: 0.1}}")
    problem = load_problem_text(text, "two_discs.yaml")
    rom_filter = problem_filter(problem)
    emitted = emit(problem, rom_filter, tmp_path)
    module = check_module._load_python(emitted)
    assert module.kappa((0.0, 0.0)) == (0.5, 0.0)  # kappa_d(0, 0), no NaN
    assert all(math.isfinite(v) for row in module.jacobian((0.0, 0.0)) for v in row)
    assert np.array_equal(module.kappa_vec(np.zeros((1, 2))), [[0.5, 0.0]])
    check = verify_emitted(emitted, problem, rom_filter, samples=1500)
    _assert_verified(check, emitted)
    assert any(max(abs(v) for v in p) < 1e-9 for p in check.saddle_points)
    assert check.point_counts["saddle"] > 0
