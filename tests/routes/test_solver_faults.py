"""Solver faults and non-finite numbers: each has its own message and exit code.

cvxpy is monkeypatched so that the solve raises ``SolverError``, reports
``optimal_inaccurate`` or ``infeasible``, returns NaN or inf, or no solver is installed.
The mapping (docs/security.md, "Solver faults"):

- no usable solver installed: exit 3, naming the solver and the fallback;
- ``SolverError`` on the first solver: the fallback (SCS) is tried, and the answer's source
  is recorded in certificate.json (``sweep[*].solver``, the ``lyap2`` detail);
- ``optimal_inaccurate``: kept only when the exact check passes, the status recorded;
- ``infeasible`` at every lambda, or a solver error on every solver: exit 1, not certified;
- NaN or inf in P, Q or gamma: no answer (never a certificate, never NaN in the file);
- NaN, inf or complex numbers in the problem data: exit 2 naming the field.

Whole runs use the double integrator through ``romsynth certify`` in-process (so the
monkeypatches apply), with the code emission and the report stubbed out: they do not
touch the solver and are tested in test_emit.py and test_report.py.
"""

from __future__ import annotations

import json
import warnings

import cvxpy as cp
import numpy as np
import pytest
import sympy as sp

import romsynth.cli as cli
import romsynth.report
from romsynth.core.errors import EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_NEGATIVE, EXIT_OK, ProblemError
from romsynth.pipeline.certify import certify
from romsynth.routes import lmi
from romsynth.routes.lmi import BoundedRealProgram, SectorProgram, finite_data, max_decay
from romsynth.spec import load_problem

from helpers import PROBLEMS
from helpers.problems import double_integrator_text

DI = PROBLEMS / "double_integrator.yaml"
DI_TEXT = double_integrator_text()
REAL_SOLVE = cp.Problem.solve
# a small program with a disturbance (so gamma is a variable): zdot = -4 z + w
A, E, C = -4 * np.eye(2), -np.eye(2), np.eye(2)


# ------------------------------------------------------------------------------ helpers
def _patch_solve(monkeypatch, behaviour) -> list[str]:
    """Replace cvxpy's solve by ``behaviour(problem, solver, real_solve)``; returns the
    list of solvers called, in order."""
    calls: list[str] = []

    def solve(self, *args, solver=None, **kwargs):
        calls.append(solver)
        return behaviour(self, solver, lambda: REAL_SOLVE(self, *args, solver=solver, **kwargs))

    monkeypatch.setattr(cp.Problem, "solve", solve)
    return calls


def _set_all(problem, value) -> None:
    for var in problem.variables():
        var.save_value(None if value is None else np.full(var.shape, value))


def _matrix_var(problem):
    return next(v for v in problem.variables() if len(v.shape) == 2)


@pytest.fixture
def no_code_or_report(monkeypatch):
    """The CLI writes certificate.json as usual, but emits no code and no report."""
    monkeypatch.setattr(cli, "_emit_into", lambda folder, problem, cert: (cert, True))
    monkeypatch.setattr(romsynth.report, "write_report", lambda *a, **k: None)


def _certify_cli(tmp_path, capsys, problem=DI) -> tuple[int, str, dict | None]:
    out = tmp_path / "out"
    code = cli.main(
        # no limits: in this process, so the patched solver's calls are seen here
        [
            "certify",
            str(problem),
            "--out",
            str(out),
            "--quiet",
            "--no-validate",
            "--timeout",
            "0",
            "--memory",
            "0",
        ]  # fmt: skip
    )
    captured = capsys.readouterr()
    cert = out / "certificate.json"
    data = json.loads(cert.read_text()) if cert.exists() else None
    return code, captured.out + captured.err, data


def _condition(data: dict, key: str) -> dict:
    return next(c for c in data["conditions"] if c["key"] == key)


