"""Property tests of verify's Taylor-model arithmetic (romsynth.verify.enclose, _TM).

Random compositions of every supported function are compiled over Taylor models; on random
boxes the enclosure of each output must contain the function's value at random points of
the box (the point values by the plain ball evaluator, a separate code path, and for a few
points by sympy at 30 digits). Degree-2 models (up to _QUAD_MAX_DIMS box dimensions) and
degree-1 models (more dimensions) are both exercised.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import sympy as sp
from flint import arb
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from romsynth.verify import enclose as E

X = sp.symbols("x0:5", real=True)
R = sp.Rational

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])

_UNARY = [
    sp.exp,
    sp.sin,
    sp.cos,
    sp.tan,
    sp.atan,
    sp.sinh,
    sp.cosh,
    sp.tanh,
    sp.asinh,
    sp.erf,
    sp.erfc,
    lambda u: sp.log(1 + u**2),
    lambda u: sp.log(u),  # undefined for u <= 0: the enclosure must then be non-finite
    sp.sqrt,  # real-domain convention where the radicand ball reaches below 0
    lambda u: sp.sqrt(2 + sp.sin(u)),
    lambda u: u ** R(3, 2),
    lambda u: (1 + u**2) ** R(-1, 2),
    lambda u: (3 + u) ** R(1, 3),
    lambda u: sp.asin(u / 4),
    lambda u: sp.acos(u / 4),
    lambda u: sp.atanh(u / 4),
    lambda u: sp.acosh(2 + u**2),
    lambda u: u**2,
    lambda u: u**3,
    lambda u: u**-1,
    lambda u: 1 / (1 + u**2),
    lambda u: u**-2,
    sp.Abs,
]
_BINARY = [
    lambda a, b: a + b,
    lambda a, b: a - b,
    lambda a, b: a * b,
    lambda a, b: a / (1 + b**2),
    lambda a, b: a / b,
    lambda a, b: sp.Max(a, b),
    lambda a, b: sp.Min(a, b),
    lambda a, b: sp.exp(a - b) / (sp.exp(a) + sp.exp(b)),
]


def _tree(draw, variables, depth: int) -> sp.Expr:
    kind = draw(st.integers(0, 3)) if depth > 0 else 0
    if kind == 0:
        leaf = draw(st.integers(0, len(variables)))
        if leaf == len(variables):
            return R(draw(st.integers(-6, 6)), draw(st.integers(1, 4)))
        return variables[leaf] * R(draw(st.integers(1, 3)), draw(st.integers(1, 2)))
    if kind == 1:
        return draw(st.sampled_from(_UNARY))(_tree(draw, variables, depth - 1))
    a, b = _tree(draw, variables, depth - 1), _tree(draw, variables, depth - 1)
    return draw(st.sampled_from(_BINARY))(a, b)


@st.composite
def _problems(draw, dims):
    n = draw(st.sampled_from(dims))
    variables = X[:n]
    try:
        exprs = [sp.sympify(_tree(draw, variables, draw(st.integers(1, 4)))) for _ in range(2)]
    except (ValueError, TypeError):  # sympy cannot build Max/Min of an infinite constant
        assume(False)
    # sympy may rewrite a composition outside the evaluator's language (Abs(exp(u)) becomes
    # exp(re(u))): the evaluator refuses re/im (NotImplementedError), which is not this property
    assume(not any(e.has(sp.re, sp.im) for e in exprs))
    lo, hi = [], []
    for _ in range(n):
        centre = Fraction(draw(st.integers(-24, 24)), 8)
        half = Fraction(1, 2 ** draw(st.integers(0, 12))) if draw(st.booleans()) else 0
        lo.append(centre - half)
        hi.append(centre + half)
    return variables, exprs, lo, hi, draw(st.integers(0, 2**31))


def _check(problem, n_points: int = 12, exact_points: int = 1) -> None:
    variables, exprs, lo, hi, seed = problem
    exprs = [e for e in exprs if not e.has(sp.zoo, sp.oo, -sp.oo, sp.nan, sp.I)]
    assume(exprs)
    models = E.compile_exprs(exprs, variables, affine=True)
    balls = E.compile_exprs(exprs, variables)
    rng = np.random.default_rng(seed)
    with E._precision():
        flo, fhi = [E._fq(a) for a in lo], [E._fq(b) for b in hi]
        encl = [E._enc(o) for o in models(E._box_nodes(flo, fhi))]
        for k in range(n_points):
            if k == 0:
                point = list(lo)
            elif k == 1:
                point = list(hi)
            else:
                point = [
                    a + (b - a) * Fraction(int(rng.integers(0, 2**16 + 1)), 2**16)
                    for a, b in zip(lo, hi, strict=True)
                ]
            values = balls([arb(E._fq(p)) for p in point])
            for e, v, expr in zip(encl, values, exprs, strict=True):
                if not e.is_finite() or not v.is_finite():
                    continue
                assert e.overlaps(v), (expr, lo, hi, point, e, v)
                if k < exact_points:
                    at = dict(zip(variables, map(sp.Rational, point), strict=True))
                    exact = expr.subs(at).evalf(30)
                    if exact.is_real and exact.is_finite:
                        gap = abs(float(e.mid()) - float(exact))
                        slack = float(e.rad()) + 1e-12 * (1 + abs(float(exact)))
                        assert e.overlaps(arb(str(exact))) or gap <= slack, (expr, point, e)


@SETTINGS
@given(_problems((1, 2, 3)))
def test_degree_two_models_contain_point_values(problem) -> None:
    _check(problem)


@SETTINGS
@given(_problems((4, 5)))
def test_degree_one_models_contain_point_values(problem) -> None:
    _check(problem)


def test_models_are_tight_on_small_boxes() -> None:
    """The overestimation of a composed function shrinks at least ~ width^2 (the model is
    exact to second order; the range of its quadratic part is bounded term by term)."""
    x, y = X[:2]
    f = sp.exp(-sp.sqrt((x - 2) ** 2 + y**2)) / (1 + sp.exp(x * y)) + sp.log(1 + x**2 + y**4)
    models = E.compile_exprs([f], (x, y), affine=True)
    points = E.compile_exprs([f], (x, y))
    excess = []
    with E._precision():
        for k in (4, 6, 8):
            h = Fraction(1, 2**k)
            lo, hi = [E._fq(Fraction(1, 3) - h)] * 2, [E._fq(Fraction(1, 3) + h)] * 2
            (e,) = [E._enc(o) for o in models(E._box_nodes(lo, hi))]
            grid = np.linspace(-1, 1, 21)
            vals = [
                float(
                    points(
                        [
                            arb(E._fq(Fraction(1, 3) + h * Fraction(s))),
                            arb(E._fq(Fraction(1, 3) + h * Fraction(t))),
                        ]
                    )[0].mid()
                )
                for s in grid
                for t in grid
            ]
            excess.append(float(e.rad()) - (max(vals) - min(vals)) / 2)
    assert excess[0] > 0 and excess[1] < excess[0] / 12 and excess[2] < excess[1] / 12


def test_model_of_a_constant_expression_and_point_boxes() -> None:
    x, y = X[:2]
    models = E.compile_exprs([sp.Integer(3), x * y + sp.sin(x)], (x, y), affine=True)
    with E._precision():
        lo = [E._fq(Fraction(1, 3)), E._fq(Fraction(1, 2))]
        out = [E._enc(o) for o in models(E._box_nodes(lo, lo))]
    assert out[0].contains(arb(3))
    assert out[1].overlaps(arb(1) / 6 + (arb(1) / 3).sin()) and out[1].rad() < 1e-15
