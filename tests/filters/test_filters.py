"""Tests of romsynth.filters.rom: ROM safety filters (eq. issf-rom) and the sampled ISSf check."""

from __future__ import annotations

import math

import casadi as ca
import cvxpy as cp
import mpmath as mp
import numpy as np
import pytest
import sympy as sp

from romsynth.filters.rom import (
    KINDS,
    SMOOTH_KINDS,
    Combination,
    FilterError,
    Region,
    build_filter,
    combine_constraints,
    issf_check,
    multiplier_phi,
    tail_bound,
)

Y1, Y2 = sp.symbols("y1 y2", real=True)
Y = (Y1, Y2)
R_O = sp.Rational(1, 2)
TAU = sp.Rational(1, 20)
ALPHA = sp.Integer(1)
EPS = sp.Integer(20)
BOX = ((-1.0, 5.0), (-3.0, 3.0))


def disc(cx, cy, r=R_O):
    return (Y1 - cx) ** 2 + (Y2 - cy) ** 2 - r**2


def tau_for(kind):
    return None if kind == "qp" else TAU


def single_integrator(kind, sigma=None):
    """2-D single integrator, disc obstacle at (2, 0), desired command towards (4, 0.1)."""
    return build_filter(
        Y,
        sp.zeros(2, 1),
        sp.eye(2),
        disc(2, 0),
        sp.Matrix([4 - Y1, sp.Rational(1, 10) - Y2]),
        alpha=ALPHA,
        epsilon=EPS,
        sigma=sigma,
        kind=kind,
        tau=tau_for(kind),
    )


def drifting_system(kind):
    """Nonzero drift, state-dependent non-identity actuation, sigma term present."""
    f = sp.Matrix([Y2 / 5, -Y1 / 10])
    g = sp.Matrix([[1, sp.Rational(1, 2)], [-sp.Rational(3, 10), 1 + Y1**2 / 4]])
    return build_filter(
        Y,
        f,
        g,
        disc(2, 0),
        sp.Matrix([4 - Y1, -Y2]),
        alpha=sp.Rational(2, 5),
        epsilon=sp.Integer(5),
        sigma=sp.Integer(5),
        kind=kind,
        tau=tau_for(kind),
    )


TWO_DISCS = combine_constraints([disc(2, -1), disc(2, 1)], sharpness=4)
SADDLE = np.array([2.0, 0.0])


def two_disc_filter(kind):
    return build_filter(
        Y,
        sp.zeros(2, 1),
        sp.eye(2),
        TWO_DISCS,
        sp.Matrix([4 - Y1, -Y2]),
        alpha=ALPHA,
        epsilon=EPS,
        sigma=sp.Integer(10),
        kind=kind,
        tau=tau_for(kind),
    )


def random_points(rng, count, box=BOX):
    lo = np.array([b[0] for b in box])
    hi = np.array([b[1] for b in box])
    return lo + rng.random((count, len(box))) * (hi - lo)


# --------------------------------------------------------------------------------------
# QP closed form against a QP solver
# --------------------------------------------------------------------------------------
def _cvxpy_qp(m):
    v = cp.Variable(m)
    kd = cp.Parameter(m)
    a = cp.Parameter(m)
    b = cp.Parameter()
    prob = cp.Problem(cp.Minimize(0.5 * cp.sum_squares(v - kd)), [a @ v >= b])
    return prob, v, kd, a, b


@pytest.mark.parametrize("make", [single_integrator, drifting_system])
def test_qp_closed_form_matches_clarabel(make):
    filt = make("qp")
    assert filt.smooth is False
    rng = np.random.default_rng(1)
    pts = random_points(rng, 400)
    t = filt.terms(pts)
    pts = pts[t["s"] > 1e-4][:200]  # a != 0
    assert len(pts) == 200
    t = filt.terms(pts)
    kd_vals = np.array([[float(e.subs({Y1: p[0], Y2: p[1]})) for e in filt.kappa_d] for p in pts])
    kappa = filt.evaluate(pts)
    prob, v, kd, a, b = _cvxpy_qp(2)
    worst = 0.0
    active = 0
    for i in range(len(pts)):
        kd.value = kd_vals[i]
        a.value = t["a"][i]
        b.value = float(t["b"][i])
        prob.solve(
            solver=cp.CLARABEL,
            tol_gap_abs=1e-13,
            tol_gap_rel=1e-13,
            tol_feas=1e-13,
            tol_ktratio=1e-12,
        )
        assert prob.status == cp.OPTIMAL
        worst = max(worst, float(np.max(np.abs(v.value - kappa[i]))))
        active += t["N"][i] > 0
    assert worst < 1e-8, worst
    assert 0 < active < len(pts)  # both active and inactive points were compared