# ------------------------------------------------------------------------ missing solver
def test_no_solver_installed_exits_3_naming_the_solver(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.setattr(cp, "installed_solvers", lambda: [])
    code, output, data = _certify_cli(tmp_path, capsys)
    assert code == EXIT_INTERNAL == 3, output
    assert "CLARABEL (certificate.options.solver) is not installed" in output
    assert "fallback SCS" in output and "cvxpy sees: none" in output
    assert "Traceback" not in output and "internal error" not in output
    assert data is None and sorted(p.name for p in tmp_path.iterdir()) == []


def test_only_the_fallback_installed_answers_with_scs(monkeypatch) -> None:
    monkeypatch.setattr(cp, "installed_solvers", lambda: ["SCS", "OSQP"])
    program = BoundedRealProgram(A, E, C)
    assert program.solver_names == ["SCS"]
    answer, check = program.solve_checked(4.0)
    assert check is not None and check.holds
    assert answer.solver == "SCS" and answer.fallback == ""


# --------------------------------------------------------------------------- SolverError
def test_solver_error_falls_back_to_scs_and_records_it(
    tmp_path, capsys, monkeypatch, no_code_or_report
) -> None:
    def clarabel_fails(problem, solver, real):
        if solver == "CLARABEL":
            raise cp.error.SolverError("simulated CLARABEL crash")
        return real()

    calls = _patch_solve(monkeypatch, clarabel_fails)
    code, output, data = _certify_cli(tmp_path, capsys)
    assert code == EXIT_OK, output
    assert data["status"] == "certified"
    assert {s["solver"] for s in data["sweep"]} == {"SCS"}  # the answers' source
    assert all(s["status"] == "optimal" for s in data["sweep"] if s["checked"])
    assert "answered by SCS (optimal)" in _condition(data, "lyap2")["detail"]
    assert calls[:2] == ["CLARABEL", "SCS"]  # the fallback was tried after the error


def test_solver_error_records_the_fallback_on_the_answer(monkeypatch) -> None:
    def clarabel_fails(problem, solver, real):
        if solver == "CLARABEL":
            raise cp.error.SolverError("simulated\n  crash")
        return real()

    _patch_solve(monkeypatch, clarabel_fails)
    answer, check = BoundedRealProgram(A, E, C).solve_checked(4.0)
    assert check.holds and answer.solver == "SCS"
    assert answer.fallback == "CLARABEL: solver error (simulated crash)"
    assert answer.source == "SCS (optimal), after CLARABEL: solver error (simulated crash)"


def test_solver_error_everywhere_is_not_certified(
    tmp_path, capsys, monkeypatch, no_code_or_report
) -> None:
    def always_fails(problem, solver, real):
        raise cp.error.SolverError(f"simulated {solver} crash")

    _patch_solve(monkeypatch, always_fails)
    code, output, data = _certify_cli(tmp_path, capsys)
    assert code == EXIT_NEGATIVE, output
    assert "NOT_CERTIFIED" in output and "Traceback" not in output
    assert data["status"] == "not_certified" and "P" not in data["matrices"]
    lyap2 = _condition(data, "lyap2")
    assert not lyap2["holds"] and "no solver answer" in lyap2["detail"]
    assert all(
        s["status"] == "CLARABEL: solver error (simulated CLARABEL crash); "
        "SCS: solver error (simulated SCS crash)"
        for s in data["sweep"]
    )


# -------------------------------------------------------------------- optimal_inaccurate
def test_optimal_inaccurate_is_accepted_when_the_exact_check_passes(
    tmp_path, capsys, monkeypatch, no_code_or_report
) -> None:
    def inaccurate(problem, solver, real):
        result = real()
        problem._status = "optimal_inaccurate"
        return result

    _patch_solve(monkeypatch, inaccurate)
    code, output, data = _certify_cli(tmp_path, capsys)
    assert code == EXIT_OK, output
    assert data["status"] == "certified"
    assert {s["status"] for s in data["sweep"]} == {"optimal_inaccurate"}  # advice, recorded
    assert {s["solver"] for s in data["sweep"]} == {"CLARABEL"}
    lyap2 = _condition(data, "lyap2")
    assert lyap2["label"] == "sdp+check" and "(optimal_inaccurate)" in lyap2["detail"]


def test_a_wrong_inaccurate_answer_is_refused_and_scs_tried(monkeypatch) -> None:
    def clarabel_wrong(problem, solver, real):
        result = real()
        if solver == "CLARABEL":
            Q = _matrix_var(problem)
            Q.save_value(-Q.value)  # P = Q^-1 negative definite: lyap1 cannot hold
            problem._status = "optimal_inaccurate"
        return result

    _patch_solve(monkeypatch, clarabel_wrong)
    answer, check = BoundedRealProgram(A, E, C).solve_checked(4.0)
    assert check.holds and answer.solver == "SCS" and answer.status == "optimal"
    assert answer.fallback == "CLARABEL: optimal_inaccurate, answer refused by the exact check"


def test_wrong_inaccurate_answers_everywhere_give_no_check(monkeypatch) -> None:
    def wrong(problem, solver, real):
        result = real()
        Q = _matrix_var(problem)
        Q.save_value(-Q.value)
        problem._status = "optimal_inaccurate"
        return result

    _patch_solve(monkeypatch, wrong)
    answer, check = BoundedRealProgram(A, E, C).solve_checked(4.0)
    assert check is not None and not check.holds  # the last answer, with its failed check
    assert answer.solver == "SCS" and "CLARABEL: optimal_inaccurate, answer refused" in (
        answer.fallback
    )


# ---------------------------------------------------------------------------- infeasible
def test_infeasible_everywhere_is_not_certified_with_the_reason(
    tmp_path, capsys, monkeypatch, no_code_or_report
) -> None:
    def infeasible(problem, solver, real):
        _set_all(problem, None)
        problem._status = "infeasible"

    calls = _patch_solve(monkeypatch, infeasible)
    code, output, data = _certify_cli(tmp_path, capsys)
    assert code == EXIT_NEGATIVE, output
    assert "NOT_CERTIFIED" in output and "Traceback" not in output
    assert data["status"] == "not_certified" and "P" not in data["matrices"]
    assert data["summary"].startswith("Not certified by route lmi, because: the decay LMI holds")
    lyap2 = _condition(data, "lyap2")
    assert not lyap2["holds"] and "at any of 40 decay rates" in lyap2["detail"]
    assert {(s["solver"], s["status"]) for s in data["sweep"]} == {("CLARABEL", "infeasible")}
    assert set(calls) == {"CLARABEL"}  # infeasible is an answer: no fallback needed


# ------------------------------------------------------------------------ NaN/inf answers
@pytest.mark.parametrize("value", [np.nan, np.inf], ids=["nan", "inf"])
def test_nan_or_inf_in_the_answer_is_no_answer(value, tmp_path, capsys, monkeypatch) -> None:
    def poisoned(problem, solver, real):
        result = real()
        _set_all(problem, value)
        return result

    _patch_solve(monkeypatch, poisoned)
    cert = certify(load_problem(DI))
    data = json.loads(cert.to_json())  # no NaN reaches the file (allow_nan=False)
    assert data["status"] == "not_certified" and "P" not in data["matrices"]
    assert not _condition(data, "lyap2")["holds"]
    for entry in data["sweep"]:
        assert not entry["checked"] and entry["gamma"] is None
        assert entry["status"] == (
            "CLARABEL: optimal, but the answer holds NaN or inf or a singular Q (treated as no "
            "answer); SCS: optimal, but the answer holds NaN or inf or a singular Q (treated "
            "as no answer)"
        )


def test_nan_answers_through_the_cli_exit_1(
    tmp_path, capsys, monkeypatch, no_code_or_report
) -> None:
    def poisoned(problem, solver, real):
        result = real()
        _set_all(problem, np.nan)
        return result

    _patch_solve(monkeypatch, poisoned)
    code, output, data = _certify_cli(tmp_path, capsys)
    assert code == EXIT_NEGATIVE, output
    assert data["status"] == "not_certified" and "Traceback" not in output


@pytest.mark.parametrize(
    "poison",
    [
        pytest.param(lambda Q, g: (Q, np.nan), id="gamma-nan"),
        pytest.param(lambda Q, g: (Q, np.inf), id="gamma-inf"),
        pytest.param(lambda Q, g: (np.full_like(Q, np.inf), g), id="Q-inf"),
        pytest.param(lambda Q, g: (np.zeros_like(Q), g), id="Q-singular"),
        pytest.param(lambda Q, g: (Q, None), id="gamma-missing"),
    ],
)
def test_a_poisoned_gamma_or_Q_is_no_answer(poison, monkeypatch) -> None:
    def poisoned(problem, solver, real):
        result = real()
        Q = _matrix_var(problem)
        gamma = next(v for v in problem.variables() if v.shape == ())
        new_Q, new_gamma = poison(Q.value, gamma.value)
        Q.save_value(new_Q)
        gamma.save_value(new_gamma)
        return result

    _patch_solve(monkeypatch, poisoned)
    program = BoundedRealProgram(A, E, C)
    assert program.with_disturbance
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        answer, check = program.solve_checked(4.0)
    assert check is None and not answer.found
    assert answer.status.count("treated as no answer") == 2  # both solvers tried
    assert answer.status.startswith("CLARABEL: optimal") and "; SCS: optimal" in answer.status


def test_a_nan_sector_multiplier_is_no_answer(monkeypatch) -> None:
    def poisoned(problem, solver, real):
        result = real()
        for var in problem.variables():
            if var.shape == () and var.name() != program.gamma.name():
                var.save_value(np.nan)
        return result

    program = SectorProgram(A, E, C, 0.5)
    _patch_solve(monkeypatch, poisoned)
    answer, check = program.solve_checked(2.0)
    assert check is None and not answer.found
    assert "the multiplier eps_s is nan (treated as no answer)" in answer.status


# ------------------------------------------------------------------ non-finite problem data
H = "h: (y1 - xo)**2 + (y2 - yo)**2 - ro**2"
DATA_CASES = [
    ("param-1e400", ("  K: 4 ", "  K: 1e400 "), "parameters.K", "exponent in '1e400' exceeds"),
    ("param-exp", ("  K: 4 ", "  K: exp(1000) "), "parameters.K", "expected a finite number"),
    ("alpha-exp", ("  alpha: 1\n", "  alpha: exp(1000)\n"), "safety.alpha", "finite number"),
    ("start-exp", ("[0, 0.2, 0.5, 0]", "[0, 0.2, exp(800), 0]"), "start.point[2]", "finite"),
    ("h-overflow", ("  ro: 0.5 ", "  ro: exp(400) "), "safety.constraints[0].h", "-exp(800)"),
    (
        "matrix-overflow",
        ("actuation: [[1, 0], [0, 1]]", "actuation: [[exp(1000), 0], [0, 1]]"),
        "rom.actuation[0][0]",
        "exp(1000) lies beyond the floating-point range",
    ),
    (
        "nan-by-cancellation",
        (H, H + " + exp(1000)/(1 + exp(1000))"),
        "safety.constraints[0].h",
        "beyond the floating-point range",
    ),
    ("complex", (H, H + " + sqrt(-1)"), "safety.constraints[0].h", "not a real number"),
    (
        "control-overflow",
        ("[-K*(vx - r1) + r1_ff,", "[-K*exp(1300)*(vx - r1) + r1_ff,"),
        "interface.control[0]",
        "exp(1300)",
    ),
    (
        "desired-overflow",
        ("desired: [kg*(xg - y1)", "desired: [kg*exp(900)*(xg - y1)"),
        "safety.desired[0]",
        "exp(900)",
    ),
    (
        "huge-integer",
        (H, H + " + 10**60*10**60*10**60*10**60*10**60*10**60"),
        "safety.constraints[0].h",
        "beyond the floating-point range",
    ),
]


@pytest.mark.parametrize(
    ("case", "edit", "field", "phrase"), DATA_CASES, ids=[c[0] for c in DATA_CASES]
)
def test_non_finite_problem_data_is_bad_input(tmp_path, capsys, case, edit, field, phrase) -> None:
    old, new = edit
    assert old in DI_TEXT, old
    problem = tmp_path / "problem.yaml"
    problem.write_text(DI_TEXT.replace(old, new, 1))
    code, output, data = _certify_cli(tmp_path, capsys, problem)
    assert code == EXIT_BAD_INPUT, output
    assert "problem.yaml:" in output and f" {field}: " in output and phrase in output, output
    assert "Traceback" not in output
    assert data is None and sorted(p.name for p in tmp_path.iterdir()) == ["problem.yaml"]


def test_non_finite_lmi_data_is_bad_input_naming_the_matrix() -> None:
    huge = sp.ImmutableMatrix([[-sp.exp(1400), 0], [0, -4]])
    with pytest.raises(ProblemError, match=r"matrix A\[0\]\[0\] = -exp\(1400\) is -inf"):
        BoundedRealProgram(huge, sp.zeros(2, 0), sp.eye(2))
    with pytest.raises(ProblemError, match="interface.control"):
        max_decay(np.array([[np.nan]]))
    with pytest.raises(ProblemError, match=r"matrix E\[1\]\[0\]"):
        finite_data(A=np.eye(2), E=np.array([[0.0], [np.inf]]))
    # raised after loading, the CLI names the problem file
    located = cli._located(ProblemError("the error dynamics matrix A is bad"), "p.yaml")
    assert str(located) == "p.yaml: the error dynamics matrix A is bad"
    assert located.exit_code == EXIT_BAD_INPUT


def test_the_fallback_solver_is_scs() -> None:
    assert lmi.FALLBACK_SOLVER == "SCS"
    assert lmi._solver_order("clarabel") == ["CLARABEL", "SCS"]
    assert lmi._solver_order("scs") == ["SCS"]
