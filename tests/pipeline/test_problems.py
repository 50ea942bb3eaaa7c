"""Every shipped problem loads, inspects, and has the discrepancy its comment block derives."""

from __future__ import annotations

import pytest
import sympy as sp

from romsynth.cli import main
from romsynth.model.symbolic import derive_model
from romsynth.spec import load_problem

from helpers import PROBLEMS, SHIPPED


def test_the_five_shipped_problems_are_there() -> None:
    names = {p.stem for p in SHIPPED}
    assert {
        "double_integrator",
        "quadrotor",
        "hopper_linear",
        "manipulator_2link",
        "current_drift",
    } <= names


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_problem_inspects(path, capsys) -> None:
    assert main(["inspect", str(path)]) == 0
    out = capsys.readouterr().out
    assert "Discrepancy" in out and "verdict" in out


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_problem_has_a_source_comment(path) -> None:
    head = path.read_text().splitlines()[:3]
    assert all(line.startswith("#") for line in head), "each problem opens with a comment block"
    assert "Where it comes from" in path.read_text()


@pytest.mark.parametrize(
    "stem",
    ["double_integrator", "quadrotor", "manipulator_2link", "hopper_linear", "cubic_damping"],
)
def test_exact_roms_are_proved_exact(stem) -> None:
    model = derive_model(load_problem(PROBLEMS / f"{stem}.yaml"))
    verdict = model.discrepancy.verdict
    assert verdict.exact and verdict.proved and verdict.label == "symbolic"
    assert model.discrepancy.open_loop.is_zero_matrix


def test_current_drift_discrepancy_equals_the_hand_derivation() -> None:
    problem = load_problem(PROBLEMS / "current_drift.yaml")
    model = derive_model(problem)
    py = sp.Symbol("py", real=True)
    hand = sp.Matrix([sp.sin(py / 2) / 10, 0])  # d = (c0 sin(py/lc), 0), c0 = 1/10, lc = 2
    assert sp.simplify(model.discrepancy.open_loop - hand) == sp.zeros(2, 1)
    verdict = model.discrepancy.verdict
    assert not verdict.exact and verdict.proved and verdict.witness is not None
    assert not model.discrepancy.depends_on_input


def test_computed_torque_closes_to_the_linear_loop() -> None:
    problem = load_problem(PROBLEMS / "manipulator_2link.yaml")
    model = derive_model(problem)
    s = {name: sp.Symbol(name, real=True) for name in ["dq1", "dq2", "r1", "r2", "r1_ff", "r2_ff"]}
    expected = sp.Matrix(
        [
            s["dq1"],
            s["dq2"],
            s["r1_ff"] - 5 * (s["dq1"] - s["r1"]),
            s["r2_ff"] - 5 * (s["dq2"] - s["r2"]),
        ]
    )
    assert sp.simplify(model.closed_loop - expected) == sp.zeros(4, 1)


def test_quadrotor_conventions() -> None:
    problem = load_problem(PROBLEMS / "quadrotor.yaml")
    assert len(problem.fom.states) == 10 and len(problem.fom.inputs) == 4
    assert problem.safety.sigma is None and problem.safety.epsilon == 20
    qw, qx, qy, qz = (sp.Symbol(n, real=True) for n in ("qw", "qx", "qy", "qz"))
    wx, wy, wz = (sp.Symbol(n, real=True) for n in ("wx", "wy", "wz"))
    qdot = problem.fom.dynamics[3:7, 0]
    # 1/2 q (x) (0, omega): at the identity attitude qdot = (0, omega)/2
    at_identity = qdot.subs({qw: 1, qx: 0, qy: 0, qz: 0})
    assert at_identity == sp.Matrix([0, wx / 2, wy / 2, wz / 2])
    # the quaternion norm is conserved: d/dt (q'q) = 2 q'qdot = 0
    q = sp.Matrix([qw, qx, qy, qz])
    assert sp.expand((q.T * qdot)[0, 0]) == 0


def test_hopper_combines_three_obstacles_below_their_minimum() -> None:
    model = derive_model(load_problem(PROBLEMS / "hopper_linear.yaml"))
    assert len(model.constraints) == 3
    k = model.problem.safety.combination.sharpness
    assert float(model.undercut) == pytest.approx(float(sp.log(3) / k))
    y1, y2 = model.problem.rom.states
    for point in [(0.0, 0.0), (2.0, 0.0), (1.5, 0.35), (3.0, 1.0), (4.6, 0.99)]:
        sub = dict(zip((y1, y2), point, strict=True))
        h = float(model.barrier.h.subs(sub))
        mins = min(float(c.h.subs(sub)) for c in model.constraints)
        assert mins - float(model.undercut) - 1e-12 <= h <= mins + 1e-12
    assert model.problem.safety.alpha == sp.Rational(2, 5)


def test_decimal_parameters_are_exact_rationals() -> None:
    problem = load_problem(PROBLEMS / "double_integrator.yaml")
    params = dict(problem.parameters)
    assert params["ro"] == sp.Rational(1, 2) and params["yg"] == sp.Rational(3, 10)
    assert isinstance(problem.safety.filter.tau, sp.Rational)


def test_inspect_shows_the_filter_its_margin_and_the_obstacle_centre(capsys) -> None:
    assert main(["inspect", str(PROBLEMS / "double_integrator.yaml")]) == 0
    out = capsys.readouterr().out
    assert "ROM safety filter" in out and "half_sontag" in out
    assert "sampled ISSf margin on the safe set" in out and "(holds;" in out
    assert "y = (2, 0): h = -0.25, b = 0.25; needs c < 0.25" in out


def test_inspect_finds_the_hopper_saddles_and_no_infeasible_point(capsys) -> None:
    # the redesigned corridor puts the obstacle centres outside Y: no point of Y has
    # L_g h = 0 with b >= 0, and the composition's saddles (b < 0) are listed
    assert main(["inspect", str(PROBLEMS / "hopper_linear.yaml")]) == 0
    out = capsys.readouterr().out
    assert "no point of the workspace with L_g h = 0 and b >= 0 was found" in out
    assert out.count("saddle y = (") >= 2