# --------------------------------------------------------------------------------------
# Strict ISSf condition of the smooth filters on Y_c, c < r_o^2
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", SMOOTH_KINDS)
@pytest.mark.parametrize("make", [single_integrator, drifting_system])
def test_smooth_filters_strict_on_region(kind, make):
    filt = make(kind)
    assert filt.smooth is True
    rng = np.random.default_rng(2)
    pts = random_points(rng, 4000)
    c = 0.2  # < r_o^2 = 0.25
    t = filt.terms(pts)
    inside = t["h"] >= -c
    pts = pts[inside]
    t = {k: v[inside] for k, v in t.items()}
    assert len(pts) > 3000
    assert np.all(np.isfinite(t["log_margin"]))  # margin > 0, even where it underflows
    assert np.all(t["margin"] >= 0)
    # the stable margin is the margin of the kappa actually produced
    kappa = filt.evaluate(pts)
    direct = np.einsum("ij,ij->i", t["a"], kappa) - t["b"]
    scale = 1 + np.abs(t["b"]) + np.linalg.norm(t["a"], axis=1) * np.linalg.norm(kappa, axis=1)
    assert np.max(np.abs(direct - t["margin"]) / scale) < 1e-12


# --------------------------------------------------------------------------------------
# The saddle of a log-sum-exp composition: a -> 0 with N < 0
# --------------------------------------------------------------------------------------
def _saddle_points():
    pts = [SADDLE.copy()]
    for k in range(3, 13):
        d = 10.0**-k
        for direction in ((1, 0), (0, 1), (1 / math.sqrt(2), -1 / math.sqrt(2))):
            pts.append(SADDLE + d * np.array(direction))
    return np.array(pts)


@pytest.mark.parametrize("kind", SMOOTH_KINDS)
def test_finite_and_close_to_kd_at_saddle(kind):
    filt = two_disc_filter(kind)
    pts = _saddle_points()
    t = filt.terms(pts)
    assert np.all(t["N"] < -0.5)  # b < 0: h(saddle) = 3/4 - log(2)/4 > 0
    assert t["s"][0] == 0.0  # grad h vanishes exactly at the saddle
    kappa = filt.evaluate(pts)
    assert np.all(np.isfinite(kappa))
    kd = np.column_stack([4 - pts[:, 0], -pts[:, 1]])
    dev = np.linalg.norm(kappa - kd, axis=1)
    bounds = np.array(
        [
            tail_bound(kind, float(N), float(math.sqrt(s)), float(TAU))
            for N, s in zip(t["N"], t["s"], strict=True)
        ]
    )
    # the Sontag bounds are tight: allow the rounding of kappa_d + correction (|kappa_d| ~ 2)
    assert np.all(dev <= bounds * (1 + 1e-9) + 2e-15)
    assert dev[0] == 0.0 and np.max(dev) < 1e-6
    assert np.all(filt.defined(pts))
    # Jacobian of kappa at the saddle equals that of kappa_d (correction is flat there)
    ysx = ca.SX.sym("y", 2)
    jac = ca.Function("J", [ysx], [ca.jacobian(filt.function(ysx), ysx)])
    assert np.allclose(np.asarray(jac(SADDLE)), [[-1, 0], [0, -1]], atol=1e-12, rtol=0)


def test_naive_multiplier_fails_at_saddle():
    """Regression test of the pitfall: u = N/||a||^2 and smoothing the slack N."""
    filt = two_disc_filter("half_sontag")
    pts = _saddle_points()
    t = filt.terms(pts)
    a, s, N = t["a"], t["s"], t["N"]
    tau = float(TAU)
    kd = np.column_stack([4 - pts[:, 0], -pts[:, 1]])
    with np.errstate(all="ignore"):
        u = N / s
        naive_hs = kd + ((u + np.sqrt(u**2 + tau)) / 2)[:, None] * a
        naive_slack = kd + (tau * np.log1p(np.exp(N / tau)) / s)[:, None] * a
    assert np.isnan(naive_hs[0]).all()  # -inf + inf at the saddle
    assert np.isnan(naive_slack[0]).all()  # 0 * inf
    dev_slack = np.linalg.norm(naive_slack[1:] - kd[1:], axis=1)
    assert np.max(dev_slack) > 1e4  # phi(N) a / ||a||^2 blows up near the saddle
    ours = filt.evaluate(pts)
    assert np.all(np.isfinite(ours))


