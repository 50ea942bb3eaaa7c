"""The empirical route and the paper's Remark for black-box interfaces (evidence, not proof)."""

from __future__ import annotations

import numpy as np
import pytest

from romsynth.pipeline.certify import CertifyOptions, certify
from romsynth.pipeline.sweep import remark_procedure
from romsynth.spec import load_problem, load_problem_text

from helpers import PROBLEMS
from helpers.problems import (
    DOUBLE_INTEGRATOR,
    double_integrator_black_box,
    double_integrator_empirical,
)

OPTIONS = CertifyOptions(validation_starts=12, validation_horizon=6.0)


def test_empirical_decay_agrees_with_the_lmi_within_its_confidence() -> None:
    lmi = certify(load_problem(DOUBLE_INTEGRATOR))
    emp = certify(load_problem_text(double_integrator_empirical(), "di_emp.yaml"), OPTIONS)
    assert emp.status == "empirical", emp.summary
    lam = lmi.constant("lambda").value
    detail = emp.condition("lyap2").detail
    low, high = (float(v) for v in detail.split("interval [")[1].rstrip("]").split(", "))
    assert low <= lam <= high
    assert {c.label for c in emp.conditions} >= {"empirical"}
    assert "evidence" in emp.guarantee


def black_box_velocity_tracker(x, r, r_ff):
    """A user's trusted interface: u = -4 (v - r) + r_ff, written in Python."""
    return -4.0 * (np.asarray(x)[2:4] - r) + r_ff


BLACK_BOX = double_integrator_black_box("velocity tracker from the vendor", route="empirical")


def test_black_box_interface_gets_an_empirical_certificate() -> None:
    problem = load_problem_text(BLACK_BOX, "bb.yaml")
    cert = certify(problem, OPTIONS, black_box=black_box_velocity_tracker)
    assert cert.status == "empirical", cert.summary
    assert cert.constant("lambda").value == pytest.approx(8.0, rel=0.05)


def test_black_box_without_its_callable_is_not_certified() -> None:
    cert = certify(load_problem_text(BLACK_BOX, "bb.yaml"), OPTIONS)
    assert cert.status == "not_certified"
    assert "--interface" in cert.condition("black_box_given").detail


def test_remark_procedure_raises_alpha_until_the_quadrotor_is_unsafe() -> None:
    steps = remark_procedure(load_problem(PROBLEMS / "quadrotor.yaml"), steps=10, horizon=12.0)
    assert all(step.safe for step in steps[:-1]) and not steps[-1].safe
    assert 1.0 < steps[-2].alpha < steps[-1].alpha < 2.5


def test_quadrotor_starts_are_sampled_on_the_unit_quaternion_manifold() -> None:
    from romsynth.simulation.starts import StartMap

    problem = load_problem(PROBLEMS / "quadrotor.yaml")
    expressions = tuple(c.expr for c in problem.certificate.error_coordinates)
    start_map = StartMap(problem, expressions)
    assert start_map.ok, start_map.reason
    rng = np.random.default_rng(3)
    for _ in range(50):
        y, r = rng.uniform(-2, 2, 2), rng.uniform(-1, 1, 2)
        z = rng.uniform(-1, 1, 7) * np.array([1, 1, 0.5, 0.5, 0.25, 0.25, 0.25])
        x = start_map(y, z, r)
        q = x[3:7]
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12) and q[0] > 0
        assert x[0:2] == pytest.approx(y) and x[7:9] == pytest.approx(z[:2] + r)
        assert x[4:7] == pytest.approx(z[4:7])


def test_quadrotor_empirical_route_runs_on_the_chart_and_says_why_it_fails() -> None:
    text = (PROBLEMS / "quadrotor.yaml").read_text().replace("route: local", "route: empirical")
    text = text.replace("  disturbance_bound: 6\n", "").replace("alpha: 1\n", "alpha: 0.5\n")
    cert = certify(load_problem_text(text, "quad_emp.yaml"), CertifyOptions())
    assert cert.condition("lyap2").label == "empirical"
    assert cert.status == "not_certified"  # c far above the obstacle scale
    assert not cert.condition("region_closure").holds
