"""Theorem 2's hypothesis on the start: x0 in W = {B + c >= 0} and in Omega_beta.

B(x) = h(pi(x)) - V(x) / mu, so B(x0) + c >= inf h(pi(x0)) - sup V(x0) / mu + c, with h
enclosed by the sound bounder at the point pi(x0) and V(x0) bounded by the simulation
function (exact rationals). When V(x0) has no enclosure the start may still be provably
outside W: B + c <= h(pi(x0)) + c < 0.

A start box X0 is proved for the whole box: pi(X0) is enclosed inside Y, inf over X0 of
h(pi(x)) and sup over X0 of V(x) (z = T(x, kappa(pi(x)))) are bounded by branch and bound
over X0, and B + c >= inf h - sup V / mu + c >= 0 and sup V <= beta. Before that, points of
X0 are tried where the box provably fails (pi(x) outside Y, V(x) > beta or B(x) + c < 0 by
rigorous bounds at the point); a box that only cannot be proved says which bound failed
by how much.
"""

from __future__ import annotations

import itertools
import math
from fractions import Fraction

import sympy as sp

from romsynth.certificate import explain
from romsynth.certificate.records import Condition
from romsynth.core import exact
from romsynth.theorem.setting import START_BOX_BUDGET

__all__ = ["start_condition"]


