"""A start box X0 (issue 21, item 1c): Theorem 2's start hypothesis for the whole box.

One certify run of problems/variants/double_integrator_box.yaml (the double integrator
with X0 = [-0.1, 0.1] x [0.1, 0.3] x [0.4, 0.6] x [-0.1, 0.1]) is shared by the module;
the failing boxes re-run only the start condition on that run's products, with the same
simulation function, beta, c and mu. Known numbers: V = e'Pe with e = v - kappa(p), so a
dense sample of X0 gives a lower bound of sup V that the certified upper bound must reach,
and inf over X0 of h(pi(x)) for the disc of radius 0.5 at (2, 0) is h at the box point
nearest (2, 0).
"""

from __future__ import annotations

import dataclasses
import itertools
from fractions import Fraction as F

import numpy as np
import pytest
import sympy as sp

from romsynth.certificate import explain
from romsynth.pipeline.certify import CertifyOptions, certify_run
from romsynth.report.validation import nominal_sentence
from romsynth.simulation.starts import declared_starts, nominal_start
from romsynth.spec import load_problem
from romsynth.theorem.setting import Setting
from romsynth.theorem.start import start_condition

from helpers import PROBLEMS

BOX = PROBLEMS / "variants" / "double_integrator_box.yaml"


@pytest.fixture(scope="module")
def run():
    result = certify_run(load_problem(BOX), CertifyOptions())
    assert result.certificate.status == "certified", result.certificate.summary
    return result


def _box(*pairs) -> tuple:
    return tuple((sp.Rational(lo), sp.Rational(hi)) for lo, hi in pairs)


def _exact(run, name: str) -> F:
    return F(run.certificate.constant(name).exact)


def _condition(run, box):
    """start_in_W for ``box`` on the run's products (as the theorem stage computes it)."""
    ctx = run.context
    start = dataclasses.replace(ctx.problem.start, point=None, box=box)
    problem = dataclasses.replace(ctx.problem, start=start)
    s = Setting(problem, ctx.model, ctx.rom_filter, ctx.dynamics, ctx.options, print, print)
    o = ctx.theorem.final.outcome
    v0 = o.function.start_value(s)
    [condition] = start_condition(s, v0, o.beta.beta, o.c, o.mu, o.function)
    return condition


def _samples(run, box, n: int = 11):
    """h(pi(x)) and V(x) on an n^4 grid of the box (floats, corners included)."""
    ctx = run.context
    y = list(ctx.problem.rom.states)
    kappa = sp.lambdify(y, list(ctx.rom_filter.kappa), "numpy")
    h = sp.lambdify(y, ctx.rom_filter.h, "numpy")
    grid = [np.linspace(float(lo), float(hi), n) for lo, hi in box]
    x = np.array(list(itertools.product(*grid)))
    r = np.array(kappa(x[:, 0], x[:, 1]), dtype=float).T
    e = x[:, 2:] - r
    P = np.array(run.certificate.matrices.P.rows)
    return h(x[:, 0], x[:, 1]), np.einsum("ki,ij,kj->k", e, P, e)


def test_the_box_is_certified_for_the_whole_box(run) -> None:
    c = run.certificate.condition("start_in_W")
    assert c.holds and c.label == "interval" and c.title == explain.START_BOX
    h0, v0 = F(c.exact["h0_lower"]), F(c.exact["V0_upper"])
    beta, mu, inflation = _exact(run, "beta"), _exact(run, "mu"), _exact(run, "c")
    # the nearest box point to the disc centre (2, 0) is (0.1, 0.1): 1.9^2 + 0.1^2 - 0.5^2
    exact_inf = F(19, 10) ** 2 + F(1, 10) ** 2 - F(1, 4)
    assert exact_inf == F(337, 100)
    assert exact_inf - F(1, 1000) < h0 <= exact_inf
    value = h0 - v0 / mu + inflation
    assert F(c.exact["value"]) == value > 3
    assert F(c.exact["margin"]) == min(value, beta - v0)
    assert v0 <= beta
    assert "B(x) + c >= 3.1" in c.detail


def test_the_bounds_hold_on_a_dense_sample_of_the_box(run) -> None:
    c = run.certificate.condition("start_in_W")
    h0, v0 = F(c.exact["h0_lower"]), F(c.exact["V0_upper"])
    mu, beta = float(_exact(run, "mu")), float(_exact(run, "beta"))
    h, V = _samples(run, run.context.problem.start.box)
    assert h.min() == pytest.approx(3.37, abs=1e-12) and float(h0) <= h.min()
    assert V.max() <= float(v0) <= 1.05 * V.max()  # sampled sup V ~ 0.2517
    B = h - V / mu  # c = 0: every sampled start lies in W and in Omega_beta
    assert B.min() >= float(c.value) > 0 and V.max() <= beta


def test_a_box_reaching_into_the_obstacle_leaves_w(run) -> None:
    c = _condition(run, _box(("1.4", "1.6"), ("-0.1", "0.1"), ("0.4", "0.6"), ("-0.1", "0.1")))
    assert not c.holds and c.label == "interval"
    assert "the start box leaves W" in c.detail and "px = 1.6" in c.detail
    assert "h(pi(x)) <= -0.09" in c.detail  # (1.6 - 2)^2 - 0.25, exactly
    assert c.value <= -0.09 and c.margin == c.value


