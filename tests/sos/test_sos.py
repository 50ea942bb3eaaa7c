"""The SOS layer: exact polynomials, Newton bases, exact Gram checks, SOS bounds.

Every claimed proof is re-verified here by code independent of romsynth.sos.check: sympy
expands m'Gm and compares it with p, and sympy decides G PSD exactly.
"""

from __future__ import annotations

import itertools
import time
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp

from romsynth.sos.basis import in_newton_polytope, monomials, newton_basis
from romsynth.sos.bounds import sos_upper_bound
from romsynth.sos.check import (
    SDP_CHECK,
    check_gram,
    is_psd_exact,
    sos_decomposition,
)
from romsynth.sos.polynomials import LinearPolynomial, RationalPolynomial
from romsynth.sos.program import SosProgram

x, y, u, v = sp.symbols("x y u v", real=True)

PARRILO = 2 * x**4 + 2 * x**3 * y - x**2 * y**2 + 5 * y**4  # Parrilo (2003), Example 3.5
MOTZKIN = x**4 * y**2 + x**2 * y**4 - 3 * x**2 * y**2 + 1


def monomial_expr(variables, alpha):
    return sp.Mul(*[s**e for s, e in zip(variables, alpha, strict=True)])


def assert_proof_is_true(expr, variables, proof):
    """Independent re-check: m'Gm == p exactly (sympy) and G PSD exactly (sympy)."""
    assert proof.holds and proof.label == SDP_CHECK
    m = sp.Matrix([monomial_expr(variables, a) for a in proof.basis])
    G = sp.Matrix([[sp.Rational(q.numerator, q.denominator) for q in row] for row in proof.gram])
    assert G == G.T
    assert sp.expand((m.T * G * m)[0] - expr) == 0
    assert G.is_positive_semidefinite
    if proof.margin > 0:
        shift = sp.Rational(proof.margin.numerator, proof.margin.denominator)
        assert (G - shift * sp.eye(G.shape[0])).is_positive_semidefinite


# -- polynomials --------------------------------------------------------------------------


def test_rational_polynomial_round_trip_and_arithmetic():
    p = RationalPolynomial.from_sympy(sp.Rational(1, 3) * x**2 * y - 2 * y + 5, (x, y))
    assert p.coefficient((2, 1)) == Fraction(1, 3)
    assert p.degree == 3 and p.min_degree == 0
    assert sp.expand(p.to_sympy() - (sp.Rational(1, 3) * x**2 * y - 2 * y + 5)) == 0
    q = RationalPolynomial.from_sympy(x - y, (x, y))
    assert sp.expand((p * q).to_sympy() - p.to_sympy() * (x - y)) == 0
    assert sp.expand(p.diff(0).to_sympy() - sp.diff(p.to_sympy(), x)) == 0
    lifted = p.lift((x, u, y))
    assert lifted.coefficient((2, 0, 1)) == Fraction(1, 3)
    assert p.evaluate([Fraction(3), Fraction(1)]) == Fraction(6)


@pytest.mark.parametrize(
    "expr, message",
    [
        (x**2 + 0.5 * y, "rational coefficients"),
        (sp.sqrt(2) * x, "rational coefficients"),
        (sp.sin(x), "not a polynomial"),
        (1 / x, "not a polynomial"),
        (x * sp.Symbol("a"), "not variables"),
    ],
)
def test_rational_polynomial_refuses_non_rational_polynomials(expr, message):
    with pytest.raises(ValueError, match=message):
        RationalPolynomial.from_sympy(expr, (x, y))


def test_linear_polynomial_evaluates_exactly():
    V = LinearPolynomial.from_block((x, y), "V", [(2, 0), (0, 2)])
    p = V.times(RationalPolynomial.from_sympy(x + 1, (x, y))).times_parameter("lam")
    value = p.evaluate({"V": [Fraction(1), Fraction(2)]}, {"lam": Fraction(1, 2)})
    assert sp.expand(value.to_sympy() - sp.Rational(1, 2) * (x**2 + 2 * y**2) * (x + 1)) == 0
    with pytest.raises(ValueError, match="already multiplied"):
        p.times_parameter("other")


# -- bases ---------------------------------------------------------------------------------


def test_newton_polytope_shrinks_the_motzkin_basis():
    support = RationalPolynomial.from_sympy(MOTZKIN, (x, y)).support
    full = monomials(2, 0, 3)
    assert len(full) == 10
    assert newton_basis(support) == ((0, 0), (1, 1), (2, 1), (1, 2))


