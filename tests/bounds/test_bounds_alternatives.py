"""Tests of equivalent forms in the sound bounder (``alternatives=`` of romsynth.bounds).

Only identities are used as alternatives here: an alternative that is not identical to the
main expression is the caller's error and voids the bound (romsynth.bounds.interval,
"Equivalent forms"); only the gross case of provably disjoint enclosures is detected.
"""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from romsynth.bounds import (
    Box,
    InconsistentAlternativesError,
    SearchOptions,
    inf,
    sup,
    sup_abs,
    sup_norm,
    sup_spectral_norm,
)
from romsynth.filters.rom import build_filter

x, y = sp.symbols("x y", real=True)
y1, y2 = sp.symbols("y1 y2", real=True)
_REPRODUCIBLE = {"derandomize": True, "database": None}
_COEF = st.integers(1, 5)


def _sontag(a, b, c):
    """tau s/(R - N) = (N + R)/s with R = sqrt(N^2 + tau s^2): cancellation for N >> 0."""
    tau = sp.Rational(a, 10)
    N = b * x + c * y + 2
    s = 1 + x**2 / 4
    R = sp.sqrt(N**2 + tau * s**2)
    return tau * s / (R - N), (N + R) / s


def _softplus(a, b, c):
    """log(1 + e^z) = z + log(1 + e^-z), z large: the first widens, the second does not."""
    z = 8 * a * x + b * y - c
    return sp.log(1 + sp.exp(z)), z + sp.log(1 + sp.exp(-z))


def _logistic(a, b, c):
    z = 6 * a * x - b * y + c
    return sp.exp(z) / (1 + sp.exp(z)), 1 / (1 + sp.exp(-z))


def _removable(a, b, c):
    """(x^2 - r^2)/(x - r) is undefined at x = r; x + r is its extension (identical elsewhere)."""
    r = sp.Rational(b - 3, 2)
    return a * (x**2 - r**2) / (x - r) + c * y, a * (x + r) + c * y


def _trig(a, b, c):
    return a * sp.sin(b * x + y) ** 2 - c, a * (1 - sp.cos(2 * b * x + 2 * y)) / 2 - c


_FAMILIES = {
    "sontag": _sontag,
    "softplus": _softplus,
    "logistic": _logistic,
    "removable": _removable,
    "trig": _trig,
}


@st.composite
def _boxes(draw):
    lower = [draw(st.floats(-3, 3)) for _ in range(2)]
    widths = [draw(st.floats(0, 2.5)) for _ in range(2)]
    return Box((x, y), tuple(lower), tuple(a + w for a, w in zip(lower, widths, strict=True)))


def _exact(expr, point):
    with mpmath.workdps(50):
        return mpmath.mpf(sp.lambdify((x, y), expr, "mpmath")(*map(mpmath.mpf, point)))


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
def test_alternatives_never_put_a_bound_below_sampled_or_exact_values(family, a, b, c, box, seed):
    main, alt = _FAMILIES[family](a, b, c)
    opts = SearchOptions(n_samples=32, n_starts=1)
    kw = dict(max_boxes=150, time_limit=3.0, seed=seed, options=opts, alternatives=[alt])
    res = sup_abs(main, box, **kw)
    top = sup(main, box, **kw)
    low = inf(main, box, **kw)
    for r in (res, top, low):
        if r.status != "bounded":  # a removable point on the box edge, say: nothing claimed
            assert r.label == "sampled"
            return
    assert res.upper >= res.lower
    assert top.rigorous >= top.sampled and low.rigorous <= low.sampled
    rng = np.random.default_rng(seed)
    for p in rng.uniform(box.lower, box.upper, size=(6, 2)):
        value = _exact(alt, p)  # the common function (alt is defined everywhere here)
        assert -res.upper <= value <= res.upper
        assert low.rigorous <= value <= top.rigorous


