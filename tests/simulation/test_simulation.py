"""Closed-loop simulation, validation and the paper's quadrotor demonstration."""

from __future__ import annotations

import json

import numpy as np
import pytest
import sympy as sp

from romsynth.cli import main
from romsynth.filters.problem import problem_filter
from romsynth.pipeline.certify import CertifyOptions, certify
from romsynth.pipeline.sweep import Overrides, run_sweep
from romsynth.simulation.closed_loop import build_closed_loop, simulate
from romsynth.spec import load_problem, load_problem_text
from romsynth.validation.runs import Claim, validate

from helpers import PROBLEMS, validated
from helpers.problems import double_integrator_with_filter, edited


def test_double_integrator_matches_its_analytic_solution() -> None:
    # QP filter far from an obstacle and a constant kappa_d: kappa = kappa_d exactly, so
    # v(t) = kd + (v0 - kd) e^{-Kt}, p(t) = p0 + kd t + (v0 - kd)(1 - e^{-Kt})/K
    text = edited(
        double_integrator_with_filter("{kind: qp}"),
        ("desired: [kg*(xg - y1), kg*(yg - y2)]", "desired: [1, 0.5]"),
        ("  xo: 2 ", "  xo: 40 "),
    )
    problem = load_problem_text(text, "di_qp.yaml")
    loop = build_closed_loop(problem, problem_filter(problem))
    x0 = np.array([0.0, 0.2, -0.3, 0.1])
    K, kd = 4.0, np.array([1.0, 0.5])
    traj = simulate(loop, x0, 3.0, rtol=1e-12, atol=1e-13)
    decay = np.exp(-K * traj.t)[:, None]
    v = kd + (x0[2:] - kd) * decay
    p = x0[:2] + kd * traj.t[:, None] + (x0[2:] - kd) * (1 - decay) / K
    assert np.max(np.abs(traj.x[:, 2:] - v)) < 1e-8
    assert np.max(np.abs(traj.x[:, :2] - p)) < 1e-8


def test_quaternion_norm_is_conserved() -> None:
    problem = load_problem(PROBLEMS / "quadrotor.yaml")
    loop = build_closed_loop(problem, problem_filter(problem))
    traj = simulate(loop, np.array([float(v) for v in problem.start.point]), 10.0)
    norm = np.linalg.norm(traj.x[:, 3:7], axis=1)
    assert np.max(np.abs(norm - 1)) < 1e-7


def _quadrotor_sweep(alphas: list[float]):
    problem = load_problem(PROBLEMS / "quadrotor.yaml")
    runs = run_sweep(problem, alphas, Overrides(horizon=12.0))
    for run in runs:  # the quadrotor is not certified: the certified range is empty
        assert not run.certified and run.c is None
        # the certificate never contradicts the simulation (vacuous when not certified)
        assert run.summary()["within_guarantee"] is None
    return {run.alpha: run for run in runs}


def test_quadrotor_alpha_sweep_reproduces_the_papers_figure_2() -> None:
    """alpha = 2 cuts into the cylinder, alpha = 1 stays clear (numbers in the problem file).

    Both fail the local route's precondition at once (-2 max Re eig A = 1 <= alpha), so the
    certify step is cheap; alpha = 0.5, which reaches the sector bounds, is the slow test below.
    """
    by_alpha = _quadrotor_sweep([2.0, 1.0])
    assert by_alpha[2.0].trajectory.min_h < 0  # too large an alpha breaks safety
    assert by_alpha[1.0].trajectory.min_h > 0


@pytest.mark.slow
def test_quadrotor_small_alpha_is_safe_but_not_certified() -> None:
    """alpha = 0.5 (min h = 3.955 in the problem file): safe, and the local route's sector
    bound (about 2 min here) is far above what the LMI tolerates: not certified."""
    assert _quadrotor_sweep([0.5])[0.5].trajectory.min_h > 0