def test_diagonal_pruning_drops_a_monomial_the_polytope_keeps():
    # x^4 y^2 + x^2 y^4 + 1: xy is in half the Newton polytope, but x^2 y^2 is neither in
    # the support nor a product of two other basis monomials, so it is pruned.
    support = RationalPolynomial.from_sympy(x**4 * y**2 + x**2 * y**4 + 1, (x, y)).support
    assert newton_basis(support) == ((0, 0), (2, 1), (1, 2))


def test_lower_dimensional_polytope_of_a_form():
    # A quartic form: its support lies in the hyperplane alpha_1 + alpha_2 + alpha_3 = 4.
    p = RationalPolynomial.from_sympy((x**2 + y**2 + u**2) ** 2 + x * y * u**2, (x, y, u))
    assert newton_basis(p.support) == monomials(3, 2, 2)
    sparse = RationalPolynomial.from_sympy(x**4 + y**4, (x, y, u))  # a segment in 3-space
    assert newton_basis(sparse.support) == ((2, 0, 0), (1, 1, 0), (0, 2, 0))


def test_hull_and_lp_membership_agree():
    rng = np.random.default_rng(3)
    for _ in range(5):
        support = {tuple(int(e) for e in rng.integers(0, 5, 3)) for _ in range(9)}
        cands = list(itertools.product(range(5), repeat=3))
        assert in_newton_polytope(support, cands, "hull") == in_newton_polytope(
            support, cands, "lp"
        )


# -- exact PSD test ------------------------------------------------------------------------


def test_exact_psd_test_handles_singular_and_indefinite_matrices():
    assert is_psd_exact([[1, -1], [-1, 1]]) == (True, 1)
    assert is_psd_exact([[2, 0], [0, 3]]) == (True, 0)
    assert is_psd_exact([[1, 2], [2, 1]])[0] is False
    assert is_psd_exact([[0, 1], [1, 0]])[0] is False
    assert is_psd_exact([[0, 0], [0, 0]]) == (True, 2)
    eps = Fraction(1, 10**30)
    assert is_psd_exact([[1, 0], [0, -eps]])[0] is False
    assert is_psd_exact([[2, 0], [0, 3]], shift=Fraction(2)) == (True, 1)
    assert is_psd_exact([[2, 0], [0, 3]], shift=Fraction(2) + eps)[0] is False


# -- SOS decompositions --------------------------------------------------------------------


def test_parrilo_example_is_certified_exactly():
    result = sos_decomposition(PARRILO, (x, y))
    assert result.holds and result.proof.method == "margin"
    assert result.proof.margin > 0
    assert_proof_is_true(PARRILO, (x, y), result.proof)
    squares = result.squares()
    assert (
        sp.expand(sum(sp.Rational(d.numerator, d.denominator) * q**2 for d, q in squares) - PARRILO)
        == 0
    )


def test_motzkin_polynomial_is_not_certified():
    result = sos_decomposition(MOTZKIN, (x, y))
    assert not result.holds
    assert result.label == "numerical only"
    assert result.eigenvalue_margin is not None and result.eigenvalue_margin < -1e-3


def test_singular_gram_matrix_is_handled_honestly():
    expr = (x**2 - y**2) ** 2  # its Gram matrix in (x^2, xy, y^2) is unique and singular
    for solver in ("clarabel", "scs"):
        result = sos_decomposition(expr, (x, y), solver=solver)
        assert result.proof.margin_test is False  # the raw answer is not interior
        if result.holds:  # what is claimed must be exactly true
            assert result.proof.method == "rounding"
            assert result.proof.nullity >= 1
            assert_proof_is_true(expr, (x, y), result.proof)
    # The rounding route does prove it (clarabel's answer rounded to 1/2^20 or coarser).
    assert sos_decomposition(expr, (x, y), solver="clarabel").holds


def test_check_gram_refuses_a_wrong_matrix():
    p = RationalPolynomial.from_sympy(PARRILO, (x, y))
    basis = ((2, 0), (1, 1), (0, 2))
    wrong = np.eye(3)  # PSD but far from matching p
    proof = check_gram(p, basis, wrong)
    assert not proof.holds and proof.gram is None
    missing = check_gram(p, ((1, 0), (0, 1)), np.eye(2))  # basis cannot produce quartics
    assert not missing.holds and "not products" in missing.detail


