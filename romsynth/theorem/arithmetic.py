"""Theorem 2 as arithmetic: gain condition, mu, the beta fixed point and the inflation c.

All decisive checks are done in exact rationals (:class:`fractions.Fraction`) from sound
upper bounds rounded up; floats only steer choices.

- Gain condition (eq. gain-conditions): lambda >= alpha + eps mu / (4 rho); given alpha,
  mu_max = 4 rho (lambda - alpha) / eps; given mu, alpha_max = lambda - eps mu / (4 rho).
- Inflation (Theorem 2): c = (sigma delta^2 / 4 + iota / mu) / alpha.
- The disturbance bound wbar(beta) = u0 + u1 sqrt(beta) (u1 = 0 when w does not depend
  on the tracking error), iota = gamma wbar^2, and Definition 1's beta > iota / lambda.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

__all__ = [
    "DisturbanceModel",
    "BetaChoice",
    "mu_max",
    "alpha_max",
    "gain_condition_margin",
    "inflation",
    "choose_beta",
    "rational_sqrt_up",
]


#: An exact rational upper bound of sqrt(2) (1.414214**2 = 2.0000012... > 2), used for
#: ||(rdot, r_ff)|| <= sqrt(2) max(||rdot||, ||r_ff||) when r_ff repeats rdot's bound.
SQRT2_UPPER = Fraction(1414214, 1000000)
assert SQRT2_UPPER * SQRT2_UPPER > 2


@dataclass(frozen=True)
class DisturbanceModel:
    """wbar(beta) = u0 + u1 sqrt(beta): a sound bound of sup ||w|| over Omega_beta.

    ``u0`` and ``u1`` are exact rationals (sound upper bounds rounded up).
    """

    u0: Fraction
    u1: Fraction

    def wbar(self, sqrt_beta: Fraction) -> Fraction:
        return self.u0 + self.u1 * sqrt_beta


@dataclass(frozen=True)
class BetaChoice:
    """The chosen beta = s^2 (s rational, so sqrt(beta) is exact) and why."""

    feasible: bool
    s: Fraction | None
    reason: str
    small_gain: float | None  # sqrt(gamma/lambda) * u1, must be < 1

    @property
    def beta(self) -> Fraction | None:
        return None if self.s is None else self.s * self.s


def mu_max(rho: Fraction, decay: Fraction, alpha: Fraction, epsilon: Fraction) -> Fraction:
    """The largest mu allowed by the gain condition: 4 rho (lambda - alpha) / eps."""
    return 4 * rho * (decay - alpha) / epsilon


def alpha_max(rho: Fraction, decay: Fraction, mu: Fraction, epsilon: Fraction) -> Fraction:
    """The largest alpha allowed by the gain condition: lambda - eps mu / (4 rho)."""
    return decay - epsilon * mu / (4 * rho)


def gain_condition_margin(
    rho: Fraction, decay: Fraction, alpha: Fraction, epsilon: Fraction, mu: Fraction
) -> Fraction:
    """lambda - alpha - eps mu / (4 rho): the condition holds iff this is >= 0."""
    return decay - alpha - epsilon * mu / (4 * rho)


def inflation(
    alpha: Fraction, mu: Fraction, iota: Fraction, sigma: Fraction | None, delta: Fraction
) -> Fraction:
    """c = (sigma delta^2 / 4 + iota / mu) / alpha (Theorem 2); sigma None drops the term."""
    term = iota / mu
    if sigma is not None:
        term += sigma * delta * delta / 4
    return term / alpha


def rational_sqrt_up(value: float, digits: int = 12) -> Fraction:
    """A rational s >= sqrt(value) (value >= 0), with about ``digits`` significant digits."""
    if value <= 0:
        return Fraction(0)
    root = Fraction(math.sqrt(value)).limit_denominator(10**digits)
    while root * root < Fraction(value):
        root += Fraction(1, 10**digits)
    return root


def _rational_up(value: float, digits: int = 12) -> Fraction:
    """A rational >= value (value >= 0) with about ``digits`` significant digits."""
    if value <= 0:
        return Fraction(0)
    out = Fraction(value).limit_denominator(10**digits)
    while out < Fraction(value):
        out += Fraction(1, 10**digits)
    return out


def choose_beta(
    disturbance: DisturbanceModel,
    gamma: Fraction,
    decay: Fraction,
    *,
    minimum: Fraction = Fraction(0),
    maximum: Fraction | None = None,
    prefer_large: bool = False,
    headroom: Fraction = Fraction(21, 20),
) -> BetaChoice:
    """Solve the fixed point beta > gamma wbar(beta)^2 / lambda (Definition 1).

    With s = sqrt(beta): s sqrt(lambda) > sqrt(gamma) (u0 + u1 s), feasible iff
    sqrt(gamma/lambda) u1 < 1 (the small-gain condition), from
    s_min = sqrt(gamma) u0 / (sqrt(lambda) - sqrt(gamma) u1). The choice is
    ``max(headroom * s_min, sqrt(minimum))`` (the start must lie in Omega_beta), or the
    largest allowed (``maximum``) when ``prefer_large`` (wbar does not grow with beta);
    the exact inequality is re-checked in rationals.
    """
    g, lam = float(gamma), float(decay)
    u0, u1 = float(disturbance.u0), float(disturbance.u1)
    loop = math.sqrt(g / lam) * u1 if lam > 0 else math.inf
    if loop >= 1:
        return BetaChoice(
            False,
            None,
            f"small-gain failure: sqrt(gamma/lambda) * u1 = {loop:.4g} >= 1 (gamma = {g:.4g}, "
            f"lambda = {lam:.4g}, u1 = sup ||J_kappa g|| / sqrt(rho) = {u1:.4g}): the filter "
            "varies too fast for the tracking loop",
            loop,
        )
    s_min = math.sqrt(g) * u0 / (math.sqrt(lam) - math.sqrt(g) * u1)
    low = rational_sqrt_up(float(minimum)) if minimum > 0 else Fraction(0)
    high = rational_sqrt_up(float(maximum)) if maximum is not None else None
    if high is not None and maximum is not None:
        while high * high > maximum:
            high -= Fraction(1, 10**12)
    if prefer_large and high is not None:
        s = high
    else:
        s = max(_rational_up(s_min) * headroom, low)
        if s == 0:
            s = high if high is not None else Fraction(1)
    if high is not None and s > high:
        return BetaChoice(
            False,
            None,
            f"beta would have to be at least {float(s * s):.4g} (fixed point "
            f"{s_min**2:.4g}, start {float(minimum):.4g}) but Omega_beta fits in the declared "
            f"coordinate bounds only up to beta = {float(maximum):.4g}",
            loop,
        )
    wbar = disturbance.wbar(s)
    if not s * s * decay > gamma * wbar * wbar:
        return BetaChoice(False, None, "beta > iota/lambda fails in exact arithmetic", loop)
    return BetaChoice(True, s, "", loop)
