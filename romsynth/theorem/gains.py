"""The declared gains alpha, epsilon, sigma as exact rational enclosures.

A problem may declare an irrational gain (``alpha: sqrt(2)``, ``epsilon: pi``). Theorem 2's
arithmetic (:mod:`romsynth.theorem.arithmetic`) is exact in rationals, so each gain is
enclosed by rationals ``lo <= g <= hi`` (an interval evaluation accurate to 200 bits,
rounded outward, then widened by :data:`WIDEN`; ``lo == hi`` for a rational) and every
formula takes the end that makes it conservative:

- mu_max = 4 rho (lambda - alpha) / eps and the gain-condition margin lambda - alpha -
  eps mu / (4 rho) decrease in alpha and eps: alpha_hi, eps_hi (a smaller mu is allowed,
  and a margin proved at the upper ends holds at the true gains);
- alpha_max = lambda - eps mu / (4 rho): eps_hi (a lower bound of the true alpha_max);
- c = (sigma delta^2 / 4 + iota / mu) / alpha grows with sigma and shrinks with alpha:
  sigma_hi, alpha_lo. A c at least the true one is still a valid inflation: with a
  linear alpha, Bdot >= -alpha (B + c) keeps {B + c' >= 0} invariant for every c' >= c.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

from romsynth.theorem import arithmetic as thm

__all__ = ["Gains", "gains_of", "enclose"]

Interval = tuple[Fraction, Fraction]


def enclose(value: object) -> Interval:
    """Rationals lo <= value <= hi for a declared constant (lo == hi when rational)."""
    from romsynth.bounds.compiler import constant_interval

    return constant_interval(sp.sympify(value) if not isinstance(value, sp.Basic) else value)


@dataclass(frozen=True)
class Gains:
    """alpha, epsilon and sigma (None when omitted) as rational enclosures."""

    alpha: Interval
    epsilon: Interval
    sigma: Interval | None

    @property
    def exact(self) -> bool:
        """True when every gain is rational (each enclosure is a point)."""
        pairs = [self.alpha, self.epsilon] + ([self.sigma] if self.sigma else [])
        return all(lo == hi for lo, hi in pairs)

    def mu_max(self, rho: Fraction, decay: Fraction) -> Fraction:
        return thm.mu_max(rho, decay, self.alpha[1], self.epsilon[1])

    def gain_margin(self, rho: Fraction, decay: Fraction, mu: Fraction) -> Fraction:
        return thm.gain_condition_margin(rho, decay, self.alpha[1], self.epsilon[1], mu)

    def alpha_max(self, rho: Fraction, decay: Fraction, mu: Fraction) -> Fraction:
        return thm.alpha_max(rho, decay, mu, self.epsilon[1])

    def inflation(self, mu: Fraction, iota: Fraction, delta: Fraction) -> Fraction:
        sigma = None if self.sigma is None else self.sigma[1]
        return thm.inflation(self.alpha[0], mu, iota, sigma, delta)


#: An irrational gain's enclosure is widened by this relative amount, so that any finer
#: sound enclosure (verify's, at 512 bits) lies inside it and verify's rebuilt mu_max, c
#: and margins are at least as favourable as certify's (arb's balls at different
#: precisions need not nest by themselves).
WIDEN = Fraction(1, 2**240)


def _widened(pair: Interval) -> Interval:
    lo, hi = pair
    if lo == hi:
        return pair
    return lo - abs(lo) * WIDEN, hi + abs(hi) * WIDEN


def gains_of(problem) -> Gains:
    """The problem's safety gains, enclosed (module docstring); each is positive."""
    safety = problem.safety
    sigma = None if safety.sigma is None else _widened(enclose(safety.sigma))
    gains = Gains(_widened(enclose(safety.alpha)), _widened(enclose(safety.epsilon)), sigma)
    for name, pair in (("alpha", gains.alpha), ("epsilon", gains.epsilon), ("sigma", sigma)):
        if pair is not None and not pair[0] > 0:
            raise ValueError(f"safety.{name}'s enclosure [{pair[0]}, {pair[1]}] is not > 0")
    return gains
