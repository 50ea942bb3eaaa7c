"""Tests of the sound bounder (romsynth.bounds): real numbers, and tests that can fail."""

from __future__ import annotations

import math

import mpmath
import numpy as np
import pytest
import sympy as sp
from flint import arb
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from romsynth.bounds import (
    Bound,
    Box,
    Extremum,
    SearchOptions,
    UnsupportedExpressionError,
    VectorEnclosure,
    inf,
    sup,
    sup_abs,
    sup_norm,
    sup_spectral_norm,
)
from romsynth.bounds import _arbmath as am

x, y = sp.symbols("x y", real=True)
x1, q0, u1 = sp.symbols("x1 q0 u1", real=True)
y1, y2 = sp.symbols("y1 y2", real=True)
t = sp.Symbol("t", real=True)

FAST = SearchOptions(n_samples=64, n_starts=1)
# Property tests draw the same examples on every run (no flaky CI, no example database).
_REPRODUCIBLE = {"derandomize": True, "database": None}


def _exact(expr: sp.Expr, point: dict) -> mpmath.mpf:
    """High-precision value of ``expr`` at a float point (independent of arb)."""
    value = expr.subs({s: sp.Float(v, 50) for s, v in point.items()}).evalf(50)
    return mpmath.mpf(sp.Float(value, 50)._mpf_)


# -- the discrepancy example ----------------------------------------------------------------


def test_delta_example_sup_abs_is_tight_and_rigorous():
    d = x1 * sp.cos(q0) - u1
    box = Box((x1, q0, u1), (-2.0, -1.0, -0.5), (2.0, 1.0, 0.5))
    res = sup_abs(d, box, quantity="delta")
    assert isinstance(res, Bound)
    assert res.status == "bounded" and res.label == "interval" and res.converged
    assert res.quantity == "delta"
    assert 2.5 <= res.upper <= 2.5 * 1.01
    assert res.lower <= 2.5
    assert res.lower >= 2.5 * (1 - 1e-6)
    assert 1.0 <= res.ratio <= 1.01
    # the witness is a point of the box where |d| equals the sampled value
    assert box.contains(res.witness)
    value = abs(float(d.subs(dict(zip(box.symbols, res.witness, strict=True)))))
    assert value == pytest.approx(res.lower, rel=1e-12)


# -- tightness of even powers ---------------------------------------------------------------


def test_square_over_interval_containing_zero_is_tight():
    box = Box((x,), (-1.0,), (2.0,))
    for affine in (False, True):
        enclosure = VectorEnclosure([x**2], (x,), affine=affine)((-1.0,), (2.0,)).values[0]
        assert am.float_down(enclosure) >= -1e-7  # [0, 4] up to ball rounding, not [-2, 4]
        assert 4.0 <= am.float_up(enclosure) <= 4.0 + 1e-7
    res = sup(x**2, box)
    assert isinstance(res, Extremum) and res.sense == "sup"
    assert 4.0 <= res.rigorous <= 4.0 + 1e-7
    assert res.sampled == 4.0
    low = inf(x**2, box)
    assert -1e-7 <= low.rigorous <= 0.0 <= low.sampled <= 1e-12


def test_trig_and_monotone_enclosures_are_tight():
    enc = VectorEnclosure([sp.sin(x), sp.cos(x), sp.exp(x), x**3], (x,), affine=False)
    sin_b, cos_b, exp_b, cube_b = enc((0.0,), (4.0,)).values
    assert 1.0 <= am.float_up(sin_b) <= 1.0 + 1e-8  # maximum at pi/2 inside
    assert am.float_down(sin_b) == pytest.approx(math.sin(4.0), abs=1e-8)
    assert am.float_down(cos_b) == pytest.approx(-1.0, abs=1e-8)  # minimum at pi inside
    assert am.float_up(exp_b) == pytest.approx(math.exp(4.0), rel=1e-8)
    assert am.float_down(cube_b) >= -1e-6 and 64 <= am.float_up(cube_b) <= 64 + 1e-6