def test_random_sos_polynomial_in_four_variables():
    rng = np.random.default_rng(0)
    zs = (x, y, u, v)
    ms = [sp.Integer(1), *zs] + [a * b for a, b in itertools.combinations_with_replacement(zs, 2)]
    expr = sp.expand(
        sum(
            sum(int(c) * m for c, m in zip(rng.integers(-3, 4, len(ms)), ms, strict=True)) ** 2
            for _ in range(len(ms))
        )
    )
    result = sos_decomposition(expr, zs)
    assert_proof_is_true(expr, zs, result.proof)


# -- bounds ------------------------------------------------------------------------------


def test_sos_upper_bound_over_a_box_is_sound_and_tight():
    expr = x * y - x**2 * y**2 + x / 2 - y**3 / 3
    box = [(-1, 1), (-1, sp.Rational(3, 2))]
    result = sos_upper_bound(expr, (x, y), box)
    assert result.holds and result.label == SDP_CHECK and result.margin > 0
    f = sp.lambdify((x, y), expr)
    gx, gy = np.meshgrid(np.linspace(-1, 1, 801), np.linspace(-1, 1.5, 801))
    sampled = float(f(gx, gy).max())
    assert float(result.bound) >= sampled
    assert float(result.bound) <= sampled + 0.03 * abs(sampled)


def test_sos_upper_bound_of_a_cubic_is_within_a_hair_of_the_maximum():
    result = sos_upper_bound(x - x**3, (x,), [(-1, 1)])
    true_max = 2 / (3 * np.sqrt(3))
    assert result.holds
    assert true_max <= float(result.bound) <= true_max * 1.001


def test_sos_upper_bound_over_an_ellipsoid():
    # max of x + y over x^2 + 2 y^2 <= 1 is sqrt(3/2).
    P = [[1, 0], [0, 2]]
    result = sos_upper_bound(x + y, (x, y), ellipsoid=(P, 1))
    assert result.holds
    assert np.sqrt(1.5) <= float(result.bound) <= np.sqrt(1.5) * 1.001


# -- the program layer --------------------------------------------------------------------


def test_parameter_change_reuses_the_compiled_problem():
    # min t s.t. t - lam * x^2 + x^4 ... a parametrised family: t - (lam x^2 - x^4) SOS.
    prog = SosProgram()
    t = prog.variable("t")
    lam = prog.parameter("lam")
    one = RationalPolynomial.constant((x,), 1)
    x2 = RationalPolynomial.from_sympy(x**2, (x,))
    x4 = RationalPolynomial.from_sympy(x**4, (x,))
    poly = (
        LinearPolynomial.scalar((x,), "t", one)
        + x4
        - LinearPolynomial.constant(x2).times_parameter("lam")
    )
    prog.add_sos("p", poly)
    prog.minimize(t[0])
    values = {}
    for value in (1.0, 2.0, 4.0):
        lam.value = value
        sol = prog.solve("CLARABEL")
        values[value] = sol.objective
        if value == 1.0:
            problem = prog.problem("CLARABEL")
            compiled = problem._cache.param_prog
    assert prog.builds == 1
    assert prog.problem("CLARABEL") is problem
    assert compiled is not None and problem.is_dcp(dpp=True)
    assert problem._cache.param_prog is compiled  # cvxpy reused its compiled program
    for value, objective in values.items():  # max of lam x^2 - x^4 is lam^2 / 4
        assert objective == pytest.approx(value**2 / 4, rel=1e-4, abs=1e-5)


@pytest.mark.slow
@pytest.mark.parametrize("n", [2, 4, 6])
def test_quartic_decomposition_times_per_backend(n, capsys):
    rng = np.random.default_rng(n)
    zs = sp.symbols(f"q1:{n + 1}")
    ms = [sp.Integer(1), *zs] + [a * b for a, b in itertools.combinations_with_replacement(zs, 2)]
    expr = sp.expand(
        sum(
            sum(int(c) * m for c, m in zip(rng.integers(-3, 4, len(ms)), ms, strict=True)) ** 2
            for _ in range(len(ms))
        )
    )
    for solver in ("clarabel", "scs"):
        start = time.perf_counter()
        result = sos_decomposition(expr, zs, solver=solver)
        with capsys.disabled():
            print(
                f"\nn={n} {solver}: basis {len(result.basis)}, solve {result.seconds:.3f} s, "
                f"check {result.check_seconds:.3f} s, total {time.perf_counter() - start:.3f} s, "
                f"{result.proof.method} by {result.solver}"
            )
        assert_proof_is_true(expr, zs, result.proof)
