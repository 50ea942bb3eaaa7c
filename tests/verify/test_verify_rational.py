"""verify's exact arithmetic (romsynth.verify.rational, theorem's sqrt bounds) against sympy.

Sylvester's criterion (with its fast path for 1x1 and 2x2 matrices, which the spectral-norm
enclosures of romsynth.verify.enclose use), the exact PSD test by symmetric elimination and
the rational square-root bounds of Theorem 2's arithmetic decide what verify accepts: each
is compared here with an independent sympy computation.
"""

from __future__ import annotations

import math
from fractions import Fraction

import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from romsynth.verify.rational import flint, positive_definite, psd_exact
from romsynth.verify.theorem import sqrt_lower, sqrt_upper

SETTINGS = settings(max_examples=80, deadline=None)

_ENTRY = st.fractions(min_value=-4, max_value=4, max_denominator=6)


@st.composite
def _symmetric(draw, low_rank: bool = False) -> sp.Matrix:
    n = draw(st.integers(1, 4))
    if low_rank:  # G = B B' with B n x k, k < n: PSD and singular
        k = draw(st.integers(0, n - 1))
        B = sp.Matrix(n, k, [sp.Rational(draw(_ENTRY)) for _ in range(n * k)])
        shift = sp.Rational(draw(st.sampled_from([0, 0, -1, 1])), 8)
        return B * B.T + shift * sp.eye(n)
    M = sp.zeros(n, n)
    for i in range(n):
        for j in range(i, n):
            M[i, j] = M[j, i] = sp.Rational(draw(_ENTRY))
    return M + sp.Rational(draw(st.integers(0, 8))) * sp.eye(n)


def _first_bad_minor(M: sp.Matrix) -> int | None:
    return next((k for k in range(1, M.rows + 1) if not M[:k, :k].det() > 0), None)


@SETTINGS
@given(_symmetric())
def test_sylvester_agrees_with_sympy_and_names_the_first_minor(M) -> None:
    ok, index = positive_definite(flint(M))
    assert ok == bool(M.is_positive_definite)
    assert index == _first_bad_minor(M)


@SETTINGS
@given(st.one_of(_symmetric(), _symmetric(low_rank=True)))
def test_exact_psd_agrees_with_sympy(M) -> None:
    assert psd_exact(flint(M)) == bool(M.is_positive_semidefinite)


@SETTINGS
@given(st.fractions(min_value=0, max_value=10**6, max_denominator=10**6))
def test_sqrt_bounds_bracket_the_root_and_are_exact_on_squares(value) -> None:
    low, high = sqrt_lower(value), sqrt_upper(value)
    assert low * low <= value <= high * high
    assert high - low <= Fraction(1, 10**20) * (1 + high)
    square = value * value
    assert sqrt_upper(square) == sqrt_lower(square) == value
    if value > 0:
        assert math.isclose(float(high), math.sqrt(value), rel_tol=1e-12)
