"""Bounds over ellipsoids ``{z : z' P z <= beta}`` (``ellipsoid=`` of romsynth.bounds).

Known suprema: ``sup c'z = sqrt(beta c' P^-1 c)`` and ``sup ||z|| = sqrt(beta / lambda_min(P))``
over the ellipsoid; on an elongated ellipsoid the box around it gives far larger bounds.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from romsynth.bounds import (
    Box,
    Ellipsoid,
    SearchOptions,
    ellipsoid_map,
    inf,
    sup,
    sup_abs,
    sup_norm,
    sup_spectral_norm,
)

z1, z2, z3 = sp.symbols("z1 z2 z3", real=True)
y = sp.Symbol("y", real=True)
_REPRODUCIBLE = {"derandomize": True, "database": None}

# Elongated: eigenvalues 2 and 1/25 (semi-axes 1/2 and 5/sqrt(2), ratio sqrt(50) ~ 7), along
# (1, 1) and (1, -1).
P_LONG = [[Fraction(51, 50), Fraction(49, 50)], [Fraction(49, 50), Fraction(51, 50)]]
BETA = Fraction(1, 2)
NO_BOX = Box((), (), ())


def _linear_sup(c: np.ndarray, P, beta) -> float:
    Pf = np.array(P, dtype=float)
    return math.sqrt(float(beta) * c @ np.linalg.solve(Pf, c))


def _bounding_box(P, beta, symbols) -> Box:
    half = Ellipsoid(symbols, P, beta).half_widths()
    return Box(symbols, tuple(-h for h in half), half)


def test_linear_supremum_matches_the_analytic_value_and_beats_the_bounding_box():
    c = np.array([1.0, 2.0])
    exact = _linear_sup(c, P_LONG, BETA)  # sqrt(beta c'P^-1 c)
    f = z1 + 2 * z2
    res = sup(f, NO_BOX, ellipsoid=((z1, z2), P_LONG, BETA))
    assert res.status == "bounded" and res.converged
    assert exact <= res.rigorous <= exact * (1 + 2e-3)
    assert exact * (1 - 1e-6) <= res.sampled <= exact
    # the witness is in the caller's coordinates and inside the ellipsoid
    assert Ellipsoid((z1, z2), P_LONG, BETA).contains(res.witness)
    assert float(f.subs(dict(zip((z1, z2), res.witness, strict=True)))) == pytest.approx(
        res.sampled, rel=1e-12
    )
    # over the bounding box of the ellipsoid the same supremum is far larger
    boxed = sup(f, _bounding_box(P_LONG, BETA, (z1, z2)))
    assert boxed.rigorous > 2.5 * exact
    # an infimum is the negative supremum (the ellipsoid is symmetric)
    low = inf(f, NO_BOX, ellipsoid=((z1, z2), P_LONG, BETA))
    assert -exact * (1 + 2e-3) <= low.rigorous <= -exact


def test_norm_over_the_ellipsoid_is_its_largest_semi_axis():
    lam_min = float(np.linalg.eigvalsh(np.array(P_LONG, dtype=float))[0])
    exact = math.sqrt(float(BETA) / lam_min)  # 5/sqrt(2) along (1, -1)
    res = sup_norm([z1, z2], NO_BOX, ellipsoid=((z1, z2), P_LONG, BETA))
    assert exact <= res.upper <= exact * (1 + 2e-3)
    assert res.lower == pytest.approx(exact, rel=1e-6)
    assert res.ratio is not None and res.ratio <= 1 + 2e-3
    # along the short axis the box around the ellipsoid is 5 times too wide
    short = sup_abs(z1 + z2, NO_BOX, ellipsoid=((z1, z2), P_LONG, BETA))
    boxed = sup_abs(z1 + z2, _bounding_box(P_LONG, BETA, (z1, z2)))
    assert short.upper == pytest.approx(_linear_sup(np.ones(2), P_LONG, BETA), rel=2e-3)
    assert boxed.upper > 5 * short.upper


def test_box_coordinates_and_ellipsoid_coordinates_mix():
    """sup over y in [0, 1] and z in the ellipsoid of y (z1 + z2) + y**2: analytic."""
    f = y * (z1 + z2) + y**2
    exact = 1 * _linear_sup(np.array([1.0, 1.0]), P_LONG, BETA) + 1  # at y = 1
    res = sup(f, Box((y,), (0.0,), (1.0,)), ellipsoid=((z1, z2), P_LONG, BETA))
    assert exact <= res.rigorous <= exact * (1 + 2e-3)
    assert len(res.witness) == 3  # (y, z1, z2): box symbols, then the ellipsoid's
    assert res.witness[0] == pytest.approx(1.0)


def test_ellipsoid_symbols_in_the_box_keep_their_box_sides():
    """The domain is the box intersected with the ellipsoid: z1 <= 1/2 cuts the long axis."""
    box = Box((z1, z2), (-10.0, -10.0), (0.5, 10.0))
    res = sup(z1 - z2, box, ellipsoid=((z1, z2), P_LONG, BETA))
    full = sup(z1 - z2, NO_BOX, ellipsoid=((z1, z2), P_LONG, BETA))
    # without the cut the maximiser is (2.5, -2.5) (value 5); with z1 <= 1/2 the
    # maximum moves along the ellipse's boundary to a smaller value
    assert full.rigorous == pytest.approx(5.0, rel=2e-3)
    assert res.rigorous < 0.8 * full.rigorous
    assert res.witness[0] <= 0.5 + 1e-12
    pts = _ellipsoid_points(P_LONG, BETA, 20000, np.random.default_rng(1))
    pts = pts[pts[:, 0] <= 0.5]
    assert np.max(pts[:, 0] - pts[:, 1]) <= res.rigorous


def _ellipsoid_points(P, beta, n, rng):
    Pf = np.array(P, dtype=float)
    L = np.linalg.cholesky(Pf)
    u = rng.standard_normal((n, len(Pf)))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    u *= rng.random((n, 1)) ** (1 / len(Pf)) * (1 - 1e-12)
    return (math.sqrt(float(beta)) * np.linalg.solve(L.T, u.T)).T


def test_the_substitution_is_exact_and_covers_the_ellipsoid():
    mapping = ellipsoid_map(((z1, z2), P_LONG, BETA))
    M = mapping.M
    assert all(isinstance(v, sp.Rational) for v in M)
    assert M[1, 0] == 0  # upper triangular
    S = M.T * sp.Matrix(P_LONG) * M - BETA * sp.eye(2)
    assert all(ev > 0 for ev in S.eigenvals())  # exact: M' P M - beta I > 0
    assert mapping.scale <= 1e-6
    # the image of the unit ball is the ellipsoid, enlarged by at most ~1 + scale
    u = np.array([[1.0, 0.0], [0.0, 1.0], [0.6, -0.8]])
    z = mapping.to_original(u)
    q = np.einsum("ni,ij,nj->n", z, np.array(P_LONG, dtype=float), z)
    assert np.all(q >= float(BETA) * (1 - 1e-12)) and np.all(q <= float(BETA) * (1 + 1e-6))


def test_three_dimensional_ellipsoid_with_spectral_norm():
    P = [[4, 1, 0], [1, 3, 1], [0, 1, 2]]
    beta = 3
    J = sp.Matrix([[z1, z2], [z3, 1]])
    res = sup_spectral_norm(J, NO_BOX, ellipsoid=((z1, z2, z3), P, beta), max_boxes=2000)
    pts = _ellipsoid_points(P, beta, 5000, np.random.default_rng(2))
    mats = np.stack(
        [np.stack([pts[:, 0], pts[:, 1]], 1), np.stack([pts[:, 2], np.ones(len(pts))], 1)], 1
    )
    sampled = np.linalg.svd(mats, compute_uv=False)[:, 0].max()
    assert res.status == "bounded" and res.upper >= sampled
    assert res.lower >= sampled * 0.999
    box = _bounding_box(P, beta, (z1, z2, z3))
    assert res.upper < sup_spectral_norm(J, box, max_boxes=2000).upper


def test_ellipsoid_inputs_are_checked():
    with pytest.raises(ValueError, match="positive definite"):
        Ellipsoid((z1, z2), [[1, 2], [2, 1]], 1)
    with pytest.raises(ValueError, match="symmetric"):
        Ellipsoid((z1, z2), [[1, 0], [Fraction(1, 10), 1]], 1)
    with pytest.raises(ValueError, match="beta"):
        Ellipsoid((z1,), [[1]], 0)
    with pytest.raises(ValueError, match="2 x 2"):
        Ellipsoid((z1, z2), [[1]], 1)
    with pytest.raises(TypeError):
        sup(z1, NO_BOX, ellipsoid=(z1, 1))
    with pytest.raises(ValueError, match="free symbols"):
        sup(z1 + y, NO_BOX, ellipsoid=((z1,), [[1]], 1))


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow], **_REPRODUCIBLE
)
@given(
    a=st.integers(1, 40),
    b=st.integers(-9, 9),
    d=st.integers(1, 40),
    beta=st.integers(1, 9),
    c1=st.integers(-3, 3),
    c2=st.integers(-3, 3),
    seed=st.integers(0, 2**16),
)
def test_bounds_over_random_ellipsoids_are_never_below_values_inside(a, b, d, beta, c1, c2, seed):
    """Random P = [[a, b], [b, d]] / 10 (positive definite), random nonlinear objective."""
    if a * d <= b * b:
        return
    P = [[Fraction(a, 10), Fraction(b, 10)], [Fraction(b, 10), Fraction(d, 10)]]
    f = sp.sin(c1 * z1 + z2) + c2 * z1 * z2 + sp.exp(z2 / 4)
    opts = SearchOptions(n_samples=64, n_starts=1)
    res = sup_abs(f, NO_BOX, ellipsoid=((z1, z2), P, beta), max_boxes=300, seed=seed, options=opts)
    assert res.status == "bounded" and res.upper >= res.lower
    pts = _ellipsoid_points(P, beta, 400, np.random.default_rng(seed))
    values = np.abs(sp.lambdify((z1, z2), f, "numpy")(pts[:, 0], pts[:, 1]))
    assert values.max() <= res.upper
    assert Ellipsoid((z1, z2), P, beta).contains(res.witness)