@pytest.mark.parametrize("affine", [False, True])
def test_erf_and_erfc_are_enclosed(affine):
    """erf, erfc (the Gaussian filter's hazard rate) are monotone: tight, rigorous enclosures."""
    exprs = [sp.erf(x), sp.erfc(x), sp.exp(-(x**2) / 2) / sp.erfc(x / sp.sqrt(2))]
    enc = VectorEnclosure(exprs, (x,), affine=affine)
    for lo, hi in ((-2.0, -1.5), (-0.25, 0.5), (3.0, 3.01), (20.0, 20.5)):
        values = enc((lo,), (hi,)).values
        assert all(v.is_finite() for v in values)
        for p in np.linspace(lo, hi, 7):
            exact = [_exact(e, {x: p}) for e in exprs]
            for ball, e in zip(values, exact, strict=True):
                assert am.float_down(ball) <= e <= am.float_up(ball)
        erf_b, erfc_b = values[0], values[1]
        assert am.float_up(erf_b) == pytest.approx(math.erf(hi), rel=1e-7, abs=1e-300)
        assert am.float_up(erfc_b) == pytest.approx(math.erfc(lo), rel=1e-7, abs=1e-300)
    res = sup(sp.erfc(x) * sp.exp(x), Box((x,), (-3.0,), (10.0,)), time_limit=5.0, options=FAST)
    assert res.status == "bounded" and res.rigorous >= res.sampled


def test_float_rounding_is_outward():
    third = arb(1) / 3
    assert arb(am.float_up(third)) >= third
    assert arb(am.float_down(third)) <= third
    assert am.float_up(am.nan()) == math.inf


# -- singularities: could not bound ---------------------------------------------------------


def test_obstacle_centre_is_reported_as_could_not_bound():
    h = (y1 - 1) ** 2 + y2**2 - sp.Rational(1, 4)
    grad = sp.Matrix([sp.diff(h, y1), sp.diff(h, y2)])
    component = grad[0] / (grad.T * grad)[0]  # 2 (y1 - 1) / (4 (y1 - 1)^2 + 4 y2^2)
    box = Box((y1, y2), (0.0, -1.0), (2.0, 1.0))
    res = sup_abs(component, box, options=FAST)
    assert res.status == "could_not_bound"
    assert res.upper is None and res.ratio is None and res.label == "sampled"
    assert "not finite" in res.reason
    assert "(1, " in res.reason  # located at the obstacle centre
    assert res.lower > 1e3  # sampling sees it blow up
    vec = sup_norm(grad / (grad.T * grad)[0], box, options=FAST)
    assert vec.status == "could_not_bound" and vec.upper is None


@pytest.mark.parametrize(
    ("expr", "lower", "upper"),
    [
        (sp.sqrt(x), -1.0, 1.0),  # sqrt of negative values
        (sp.log(x), 0.0, 1.0),  # log at 0
        (1 / x, -1.0, 1.0),  # division by a ball containing 0
        (sp.asin(x), -2.0, 0.0),  # outside the domain
        (sp.tan(x), 1.0, 2.0),  # pole at pi/2
    ],
)
def test_domain_violations_never_give_a_number(expr, lower, upper):
    res = sup_abs(expr, Box((x,), (lower,), (upper,)), max_boxes=400, options=FAST)
    assert res.status == "could_not_bound"
    assert res.upper is None


def test_budget_spent_with_a_singular_box_left_is_could_not_bound():
    res = sup_abs(
        1 / (y1 - y2), Box((y1, y2), (-1.0, -1.0), (1.0, 1.0)), max_boxes=30, options=FAST
    )
    assert res.status == "could_not_bound" and res.upper is None
    assert "box budget" in res.reason


# -- matrices -------------------------------------------------------------------------------


def test_spectral_norm_of_constant_matrix():
    true = mpmath.sqrt(15 + mpmath.sqrt(221))  # singular value of [[1, 2], [3, 4]]
    res = sup_spectral_norm(sp.Matrix([[1, 2], [3, 4]]), Box((t,), (0.0,), (1.0,)))
    assert res.status == "bounded"
    assert res.upper >= true
    assert res.upper - true <= 1e-9
    assert abs(res.lower - float(true)) <= 1e-12


def test_spectral_norm_of_diagonal_matrix_function():
    res = sup_spectral_norm(sp.diag(sp.cos(t), 2), Box((t,), (-1.0,), (1.0,)))
    assert 2.0 <= res.upper <= 2.0 + 1e-9
    assert res.lower == pytest.approx(2.0, abs=1e-12)