# --------------------------------------------------------------------------------------
# Constraint composition
# --------------------------------------------------------------------------------------
def test_combination_bounds_sampled():
    parts = [disc(2, 0), disc(0, 3, sp.Rational(3, 10)), (Y1 + 1) ** 2 / 4 + Y2**2 / 9 - 1]
    k = 3
    comb = combine_constraints(parts, sharpness=k)
    assert isinstance(comb, Combination)
    assert comb.undercut == sp.log(3) / 3
    rng = np.random.default_rng(3)
    pts = random_points(rng, 5000, box=((-20.0, 20.0), (-20.0, 20.0)))
    h, hmin = comb.evaluate(Y, pts)
    assert np.all(np.isfinite(h))
    assert np.all(h <= hmin + 1e-12)
    assert np.all(h >= hmin - math.log(3) / k - 1e-12)
    # far away the unshifted log-sum-exp underflows to log(0): the shift matters
    naive = sp.lambdify(Y, comb.h, modules="numpy")
    with np.errstate(all="ignore"):
        far = naive(60.0, 60.0)
    assert not np.isfinite(far)
    h_far, hmin_far = comb.evaluate(Y, [[60.0, 60.0]])
    assert np.isfinite(h_far[0]) and hmin_far[0] - math.log(3) / k <= h_far[0] <= hmin_far[0]


def test_single_constraint_passes_through():
    h = disc(2, 0)
    comb = combine_constraints([h])
    assert comb.h is h and comb.undercut == 0 and comb.sharpness is None
    assert (
        build_filter(
            Y,
            sp.zeros(2, 1),
            sp.eye(2),
            comb,
            sp.Matrix([-Y1, -Y2]),
            alpha=1,
            epsilon=20,
            kind="softplus",
            tau=TAU,
        ).h
        is h
    )
    with pytest.raises(FilterError):
        combine_constraints([h, disc(0, 0)])


# --------------------------------------------------------------------------------------
# One construction: symbolic and casadi agree
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("make", [drifting_system, two_disc_filter])
def test_symbolic_and_casadi_agree(kind, make):
    filt = make(kind)
    mp.mp.dps = 40
    kappa_mp = sp.lambdify(Y, filt.kappa, modules="mpmath")
    margin_mp = sp.lambdify(Y, filt.margin_expr, modules="mpmath")
    excess_mp = sp.lambdify(Y, filt.margin_excess_expr, modules="mpmath")
    rng = np.random.default_rng(4)
    pts = random_points(rng, 80)
    t = filt.terms(pts)
    pts = pts[t["s"] > 1e-6][:30]
    num = filt.evaluate(pts)
    marg = filt.margin(pts)
    err = 0.0
    merr = 0.0
    for p, k_num, m_num in zip(pts, num, marg, strict=True):
        x1, x2 = mp.mpf(p[0]), mp.mpf(p[1])
        k_ref = np.array([float(v) for v in kappa_mp(x1, x2)], dtype=float).ravel()
        err = max(err, float(np.max(np.abs(k_ref - k_num)) / max(1.0, np.max(np.abs(k_ref)))))
        m_ref = margin_mp(x1, x2)
        e_ref = excess_mp(x1, x2)
        assert abs(m_ref - e_ref) <= mp.mpf(10) ** -25 * (1 + abs(m_ref))
        merr = max(merr, abs(float(m_ref) - m_num) / max(1.0, abs(float(m_ref))))
    assert err < 1e-12, err
    assert merr < 1e-12, merr