def start_condition(
    s, v0: Fraction | None, beta: Fraction, c: Fraction, mu: Fraction, function=None
) -> list:
    """The ``start_in_W`` condition (a list of one) for the start point or box of the problem
    (``function``: the simulation function, whose V a start box is bounded with; None: the
    empirical route's V = ||z||^2)."""
    from romsynth.bounds import inf

    p = s.problem
    if p.start.point is None:
        return [_box_condition(s, v0, beta, c, mu, function)]
    y0 = s.start_y
    box = s.start_box_of(s.rom_filter.h)  # the exact pi(x0), enclosed by rationals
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
    inside_y = all(  # exactly: the enclosure of pi(x0) inside Y's rational ends
        exact.to_fraction(lo) <= a and b <= exact.to_fraction(hi)
        for (a, b), lo, hi in zip(s.start_y_enclosure, ws.lower, ws.upper, strict=True)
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


# ----------------------------------------------------------------------- a start box
#: The branch and bound's budget per quantity over the start box (h, each pi_i; V gets
#: :data:`V_BUDGET`): boxes, not seconds, decide where it stops (the time limit is a safety
#: net), so the bounds are reproducible (``romsynth.theorem.setting.START_BOX_BUDGET``).
BOX_BUDGET = START_BOX_BUDGET
V_BUDGET = {"max_boxes": 40000, "time_limit": 60.0}

#: The box's bounds are shown rounded outward by this relative slack (then to 6 digits),
#: so that verify's own branch and bound can confirm them (``target``) with room to spare.
BOX_SLACK = Fraction(1, 10**4)

#: The relative gap at which the branch and bound of sup V over X0 stops (V's filter terms
#: are costly to bisect; a 1% looser V costs little margin).
BOX_TOL = 0.01

#: At most this many corners of X0 are tried for a point where the box provably fails.
BOX_CORNERS = 16


def _box_condition(s, v0, beta: Fraction, c: Fraction, mu: Fraction, function) -> Condition:
    """``start_in_W`` for the start box X0 (module docstring)."""
    from romsynth.bounds import inf, sup

    image = _pi_image(s)
    if isinstance(image, str):
        return _box_not_enclosed("pi(x)", image)
    outside = _leaves_y(s, image)
    if outside is not None:
        return outside
    h = _h_of_x(s)
    V = _v_of_x(s, function)
    low = inf(h, s.start_box_of(h), quantity="h(pi(X0))", **BOX_BUDGET)
    probes = [_point_in_box(s, low.witness, s.start_box_of(h).symbols), *_corners(s)]
    for point in probes:  # cheap rigorous checks at points first: a box that provably fails
        outside = _leaves_w(s, h, V, point, beta, c, mu)
        if outside is not None:
            return outside
    high = sup(V, s.start_box_of(V), quantity="V(X0)", **V_BUDGET, rel_tol=BOX_TOL)
    point = _point_in_box(s, high.witness, s.start_box_of(V).symbols)
    outside = _leaves_w(s, h, V, point, beta, c, mu)
    if outside is not None:
        return outside
    uppers = [v for v in (v0, high.rigorous) if v is not None]
    if low.rigorous is None:
        return _box_not_enclosed("h(pi(x))", low.reason)
    if not uppers:
        return _box_not_enclosed("V(x)", high.reason)
    h_low = _outward(exact.to_fraction(low.rigorous), up=False)
    v_up = _outward(min(exact.to_fraction(v) for v in uppers), up=True)
    return _box_in_w(s, image, h_low, v_up, beta, c, mu)


def _box_in_w(s, image, h_low: Fraction, v_up: Fraction, beta, c, mu) -> Condition:
    ws = s.problem.certificate.workspace
    beyond = [
        (str(name), lo, hi, ylo, yhi)
        for name, (lo, hi, _, _), ylo, yhi in zip(
            s.problem.rom.states, image, ws.lower, ws.upper, strict=True
        )
        if not (_limit(ylo, up=True) <= lo and hi <= _limit(yhi, up=False))
    ]
    b_plus_c = h_low - v_up / mu + c
    ok = not beyond and v_up <= beta and b_plus_c >= 0
    return Condition.stated(
        "start_in_W",
        explain.start_box_in_w(ok, beyond, h_low, v_up, beta, mu, c, b_plus_c),
        ok,
        "interval",
        value=b_plus_c,
        margin=min(b_plus_c, beta - v_up),
        exact={"h0_lower": exact.fraction_text(h_low), "V0_upper": exact.fraction_text(v_up)},
    )


def _box_not_enclosed(what: str, reason: str) -> Condition:
    return Condition.stated(
        "start_in_W", explain.start_box_not_enclosed(what, reason), False, "sampled"
    )


def _h_of_x(s) -> sp.Expr:
    """h(pi(x)): the (combined) constraint in the FOM states."""
    p = s.problem
    y_sub = dict(zip(p.rom.states, p.rom.state_projection, strict=True))
    return sp.sympify(s.rom_filter.h).subs(y_sub)


def _v_of_x(s, function) -> sp.Expr:
    """V(z) at z = T(x, kappa(pi(x))), in the FOM states (V = ||z||^2 without a function)."""
    z = list(s.start_z0())
    if function is None:
        return sp.Add(*[zi**2 for zi in z])
    return sp.sympify(function.V(z))


def _limit(bound, up: bool) -> Fraction:
    """A workspace end as a rational: exact, or one float step inward when irrational."""
    if bound.is_Rational:
        return exact.to_fraction(bound)
    value = float(sp.N(bound, 30))
    return Fraction(math.nextafter(value, math.inf if up else -math.inf))


def _outward(value: Fraction, up: bool) -> Fraction:
    """``value`` moved outward by :data:`BOX_SLACK` and rounded (outward) to 6 digits."""
    slack = BOX_SLACK * (1 + abs(value))
    return explain.round_up(value + slack) if up else explain.round_down(value - slack)


def _box_corner(s) -> dict:
    """The exact ends of X0 per FOM state (rationals, or floats rounded inward)."""
    p = s.problem
    return {
        x: (_limit(lo, up=True), _limit(hi, up=False))
        for x, (lo, hi) in zip(p.fom.states, p.start.box, strict=True)
    }


def _point_in_box(s, witness, names) -> dict:
    """A point of X0 (exact rationals): the box centre, with the ``witness`` coordinates
    (floats over ``names``, as short rationals) clamped into X0."""
    ends = _box_corner(s)
    point = {x: (lo + hi) / 2 for x, (lo, hi) in ends.items()}
    for x, v in zip(names, witness or (), strict=False):
        lo, hi = ends[x]
        point[x] = min(max(Fraction(v).limit_denominator(10**6), lo), hi)
    return point


def _at_point(expr, point: dict, sense: str) -> Fraction | None:
    """A rigorous upper (``sup``) or lower (``inf``) bound of ``expr`` at one point."""
    from romsynth.bounds import Box, inf, sup

    names = tuple(point)
    box = Box(names, tuple(point[x] for x in names), tuple(point[x] for x in names))
    found = (sup if sense == "sup" else inf)(expr, box, quantity="start point", time_limit=2.0)
    return None if found.rigorous is None else exact.to_fraction(found.rigorous)


def _pi_image(s):
    """pi(X0) enclosed: per ROM state (lo, hi, a point of X0 at lo, a point at hi), exact
    for a coordinate projection; or the bounder's reason (a str) when it cannot enclose."""
    from romsynth.bounds import inf, sup

    ends = _box_corner(s)
    out = []
    for e in s.problem.rom.state_projection:
        if e in ends:
            lo, hi = ends[e]
            out.append((lo, hi, _point_in_box(s, (lo,), (e,)), _point_in_box(s, (hi,), (e,))))
            continue
        box = s.start_box_of(e)
        low = inf(e, box, quantity="pi(X0)", **BOX_BUDGET)
        high = sup(e, box, quantity="pi(X0)", **BOX_BUDGET)
        if low.rigorous is None or high.rigorous is None:
            return (low if low.rigorous is None else high).reason
        out.append(
            (
                exact.to_fraction(low.rigorous),
                exact.to_fraction(high.rigorous),
                _point_in_box(s, low.witness, box.symbols),
                _point_in_box(s, high.witness, box.symbols),
            )
        )
    return out


def _leaves_y(s, image) -> Condition | None:
    """Part of pi(X0) provably outside Y: a point of X0 whose pi_i lies outside Y's interval
    (a rigorous bound of pi_i at the point beyond the workspace end)."""
    p = s.problem
    ws = p.certificate.workspace
    for name, e, (lo, hi, at_lo, at_hi), ylo, yhi in zip(
        p.rom.states, p.rom.state_projection, image, ws.lower, ws.upper, strict=True
    ):
        low_end, high_end = _limit(ylo, up=False), _limit(yhi, up=True)
        found = None
        if lo < low_end:
            value = _at_point(e, at_lo, "sup")
            found = (at_lo, value) if value is not None and value < low_end else None
        if found is None and hi > high_end:
            value = _at_point(e, at_hi, "inf")
            found = (at_hi, value) if value is not None and value > high_end else None
        if found is not None:
            point, value = found
            words = explain.start_box_leaves_y(
                str(name), _shown_point(point), value, ylo, yhi, lo, hi
            )
            return Condition.stated("start_in_W", words, False, "interval")
    return None


def _corners(s) -> list[dict]:
    """The centre and the corners of X0 (at most :data:`BOX_CORNERS`; a flat side once)."""
    ends = _box_corner(s)
    sides = [sorted({lo, hi}) for lo, hi in ends.values()]
    corners = itertools.islice(itertools.product(*sides), BOX_CORNERS)
    centre = {x: (lo + hi) / 2 for x, (lo, hi) in ends.items()}
    return [centre] + [dict(zip(ends, corner, strict=True)) for corner in corners]


def _leaves_w(s, h, V, point: dict, beta, c: Fraction, mu: Fraction) -> Condition | None:
    """X0 provably leaves Omega_beta (V(x) > beta) or W (B(x) + c < 0) at ``point`` of X0.
    V >= 0 everywhere (lyap1: V >= rho ||psi - kappa||^2), so without an enclosure of V
    at the point, B(x) + c <= h(pi(x)) + c."""
    h_up, v_low = _at_point(h, point, "sup"), _at_point(V, point, "inf")
    shown = _shown_point(point)
    if v_low is not None and v_low > beta:
        words = explain.start_box_leaves_omega(shown, v_low, beta)
        return Condition.stated(
            "start_in_W", words, False, "interval", value=beta - v_low, margin=beta - v_low
        )
    if h_up is None:
        return None
    b_up = h_up - max(v_low or Fraction(0), Fraction(0)) / mu + c
    if b_up >= 0:
        return None
    words = explain.start_box_leaves_w(shown, h_up, v_low, mu, c, b_up)
    return Condition.stated("start_in_W", words, False, "interval", value=b_up, margin=b_up)


def _shown_point(point: dict) -> str:
    return "(" + ", ".join(f"{x} = {float(v):.6g}" for x, v in point.items()) + ")"