def test_spectral_norm_with_mixed_signs_converges():
    rot = sp.Matrix([[sp.cos(t), -sp.sin(t)], [sp.sin(t), sp.cos(t)]])  # norm 1 everywhere
    res = sup_spectral_norm(rot, Box((t,), (-3.0,), (3.0,)))
    assert res.converged
    assert 1.0 <= res.upper <= 1.002  # |entries| alone would give sqrt(2)
    assert res.lower == pytest.approx(1.0, abs=1e-12)


def test_sup_norm_of_vector():
    vec = sp.Matrix([sp.cos(t), sp.sin(t)]) * (1 + t**2)
    res = sup_norm(vec, Box((t,), (-1.0,), (2.0,)))
    assert res.converged
    assert 5.0 <= res.upper <= 5.0 * (1 + 2e-3)
    assert res.lower == pytest.approx(5.0, rel=1e-9)


# -- region ---------------------------------------------------------------------------------


def test_region_restricts_the_supremum():
    box = Box((y1, y2), (-2.0, -2.0), (2.0, 2.0))
    res = sup(y1, box, region=(1 - y1**2 - y2**2, 0))
    assert res.status == "bounded"
    assert 1.0 <= res.rigorous <= 1.05
    assert res.sampled <= 1.0 and res.sampled >= 0.99
    w1, w2 = res.witness
    assert 1 - w1**2 - w2**2 >= -1e-12
    # without the region the supremum is the box edge
    assert sup(y1, box).rigorous >= 2.0


def test_region_margin_c_inflates_the_region():
    box = Box((y1, y2), (-2.0, -2.0), (2.0, 2.0))
    res = sup(y1, box, region=(1 - y1**2 - y2**2, sp.Rational(3, 4)))  # radius sqrt(7/4)
    assert math.sqrt(1.75) <= res.rigorous <= math.sqrt(1.75) * 1.01


def test_empty_region_is_reported():
    box = Box((y1, y2), (-1.0, -1.0), (1.0, 1.0))
    res = sup_abs(y1, box, region=(-1 - y1**2, 0), options=FAST)
    assert res.region_empty and res.status == "bounded" and res.upper == 0.0
    assert res.lower is None and res.witness == ()
    assert "empty" in res.reason


def test_several_regions_are_intersected():
    """Lens of the unit discs about (0, 0) and (1, 0): sup y2 = sqrt(3)/2 at (1/2, sqrt(3)/2)."""
    box = Box((y1, y2), (-2.0, -2.0), (3.0, 2.0))
    disc0 = (1 - y1**2 - y2**2, 0)
    disc1 = (1 - (y1 - 1) ** 2 - y2**2, 0)
    res = sup(y2, box, regions=[disc0, disc1])
    top = math.sqrt(3) / 2
    assert top <= res.rigorous <= top * 1.01
    assert top * 0.999 <= res.sampled <= top
    w1, w2 = res.witness
    assert 1 - w1**2 - w2**2 >= -1e-9 and 1 - (w1 - 1) ** 2 - w2**2 >= -1e-9
    # region= and regions= together mean the same intersection
    both = sup(y2, box, region=disc0, regions=[disc1])
    assert both.rigorous == res.rigorous
    # each disc alone allows y2 = 1
    assert sup(y2, box, region=disc0).rigorous >= 1.0
    # with a margin c each disc grows: radius sqrt(1 + c)
    grown = sup(y1, box, regions=[disc0, (1 - (y1 - 1) ** 2 - y2**2, sp.Rational(1, 2))])
    assert 1.0 <= grown.rigorous <= 1.01


def test_disjoint_regions_are_an_empty_region():
    box = Box((y1, y2), (-3.0, -3.0), (3.0, 3.0))
    far = (1 - (y1 - 2.5) ** 2 - y2**2, 0)
    res = sup_abs(y1, box, regions=[(1 - y1**2 - y2**2, 0), far], options=FAST)
    assert res.region_empty and res.upper == 0.0 and res.lower is None