def test_a_box_whose_v_exceeds_beta_leaves_omega_beta(run) -> None:
    box = _box(("-0.1", "0.1"), ("0.1", "0.3"), ("2.9", "3.1"), ("-0.1", "0.1"))
    c = _condition(run, box)
    assert not c.holds and "the start box leaves Omega_beta" in c.detail
    beta = float(_exact(run, "beta"))
    assert f"beta = {beta:.6g}" in c.detail
    # the point named is the box point nearest the disc (px, py) at the centre's velocities
    assert "x = (px = 0.1, py = 0.1, vx = 3, vy = 0)" in c.detail
    _, V = _samples(run, _box(("0.1", "0.1"), ("0.1", "0.1"), ("3", "3"), ("0", "0")), n=1)
    assert beta - c.value == pytest.approx(V[0], rel=1e-6)  # the margin is V(x) - beta there
    _, V = _samples(run, box, n=5)
    assert 0 < -c.value <= V.max() - beta


def test_a_box_sticking_out_of_y_leaves_the_workspace(run) -> None:
    c = _condition(run, _box(("-1.2", "-0.8"), ("0.1", "0.3"), ("0.4", "0.6"), ("-0.1", "0.1")))
    assert not c.holds and "leaves the workspace Y" in c.detail
    assert "y1 = pi(x) is -1.2, outside Y's [-1, 5]" in c.detail


@pytest.mark.slow  # about 11 s of branch and bound; the other failing boxes run by default
def test_a_box_that_is_only_not_proved_names_the_failing_bound(run) -> None:
    # inf h (at px = 0.7) and sup V (at px = -0.9, vx = -0.4) sit at different corners: the
    # sampled B stays positive, the separate bounds do not prove it
    box = _box(("-0.9", "0.7"), ("-0.1", "0.1"), ("-0.4", "-0.2"), ("-0.1", "0.1"))
    c = _condition(run, box)
    assert not c.holds and c.label == "interval"
    h0, v0 = F(c.exact["h0_lower"]), F(c.exact["V0_upper"])
    mu, inflation = _exact(run, "mu"), _exact(run, "c")
    assert h0 <= F(144, 100) and F(c.exact["value"]) == h0 - v0 / mu + inflation < 0
    h, V = _samples(run, box, n=9)
    assert (h - V / float(mu)).min() > 0  # sampled: the box may well lie in W
    assert "not proved for the whole box" in c.detail and "short of B + c >= 0 by" in c.detail


def test_validation_starts_of_a_box_are_its_centre_and_corners(run) -> None:
    problem = run.context.problem
    starts = declared_starts(problem)
    assert len(starts) == 1 + 16
    assert np.allclose(starts[0], [0, 0.2, 0.5, 0])
    assert np.allclose(nominal_start(problem), starts[0])
    assert {tuple(np.round(s, 9)) for s in starts[1:]} == set(
        itertools.product((-0.1, 0.1), (0.1, 0.3), (0.4, 0.6), (-0.1, 0.1))
    )


def test_the_report_says_where_the_nominal_run_of_a_box_starts(run) -> None:
    from romsynth.certificate.subrecords import NominalRecord

    record = NominalRecord(
        horizon=10.0, left_workspace=False, left_at=None, end=[4.0, 0.3], goal=[4.0, 0.3],
        goal_tolerance=0.1, goal_distance=0.01, reached_goal=True, reached_at=8.0,
    )  # fmt: skip
    assert "from the centre of the start box" in nominal_sentence(record, run.context.problem)


def test_an_obstacle_box_is_not_certified_end_to_end(tmp_path) -> None:
    text = BOX.read_text().replace(
        "box: [[-0.1, 0.1], [0.1, 0.3], [0.4, 0.6], [-0.1, 0.1]]",
        "box: [[1.4, 1.6], [-0.1, 0.1], [0.4, 0.6], [-0.1, 0.1]]",
    )
    path = tmp_path / "obstacle_box.yaml"
    path.write_text(text)
    cert = certify_run(load_problem(path), CertifyOptions()).certificate
    assert cert.status == "not_certified"
    c = cert.condition("start_in_W")
    assert not c.holds and "the start box leaves W" in c.detail


def test_a_box_takes_a_horizon_and_its_irrational_ends_are_rounded_outward(tmp_path):
    text = BOX.read_text().replace("[0.1, 0.3]", "[0.1, sqrt(2)/4]")
    text = text.replace("  goal: [xg, yg]", "  goal: [xg, yg]\n  horizon: 12", 1)
    path = tmp_path / "box.yaml"
    path.write_text(text)
    p = load_problem(path)
    assert p.start.horizon == 12
    lo, hi = p.start.box[1]
    assert lo == sp.Rational(1, 10) and hi.is_Rational
    assert sp.sqrt(2) / 4 < hi < sp.sqrt(2) / 4 + sp.Rational(1, 10**70)
