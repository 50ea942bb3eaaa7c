"""romsynth.core.exact: the exact interval bound of a quadratic form (used for V(x0))."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from romsynth.core.exact import quadratic_form_upper


def test_a_point_box_gives_the_exact_value() -> None:
    z = [(Fraction(1), Fraction(1)), (Fraction(-2), Fraction(-2))]
    # z'Pz = 2*1 + 2*(1)(1)(-2) + 3*4 = 10
    assert quadratic_form_upper([[2, 1], [1, 3]], z) == 10


def test_a_square_is_never_negative() -> None:
    # x^2 over [-1, 2] is at most 4 and y^2 over [0, 1] at most 1: 5, not 4 + 1 from products
    z = [(Fraction(-1), Fraction(2)), (Fraction(0), Fraction(1))]
    assert quadratic_form_upper([[1, 0], [0, 1]], z) == 5
    # an indefinite form: -x^2 over [-1, 2] contributes at most 0 (x = 0 is in the box)
    assert quadratic_form_upper([[-1, 0], [0, 1]], z) == 1


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(
    seed=st.integers(0, 2**16),
    n=st.integers(1, 4),
    width=st.sampled_from([0.0, 1e-12, 1e-3, 1.0]),
)
def test_the_bound_is_never_below_a_value_in_the_box(seed, n, width) -> None:
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(n, n))
    P = (P + P.T) / 2
    centre = rng.normal(size=n)
    box = [(Fraction(c - width), Fraction(c + width)) for c in centre]
    top = quadratic_form_upper(P.tolist(), box)
    Pq = [[Fraction(v) for v in row] for row in P]
    for _ in range(20):
        z = [lo + (hi - lo) * Fraction(float(rng.random())) for lo, hi in box]
        value = sum(Pq[i][j] * z[i] * z[j] for i in range(n) for j in range(n))
        assert value <= top