def test_region_and_ellipsoid_together():
    """sup y1 + z1 over the unit disc in y and {z'Pz <= beta}: 1 + sqrt(beta (P^-1)_11)."""
    z1, z2 = sp.symbols("z1 z2", real=True)
    P = [[2, 1], [1, 3]]
    beta = sp.Rational(1, 2)
    box = Box((y1, y2), (-2.0, -2.0), (2.0, 2.0))
    disc = (1 - y1**2 - y2**2, 0)
    res = sup(y1 + z1, box, regions=[disc], ellipsoid=((z1, z2), P, beta), rel_tol=5e-3)
    exact = 1 + math.sqrt(0.5 * 3 / 5)  # (P^-1)_11 = 3/5
    assert exact <= res.rigorous <= exact * 1.01
    # the local optimiser ends on both boundaries; its answer is pulled back inside
    assert exact * (1 - 1e-6) <= res.sampled <= exact


def test_regions_must_be_pairs():
    box = Box((y1,), (0.0,), (1.0,))
    with pytest.raises(TypeError):
        sup(y1, box, regions=(y1, 0))
    with pytest.raises(TypeError):
        sup(y1, box, regions=[y1])


def test_inf_is_a_rigorous_lower_bound_for_a_margin():
    h = (y1 - 1) ** 2 + y2**2 - sp.Rational(1, 4)
    box = Box((y1, y2), (-1.0, -1.0), (0.0, 1.0))  # away from the obstacle
    res = inf(h, box)
    assert res.sense == "inf" and res.status == "bounded"
    assert res.rigorous <= 0.75 <= res.sampled  # inf h = (0 - 1)^2 - 1/4 at (0, 0)
    assert res.sampled == pytest.approx(0.75, abs=1e-9)
    assert 0.75 - res.rigorous <= 1e-3


# -- budgets --------------------------------------------------------------------------------


def test_box_budget_exhaustion_is_reported_with_the_gap():
    f = sp.sin(5 * x) * sp.cos(7 * y) + x * y
    res = sup(f, Box((x, y), (-3.0, -3.0), (3.0, 3.0)), max_boxes=20, rel_tol=1e-6)
    assert res.status == "bounded" and not res.converged
    assert res.gap is not None and res.gap > 0
    assert res.rigorous >= res.sampled
    assert "box budget (20)" in res.reason and "gap target not met" in res.reason


def test_time_limit_is_reported():
    f = sp.sin(5 * x) * sp.cos(7 * y) + x * y
    res = sup(f, Box((x, y), (-3.0, -3.0), (3.0, 3.0)), time_limit=1e-3, rel_tol=0.0)
    assert not res.converged and "time limit" in res.reason
    assert res.rigorous >= res.sampled


# -- inputs ---------------------------------------------------------------------------------


def test_box_validation():
    with pytest.raises(ValueError):
        Box((x,), (1.0,), (0.0,))
    with pytest.raises(ValueError):
        Box((x,), (0.0,), (math.inf,))
    with pytest.raises(ValueError):
        Box((x, x), (0.0, 0.0), (1.0, 1.0))


def test_inputs_are_never_parsed_and_symbols_are_checked():
    box = Box((x,), (0.0,), (1.0,))
    with pytest.raises(TypeError):
        sup_abs("x**2", box)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        sup_abs(x + y, box)
    with pytest.raises(ValueError):
        sup_abs(sp.Symbol("x") ** 2, box)  # same name, different assumptions
    with pytest.raises(UnsupportedExpressionError):
        sup_abs(sp.gamma(x), box)


def test_results_are_reproducible():
    f = sp.exp(x) * sp.sin(3 * y)
    box = Box((x, y), (-1.0, -1.0), (1.0, 1.0))
    first, second = sup_abs(f, box, options=FAST), sup_abs(f, box, options=FAST)
    assert (first.upper, first.lower, first.witness) == (second.upper, second.lower, second.witness)


def test_nonsmooth_and_atan2_nodes():
    box = Box((x, y), (-1.0, 0.5), (1.0, 2.0))
    res = sup(sp.Max(x, y) - sp.Min(x, y) + sp.Abs(x), box)
    assert 4.0 - 1e-9 <= res.sampled <= 4.0 <= res.rigorous <= 4.0 * 1.001  # at (-1, 2)
    ang = sup(sp.atan2(y, x), box)
    assert ang.sampled <= ang.rigorous
    best = math.pi - math.atan(0.5)  # atan2(0.5, -1)
    assert best - 1e-9 <= ang.sampled <= best <= ang.rigorous <= best * 1.001


