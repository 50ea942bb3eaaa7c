"""romsynth.verify.enclose: verify's own sound evaluator (independent of romsynth.bounds)."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from flint import arb
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from romsynth.verify import enclose as E

x, y, t = sp.symbols("x y t", real=True)
z1, z2 = sp.symbols("z1 z2", real=True)
R = sp.Rational

FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _value(expr, point: dict) -> float:
    return float(expr.subs(point).evalf(30))


# ------------------------------------------------------------------------ compiler
def test_compiled_balls_contain_exact_values() -> None:
    exprs = [
        x**2 - 3 * x * y + sp.Rational(1, 3),
        sp.exp(-(x**2) / 2) / sp.erfc(x / sp.sqrt(2)),
        sp.sqrt(1 + x**2) ** 3 + x ** R(3, 2) * 0 + sp.log(2 + sp.cos(y)),
        sp.atan(x) + sp.tanh(y) + sp.sinh(x) * sp.cosh(y) + sp.tan(x / 4),
        sp.atan2(y, 2 + x) + sp.Max(x, y, R(1, 7)) + sp.Min(x, -y) + sp.Abs(x - y),
        sp.pi * sp.E + sp.Float(0.1) * x + sp.sign(x - R(1, 3)) + sp.Heaviside(y + 2),
        (x**2 + y**2 + 1) ** R(-3, 2) + sp.asin(x / 2) + sp.acos(y / 2),
    ]
    program = E.compile_exprs(exprs, (x, y))
    point = {x: R(3, 10), y: R(-7, 10)}
    with E._precision():
        balls = program([arb(E._fq(Fraction(3, 10))), arb(E._fq(Fraction(-7, 10)))])
    for expr, ball in zip(exprs, balls, strict=True):
        exact = expr.subs(point).evalf(40)
        assert ball.is_finite(), expr
        assert ball.contains(arb(str(exact))) or abs(float(ball.mid()) - float(exact)) < 1e-14


def test_unsupported_node_raises() -> None:
    with pytest.raises(NotImplementedError):
        E.compile_exprs([sp.gamma(x)], (x,))
    with pytest.raises(ValueError, match="not box variables"):
        E.compile_exprs([x + y], (x,))


def test_floats_are_converted_exactly() -> None:
    assert E._fraction(sp.Float(0.1)) == Fraction(0.1)
    assert E.enclosing_interval(sp.Rational(1, 3)) == (Fraction(1, 3), Fraction(1, 3))
    lo, hi = E.enclosing_interval(sp.sqrt(2))
    assert lo < Fraction(math.sqrt(2)) * (1 + Fraction(1, 10**15)) and lo * lo < 2 < hi * hi


# ------------------------------------------------------------------- known values
def test_quadratic_sup_and_inf() -> None:
    b = E.sup(x * (1 - x), {x: (0, 1)}, rel_tol=1e-4)
    assert b.upper >= Fraction(1, 4)
    assert float(b.upper) <= 0.25 * (1 + 1e-4) + 1e-12
    assert b.sampled <= 0.25 and b.converged
    low = E.inf(x * (1 - x), {x: (R(1, 10), 1)}, rel_tol=1e-4)
    assert low.lower <= 0 <= low.sampled + 1e-12


def test_rotation_spectral_norm_within_one_percent() -> None:
    M = sp.Matrix([[sp.cos(t), -sp.sin(t)], [sp.sin(t), sp.cos(t)]])
    b = E.sup_spectral_norm(M, {t: (0, 6)}, rel_tol=1e-2)
    assert 1 <= b.upper <= Fraction(101, 100)
    assert 0.99 <= b.sampled <= 1 + 1e-12


def test_spectral_norm_of_vector_is_euclidean() -> None:
    b = E.sup_spectral_norm(sp.Matrix([[x, 2 * x]]), {x: (-1, 1)}, rel_tol=1e-6)
    assert math.sqrt(5) <= float(b.upper) <= math.sqrt(5) * (1 + 1e-6)


def test_region_excludes_a_disc() -> None:
    # outside the unit disc (h = x^2 + y^2 - 1 >= 0) in [-1/2, 2]^2:
    # 1/(x^2 + y^2) + x/10 is largest on the circle, at (1, 0): 11/10
    f = 1 / (x**2 + y**2) + x / 10
    box = {x: (R(-1, 2), 2), y: (R(-1, 2), 2)}
    b = E.sup(f, box, region=(x**2 + y**2 - 1, 0), rel_tol=1e-3)
    assert b.upper is not None and Fraction(11, 10) <= b.upper <= Fraction(111, 100)
    # without the region the singularity at 0 is in the box: no bound
    assert E.sup(f, box, max_boxes=300).upper is None


def test_region_with_cbar_inflates_the_set() -> None:
    # {x in [-2, 2] : 1 - x^2 >= -3/4} = [-sqrt(7)/2, sqrt(7)/2]
    b = E.sup(x, {x: (-2, 2)}, region=(1 - x**2, R(3, 4)), rel_tol=1e-6)
    assert math.sqrt(7) / 2 <= float(b.upper) <= math.sqrt(7) / 2 * (1 + 1e-5)


def test_ellipsoid_sup_of_z1() -> None:
    P = sp.Matrix([[2, 1], [1, 2]])
    b = E.sup(z1, {}, ellipsoid=((z1, z2), P, 1), rel_tol=1e-3)
    exact = math.sqrt(2 / 3)  # sqrt((P^-1)_11)
    assert exact <= float(b.upper) <= exact * 1.01
    assert b.sampled <= exact + 1e-12
    w1, w2 = b.witness
    assert 2 * w1 * w1 + 2 * w1 * w2 + 2 * w2 * w2 <= 1 + 1e-12


def test_ellipsoid_with_box_variables_and_level() -> None:
    P = sp.Matrix([[4]])
    # x in [0, 1], 4 z^2 <= 1/4 -> |z| <= 1/4: sup (x + z)^2 = (5/4)^2
    b = E.sup_norm(sp.Matrix([x + z1]), {x: (0, 1)}, ellipsoid=((z1,), P, R(1, 4)), rel_tol=1e-6)
    assert 1.25 <= float(b.upper) <= 1.25 * (1 + 1e-5)


def test_ellipsoid_rejects_indefinite_or_asymmetric() -> None:
    with pytest.raises(ValueError, match="positive definite"):
        E.sup(z1, {}, ellipsoid=((z1, z2), sp.Matrix([[1, 2], [2, 1]]), 1))
    with pytest.raises(ValueError, match="symmetric"):
        E.sup(z1, {}, ellipsoid=((z1, z2), sp.Matrix([[2, 1], [0, 2]]), 1))


def test_division_by_an_interval_containing_zero_gives_no_bound() -> None:
    assert E.sup(1 / x, {x: (-1, 1)}, max_boxes=500).upper is None
    kept = E.sup(1 / x, {x: (-1, 1)}, region=(x - R(1, 2), 0))  # x >= 1/2 only
    assert kept.upper is not None and 2 <= kept.upper <= Fraction(2002, 1000)


def test_log_of_a_non_positive_ball_gives_no_bound() -> None:
    assert E.sup(sp.log(x), {x: (-1, 1)}, max_boxes=300).upper is None
    assert E.sup(sp.log(x - 2), {x: (-1, 1)}, max_boxes=50).upper is None
    b = E.sup(sp.log(x), {x: (R(1, 2), 2)}, rel_tol=1e-6)
    assert math.log(2) <= float(b.upper) <= math.log(2) * (1 + 1e-5)


def test_alternatives_tighten() -> None:
    # on the first box alone: sin^2 + cos^2 on [0, 3] is loose (even in Taylor models);
    # the identical form 1 is exact
    f = sp.sin(x) ** 2 + sp.cos(x) ** 2
    single = E.sup(f, {x: (0, 3)}, max_boxes=1)
    both = E.sup(f, {x: (0, 3)}, alternatives=[sp.Integer(1)], max_boxes=1)
    assert single.upper > Fraction(3, 2)
    assert 1 <= both.upper <= 1 + Fraction(1, 10**8)


def test_disjoint_alternatives_are_rejected() -> None:
    with pytest.raises(ValueError, match="disjoint"):
        E.sup(x, {x: (0, 1)}, alternatives=[x + 10])


def test_target_confirms_or_refutes_early() -> None:
    ok = E.sup(sp.sin(x), {x: (0, 3)}, target=Fraction(11, 10))
    assert ok.converged and ok.upper <= Fraction(11, 10) and ok.boxes < 20
    bad = E.sup(sp.sin(x), {x: (0, 3)}, target=Fraction(9, 10))
    assert bad.sampled > 0.9 and bad.upper > Fraction(9, 10)
    assert bad.reason.startswith("violated")


def test_point_box_is_exact() -> None:
    b = E.sup(x**2 + y, {x: (R(1, 3), R(1, 3)), y: (1, 1)})
    assert Fraction(10, 9) <= b.upper <= Fraction(10, 9) * (1 + Fraction(1, 10**15))
    low = E.inf(x**2 + y, {x: (R(1, 3), R(1, 3)), y: (1, 1)})
    assert Fraction(10, 9) * (1 - Fraction(1, 10**15)) <= low.lower <= Fraction(10, 9)


def test_empty_set() -> None:
    b = E.sup(x, {x: (0, 1)}, region=(-1 - x, 0))  # h <= -1 < 0 everywhere
    assert b.upper is None and b.empty


# ------------------------------------------------------------------- property tests
_coef = st.integers(-5, 5)
_end = st.fractions(min_value=-3, max_value=3, max_denominator=8)


@st.composite
def _expressions(draw):
    terms = []
    for _ in range(draw(st.integers(1, 4))):
        c = draw(_coef)
        i, j = draw(st.integers(0, 3)), draw(st.integers(0, 2))
        factor = draw(st.sampled_from([sp.Integer(1), sp.sin(x), sp.cos(y), sp.exp(-x * y)]))
        terms.append(c * x**i * y**j * factor)
    return sp.Add(*terms)


@st.composite
def _boxes(draw):
    box = {}
    for s in (x, y):
        a, b = sorted((draw(_end), draw(_end)))
        box[s] = (a, b)
    return box


def _points(box, n, seed):
    rng = np.random.default_rng(seed)
    pts = []
    for _ in range(n):
        pts.append(
            {
                s: R(Fraction(float(lo + (hi - lo) * rng.random())).limit_denominator(10**6))
                for s, (lo, hi) in box.items()
            }
        )
    return [{s: min(max(v, R(box[s][0])), R(box[s][1])) for s, v in p.items()} for p in pts]


@FAST
@given(_expressions(), _boxes(), st.integers(0, 10**6))
def test_sup_and_inf_enclose_sampled_values(expr, box, seed) -> None:
    up = E.sup(expr, box, max_boxes=200)
    low = E.inf(expr, box, max_boxes=200)
    assert up.upper is not None and low.lower is not None
    for p in _points(box, 8, seed):
        v = _value(expr, p)
        assert v <= float(up.upper) + 1e-9 * (1 + abs(v))
        assert v >= float(low.lower) - 1e-9 * (1 + abs(v))
    assert up.sampled is not None and up.sampled <= float(up.upper) + 1e-12
    assert low.sampled >= float(low.lower) - 1e-12


@FAST
@given(_expressions(), _expressions(), _boxes(), st.integers(0, 10**6))
def test_norms_enclose_sampled_values(e1, e2, box, seed) -> None:
    vec = sp.Matrix([e1, e2])
    mat = sp.Matrix([[e1, e2], [e2 - e1, 1]])
    n = E.sup_norm(vec, box, max_boxes=100)
    s = E.sup_spectral_norm(mat, box, max_boxes=100)
    a = E.sup_abs(e1, box, max_boxes=100)
    for p in _points(box, 5, seed):
        v = np.array([_value(e1, p), _value(e2, p)])
        m = np.array([[v[0], v[1]], [v[1] - v[0], 1.0]])
        assert np.linalg.norm(v) <= float(n.upper) * (1 + 1e-9) + 1e-9
        assert np.linalg.norm(m, 2) <= float(s.upper) * (1 + 1e-9) + 1e-9
        assert abs(v[0]) <= float(a.upper) * (1 + 1e-9) + 1e-9


@FAST
@given(
    _expressions(), st.fractions(min_value=0, max_value=2, max_denominator=8), st.integers(0, 10**6)
)
def test_region_sup_bounds_points_in_the_region(expr, cbar, seed) -> None:
    box = {x: (-2, 2), y: (-2, 2)}
    h = 1 - x**2 - y**2
    up = E.sup(expr, box, region=(h, cbar), max_boxes=200)
    assert up.upper is not None
    for p in _points(box, 20, seed):
        if _value(h, p) >= -float(cbar):
            assert _value(expr, p) <= float(up.upper) + 1e-9