@pytest.mark.parametrize("kind", SMOOTH_KINDS)
def test_division_free_correction_equals_phi_of_multiplier(kind):
    """kappa - kappa_d = phi(N/||a||^2) a^T, phi from multiplier_phi, at high precision."""
    filt = single_integrator(kind, sigma=sp.Integer(3))
    u = sp.Symbol("u", real=True)
    phi = sp.lambdify(u, multiplier_phi(kind, u, TAU), modules="mpmath")
    mp.mp.dps = 40
    rng = np.random.default_rng(5)
    pts = random_points(rng, 60)
    t = filt.terms(pts)
    keep = t["s"] > 1e-3
    pts, N, s, a = pts[keep], t["N"][keep], t["s"][keep], t["a"][keep]
    kd = np.column_stack([4 - pts[:, 0], 0.1 - pts[:, 1]])
    corr = filt.evaluate(pts) - kd
    for ci, Ni, si, ai in zip(corr, N, s, a, strict=True):
        ref = float(phi(mp.mpf(Ni) / mp.mpf(si))) * ai
        assert np.allclose(ci, ref, rtol=1e-10, atol=1e-13)


def test_sontag_rationalisation_is_exact():
    N = sp.Symbol("N", real=True)
    s, tau = sp.symbols("s tau", positive=True)
    R = sp.sqrt(N**2 + tau * s**2)
    for kind, k in (("sontag", 1), ("half_sontag", 2)):
        phi = multiplier_phi(kind, N / s, sp.Rational(1, 7)).subs(sp.Rational(1, 7), tau)
        corr = tau * s / (k * (R - N))  # R - N > 0 wherever s > 0 or N < 0
        assert sp.simplify(sp.expand((phi - corr) * (R - N))) == 0


@pytest.mark.parametrize("kind", SMOOTH_KINDS)
def test_phi_dominates_relu(kind):
    u = sp.Symbol("u", real=True)
    mp.mp.dps = 80  # 1 + exp(-150) must not round to 1 in the reference
    for tau in (sp.Rational(1, 100), sp.Rational(1, 2), sp.Integer(3)):
        phi = sp.lambdify(u, multiplier_phi(kind, u, tau), modules="mpmath")
        for x in float(tau) * np.linspace(-150, 150, 301):
            val = phi(mp.mpf(x))
            assert val > max(0, x)
            assert val >= 0
    sup = {
        "softplus": float(TAU) * math.log(2),
        "gaussian": float(TAU) * math.sqrt(2 / math.pi),
        "half_sontag": math.sqrt(float(TAU)) / 2,
        "sontag": math.sqrt(float(TAU)),
    }[kind]
    assert float(multiplier_phi(kind, sp.Integer(0), TAU)) == pytest.approx(sup, rel=1e-14)


# --------------------------------------------------------------------------------------
# Undefined points: a = 0, b >= 0
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", KINDS)
def test_obstacle_centre_is_inf_not_nan(kind):
    filt = single_integrator(kind)
    centre = np.array([2.0, 0.0])
    out = filt.evaluate(centre)
    assert np.all(np.isposinf(out))
    assert not filt.defined(centre)
    assert filt.margin(centre) == pytest.approx(-0.25)  # -b = -alpha r_o^2
    assert np.isneginf(filt.log_margin(centre))


# --------------------------------------------------------------------------------------
# Sampled ISSf check
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", SMOOTH_KINDS)
def test_issf_check_finds_obstacle_centre(kind):
    filt = single_integrator(kind)
    bad = issf_check(filt, Region(BOX, c=0.3), samples=2048, starts=8)
    assert bad.label == "sampled"
    assert not bad.holds_sampled
    assert len(bad.infeasible_points) == 1
    p = bad.infeasible_points[0]
    assert np.allclose(p.point, (2.0, 0.0), atol=1e-7)
    assert p.b == pytest.approx(0.25, abs=1e-9)
    good = issf_check(filt, Region(BOX, c=0.2), samples=2048, starts=8)
    assert good.holds_sampled, good
    assert good.infeasible_points == ()
    assert good.worst_margin >= 0 and math.isfinite(good.worst_log_margin)
    assert good.samples > 1500


def test_issf_check_saddle_is_degenerate_not_infeasible():
    filt = two_disc_filter("gaussian")
    res = issf_check(filt, Region(BOX, c=0.2), samples=2048, starts=10)
    assert res.holds_sampled
    assert res.infeasible_points == ()
    assert any(np.allclose(p.point, SADDLE, atol=1e-7) and p.b < 0 for p in res.degenerate_points)
    res = issf_check(filt, Region(BOX, c=0.3), samples=2048, starts=10)
    centres = sorted(p.point for p in res.infeasible_points)
    assert len(centres) == 2
    assert np.allclose(centres, [(2.0, -1.0), (2.0, 1.0)], atol=1e-6)