# -- property tests -------------------------------------------------------------------------

_COEF = st.integers(-5, 5)
_FAMILIES = {
    "poly": lambda a, b, c: a * x**3 - b * x * y**2 + c * y + sp.Rational(a, 3) * x * y,
    "trig": lambda a, b, c: a * sp.sin(b * x + y) + sp.cos(c * x * y) - sp.sin(x) ** 2,
    "exp": lambda a, b, c: sp.exp(sp.Rational(a, 4) * x) - b * y**2 * sp.exp(-x) + c,
    "rational": lambda a, b, c: (a * x + b) / (1 + x**2 + y**2) + c * sp.sqrt(1 + y**2),
    "tanh": lambda a, b, c: sp.tanh(a * x - b * y) * sp.atan(c + x) + sp.cosh(y) / 4,
}


@st.composite
def _boxes(draw):
    lower = [draw(st.floats(-3, 3)) for _ in range(2)]
    widths = [draw(st.floats(0, 2.5)) for _ in range(2)]
    return Box((x, y), tuple(lower), tuple(a + w for a, w in zip(lower, widths, strict=True)))


@settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow], **_REPRODUCIBLE
)
@given(
    family=st.sampled_from(sorted(_FAMILIES)),
    a=_COEF,
    b=_COEF,
    c=_COEF,
    box=_boxes(),
    seed=st.integers(0, 2**16),
)
def test_rigorous_bound_never_below_sampled_or_pointwise_values(family, a, b, c, box, seed):
    f = _FAMILIES[family](a, b, c)
    opts = SearchOptions(n_samples=32, n_starts=1)
    res = sup_abs(f, box, max_boxes=150, time_limit=2.0, seed=seed, options=opts)
    top = sup(f, box, max_boxes=150, time_limit=2.0, seed=seed, options=opts)
    low = inf(f, box, max_boxes=150, time_limit=2.0, seed=seed, options=opts)
    assert res.status == top.status == low.status == "bounded"
    assert res.upper >= res.lower
    assert top.rigorous >= top.sampled and low.rigorous <= low.sampled
    rng = np.random.default_rng(seed)
    for p in rng.uniform(box.lower, box.upper, size=(6, 2)):
        value = _exact(f, {x: p[0], y: p[1]})
        assert value <= res.upper and -value <= res.upper
        assert low.rigorous <= value <= top.rigorous


@settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow], **_REPRODUCIBLE
)
@given(a=_COEF, b=_COEF, box=_boxes(), seed=st.integers(0, 2**16))
def test_norm_bounds_never_below_pointwise_values(a, b, box, seed):
    mat = sp.Matrix([[sp.cos(a * x), y * sp.sin(x)], [b - x * y, sp.exp(y / 3)]])
    opts = SearchOptions(n_samples=32, n_starts=1)
    spec = sup_spectral_norm(mat, box, max_boxes=100, time_limit=2.0, seed=seed, options=opts)
    vec = sup_norm(mat[:, 0], box, max_boxes=100, time_limit=2.0, seed=seed, options=opts)
    assert spec.upper >= spec.lower and vec.upper >= vec.lower
    rng = np.random.default_rng(seed)
    for p in rng.uniform(box.lower, box.upper, size=(6, 2)):
        m = np.array(mat.subs({x: p[0], y: p[1]}).evalf(), dtype=float)
        assert np.linalg.norm(m, 2) <= spec.upper * (1 + 1e-12)
        assert np.linalg.norm(m[:, 0]) <= vec.upper * (1 + 1e-12)


