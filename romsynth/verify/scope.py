"""The guarantee's scope and strength, re-established with verify's own arithmetic.

Scope. A certificate that claims ``workspace_invariance`` (pi(x(t)) never leaves Y) must
state the invariant scope, and verify re-bounds the combined h on every face of Y with
its own evaluator (:mod:`romsynth.verify.enclose`): each bound must be below -c. A
certificate that does not claim it must state the weaker scope (while pi(x) stays in Y);
the reason it gives in parentheses is certify's advice, not a claim.

Strength. For each constraint verify evaluates h_i at the recorded witness (an exact point,
checked to lie in Y; exact when h_i is rational there, else an interval upper bound): the
recorded depth lower bound must not exceed -h_i there. It confirms the recorded upper end
(inf_Y h_i >= -depth_upper) with its own branch and bound, re-derives the level from c
and the depth lower bounds by the documented rule (its own code), and rebuilds each
clearance from the constraint's shape (the shared symbolic recognition,
:mod:`romsynth.model.shapes`).
"""

from __future__ import annotations

from fractions import Fraction

import sympy as sp

from romsynth.certificate import explain
from romsynth.certificate.constants import WEAK_FRACTION, depth_upper_allowed
from romsynth.model.shapes import clearance_dict, clearance_of
from romsynth.verify import enclose
from romsynth.verify.problem import filter_of
from romsynth.verify.rational import fraction_or_none
from romsynth.verify.session import VERIFY_TIME, Session

__all__ = ["check_scope", "check_strength", "level_of"]

#: How far below -h_i(w) the recorded (rounded-down) depth may lie: one rounding to a double.
_ROUNDING = Fraction(1, 2**50)


def _box(ws) -> dict:
    return {
        s: (Fraction(str(sp.Rational(lo))), Fraction(str(sp.Rational(hi))))
        for s, lo, hi in zip(ws.symbols, ws.lower, ws.upper, strict=True)
    }


def _faces(ws):
    box = _box(ws)
    for s, (lo, hi) in box.items():
        for value in (lo, hi):
            yield s.name, value, {**box, s: (value, value)}


def check_scope(ck: Session, problem, c: Fraction) -> None:
    """The invariance claim re-proved face by face, and the scope sentence it implies."""
    claimed = ck.cert.condition("workspace_invariance")
    if claimed is None:
        ok = ck.cert.scope.startswith(explain.SCOPE_WHILE_IN_Y)
        ck.require(
            "scope",
            ok,
            "the scope is the guarantee's while pi(x) stays in Y (Y not claimed invariant)"
            if ok
            else "the scope claims more than 'while pi(x) stays in Y' without the invariance "
            "condition",
            "scope",
        )
        return
    h = filter_of(problem).h
    for name, value, face in _faces(problem.certificate.workspace):
        bound = enclose.sup(h, face, rel_tol=1e-2, time_limit=VERIFY_TIME).upper
        ck.require(
            "workspace_invariance",
            bound is not None and bound < -c,
            f"on the face {name} = {float(value):.6g}: h <= {_g(bound)} < -c = {-float(c):.6g}"
            if bound is not None and bound < -c
            else f"cannot confirm h < -c = {-float(c):.6g} on the face {name} = "
            f"{float(value):.6g} (verify's bound {_g(bound)})",
            "conditions[workspace_invariance]",
        )
    ck.require(
        "scope",
        ck.cert.scope == explain.SCOPE_INVARIANT,
        "the scope is the invariant one the condition proves",
        "scope",
    )


def _g(value) -> str:
    return "none" if value is None else f"{float(value):.6g}"


def level_of(c: Fraction, depths: list[Fraction]) -> str:
    """The documented rule (docs/certificate.md), written again here."""
    if all(c >= d for d in depths):
        return "vacuous"
    if any(d > 0 and c >= WEAK_FRACTION * d for d in depths):
        return "weak"
    return "strong"


