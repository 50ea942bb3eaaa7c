"""Definition 1 and Theorem 2 in exact rationals, rebuilt from the certificate's constants.

Claims re-checked (iota, alpha_max and c must be *exactly* the rebuilt values, and every
condition's value and margin the rebuilt ones):

- ``wbar``: wbar = u0 + u1 sqrt(beta) from the bound claims (A2 delta for w = J_kappa d;
  A0 + A2 delta + A1 sqrt(beta/rho) for w = rdot, times 1.414214 >= sqrt 2 for
  w = (rdot, r_ff)), exact when beta is a rational square;
- ``iota`` = gamma wbar^2; ``beta_fixed_point`` (Definition 1): beta > iota / lambda;
- ``gain_condition`` (eq. (gain-conditions)): 0 < mu <= mu_max = 4 rho (lambda - alpha)/eps,
  and ``alpha_max`` = lambda - eps mu / (4 rho);
- ``inflation`` (Theorem 2): c = (sigma delta^2/4 + iota/mu)/alpha; ``region_closure``
  (docs/method.md, section 2): c <= cbar; ``beta_within_cap``: beta <= beta_cap;
- ``omega_in_domain`` (Definition 1, Omega_beta in D): max_i beta (P^-1)_ii / bound_i^2
  <= 1 with the exact inverse of P; ``w_in_box`` (local route, phi depends on w):
  wbar <= w_bound, the box of L and L_w.

Mirrors ``romsynth.theorem.arithmetic`` (``mu_max``, ``alpha_max``, ``inflation``,
``gain_condition_margin``, ``rational_sqrt_up``) and the domain conditions of
``romsynth.theorem.records``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

from flint import fmpq_mat

from romsynth.model.symbolic import SymbolicModel
from romsynth.verify import claims
from romsynth.verify.rational import fq
from romsynth.verify.session import Session

if TYPE_CHECKING:
    from romsynth.verify.bounds import BoundClaims
    from romsynth.verify.dynamics import Dynamics

__all__ = ["check_domain", "check_theorem", "sqrt_lower", "sqrt_upper"]

_SQRT2_UPPER = Fraction(1414214, 1000000)  # 1.414214^2 = 2.0000012... > 2
assert _SQRT2_UPPER * _SQRT2_UPPER > 2


def sqrt_upper(value: Fraction) -> Fraction:
    """A rational >= sqrt(value), exact for perfect squares."""
    if value <= 0:
        return Fraction(0)
    num, den = value.numerator, value.denominator
    rn, rd = math.isqrt(num), math.isqrt(den)
    if rn * rn == num and rd * rd == den:
        return Fraction(rn, rd)
    scale = 10**30
    root = Fraction(math.isqrt(num * scale * scale // den) + 1, scale)
    while root * root < value:
        root += Fraction(1, scale)
    return root


def sqrt_lower(value: Fraction) -> Fraction:
    """A rational <= sqrt(value) (value / sqrt_upper(value)), exact for perfect squares."""
    upper = sqrt_upper(value)
    return value / upper if upper else Fraction(0)


@dataclass(frozen=True)
class _Constants:
    """The certificate's exact constants and the problem's declared gains."""

    lam: Fraction
    gamma: Fraction
    rho: Fraction
    beta: Fraction
    mu: Fraction
    wbar: Fraction
    cbar: Fraction
    alpha: Fraction  # declared gains: the upper ends of verify's own enclosures
    eps: Fraction
    sigma: Fraction | None
    alpha_range: tuple[Fraction, Fraction] = (Fraction(0), Fraction(0))
    eps_range: tuple[Fraction, Fraction] = (Fraction(0), Fraction(0))
    sigma_range: tuple[Fraction, Fraction] | None = None


def _constants(ck: Session, s) -> _Constants:
    lam, gamma, rho = ck.constant("lambda"), ck.constant("gamma"), ck.constant("rho")
    beta, mu = ck.constant("beta"), ck.constant("mu")
    wbar, cbar = ck.constant("wbar"), ck.constant("cbar")
    alpha, eps = _gain(s.alpha), _gain(s.epsilon)
    sigma = None if s.sigma is None else _gain(s.sigma)
    return _Constants(
        lam, gamma, rho, beta, mu, wbar, cbar, alpha[1], eps[1], sigma and sigma[1],
        alpha, eps, sigma,
    )  # fmt: skip


def _gain(value) -> tuple[Fraction, Fraction]:
    """A declared gain enclosed by rationals (a point when rational; 512 bits for an
    irrational one such as sqrt(2), finer than certify's 256, so certify's conservative
    ends lie beyond verify's)."""
    from romsynth.verify.enclose import enclosing_interval

    return enclosing_interval(value, bits=512)


def _wider(pair: tuple[Fraction, Fraction]) -> tuple[Fraction, Fraction]:
    """The enclosure widened by its width (and 2^-200 relative): how far another sound
    enclosure (certify's) may reach; a point stays a point."""
    lo, hi = pair
    if lo == hi:
        return pair
    slack = max(hi - lo, abs(hi) / 2**200)
    return lo - slack, hi + slack


def _gains(dyn: Dynamics, bounds: BoundClaims, rho: Fraction) -> tuple[Fraction, Fraction]:
    """(u0, u1) of ||w|| <= u0 + u1 sqrt(beta) on Omega_beta x Y_cbar."""
    if dyn.vanishes:
        return Fraction(0), Fraction(0)
    if dyn.kind == "jkd":
        return bounds.a2 * bounds.delta, Fraction(0)
    # ||(rdot, r_ff)|| <= sqrt(2) max(||rdot||, ||r_ff||): any rational factor >= sqrt(2)
    scale = Fraction(1) if dyn.kind == "rdot" else _SQRT2_UPPER
    return scale * (bounds.a0 + bounds.a2 * bounds.delta), scale * bounds.a1 / sqrt_lower(rho)


def _require_wbar(ck: Session, k: _Constants, u0: Fraction, u1: Fraction) -> None:
    """wbar is the bound u0 + u1 sqrt(beta) itself (exact when beta is a rational square)."""
    low, high = u0 + u1 * sqrt_lower(k.beta), u0 + u1 * sqrt_upper(k.beta)
    wbar = k.wbar
    ck.require(
        "wbar",
        low <= wbar <= high,
        f"wbar = {float(wbar):.6g} = u0 + u1 sqrt(beta) = {float(high):.6g}, rebuilt from the "
        "confirmed bounds"
        if low <= wbar <= high
        else f"wbar = {float(wbar):.6g} is not u0 + u1 sqrt(beta) = {float(high):.6g} rebuilt "
        "from the bounds" + (" (it is below: not a bound of ||w||)" if wbar < low else ""),
        "constants[wbar]",
    )


def _fixed_point_and_gain(ck: Session, k: _Constants, iota: Fraction) -> list[tuple]:
    """beta > iota/lambda, the gain condition and alpha_max; the rows to compare."""
    ck.require(
        "beta_fixed_point",
        k.beta * k.lam > iota,
        f"beta = {float(k.beta):.6g} > iota/lambda = {float(iota / k.lam):.6g}",
        "constants[beta]",
    )
    mu, rho, eps = k.mu, k.rho, k.eps
    mu_max = 4 * rho * (k.lam - k.alpha) / eps
    gain = k.lam - k.alpha - eps * mu / (4 * rho)
    ck.require(
        "gain_condition",
        0 < mu <= mu_max and gain >= 0,
        f"0 < mu = {float(mu):.6g} <= mu_max = 4 rho (lambda - alpha)/eps = {float(mu_max):.6g}"
        f": lambda - alpha - eps mu/(4 rho) = {float(gain):.6g} >= 0",
        "constants[mu]",
    )
    if ck.cert.constant("alpha_max") is not None:
        widest = _wider(k.eps_range)[1]
        ck.within(
            "alpha_max",
            k.lam - widest * mu / (4 * rho),
            k.lam - eps * mu / (4 * rho),
            "lambda - eps mu / (4 rho)",
        )
    return [
        ("beta_fixed_point", k.beta, k.beta - iota / k.lam, "beta; margin beta - iota/lambda"),
        ("gain_condition", k.lam, _gain_range(k, gain), "lambda; lambda - alpha - eps mu/(4 rho)"),
    ]


def _inflation(ck: Session, k: _Constants, iota: Fraction, delta: Fraction) -> Fraction:
    """c = (sigma delta^2/4 + iota/mu)/alpha, rebuilt exactly, and c <= cbar."""
    alpha_lo = k.alpha_range[0]
    c = _c(iota, k.mu, k.sigma, delta, alpha_lo)
    sigma_wide = None if k.sigma_range is None else _wider(k.sigma_range)[1]
    widest = _c(iota, k.mu, sigma_wide, delta, _wider(k.alpha_range)[0])
    ck.within("c", c, widest, "(sigma delta^2/4 + iota/mu)/alpha", key="inflation")
    c = ck.constant("c")  # the certificate's own: exactly the rebuilt one for rational gains
    ck.require(
        "region_closure", c <= k.cbar, f"c = {float(c):.6g} <= cbar = {float(k.cbar):.6g}",
        "constants[cbar]",
    )  # fmt: skip
    return c


def _gain_range(k: _Constants, gain: Fraction):
    """The gain margin verify rebuilt, or for irrational gains the range certify's own
    conservative enclosure may give (its ends reach at most :func:`_wider`)."""
    if k.alpha_range[0] == k.alpha_range[1] and k.eps_range[0] == k.eps_range[1]:
        return gain
    low = k.lam - _wider(k.alpha_range)[1] - _wider(k.eps_range)[1] * k.mu / (4 * k.rho)
    return (low, gain)


def _c(iota, mu, sigma, delta, alpha) -> Fraction:
    c = iota / mu
    if sigma is not None:
        c += sigma * delta * delta / 4
    return c / alpha


def _recorded_rows(ck: Session, bounds: BoundClaims, beta: Fraction) -> list[tuple]:
    """The bound conditions' values, the ISSf separation and beta <= beta_cap (when
    recorded), to compare with the certificate's conditions."""
    separation = ck.optional("issf_separation")
    shown: list[tuple] = [
        ("bound_delta", bounds.delta, None),
        ("bound_A0", bounds.a0, None),
        ("bound_A1", bounds.a1, None),
        ("bound_A2", bounds.a2, None),
        ("issf", separation, separation),
    ]
    if ck.cert.condition("beta_within_cap") is not None:
        cap = ck.constant("beta_cap")
        ck.require(
            "beta_within_cap",
            0 < cap and beta <= cap,
            f"beta = {float(beta):.6g} <= beta_cap = {float(cap):.6g} (exact)",
            "constants[beta_cap]",
        )
        shown.append(("beta_within_cap", beta, cap - beta))
    return shown


def check_theorem(
    ck: Session, model: SymbolicModel, dyn: Dynamics, bounds: BoundClaims
) -> Fraction:
    """Definition 1 and Theorem 2 in exact rationals; iota, mu_max, alpha_max and c are
    rebuilt here and the certificate's must be the rebuilt ones. Returns the rebuilt c."""
    k = _constants(ck, model.problem.safety)
    u0, u1 = _gains(dyn, bounds, k.rho)
    _require_wbar(ck, k, u0, u1)
    iota = k.gamma * k.wbar * k.wbar
    ck.same("iota", iota, "gamma wbar^2")
    small_gain = math.sqrt(float(k.gamma) / float(k.lam)) * float(u1)
    ck.derived += [float(iota / k.lam), small_gain, float(u0), float(u1)]
    shown = _fixed_point_and_gain(ck, k, iota)
    c = _inflation(ck, k, iota, bounds.delta)
    shown.append(("region_closure", c, k.cbar - c, "c; margin cbar - c"))
    shown += _recorded_rows(ck, bounds, k.beta)
    for key, value, margin, *formula in shown:
        claims.compare_condition(ck, key, value, margin, *formula)
    return c


def check_domain(ck: Session, dyn: Dynamics, P: fmpq_mat) -> None:
    """Omega_beta in D (exact inverse of P), and wbar <= w_bound when phi depends on w."""
    if all(b is None for b in dyn.bounds):
        ck.record("omega_in_domain", True, "no coordinate bounds declared: D is the whole space")
        return
    Pinv = P.inv()
    beta = fq(ck.constant("beta"))
    cap = ck.optional("beta_cap")
    if cap is not None:  # the half-widths of the box around {z'Pz <= beta_cap} (prose)
        ck.derived += [math.sqrt(float(cap) * float(Pinv[i, i])) for i in range(P.nrows())]
    worst = []
    for i, bound in enumerate(dyn.bounds):
        if bound is None:
            continue
        reach = beta * Pinv[i, i] / fq(Fraction(str(bound)) ** 2)
        worst.append((Fraction(int(reach.p), int(reach.q)), dyn.names[i]))
    ratio, name = max(worst)
    ck.record(
        "omega_in_domain",
        ratio <= 1,
        f"max_i beta (P^-1)_ii / bound_i^2 = {float(ratio):.6g} <= 1 (coordinate {name}), exact",
    )
    claims.compare_condition(ck, "omega_in_domain", ratio, None)
    if dyn.w_bound is not None:
        wbar = ck.constant("wbar")
        ck.require(
            "w_in_box",
            wbar <= dyn.w_bound,
            f"wbar = {float(wbar):.6g} <= w_bound = {float(dyn.w_bound):.6g} (the box of L, L_w)",
        )
        claims.compare_condition(ck, "w_in_box", wbar, dyn.w_bound - wbar)
