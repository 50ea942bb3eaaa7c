"""The sentences a reader sees, as pure functions of exact values.

certify writes them and verify rebuilds them from the numbers it re-established, so a
sentence in a certificate is never more than what was proved. Every number in a sentence
is rounded *outward*: the inflation c is rounded up (the guarantee h >= -c shown is never
stronger than the one proved).
"""

from __future__ import annotations

import math
from fractions import Fraction

import sympy as sp

__all__ = [
    "SCOPE",
    "SHOWN_DIGITS",
    "round_up",
    "round_down",
    "guarantee_sentence",
    "obstacle_scales",
    "certificate_notes",
]

#: The scope of Theorem 2's conclusion, as every certified certificate states it.
SCOPE = (
    "for every start state in W = {B + c >= 0} intersected with Omega_beta, for as long as "
    "pi(x(t)) stays in the workspace box Y"
)

#: Significant digits of a number shown in a sentence.
SHOWN_DIGITS = 6


def _rounded(value: Fraction, digits: int, up: bool) -> Fraction:
    if value == 0:
        return Fraction(0)
    exponent = math.floor(math.log10(abs(float(value)))) - digits + 1
    unit = Fraction(10) ** exponent
    steps = value / unit
    whole = math.ceil(steps) if up else math.floor(steps)
    return whole * unit


def round_up(value: Fraction, digits: int = SHOWN_DIGITS) -> Fraction:
    """The smallest number of ``digits`` significant digits that is >= value."""
    return _rounded(Fraction(value), digits, up=True)


def round_down(value: Fraction, digits: int = SHOWN_DIGITS) -> Fraction:
    """The largest number of ``digits`` significant digits that is <= value."""
    return _rounded(Fraction(value), digits, up=False)


def _shown(value: Fraction) -> str:
    return f"{float(value):.{SHOWN_DIGITS}g}"


def _shown_up(value, digits: int) -> str:
    """An irrational bound (a sympy number) shown rounded up to ``digits`` digits."""
    approx = Fraction(float(sp.N(value, 30)))
    return f"{float(round_up(approx * (1 + Fraction(1, 10**12)), digits)):.{digits}g}"


def guarantee_sentence(c: Fraction) -> str:
    """Theorem 2's conclusion h(pi(x(t))) >= -c, with c rounded up (never overstated)."""
    c = Fraction(c)
    if c < 0:
        raise ValueError("the inflation c is negative")
    if c == 0:
        return "h(pi(x(t))) >= 0 for all t >= 0 (no inflation: c = 0)"
    return f"h(pi(x(t))) >= -{_shown(round_up(c))} for all t >= 0"


def obstacle_scales(problem) -> list[Fraction]:
    """-min h_i over the plane for quadratic disc-like constraints (h = ||y - o||^2 - r^2):
    r^2, exact."""
    out = []
    states = problem.rom.states
    for con in problem.safety.constraints:
        if not con.h.is_polynomial(*states) or sp.Poly(con.h, *states).total_degree() != 2:
            continue
        grad = [sp.diff(con.h, s) for s in states]
        solution = sp.solve(grad, states, dict=True)
        if solution:
            value = sp.nsimplify(con.h.subs(solution[0]))
            if value.is_Rational and value < 0:
                out.append(Fraction(int(-value.p), int(value.q)))
    return out


def certificate_notes(problem, undercut: Fraction | float, c: Fraction) -> tuple[str, ...]:
    """The warnings of a certified certificate: a weak inflation, a combined barrier."""
    notes = []
    scales = obstacle_scales(problem)
    if c > 0 and scales:
        smallest = min(scales)
        if c >= smallest / 2:
            notes.append(
                f"weak certificate: the inflation c = {_shown(round_up(c))} is at least half of "
                f"the smallest obstacle scale r_o^2 = {_shown(smallest)}: the guarantee allows "
                "deep penetration"
            )
    if len(problem.safety.constraints) > 1:
        notes.append(
            "several constraints are combined by log-sum-exp; the guarantee is on the "
            "combined h, which under-approximates min_i h_i by at most "
            f"{_shown_up(undercut, 4)}"
        )
    return tuple(notes)