def check_strength(ck: Session, problem, c: Fraction) -> None:
    """The strength record: depths at their witnesses, the level and the clearances."""
    record = ck.cert.strength
    ck.require("strength", record is not None, "a certified certificate states its strength")
    names = [k.name for k in problem.safety.constraints]
    ck.require(
        "strength",
        [d.name for d in record.constraints] == names and Fraction(record.c) == Fraction(float(c)),
        f"one depth per constraint ({', '.join(names)}) at c = {float(c):.6g}",
        "strength.constraints",
    )
    ws = problem.certificate.workspace
    for k, d in zip(problem.safety.constraints, record.constraints, strict=True):
        _check_depth(ck, k.h, ws, d)
        _check_clearance(ck, k.h, ws, d, c)
    level = level_of(c, [Fraction(d.depth_lower) for d in record.constraints])
    ck.require(
        "strength_level",
        record.level == level and Fraction(record.weak_fraction) == WEAK_FRACTION,
        f"c = {float(c):.6g} against the depth lower bounds gives '{level}' "
        f"(the certificate says '{record.level}')",
        "strength.level",
    )


def _upper_at(h, box: dict, point: list[Fraction]) -> Fraction | None:
    exact = h.subs(
        {s: sp.Rational(p.numerator, p.denominator) for s, p in zip(box, point, strict=True)}
    )
    if exact.is_Rational:
        return Fraction(int(exact.p), int(exact.q))
    return enclose.sup(h, {s: (p, p) for s, p in zip(box, point, strict=True)}, max_boxes=4).upper


def _check_depth(ck: Session, h, ws, d) -> None:
    box = _box(ws)
    point = [fraction_or_none(w) for w in d.witness]
    inside = len(point) == len(box) and all(
        p is not None and a <= p <= b for p, (a, b) in zip(point, box.values(), strict=True)
    )
    at = _upper_at(h, box, point) if inside else None
    # the recorded lower end is -h_i(w) rounded down to a double: no lower (weaker) number
    ok = at is not None and -at - _ROUNDING * (abs(at) + 1) <= Fraction(d.depth_lower) <= -at
    ck.require(
        f"depth_{d.name}",
        ok,
        f"h_{d.name} at the witness (in Y) is at most {float(at):.6g}: depth over Y >= "
        f"{float(-at):.6g} >= recorded {d.depth_lower:.6g}"
        if ok
        else f"the recorded depth lower bound {d.depth_lower:.6g} of '{d.name}' is not -h at "
        "its witness in Y (rounded down)",
        f"strength.constraints[{d.name}].depth_lower",
    )
    if d.depth_upper is None:
        return
    target = -Fraction(d.depth_upper)
    tight = depth_upper_allowed(Fraction(d.depth_lower), Fraction(d.depth_upper))
    found = enclose.inf(h, box, target=target, time_limit=VERIFY_TIME)
    ok = tight and found.lower is not None and found.lower >= target
    ck.require(
        f"depth_upper_{d.name}",
        ok,
        f"inf_Y h_{d.name} >= {_g(found.lower)} >= -{d.depth_upper:.6g}: depth <= recorded upper"
        if ok
        else f"cannot confirm the recorded depth upper bound {d.depth_upper:.6g} of '{d.name}' "
        f"(verify's lower bound of inf h: {_g(found.lower)}; within DEPTH_GAP of the lower "
        f"end: {tight})",
        f"strength.constraints[{d.name}].depth_upper",
    )


def _check_clearance(ck: Session, h, ws, d, c: Fraction) -> None:
    clearance = clearance_of(h, ws.symbols, c)
    mine = None if clearance is None else clearance_dict(clearance)
    theirs = None if d.clearance is None else d.clearance.model_dump()
    ck.require(
        f"clearance_{d.name}",
        mine == theirs,
        f"the clearance of '{d.name}' is rebuilt from its shape and c"
        if mine == theirs
        else f"the clearance of '{d.name}' differs from the rebuilt {mine}",
        f"strength.constraints[{d.name}].clearance",
    )