def test_issf_check_qp_is_not_strict():
    res = issf_check(single_integrator("qp"), Region(BOX, c=0.2), samples=1024, starts=4)
    assert res.worst_margin == 0.0 and not res.holds_sampled


# --------------------------------------------------------------------------------------
# Input errors
# --------------------------------------------------------------------------------------
def test_input_errors():
    kd = sp.Matrix([-Y1, -Y2])
    base = dict(alpha=1, epsilon=20, kind="softplus", tau=TAU)
    with pytest.raises(TypeError):
        build_filter(Y, sp.zeros(2, 1), sp.eye(2), disc(2, 0), kd, **{**base, "alpha": "1"})
    with pytest.raises(FilterError, match="undeclared"):
        build_filter(Y, sp.zeros(2, 1), sp.eye(2), disc(2, 0) + sp.Symbol("p"), kd, **base)
    with pytest.raises(FilterError):
        build_filter(Y, sp.zeros(2, 1), sp.eye(2), disc(2, 0), kd, **{**base, "tau": None})
    with pytest.raises(FilterError):
        build_filter(Y, sp.zeros(2, 1), sp.eye(2), disc(2, 0), kd, **{**base, "kind": "relu"})
    with pytest.raises(FilterError):
        build_filter(Y, sp.zeros(3, 1), sp.eye(2), disc(2, 0), kd, **base)
    with pytest.raises(FilterError):
        build_filter(Y, sp.zeros(2, 1), sp.eye(2), disc(2, 0), kd, **{**base, "epsilon": -1})


# --------------------------------------------------------------------------------------
# Equivalent symbolic forms (RomFilter.kappa_forms and friends)
# --------------------------------------------------------------------------------------
def _expected_forms(kind, n_parts):
    per_composition = 2 if kind in ("softplus", "sontag", "half_sontag") else 1
    return per_composition * (2 if n_parts >= 2 else 1)


def _mp_values(exprs, point):
    """Values of sympy expressions at a point, in mpmath at 30 digits (None if undefined)."""
    out = []
    for fn in exprs:
        try:
            val = fn(*point)
        except (ZeroDivisionError, ValueError):
            out.append(None)
            continue
        vals = [mp.mpf(v) for v in (val if isinstance(val, list) else [val])]
        out.append(vals if all(mp.isfinite(v) for v in vals) else None)
    return out


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("make", [single_integrator, drifting_system, two_disc_filter])
def test_equivalent_forms_agree_at_30_digits(kind, make):
    filt = make(kind)
    n_forms = _expected_forms(kind, filt.combination.n_parts)
    assert len(filt.kappa_forms) == len(filt.jacobian_forms) == n_forms
    assert len(filt.margin_excess_forms) == n_forms
    assert len(filt.s_forms) == len(filt.b_forms) == (2 if filt.combination.n_parts >= 2 else 1)
    assert filt.kappa_forms[0] == filt.kappa and filt.s_forms[0] == filt.s
    assert filt.b_forms[0] == filt.b and filt.margin_excess_forms[0] == filt.margin_excess_expr
    assert filt.jacobian_forms[0] == filt.kappa.jacobian(Y)
    assert len(set(filt.kappa_forms)) == n_forms  # really different expressions

    def lamb(forms):
        return [sp.lambdify(Y, list(F) if F.is_Matrix else F, "mpmath", cse=True) for F in forms]

    groups = {
        "kappa": lamb(filt.kappa_forms),
        "jacobian": lamb(filt.jacobian_forms),
        "margin_excess": lamb(filt.margin_excess_forms),
        "s": lamb(filt.s_forms),
        "b": lamb(filt.b_forms),
    }
    rng = np.random.default_rng(11)
    compared = 0
    with mp.workdps(30):
        for p in random_points(rng, 12):
            point = [mp.mpf(float(v)) for v in p]
            for name, fns in groups.items():
                values = [v for v in _mp_values(fns, point) if v is not None]
                assert values, f"no form of {name} is defined at {p}"
                for other in values[1:]:
                    for ref, v in zip(values[0], other, strict=True):
                        assert abs(v - ref) <= mp.mpf(10) ** -20 * (1 + abs(ref)), (name, p)
                        compared += 1
    assert compared > 0 or n_forms == 1


