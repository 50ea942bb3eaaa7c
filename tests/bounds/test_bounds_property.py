"""Property tests of the sound bounder: a rigorous bound is never below a value that occurs.

Random expressions are composed from every supported node (the elementary functions, powers,
Max/Min, atan2, Abs, sign), random boxes are drawn, and the checks are:

- the rigorous upper bound of ``sup`` (``sup_abs``) is never below the sampled value, nor
  below the exact value (50 digits, independent of arb) at random points of the box;
- with a random region ``g >= -c``, never below the exact value at random points of the
  region, and the sampled witness satisfies the region;
- every enclosure (affine and ball mode) of a random expression over small and wide boxes
  contains the exact values at random points, corners and the centre: this exercises the
  secant (convex/concave) linearisation of affine arithmetic on both regimes;
- a subset of identical forms gives a valid enclosure.

And one known supremum: ``d = x1 cos(q0) - u1`` over a stated box, within 1 %.
"""

from __future__ import annotations

import math

import mpmath
import numpy as np
import sympy as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from romsynth.bounds import (
    Box,
    SearchOptions,
    UnsupportedExpressionError,
    VectorEnclosure,
    inf,
    sup,
    sup_abs,
)
from romsynth.bounds import _arbmath as am

x, y = sp.symbols("x y", real=True)
x1, q0, u1 = sp.symbols("x1 q0 u1", real=True)
_REPRODUCIBLE = {"derandomize": True, "database": None}
_FAST = SearchOptions(n_samples=32, n_starts=1)

_UNARY = [
    sp.sin,
    sp.cos,
    sp.tan,
    sp.exp,
    sp.log,
    sp.sqrt,
    sp.tanh,
    sp.sinh,
    sp.cosh,
    sp.atan,
    sp.asin,
    sp.acos,
    sp.asinh,
    sp.acosh,
    sp.atanh,
    sp.erf,
    sp.erfc,
    sp.Abs,
    sp.sign,
]
_POWERS = [2, 3, 4, 5, -1, -2, -3, sp.Rational(1, 2), sp.Rational(3, 2), sp.Rational(-1, 2)]
_POWERS += [sp.Rational(1, 3), sp.Rational(5, 2)]
_LEAVES = st.sampled_from(
    [x, y, x, y, 2 * x - y, x + 3, sp.pi / 3, sp.Rational(-3, 2), sp.Integer(2), sp.E]
)


def _combine(children):
    pairs = st.tuples(children, children)
    return st.one_of(
        pairs.map(lambda p: p[0] + p[1]),
        pairs.map(lambda p: p[0] - p[1]),
        pairs.map(lambda p: p[0] * p[1]),
        pairs.map(lambda p: p[0] / p[1]),
        st.tuples(children, st.sampled_from(_POWERS)).map(lambda p: p[0] ** p[1]),
        st.tuples(st.sampled_from(_UNARY), children).map(lambda p: p[0](p[1])),
        st.tuples(st.sampled_from([sp.Max, sp.Min, sp.atan2]), children, children).map(
            lambda p: p[0](p[1], p[2])
        ),
    )


@st.composite
def _expressions(draw, max_leaves=8):
    try:
        expr = draw(st.recursive(_LEAVES, _combine, max_leaves=max_leaves))
    except (ValueError, TypeError, ZeroDivisionError):  # sympy refuses some constant pairs
        expr = x * y
    return expr


@st.composite
def _boxes(draw, max_width=2.5):
    lower = [draw(st.floats(-3, 3)) for _ in range(2)]
    widths = [draw(st.floats(0, max_width)) for _ in range(2)]
    return Box((x, y), tuple(lower), tuple(a + w for a, w in zip(lower, widths, strict=True)))


def _exact(expr: sp.Expr, px: float, py: float) -> mpmath.mpf | None:
    """50-digit value at a float point (None where undefined or not real)."""
    try:
        value = expr.subs({x: sp.Float(px, 50), y: sp.Float(py, 50)}).evalf(50)
    except (ValueError, TypeError, ZeroDivisionError):
        return None
    if value is sp.nan or not (value.is_real and value.is_finite):
        return None
    return mpmath.mpf(sp.Float(value, 50)._mpf_)


def _slack(value: mpmath.mpf) -> mpmath.mpf:
    return mpmath.mpf(10) ** -30 * max(1, abs(value))  # evalf's own rounding at 50 digits


def _points(box: Box, fractions) -> list[tuple[float, float]]:
    pts = []
    for fx, fy in fractions:
        px = min(max(box.lower[0] + fx * box.widths[0], box.lower[0]), box.upper[0])
        py = min(max(box.lower[1] + fy * box.widths[1], box.lower[1]), box.upper[1])
        pts.append((px, py))
    return pts


def _supported(expr: sp.Expr) -> bool:
    try:
        VectorEnclosure([expr], (x, y), affine=False)
    except UnsupportedExpressionError:  # complex constants (I, zoo) built by sympy
        return False
    return True