@settings(
    max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow], **_REPRODUCIBLE
)
@given(a=_COEF, b=_COEF, c=_COEF, box=_boxes(), seed=st.integers(0, 2**16))
def test_norm_alternatives_never_below_pointwise_values(a, b, c, box, seed):
    s_main, s_alt = _sontag(a, b, c)
    l_main, l_alt = _logistic(a, b, c)
    opts = SearchOptions(n_samples=32, n_starts=1)
    kw = dict(max_boxes=100, time_limit=3.0, seed=seed, options=opts)
    mat = sp.Matrix([[s_main, l_main], [x * y, l_main * s_main]])
    mat_alt = sp.Matrix([[s_alt, l_alt], [x * y, l_alt * s_alt]])
    spec = sup_spectral_norm(mat, box, alternatives=[mat_alt], **kw)
    vec = sup_norm(mat[:, 0], box, alternatives=[mat_alt[:, 0]], **kw)
    assert spec.status == vec.status == "bounded"
    assert spec.upper >= spec.lower and vec.upper >= vec.lower
    fn = sp.lambdify((x, y), mat_alt, "numpy")
    for p in np.random.default_rng(seed).uniform(box.lower, box.upper, size=(6, 2)):
        m = np.array(fn(*p), dtype=float)
        assert np.linalg.norm(m, 2) <= spec.upper * (1 + 1e-12)
        assert np.linalg.norm(m[:, 0]) <= vec.upper * (1 + 1e-12)


def test_removable_singularity_is_bounded_only_with_the_alternative():
    """Main form 0/0 at x = 1: could_not_bound alone, bounded and converged with x + 1."""
    main = (x**2 - 1) / (x - 1)
    box = Box((x,), (0.0,), (2.0,))
    alone = sup(main, box, max_boxes=2000, time_limit=30)
    assert alone.status == "could_not_bound" and alone.rigorous is None
    both = sup(main, box, max_boxes=2000, time_limit=30, alternatives=[x + 1])
    assert both.status == "bounded" and both.converged
    assert 3.0 <= both.rigorous <= 3.0 * (1 + 1e-3)
    # the sampled value falls back on the alternative where the main form is NaN (x = 1)
    low = inf(main, box, max_boxes=2000, time_limit=30, alternatives=[x + 1])
    assert low.converged and 0.999 <= low.rigorous <= 1.0 <= low.sampled


def _disc_filter():
    """The shipped double integrator's filter: half-Sontag, tau = 0.1, disc at (2, 0)."""
    h = (y1 - 2) ** 2 + y2**2 - sp.Rational(1, 4)
    kd = sp.Matrix([(4 - y1) / 2, (sp.Rational(3, 10) - y2) / 2])
    filt = build_filter(
        (y1, y2), sp.zeros(2, 1), sp.eye(2), h, kd,
        alpha=1, epsilon=20, kind="half_sontag", tau=sp.Rational(1, 10),
    )  # fmt: skip
    return filt, Box((y1, y2), (-1.0, -2.5), (5.0, 2.5))


def test_filter_forms_make_the_rate_bound_converge_within_the_same_budget():
    """sup over Y_c of ||J_kappa (f + g kappa)||: one form does not converge, two do."""
    filt, box = _disc_filter()
    region = (filt.h, sp.Rational(3, 25))
    drifts = [
        sp.ImmutableMatrix(J * (filt.f + filt.g * K))
        for J, K in zip(filt.jacobian_forms, filt.kappa_forms, strict=True)
    ]
    assert len(drifts) == 2
    kw = dict(
        region=region, max_boxes=3000, time_limit=300, rel_tol=1e-2,
        options=SearchOptions(n_samples=200, n_starts=2),
    )  # fmt: skip
    alone = sup_norm(drifts[0], box, **kw)
    both = sup_norm(drifts[0], box, alternatives=drifts[1:], **kw)
    assert alone.status == "bounded" and not alone.converged
    assert both.status == "bounded" and both.converged, both.reason
    assert both.upper < alone.upper
    assert both.lower <= both.upper <= both.lower * (1 + 1e-2) + 1e-9


def test_provably_different_alternative_is_refused():
    """Disjoint enclosures prove the forms differ: an error, never a number."""
    box = Box((x,), (0.0,), (1.0,))
    with pytest.raises(InconsistentAlternativesError):
        sup_abs(x, box, alternatives=[x + 10])


def test_alternative_shapes_and_types_are_checked():
    box = Box((x, y), (0.0, 0.0), (1.0, 1.0))
    with pytest.raises(ValueError, match="components"):
        sup_norm([x, y], box, alternatives=[[x]])
    with pytest.raises(ValueError, match="shape"):
        sup_spectral_norm(sp.eye(2) * x, box, alternatives=[sp.Matrix([[x, y]])])
    with pytest.raises(TypeError):
        sup(x, box, alternatives=x)
    with pytest.raises(TypeError):
        sup(x, box, alternatives=["x"])
    with pytest.raises(ValueError, match="free symbols"):
        sup(x, box, alternatives=[sp.Symbol("z")])