@settings(max_examples=40, deadline=None, **_REPRODUCIBLE)
@given(
    family=st.sampled_from(sorted(_FAMILIES)),
    a=_COEF,
    b=_COEF,
    c=_COEF,
    box=_boxes(),
    affine=st.booleans(),
    data=st.data(),
)
def test_enclosures_contain_exact_values(family, a, b, c, box, affine, data):
    f = _FAMILIES[family](a, b, c)
    ball = VectorEnclosure([f], (x, y), affine=affine)(box.lower, box.upper).values[0]
    if not ball.is_finite():
        return
    lo, hi = am.float_down(ball), am.float_up(ball)
    fractions = data.draw(
        st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=4)
    )
    for fx, fy in fractions:
        p = [a0 + f0 * (b0 - a0) for a0, b0, f0 in zip(box.lower, box.upper, (fx, fy), strict=True)]
        p = [min(max(v, a0), b0) for v, a0, b0 in zip(p, box.lower, box.upper, strict=True)]
        value = _exact(f, {x: p[0], y: p[1]})
        assert lo <= value <= hi


_UNARY_FUNCS = [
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
    sp.Abs,
    sp.sign,
]
_LEAVES = st.sampled_from([x, y, x, y, sp.pi / 3, sp.Rational(-3, 2), sp.Integer(2)])


def _combine(children):
    pairs = st.tuples(children, children)
    powers = st.sampled_from(
        [
            2,
            3,
            4,
            -1,
            -2,
            sp.Rational(1, 2),
            sp.Rational(3, 2),
            sp.Rational(-1, 2),
            sp.Rational(1, 3),
        ]
    )
    return st.one_of(
        pairs.map(lambda p: p[0] + p[1]),
        pairs.map(lambda p: p[0] * p[1]),
        st.tuples(children, powers).map(lambda p: p[0] ** p[1]),
        st.tuples(st.sampled_from(_UNARY_FUNCS), children).map(lambda p: p[0](p[1])),
        st.tuples(st.sampled_from([sp.Max, sp.Min, sp.atan2]), children, children).map(
            lambda p: p[0](p[1], p[2])
        ),
    )


@st.composite
def _random_expressions(draw):
    try:
        expr = draw(st.recursive(_LEAVES, _combine, max_leaves=8))
    except (ValueError, TypeError):  # e.g. Max of non-comparable complex constants
        expr = x
    return expr


@settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow], **_REPRODUCIBLE
)
@given(expr=_random_expressions(), box=_boxes(), affine=st.booleans(), data=st.data())
def test_random_expression_trees_are_enclosed(expr, box, affine, data):
    """Every supported node, composed at random: the enclosure holds at exact values."""
    try:
        enclosure = VectorEnclosure([expr], (x, y), affine=affine)
    except UnsupportedExpressionError:  # complex constants (I, zoo) built by sympy
        return
    ball = enclosure(box.lower, box.upper).values[0]
    if not ball.is_finite():
        return
    lo, hi = am.float_down(ball), am.float_up(ball)
    fx, fy = data.draw(st.tuples(st.floats(0, 1), st.floats(0, 1)))
    px = min(max(box.lower[0] + fx * box.widths[0], box.lower[0]), box.upper[0])
    py = min(max(box.lower[1] + fy * box.widths[1], box.lower[1]), box.upper[1])
    try:
        value = expr.subs({x: sp.Float(px, 50), y: sp.Float(py, 50)}).evalf(50)
    except (ValueError, TypeError):  # sympy refuses e.g. Max(nan, 1) at atan2(0, 0)
        return
    if value is sp.nan or not (value.is_real and value.is_finite):
        return
    exact = mpmath.mpf(sp.Float(value, 50)._mpf_)
    slack = mpmath.mpf(10) ** -30 * max(1, abs(exact))  # evalf's own 50-digit rounding
    assert lo - slack <= exact <= hi + slack


def test_an_even_side_is_split_even_when_its_linear_score_is_zero():
    """z1**4 - z1**2 z2**2 + z2**4 on [-1, 1]^2: sup 1 (at the corners and the axes' ends).

    Over a side that is symmetric about 0 the affine form has no linear term in z1, so a
    gradient score alone never splits it and the bound stays at 2 (a regression that was
    caught by benchmarks/bound_methods.py).
    """
    z1, z2 = sp.symbols("z1 z2", real=True)
    res = sup(z1**4 - z1**2 * z2**2 + z2**4, Box((z1, z2), (-1.0, -1.0), (1.0, 1.0)))
    assert res.converged
    assert 1.0 <= res.rigorous <= 1.001