_FRACTIONS = st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=4)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow], **_REPRODUCIBLE
)
@given(expr=_expressions(), box=_boxes(), seed=st.integers(0, 2**16), fractions=_FRACTIONS)
def test_rigorous_bounds_are_never_below_sampled_or_exact_values(expr, box, seed, fractions):
    assume(_supported(expr))
    budget = {"max_boxes": 60, "time_limit": 2.0, "seed": seed, "options": _FAST}
    top = sup(expr, box, **budget)
    low = inf(expr, box, **budget)
    mag = sup_abs(expr, box, **budget)
    for res in (top, low):
        if res.rigorous is not None and res.sampled is not None:
            assert (
                (res.rigorous >= res.sampled)
                if res.sense == "sup"
                else (res.rigorous <= res.sampled)
            )
    if mag.upper is not None and mag.lower is not None:
        assert mag.upper >= mag.lower
    for px, py in _points(box, fractions + [(0, 0), (1, 1), (0.5, 0.5)]):
        value = _exact(expr, px, py)
        if value is None:
            continue
        slack = _slack(value)
        if top.rigorous is not None:
            assert value <= top.rigorous + slack
        if low.rigorous is not None:
            assert value >= low.rigorous - slack
        if mag.upper is not None:
            assert abs(value) <= mag.upper + slack


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow], **_REPRODUCIBLE
)
@given(
    expr=_expressions(max_leaves=6),
    g=_expressions(max_leaves=4),
    c=st.sampled_from([0, sp.Rational(1, 4), 1]),
    box=_boxes(),
    seed=st.integers(0, 2**16),
    fractions=st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=4, max_size=12),
)
def test_region_bounds_are_never_below_values_in_the_region(expr, g, c, box, seed, fractions):
    assume(_supported(expr) and _supported(g))
    budget = {"max_boxes": 60, "time_limit": 2.0, "seed": seed, "options": _FAST}
    top = sup(expr, box, region=(g, c), **budget)
    if top.rigorous is None:
        return
    if top.sampled is not None and not top.region_empty:
        assert top.rigorous >= top.sampled
        gw = _exact(g, *top.witness)
        assert gw is not None and gw >= -c - _slack(gw) - 1e-9
    for px, py in _points(box, fractions):
        gv = _exact(g, px, py)
        if gv is None or gv < -c:
            continue
        value = _exact(expr, px, py)
        if value is not None:
            assert value <= top.rigorous + _slack(value)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow], **_REPRODUCIBLE
)
@given(
    expr=_expressions(),
    box=st.one_of(_boxes(max_width=0.05), _boxes(max_width=0.5), _boxes()),
    affine=st.booleans(),
    fractions=_FRACTIONS,
)
def test_enclosures_contain_exact_values_on_small_and_wide_boxes(expr, box, affine, fractions):
    assume(_supported(expr))
    ball = VectorEnclosure([expr], (x, y), affine=affine)(box.lower, box.upper).values[0]
    if not ball.is_finite():
        return
    lo, hi = am.float_down(ball), am.float_up(ball)
    for px, py in _points(box, fractions + [(0, 0), (0, 1), (1, 0), (1, 1), (0.5, 0.5)]):
        value = _exact(expr, px, py)
        if value is not None:
            assert lo - _slack(value) <= value <= hi + _slack(value)


@settings(max_examples=40, deadline=None, **_REPRODUCIBLE)
@given(
    a=st.integers(1, 5),
    b=st.integers(-3, 3),
    box=_boxes(max_width=1.0),
    subset=st.integers(1, 3),
    fractions=_FRACTIONS,
)
def test_any_subset_of_identical_forms_encloses(a, b, box, subset, fractions):
    """``forms=`` (the sub-box hint of the search) selects forms; each subset is valid."""
    z = a * x + b * y
    main = sp.log(1 + sp.exp(z))
    other = z + sp.log(1 + sp.exp(-z))
    enc = VectorEnclosure([main], (x, y), affine=True, alternatives=[[other]])
    ball = enc(box.lower, box.upper, forms=subset).values[0]
    assert ball.is_finite()
    for px, py in _points(box, fractions):
        value = _exact(main, px, py)
        assert am.float_down(ball) - _slack(value) <= value <= am.float_up(ball) + _slack(value)


# -- a known supremum -----------------------------------------------------------------------


def test_discrepancy_example_reaches_the_analytic_supremum_within_one_percent():
    """``d = x1 cos(q0) - u1`` over x1 in [-1, 1], q0 in [-pi/3, pi/3], u1 in [-1/2, 1/4].

    ``sup d = 1 * cos(0) - (-1/2) = 3/2`` (at x1 = 1, q0 = 0, u1 = -1/2) and
    ``inf d = -1 * cos(0) - 1/4 = -5/4``, so ``sup |d| = 3/2``.
    """
    d = x1 * sp.cos(q0) - u1
    box = Box((x1, q0, u1), (-1, -sp.pi / 3, sp.Rational(-1, 2)), (1, sp.pi / 3, sp.Rational(1, 4)))
    top = sup(d, box)
    assert 1.5 <= top.rigorous <= 1.5 * 1.01
    assert 1.5 * (1 - 1e-6) <= top.sampled <= 1.5
    low = inf(d, box)
    assert -1.25 * 1.01 <= low.rigorous <= -1.25 <= low.sampled <= -1.25 * (1 - 1e-6)
    mag = sup_abs(d, box)
    assert mag.converged and 1.5 <= mag.upper <= 1.5 * 1.01
    assert mag.ratio is not None and 1.0 <= mag.ratio <= 1.01
    w = dict(zip(box.symbols, mag.witness, strict=True))
    assert math.isclose(abs(float(d.subs(w))), mag.lower, rel_tol=1e-12)


def test_random_points_of_the_box_never_exceed_the_bound():
    """A dense float check on a fixed nonlinear expression (fast, complements the above)."""
    f = sp.exp(sp.sin(3 * x) * y) / (1 + x**2) - sp.sqrt(2 + sp.cos(x * y))
    box = Box((x, y), (-2.0, -1.5), (1.0, 2.0))
    top = sup(f, box, max_boxes=400)
    pts = np.random.default_rng(3).uniform(box.lower, box.upper, size=(20000, 2))
    values = sp.lambdify((x, y), f, "numpy")(pts[:, 0], pts[:, 1])
    assert values.max() <= top.rigorous
    assert top.sampled >= values.max() - 1e-9