def test_simulate_cli_json_lines(tmp_path, capsys) -> None:
    code = main(["simulate", str(PROBLEMS / "double_integrator.yaml"), "--alpha", "1,0.5",
                 "--horizon", "5", "--out", str(tmp_path), "--json", "--quiet"])
    assert code == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    assert [line["alpha"] for line in lines] == [1.0, 0.5]
    for line in lines:
        assert {"alpha", "min_h", "max_tracking_error", "certified", "c", "safe"} <= set(line)
        assert line["certified"] and line["c"] == 0 and line["safe"]
        assert line["min_h"] >= -line["c"]
    assert (tmp_path / "data" / "simulate.json").exists()
    assert (tmp_path / "data" / "simulate_alpha_0.5.npz").exists()


# --------------------------------------------------------------------------- refutation
SCALAR = """\
name: scalar_loop
parameters: {K: 2}
fom:
  states: [p, v]
  inputs: [u]
  dynamics: [v, u]
rom:
  states: [y]
  inputs: [w]
  state_projection: [p]
  control_projection: [v]
  drift: [0]
  actuation: [[1]]
safety:
  constraints:
    - {name: wall, h: y + 1}
  desired: [-1 - 0.5*y]
  filter: {kind: softplus, tau: 0.05}
  alpha: 1
  epsilon: 20
interface:
  reference: [r]
  control: [-K*(v - r)]
start:
  point: [2, 0]
certificate:
  route: lmi
  workspace: {y: [-3, 3]}
  error_coordinates:
    - {name: e, expr: v - r, bound: 5}
"""


def test_a_false_certificate_is_refuted() -> None:
    """Claim: V = e^2 with a decay above the true 2K and beta below the true iota/lambda.

    The true error obeys edot = -K e - rdot with rdot != 0 whenever kappa moves, so
    V = e^2 leaves {V <= beta} for a tiny beta: validation must find it.
    """
    problem = load_problem_text(SCALAR, "scalar.yaml")
    v, r = sp.Symbol("v", real=True), sp.Symbol("r", real=True)
    claim = Claim((v - r,), np.array([[1.0]]), beta=1e-6, mu=1.0, c=0.0)
    result = validate(problem, problem_filter(problem), claim, starts=8, horizon=6.0)
    assert result.refuted
    assert any(violation.kind in ("V", "B") for violation in result.violations)
    violation = result.violations[0]
    assert violation.value < violation.bound - violation.tolerance


@pytest.mark.parametrize("name", ["double_integrator", "manipulator_2link", "current_drift"])
def test_no_shipped_certificate_is_refuted(name) -> None:
    options = CertifyOptions(validation_starts=8, validation_horizon=6.0)
    cert = validated(load_problem(PROBLEMS / f"{name}.yaml"), options)
    assert cert.status == "certified", cert.summary
    record = cert.validation
    assert record.runs >= 9 and not record.violations
    assert record.worst_h_margin >= 0 and record.worst_B_margin >= -1e-9


@pytest.mark.slow
def test_hopper_demonstration_alpha_04_stays_safe_within_lemma_1() -> None:
    """The paper's hardware section on the linearized surrogate (about 6 minutes: slow).

    alpha = 0.4, three obstacles combined into one barrier, a smooth kappa_d past them: the
    certificate closes, h(pi(x(t))) stays positive along the run from the declared start,
    and the velocity error stays within Lemma 1's bound built from the certificate.
    """
    problem = load_problem(PROBLEMS / "hopper_linear.yaml")
    assert problem.safety.alpha == sp.Rational(2, 5) and len(problem.safety.constraints) >= 3
    cert = certify(problem)
    assert cert.status == "certified", cert.summary
    loop = build_closed_loop(problem, problem_filter(problem))
    traj = simulate(loop, np.array([float(v) for v in problem.start.point]), 60.0)
    assert traj.min_h > 0
    const = {q.name: q.value for q in cert.constants}
    from romsynth.simulation.closed_loop import certificate_monitor

    P = np.array(cert.matrices.P.rows, dtype=float)
    expressions = tuple(c.expr for c in problem.certificate.error_coordinates)
    monitor = certificate_monitor(problem, expressions, P, const["beta"], const["mu"], const["c"])
    run = simulate(loop, np.array([float(v) for v in problem.start.point]), 60.0, monitor=monitor)
    bound = np.sqrt(run.V[0] * np.exp(-const["lambda"] * run.t) + const["iota"] / const["lambda"])
    assert np.all(run.tracking_error <= bound + 1e-7)
