"""romsynth certify on known systems: analytic rates, exact zeros, and mutations that must fail."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
import sympy as sp

from romsynth.certificate.records import Certificate
from romsynth.cli import main
from romsynth.core.output import OutputFolder
from romsynth.model.error_dynamics import error_dynamics
from romsynth.model.symbolic import derive_model
from romsynth.pipeline.certify import CertifyOptions, certify, certify_run
from romsynth.routes.lmi import BoundedRealProgram, check_solution
from romsynth.spec import load_problem, load_problem_text

from helpers import PROBLEMS
from helpers.problems import DI_FILTER, DI_START, DI_START_OUTSIDE_W, double_integrator_text

DI_TEXT = double_integrator_text()
K = 4  # the double integrator's tracking gain


def _variant(*replacements: tuple[str, str]) -> str:
    text = DI_TEXT
    for old, new in replacements:
        assert old in text, f"{old!r} not in the problem"
        text = text.replace(old, new)
    return text


def _certify_text(text: str) -> Certificate:
    return certify(load_problem_text(text, "variant.yaml"))


@pytest.fixture(scope="module")
def di_certificate() -> Certificate:
    return certify(load_problem(PROBLEMS / "double_integrator.yaml"))


def _const(cert: Certificate, name: str) -> float:
    q = cert.constant(name)
    assert q is not None, f"constant {name} missing"
    return q.value


# ------------------------------------------------------------------ the double integrator
def test_double_integrator_with_feedforward_is_certified(di_certificate) -> None:
    cert = di_certificate
    assert cert.status == "certified", cert.summary
    assert _const(cert, "lambda") == pytest.approx(2 * K, rel=1e-3)
    assert _const(cert, "iota") == 0
    assert _const(cert, "c") == 0
    delta = cert.constant("delta")
    assert delta.value == 0 and delta.label == "symbolic"
    assert cert.condition("lyap2").label == "sdp+check" and cert.condition("lyap2").margin > 0
    assert cert.condition("lyap1").margin > 0
    assert cert.disturbance.kind == "jkd"
    labels = {c.label for c in cert.conditions}
    assert labels <= {"symbolic", "sdp+check", "interval"}


def test_alpha_max_and_mu_follow_the_gain_condition(di_certificate) -> None:
    cert = di_certificate
    lam, mu, eps, alpha = (_const(cert, n) for n in ("lambda", "mu", "epsilon", "alpha"))
    assert mu == pytest.approx(4 * (lam - alpha) / eps, rel=1e-12)  # mu_max, rho = 1
    assert _const(cert, "alpha_max") == pytest.approx(lam - eps * mu / 4, rel=1e-12)
    assert _const(cert, "alpha_max") == pytest.approx(alpha, rel=1e-9)


def test_certificate_json_round_trip(di_certificate) -> None:
    text = di_certificate.to_json()
    data = json.loads(text)
    assert data["schema_version"] and data["problem_sha256"] == di_certificate.problem_sha256
    for name in ("rho", "lambda", "gamma", "iota", "beta", "mu", "alpha", "epsilon", "c"):
        assert any(q["name"] == name for q in data["constants"]), name
    assert Certificate.from_json(text) == di_certificate
    assert data["matrices"]["P"]["exact"] and data["matrices"]["A"]["exact"] == [
        ["-4", "0"],
        ["0", "-4"],
    ]


@pytest.mark.parametrize("decay", [1.0, 4.0, 7.0])
def test_gamma_without_feedforward_is_one_over_2k_minus_lambda(decay) -> None:
    text = _variant(
        ("  feedforward: [r1_ff, r2_ff]  # r_ff = J_kappa(y) (f(y) + g(y) psi(x))\n", ""),
        (
            "control: [-K*(vx - r1) + r1_ff, -K*(vy - r2) + r2_ff]",
            "control: [-K*(vx - r1), -K*(vy - r2)]",
        ),
    )
    dynamics = error_dynamics(derive_model(load_problem_text(text, "noff.yaml")))
    assert dynamics.w_kind == "rdot"
    assert dynamics.A == sp.ImmutableMatrix([[-K, 0], [0, -K]])
    program = BoundedRealProgram(dynamics.A, dynamics.E, dynamics.C)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        answer, check = program.solve_checked(decay)
    assert check is not None and check.holds
    assert answer.gamma == pytest.approx(1 / (2 * K - decay), rel=1e-4)
    # the exact check used a gamma rounded up, never down
    assert float(check.gamma) >= answer.gamma


def test_the_exact_check_rejects_a_claim_below_the_true_gamma() -> None:
    A, E, C = -K * np.eye(2), -np.eye(2), np.eye(2)
    program = BoundedRealProgram(A, E, C)
    answer, check = program.solve_checked(4.0)
    assert check.holds
    lowered = type(answer)(answer.decay, answer.gamma * 0.99, answer.P, "test", "x", 0.0)
    assert not check_solution(lowered, A, E, C).holds
    raised = type(answer)(answer.decay * 1.01, answer.gamma, answer.P, "test", "x", 0.0)
    assert not check_solution(raised, A, E, C).holds


# ------------------------------------------------------------------------- the arm
def test_two_link_arm_computed_torque_gives_the_rate_its_gain_implies() -> None:
    problem = load_problem(PROBLEMS / "manipulator_2link.yaml")
    dynamics = error_dynamics(derive_model(problem))
    gain = dict(problem.parameters)["K"]
    assert dynamics.A == sp.ImmutableMatrix([[-gain, 0], [0, -gain]])  # exact, symbolic
    cert = certify(problem)
    assert cert.status == "certified", cert.summary
    assert _const(cert, "lambda") == pytest.approx(2 * float(gain), rel=1e-3)


def test_quadrotor_says_why_the_exact_route_does_not_apply() -> None:
    text = (PROBLEMS / "quadrotor.yaml").read_text()
    text = text.replace("route: local", "route: lmi")
    cut = text.index("  chart:")
    text = text[:cut] + text[text.index("  mu: auto") :]
    cert = certify(load_problem_text(text, "quadrotor_lmi.yaml"))
    assert cert.status == "not_certified"
    failing = cert.condition("linear_error_dynamics")
    assert not failing.holds and "nonlinear terms" in failing.detail
    assert "sector" in failing.detail


def test_non_exact_rom_gets_an_inflation() -> None:
    cert = certify(load_problem(PROBLEMS / "current_drift.yaml"))
    assert cert.status == "certified", cert.summary
    delta = cert.constant("delta")
    assert delta.label == "interval" and 0.0948 <= delta.value <= 0.1  # sup |sin(py/2)|/10
    c = _const(cert, "c")
    assert 0 < c < 0.25  # below r_o^2: the inflation does not reach the centre
    assert cert.condition("region_closure").holds


# ----------------------------------------------------------------- must not certify
MUTATIONS = [
    ("alpha-above-lambda", [("  alpha: 1\n", "  alpha: 10\n")], "decay_above_alpha", "alpha"),
    ("unstable-loop", [("  K: 4 ", "  K: -1 ")], "decay_above_alpha", "not stable"),
    (
        "qp-filter",
        [(DI_FILTER, "filter: {kind: qp}")],
        "smooth_filter",
        "Lipschitz",
    ),
    (
        "start-outside-W",
        [(DI_START, DI_START_OUTSIDE_W)],
        "start_in_W",
        "outside W",
    ),
]


@pytest.mark.parametrize(
    ("case", "changes", "key", "phrase"), MUTATIONS, ids=[m[0] for m in MUTATIONS]
)
def test_mutation_is_not_certified(case, changes, key, phrase) -> None:
    cert = _certify_text(_variant(*changes))
    assert cert.status == "not_certified"
    condition = cert.condition(key)
    assert condition is not None and not condition.holds, cert.summary
    assert phrase in condition.detail


def test_small_gain_failure_names_both_numbers() -> None:
    text = _variant(
        ("  feedforward: [r1_ff, r2_ff]  # r_ff = J_kappa(y) (f(y) + g(y) psi(x))\n", ""),
        (
            "control: [-K*(vx - r1) + r1_ff, -K*(vy - r2) + r2_ff]",
            "control: [-K*(vx - r1), -K*(vy - r2)]",
        ),
        ("  kg: 0.5 ", "  kg: 20 "),
    )
    # two region candidates suffice: the small-gain factor fails on every region
    run = certify_run(load_problem_text(text, "variant.yaml"), CertifyOptions(candidates=2))
    cert = run.certificate
    assert cert.status == "not_certified"
    beta = run.context.theorem.final.outcome.beta  # the typed result behind the verdict
    assert not beta.feasible and beta.small_gain is not None and beta.small_gain >= 1
    condition = cert.condition("beta_fixed_point")
    assert not condition.holds  # and its words name both numbers:
    assert "small-gain failure" in condition.detail
    assert "gamma = " in condition.detail and "u1 = " in condition.detail


def test_inflation_reaching_the_centre_is_not_certified() -> None:
    text = (PROBLEMS / "current_drift.yaml").read_text().replace("  c0: 0.1 ", "  c0: 1.5 ")
    run = certify_run(load_problem_text(text, "strong_current.yaml"))
    cert = run.certificate
    assert cert.status == "not_certified"
    final = run.context.theorem.final  # the cbar fixed point: no candidate closed
    assert not final.closed and float(final.outcome.c) > final.cbar
    closure = cert.condition("region_closure")
    assert not closure.holds and closure.margin < 0
    assert closure.value > 0.25 * 0.9  # c beyond the largest region clear of the centre
    assert "no candidate region closes" in closure.detail  # the words say so


# ----------------------------------------------------------------------------- the CLI
def test_cli_writes_the_certificate_and_exits_0(tmp_path, capfd) -> None:
    out = tmp_path / "di"
    code = main(
        [
            "certify",
            str(PROBLEMS / "double_integrator.yaml"),
            "--out",
            str(out),
            "--json",
            "--quiet",
        ]
    )
    assert code == 0
    line = json.loads(capfd.readouterr().out.strip().splitlines()[-1])  # the worker's fd 1
    assert line["status"] == "certified"
    cert = Certificate.read(out / "certificate.json")
    assert cert.status == "certified"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["di"], "no staging folder left"


def test_a_failing_run_leaves_the_previous_folder_as_it_was(tmp_path, monkeypatch) -> None:
    out = tmp_path / "di"
    with OutputFolder(out) as folder:  # a previous run's folder (with its manifest)
        (folder.path / "certificate.json").write_text("previous")
        (folder.path / "old.txt").write_text("old")
        folder.commit()

    def boom(*args, **kwargs):
        raise RuntimeError("solver crashed")

    monkeypatch.setattr("romsynth.pipeline.certify.certify_run", boom)
    code = main(["certify", str(PROBLEMS / "double_integrator.yaml"), "--out", str(out), "--quiet"])
    assert code == 3
    assert (out / "certificate.json").read_text() == "previous"
    assert (out / "old.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["di"]


def test_bad_input_writes_nothing(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(DI_TEXT.replace("  alpha: 1\n", "  alpha: -1\n"))
    out = tmp_path / "out"
    assert main(["certify", str(bad), "--out", str(out), "--quiet"]) == 2
    assert not out.exists()
