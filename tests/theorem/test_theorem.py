"""Theorem 2 arithmetic: the gain condition, mu_max, the inflation and the beta fixed point."""

from __future__ import annotations

from fractions import Fraction as F

import pytest

from romsynth.theorem import arithmetic as thm


def test_gain_condition_and_its_two_readings() -> None:
    rho, lam, alpha, eps = F(1), F(8), F(1), F(20)
    mu = thm.mu_max(rho, lam, alpha, eps)
    assert mu == F(7, 5)  # 4 rho (lambda - alpha) / eps
    assert thm.gain_condition_margin(rho, lam, alpha, eps, mu) == 0
    assert thm.alpha_max(rho, lam, mu, eps) == alpha
    assert thm.gain_condition_margin(rho, lam, alpha, eps, mu * 2) < 0


def test_inflation_formula() -> None:
    # c = (sigma delta^2 / 4 + iota / mu) / alpha
    assert thm.inflation(F(2), F(1, 2), F(1, 10), F(4), F(1, 2)) == (F(1) / 4 + F(1, 5)) / 2
    assert thm.inflation(F(1), F(1), F(1, 10), None, F(7)) == F(1, 10)  # sigma omitted


def test_beta_fixed_point_is_the_analytic_one() -> None:
    # sqrt(beta) > sqrt(gamma/lambda) (u0 + u1 sqrt(beta)) has the edge
    # s_min = sqrt(gamma) u0 / (sqrt(lambda) - sqrt(gamma) u1) = 0.5 for these numbers
    model = thm.DisturbanceModel(F(1), F(2))
    choice = thm.choose_beta(model, F(1, 4), F(4))
    assert choice.feasible and choice.small_gain == pytest.approx(0.5)
    assert float(choice.s) == pytest.approx(1.05 * 0.5, rel=1e-9)
    wbar = model.wbar(choice.s)
    assert choice.beta * 4 > F(1, 4) * wbar * wbar  # exact


def test_beta_small_gain_failure_names_the_numbers() -> None:
    choice = thm.choose_beta(thm.DisturbanceModel(F(1), F(5)), F(1), F(4))
    assert not choice.feasible and "small-gain failure" in choice.reason
    assert "gamma = 1" in choice.reason and "u1 = " in choice.reason


def test_beta_too_large_for_the_domain_is_refused() -> None:
    choice = thm.choose_beta(thm.DisturbanceModel(F(1), F(2)), F(1, 4), F(4), maximum=F(1, 10))
    assert not choice.feasible and "Omega_beta fits" in choice.reason
