"""Interface synthesis: feedback linearization, LQR and the joint LMI, checked on known systems."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from romsynth.cli import main
from romsynth.core.errors import ProblemError
from romsynth.interface.synthesis import (
    SynthesisRefusal,
    _bisect_decay,
    joint_program,
    synthesize_interface,
)
from romsynth.model.error_dynamics import open_loop_error_dynamics
from romsynth.model.symbolic import derive_model
from romsynth.pipeline.certify import certify
from romsynth.routes.lmi import BoundedRealProgram
from romsynth.spec import load_problem, load_problem_text
from romsynth.verify import verify

from helpers import PROBLEMS
from helpers.problems import synthesized


@pytest.mark.parametrize(
    "synthesize",
    [
        "{method: feedback_linearization, gain: 4}",
        "{method: lqr, state_weight: 16}",
        "{method: lmi, max_effort: 4}",
    ],
    ids=["feedback_linearization", "lqr", "lmi"],
)
def test_double_integrator_gets_the_hand_written_law(synthesize, tmp_path) -> None:
    problem = load_problem_text(synthesized("double_integrator", synthesize), "di.yaml")
    result = synthesize_interface(problem)
    hand = load_problem(PROBLEMS / "double_integrator.yaml").interface.control
    K = result.gains["K"]
    gain = abs(float(K[0, 0]))
    assert gain == pytest.approx(4, rel=1e-4)
    vx, r1, r1_ff = (sp.Symbol(n, real=True) for n in ("vx", "r1", "r1_ff"))
    law = result.control[0]
    assert float(law.coeff(vx)) == pytest.approx(-4, rel=1e-4)  # u = -K (v - r) + r_ff
    assert float(law.coeff(r1)) == pytest.approx(4, rel=1e-4)
    assert law.coeff(r1_ff) == 1
    if synthesize.startswith("{method: feedback"):
        assert sp.simplify(result.control - hand) == sp.zeros(2, 1)
    cert = certify(problem)
    assert cert.status == "certified", cert.summary
    assert cert.constant("lambda").value == pytest.approx(2 * gain, rel=1e-3)
    assert cert.interface.method == synthesize.split(",")[0].split()[-1]
    path = tmp_path / "certificate.json"
    path.write_text(cert.to_json())
    source = tmp_path / "di.yaml"
    source.write_text(synthesized("double_integrator", synthesize))
    cert_file = tmp_path / "c.json"
    cert_file.write_text(certify(load_problem(source)).to_json())
    assert verify(cert_file, source).ok


def test_two_link_feedback_linearization_equals_computed_torque() -> None:
    problem = load_problem_text(
        synthesized("manipulator_2link", "{method: feedback_linearization, gain: K}"),
        "arm.yaml",
    )
    result = synthesize_interface(problem)
    hand = load_problem(PROBLEMS / "manipulator_2link.yaml").interface.control
    assert sp.simplify(result.control - hand) == sp.zeros(2, 1)
    assert any("full row rank" in note or "singular" in note for note in result.notes)


def test_relative_degree_above_one_is_refused_with_a_fix() -> None:
    problem = load_problem_text(
        synthesized("hopper_linear", "{method: feedback_linearization, gain: 2}"), "h.yaml"
    )
    with pytest.raises(SynthesisRefusal, match="relative degree above one") as info:
        synthesize_interface(problem)
    assert "dynamic extension" in str(info.value)
    cert = certify(problem)
    assert cert.status == "not_certified"
    assert not cert.condition("interface_synthesis").holds


def test_refusal_exits_1_from_the_cli(tmp_path) -> None:
    path = tmp_path / "h.yaml"
    path.write_text(synthesized("hopper_linear", "{method: feedback_linearization, gain: 2}"))
    assert main(["certify", str(path), "--out", str(tmp_path / "out"), "--quiet"]) == 1
    assert main(["inspect", str(path)]) == 1


def test_black_box_and_synthesize_together_is_bad_input() -> None:
    text = synthesized("double_integrator", "{method: lqr}").replace(
        "  synthesize:", "  black_box: {}\n  synthesize:"
    )
    with pytest.raises(ProblemError, match="exactly one of"):
        load_problem_text(text, "both.yaml")


def test_lmi_needs_an_effort_bound() -> None:
    with pytest.raises(ProblemError, match="max_effort"):
        load_problem_text(synthesized("double_integrator", "{method: lmi}"), "x.yaml")


# ----------------------------------------------------------------- the hopper, joint LMI
def _hopper_open_loop():
    problem = load_problem_text(
        synthesized("hopper_linear", "{method: lmi, max_effort: 300}"), "h.yaml"
    )
    dyn = open_loop_error_dynamics(derive_model(problem))
    hand = load_problem(PROBLEMS / "hopper_linear.yaml")
    z = sp.Matrix(dyn.expressions)
    variables = list(hand.fom.states) + list(hand.interface.reference)
    G, _ = sp.linear_eq_to_matrix(list(hand.interface.control), variables)
    H, _ = sp.linear_eq_to_matrix(list(z), variables)
    K_hand = G * H.T * (H * H.T).inv()  # u_hand = K_hand z exactly
    assert sp.simplify(K_hand * H - G) == sp.zeros(*G.shape)
    return dyn, np.array(K_hand, dtype=float)


def test_hopper_lmi_synthesis_is_consistent_with_its_closed_loop() -> None:
    dyn, _ = _hopper_open_loop()
    A, B = np.array(dyn.A, float), np.array(dyn.B, float)
    E, C = np.array(dyn.E_rdot, float), np.array(dyn.C, float)
    answer = _bisect_decay(joint_program(A, B, E, 300.0))
    closed = A + B @ answer.K
    spectral_limit = -2 * np.max(np.linalg.eigvals(closed).real)
    assert answer.decay < spectral_limit  # no quadratic V decays faster than the spectrum
    program = BoundedRealProgram(closed, E, C)
    _, check = program.solve_checked(0.9 * answer.decay)
    assert check is not None and check.holds  # certified (exact a posteriori check)
    assert float(check.decay) < spectral_limit


def test_hopper_lmi_gamma_is_no_larger_than_the_hand_tuned_gains() -> None:
    dyn, K_hand = _hopper_open_loop()
    A, B, E = np.array(dyn.A, float), np.array(dyn.B, float), np.array(dyn.E_rdot, float)
    effort = 1.01 * np.linalg.norm(K_hand, 2)  # the hand gains satisfy the stated bound
    decay = 2.0
    hand = joint_program(A, B, E, effort, fixed_gain=K_hand)(decay)
    synthesized = joint_program(A, B, E, effort)(decay)
    assert hand.gamma is not None and synthesized.gamma is not None
    assert synthesized.gamma <= hand.gamma * (1 + 1e-6)
