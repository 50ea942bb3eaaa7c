"""The local LMI route: a sector-bounded remainder kept inside the LMI (S-procedure)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import pytest

from romsynth.certificate.explain import guarantee_sentence
from romsynth.certificate.records import status_sentence
from romsynth.pipeline.certify import CertifyOptions, certify
from romsynth.routes.local import SectorBounds
from romsynth.spec import load_problem, load_problem_text
from romsynth.verify import verify

from helpers import PROBLEMS, validated
from helpers.problems import CUBIC_LOOP, cubic_loop_lmi

CUBIC = CUBIC_LOOP


def test_cubic_loop_gets_the_analytic_local_decay_rate(tmp_path) -> None:
    cert = certify(load_problem(CUBIC))
    assert cert.status == "certified", cert.summary
    L = cert.constant("L")
    assert L.label == "interval" and L.value == pytest.approx(0.25, rel=1e-6)  # b^2
    assert cert.constant("lambda").value == pytest.approx(2 * (2 - 0.25), rel=1e-3)
    path = tmp_path / "certificate.json"
    path.write_text(cert.to_json())
    assert verify(path, CUBIC).ok


def test_the_exact_route_refuses_the_cubic_loop_and_names_the_term() -> None:
    cert = certify(load_problem_text(cubic_loop_lmi(), "cubic_lmi.yaml"))
    condition = cert.condition("linear_error_dynamics")
    assert not condition.holds and "**3" in condition.detail


@dataclass(frozen=True)
class _FakeBound:
    upper: float
    lower: float = 0.01
    ratio: float = 1.0
    reason: str = ""


def test_a_too_small_sector_bound_is_rejected_by_verify_and_refuted(tmp_path, monkeypatch) -> None:
    # K = 1 and |e| <= 2: the true sector is b^2 = 4 and the loop diverges for |e| > 1
    text = (
        CUBIC.read_text()
        .replace("parameters: {K: 2}", "parameters: {K: 1}")
        .replace("bound: 0.5", "bound: 2")
    )
    source = tmp_path / "cubic_wide.yaml"
    source.write_text(text)
    monkeypatch.setattr(
        "romsynth.routes.local.sector_bound", lambda dyn: SectorBounds(_FakeBound(0.01), None)
    )
    options = CertifyOptions(validation_starts=6, validation_horizon=4.0)
    cert = validated(load_problem(source), options)
    assert cert.constant("L").value == pytest.approx(0.01)
    assert cert.status == "refuted", cert.summary
    assert cert.validation.violations
    forged = tmp_path / "certificate.json"
    # the forger restores every sentence a certified certificate has
    data = json.loads(cert.to_json())
    data["status"] = "certified"
    data["summary"] = status_sentence(
        "certified", cert.conditions, cert.route, cert.strength, cert.validation
    )
    data["guarantee"] = guarantee_sentence(Fraction(cert.constant("c").exact))
    forged.write_text(json.dumps(data))
    report = verify(forged, source)
    assert not report.ok
    assert "sector_bound" in [c.key for c in report.checks if not c.holds]


QUADROTOR = PROBLEMS / "quadrotor.yaml"


def test_quadrotor_local_error_dynamics_on_the_quaternion_chart() -> None:
    from romsynth.model.symbolic import derive_model
    from romsynth.routes.local import local_error_dynamics

    dyn = local_error_dynamics(derive_model(load_problem(QUADROTOR)))
    assert dyn.names == ("ev1", "ev2", "ez", "evz", "ax", "ay", "az")
    assert dyn.w_kind == "rdot_and_rff" and dyn.phi_depends_on_w
    A = np.array(dyn.A, dtype=float)
    # linearised cascade: tilt -> 2 g horizontal acceleration, kR/2 attitude rate
    assert A[0, 5] == pytest.approx(2 * 9.81) and A[1, 4] == pytest.approx(-2 * 9.81)
    # kv = 2, kR = 1: the horizontal modes are s^2 + s + 2 = 0 (Re = -1/2), yaw -2
    eig = np.linalg.eigvals(A)
    assert max(eig.real) == pytest.approx(-0.5, abs=1e-9)
    assert sorted(np.round(eig.real, 9))[:3] == pytest.approx([-2.0, -2.0, -2.0])


def test_a_chart_that_is_not_invariant_is_refused() -> None:
    text = QUADROTOR.read_text().replace(
        "chart: {qw: sqrt(1 - qx**2 - qy**2 - qz**2)}", "chart: {qw: 1 - qx**2 - qy**2 - qz**2}"
    )
    cert = certify(load_problem_text(text, "bad_chart.yaml"))
    failing = cert.condition("linear_error_dynamics")
    assert not failing.holds and "not invariant" in failing.detail


def test_the_plain_quadrotor_fails_the_gain_precondition_with_its_numbers() -> None:
    cert = certify(load_problem(QUADROTOR))
    assert cert.status == "not_certified"
    decay = cert.condition("decay_above_alpha")
    assert not decay.holds and decay.value == pytest.approx(1.0, abs=1e-9)
    assert "alpha = 1" in decay.detail


def test_joint_sector_lmi_is_checked_exactly_with_its_sector_bounds() -> None:
    from romsynth.routes.sector import JointSectorProgram, check_joint_sector_solution

    A, E, C = -4 * np.eye(2), np.hstack([-np.eye(2), np.eye(2)]), np.eye(2)
    program = JointSectorProgram(A, E, C, 0.12, 0.005)
    answer, check = program.solve_checked(3.0)
    assert check is not None and check.holds and check.sector_w == pytest.approx(0.005)
    # without a remainder, z_i' = -4 z_i + e_i'w with ||e_i||^2 = 2 and P >= I give the
    # bounded-real gamma = ||e_i||^2 / (2 * 4 - lambda) = 2/5; the sector terms add a little
    assert 0.4 <= answer.gamma <= 0.45
    # the same answer does not prove the LMI for a sector bound ten times larger
    assert not check_joint_sector_solution(answer, A, E, C, 1.2, 0.005).holds
