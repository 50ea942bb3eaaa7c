"""Theorem 2's hypothesis on the start: x0 in W = {B + c >= 0} and in Omega_beta.

B(x) = h(pi(x)) - V(x) / mu, so B(x0) + c >= inf h(pi(x0)) - sup V(x0) / mu + c, with h
enclosed by the sound bounder at the point pi(x0) and V(x0) bounded by the simulation
function (exact rationals). When V(x0) has no enclosure the start may still be provably
outside W: B + c <= h(pi(x0)) + c < 0.
"""

from __future__ import annotations

from fractions import Fraction

import sympy as sp

from romsynth.certificate import explain
from romsynth.certificate.records import Condition
from romsynth.core import exact

__all__ = ["start_condition"]


def start_condition(s, v0: Fraction | None, beta: Fraction, c: Fraction, mu: Fraction) -> list:
    """The ``start_in_W`` condition (a list of one) for the start point of the problem."""
    from romsynth.bounds import Box, inf

    p = s.problem
    if p.start.point is None:
        return [Condition.stated("start_in_W", explain.start_box(), False, "sampled")]
    y0 = s.start_y
    box = Box(tuple(p.rom.states), tuple(y0), tuple(y0))
    h0 = inf(s.rom_filter.h, box, quantity="h(y0)", time_limit=2.0)
    if v0 is None:
        outside = _below_inflation(s, box, y0, c)
        if outside is not None:
            return [outside]
    if h0.rigorous is None or v0 is None:
        return [Condition.stated("start_in_W", explain.start_not_enclosed(), False, "sampled")]
    return [_in_w(s, exact.to_fraction(h0.rigorous), v0, beta, c, mu)]


def _in_w(s, h_low: Fraction, v0: Fraction, beta: Fraction, c: Fraction, mu: Fraction):
    y0 = s.start_y
    ws = s.problem.certificate.workspace
    inside_y = all(
        float(lo) <= v <= float(hi) for v, lo, hi in zip(y0, ws.lower, ws.upper, strict=True)
    )
    b_plus_c = h_low - v0 / mu + c
    ok = inside_y and v0 <= beta and b_plus_c >= 0
    return Condition.stated(
        "start_in_W",
        explain.start_in_w(ok, inside_y, y0, h_low, v0, beta, b_plus_c),
        ok,
        "interval",
        value=b_plus_c,
        margin=min(b_plus_c, beta - v0),
        exact={"h0_lower": exact.fraction_text(h_low), "V0_upper": exact.fraction_text(v0)},
    )


def _below_inflation(s, box, y0, c: Fraction) -> Condition | None:
    """When V(x0) has no enclosure (kappa undefined at pi(x0)), the start may still be
    provably outside W: B + c = h - V/mu + c <= h + c < 0 needs only h(pi(x0)) + c < 0."""
    from romsynth.bounds import sup

    h_up = sup(s.rom_filter.h, box, quantity="h(y0)", time_limit=2.0).rigorous
    if h_up is None or exact.to_fraction(h_up) + c >= 0:
        return None
    at = dict(zip(s.problem.rom.states, (sp.nsimplify(v) for v in y0), strict=True))
    a0 = [sp.simplify(e.subs(at)) for e in s.rom_filter.a]
    b0 = sp.simplify(s.rom_filter.b.subs(at))
    where = ""
    if all(e == 0 for e in a0) and b0.is_number and b0 >= 0:
        where = explain.filter_undefined_at(sp.sstr(b0))
    return Condition.stated(
        "start_in_W",
        explain.start_in_obstacle(h_up, c, y0, where),
        False,
        "interval",
        value=float(h_up) + float(c),
        margin=float(h_up) + float(c),
    )