def test_multiplier_form_identities_are_symbolic():
    """tau s/(k(R - N)) = (N + R)/(k s) and log(1 + e^z) = z + log(1 + e^-z), by sympy."""
    from romsynth.filters.rom import _COEF, _SympyBackend

    N = sp.Symbol("N", real=True)
    s, tau = sp.symbols("s tau", positive=True)
    R = sp.sqrt(N**2 + tau * s**2)
    for kind in ("sontag", "half_sontag", "softplus"):
        c1, m1, _ = _COEF[kind](_SympyBackend(), N, s, tau)
        c2, m2, _ = _COEF[kind](_SympyBackend(alt=True), N, s, tau)
        assert c1 != c2
        assert sp.simplify(c1 - c2) == 0, kind
        assert sp.simplify(m1 - m2) == 0, kind
    c1, _, _ = _COEF["half_sontag"](_SympyBackend(), N, s, tau)
    c2, _, _ = _COEF["half_sontag"](_SympyBackend(alt=True), N, s, tau)
    # the proof: (R - N)(R + N) = tau s^2
    assert sp.expand((R - N) * (R + N)) == tau * s**2
    assert sp.simplify(c1 * 2 * (R - N) - tau * s) == 0 and sp.simplify(c2 * 2 * s - (N + R)) == 0
    c1, _, _ = _COEF["softplus"](_SympyBackend(), N, s, tau)
    c2, _, _ = _COEF["softplus"](_SympyBackend(alt=True), N, s, tau)
    assert sp.expand(sp.exp(c1 / tau) - sp.exp(c2 / tau)) == 0  # 1 + e^z = e^z (1 + e^-z)


def test_softmin_forms_and_derivative_identities_are_symbolic():
    """Self-shifted weights equal the plain ones; dH and dW_j identities of the chain rule."""
    from romsynth.filters.rom import _SympyBackend

    k = sp.Symbol("k", positive=True)
    hs = list(sp.symbols("h0:3", real=True))
    h_plain, w_plain = _SympyBackend("plain").softmin(hs, k)
    h_self, w_self = _SympyBackend("self").softmin(hs, k)
    assert h_plain == h_self
    for a, b in zip(w_plain, w_self, strict=True):
        assert a != b and sp.simplify(a - b) == 0
    t = sp.Symbol("t", real=True)
    hf = [sp.Function(f"g{i}")(t) for i in range(3)]
    H, W = _SympyBackend("plain").softmin(hf, k)
    mean = sum(Wl * sp.diff(hl, t) for Wl, hl in zip(W, hf, strict=True))
    assert sp.simplify(sp.diff(H, t) - mean) == 0
    for j in range(3):
        assert sp.simplify(sp.diff(W[j], t) + k * W[j] * (sp.diff(hf[j], t) - mean)) == 0


def test_alternative_forms_are_finite_where_the_first_is_not():
    """The point of the forms: each is finite (in floats) where another overflows or is 0/0."""

    def floats(expr, point):
        with np.errstate(all="ignore"):
            return np.array(sp.lambdify(Y, expr, "numpy")(*point), dtype=float)

    def reference(expr, point):
        with mp.workdps(30):
            return np.array(sp.lambdify(Y, expr, "mpmath")(*point), dtype=float)

    # far from the discs the plain weights are 0/0 in floats; the self-shifted ones are not
    filt = two_disc_filter("softplus")
    far = (60.0, 40.0)
    assert not np.isfinite(floats(filt.s_forms[0], far))
    assert floats(filt.s_forms[1], far) == pytest.approx(reference(filt.s_forms[0], far), rel=1e-12)
    # half-Sontag near the disc centre (N ~ 0.25 >> sqrt(tau) s ~ 1e-10): R - N is 0 in
    # floats, so tau s/(2(R - N)) is not finite; (N + R)/(2s) keeps every digit
    hs = single_integrator("half_sontag")
    pt = (2.0, 1e-5)
    first, second = (list(F) for F in hs.kappa_forms)
    assert not np.all(np.isfinite(floats(first, pt)))
    assert floats(second, pt) == pytest.approx(reference(first, pt), rel=1e-12)
