"""The zero-order-hold closed loop and validation at the declared sample time."""

from __future__ import annotations

import re

import numpy as np
import pytest
import sympy as sp
from scipy.interpolate import interp1d

from romsynth.certificate.subrecords import SampledRecord, ValidationRecord
from romsynth.filters.problem import problem_filter
from romsynth.pipeline.certify import CertifyOptions, certify
from romsynth.simulation.closed_loop import build_closed_loop, simulate, simulate_sampled
from romsynth.spec.build import load_problem_text
from romsynth.validation.runs import Claim, validate

from helpers import validated
from helpers.problems import double_integrator_text, edited

CONTROL = "  control: [-K*(vx - r1) + r1_ff, -K*(vy - r2) + r2_ff]"
FILTER_LINE = re.compile(r"^  filter: .*$", re.MULTILINE)
K, KD = 4.0, np.array([1.0, 0.5])
X0 = np.array([0.0, 0.2, -0.3, 0.1])


def with_sample_time(text: str, period: str) -> str:
    """``text`` with ``interface.sample_time: period`` declared after its control law."""
    return edited(text, (CONTROL, f"{CONTROL}\n  sample_time: {period}"))


@pytest.fixture(scope="module")
def free_loop():
    """The double integrator with kappa = kappa_d = (1, 0.5) exactly (QP filter, the
    obstacle far away): u = -K (v - kd), r_ff = 0, a linear loop with a known answer."""
    text, count = FILTER_LINE.subn("  filter: {kind: qp}", double_integrator_text())
    assert count == 1, "expected one safety.filter line"
    text = edited(
        text,
        ("desired: [kg*(xg - y1), kg*(yg - y2)]", "desired: [1, 0.5]"),
        ("  xo: 2 ", "  xo: 40 "),
    )
    problem = load_problem_text(text, "di_free.yaml")
    return build_closed_loop(problem, problem_filter(problem))


def test_a_black_box_interface_is_held_the_same_way(free_loop) -> None:
    def law(x, r, r_ff):
        return -K * (x[2:] - r) + r_ff

    boxed = build_closed_loop(free_loop.problem, free_loop.rom_filter, black_box=law)
    declared = simulate_sampled(free_loop, X0, 1.0, 0.2, rtol=1e-11, atol=1e-13)
    held = simulate_sampled(boxed, X0, 1.0, 0.2, rtol=1e-11, atol=1e-13)
    assert np.max(np.abs(held.x - declared.x)) < 1e-9


def exact_zoh(t: np.ndarray, period: float) -> np.ndarray:
    """The held loop's exact states at ``t``: u_k = -K (v_k - kd) constant over a period,
    so v_(k+1) - kd = (1 - K T)(v_k - kd) and p grows by T v_k + T^2 u_k / 2."""
    out = np.empty((len(t), 4))
    for i, ti in enumerate(t):
        k = min(int(np.floor(ti / period + 1e-9)), int(round(ti / period)))
        p, v = X0[:2].copy(), X0[2:].copy()
        for _ in range(k):
            u = -K * (v - KD)
            p, v = p + period * v + period**2 / 2 * u, v + period * u
        s = ti - k * period
        u = -K * (v - KD)
        out[i] = np.concatenate([p + s * v + s**2 / 2 * u, v + s * u])
    return out


def test_a_coarse_hold_matches_the_exact_discrete_solution(free_loop) -> None:
    # K T = 0.8: the error shrinks by 1 - K T = 0.2 per period instead of e^(-0.8) = 0.45
    period = 0.2
    run = simulate_sampled(free_loop, X0, 3.0, period, rtol=1e-11, atol=1e-13)
    assert run.t[0] == 0 and run.end_time == pytest.approx(3.0) and not run.left_workspace
    assert np.max(np.abs(run.x - exact_zoh(run.t, period))) < 1e-8
    continuous = simulate(free_loop, X0, 3.0, rtol=1e-11, atol=1e-13)
    gap = np.abs(interp1d(continuous.t, continuous.x, axis=0)(run.t) - run.x)
    assert np.max(gap) > 0.02  # visibly another loop
    assert run.extra["sample_time"] == period
    assert np.allclose(run.y, run.x[:, :2])


def test_a_tiny_hold_converges_to_the_continuous_loop(free_loop) -> None:
    continuous = simulate(free_loop, X0, 2.0, rtol=1e-11, atol=1e-13)
    gaps = []
    for period in (1e-2, 1e-3):
        run = simulate_sampled(free_loop, X0, 2.0, period, rtol=1e-11, atol=1e-13)
        gaps.append(np.max(np.abs(interp1d(continuous.t, continuous.x, axis=0)(run.t) - run.x)))
    assert gaps[1] < 1e-3
    assert 5 < gaps[0] / gaps[1] < 20  # first order in T, as a hold is


def test_the_grid_has_points_between_samples(free_loop) -> None:
    run = simulate_sampled(free_loop, X0, 1.0, 0.1, rtol=1e-9, atol=1e-11)
    per_period = np.sum((run.t > 0) & (run.t <= 0.1 + 1e-12))
    assert per_period >= 4


@pytest.fixture(scope="module")
def sampled_certificate():
    """The double integrator certified and validated with interface.sample_time = 1/5."""
    problem = load_problem_text(with_sample_time(double_integrator_text(), "1/5"), "di_T.yaml")
    assert problem.interface.sample_time is not None
    options = CertifyOptions(validation_starts=4, validation_horizon=4.0)
    return validated(problem, options)


def test_validate_fills_the_sampled_record(sampled_certificate) -> None:
    cert = sampled_certificate
    assert cert.status == "certified", cert.summary
    sampled = cert.validation.sampled
    assert isinstance(sampled, SampledRecord)
    assert sampled.sample_time == pytest.approx(0.2)
    assert sampled.runs == cert.validation.runs > 0
    assert sampled.worst_h_margin is not None and sampled.seconds > 0
    record = ValidationRecord.model_validate(cert.validation.model_dump())
    SampledRecord.model_validate(record.sampled.model_dump())


def test_a_sampled_violation_does_not_refute() -> None:
    # K T = 2.4 > 2: the held loop is unstable, the continuous one certified
    text = with_sample_time(double_integrator_text(), "3/5")
    problem = load_problem_text(text, "di_unstable.yaml")
    cert = certify(problem)
    assert cert.status == "certified", cert.summary
    P = np.array(cert.matrices.P.rows, dtype=float)
    constants = [cert.constant(n).value for n in ("beta", "mu", "c")]
    vx, vy, r1, r2 = sp.symbols("vx vy r1 r2", real=True)
    claim = Claim((vx - r1, vy - r2), P, *constants)
    start = (np.array([0.0, 0.2, 0.5, 0.0]),)
    result = validate(
        problem, problem_filter(problem), claim, starts=2, horizon=4.0, extra_starts=start
    )
    assert not result.refuted and result.sampled is not None
    assert result.sampled.violations
    assert any("zero-order hold" in note for note in result.notes)
    record = result.record()
    SampledRecord.model_validate(record["sampled"])
    assert "traces" not in record
