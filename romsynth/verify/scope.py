"""The guarantee's scope and strength, re-established (:mod:`romsynth.theorem.scope`).

verify re-bounds the combined h on every face of Y (interval arithmetic) and rebuilds the
scope sentence from its own bounds; a ``workspace_invariance`` condition holds only when
every face bound is below -c. For the strength it re-evaluates each constraint at the
recorded witness (an exact point, checked to lie in Y): the recorded depth lower bound
must not exceed what h_i attains there; it re-bounds min_Y h_i for the upper end, and
re-derives the level and the clearance from c.
"""

from __future__ import annotations

from fractions import Fraction

from romsynth.certificate import explain
from romsynth.theorem import scope
from romsynth.verify.problem import filter_of
from romsynth.verify.rational import fraction_or_none
from romsynth.verify.session import Session

__all__ = ["check_scope", "check_strength"]


def check_scope(ck: Session, problem, c: Fraction) -> None:
    """The scope sentence and the invariance condition, from verify's face bounds."""
    invariance = scope.invariance_of(filter_of(problem).h, problem.certificate.workspace, c)
    claimed = ck.cert.condition("workspace_invariance")
    if claimed is not None:
        ck.require(
            "workspace_invariance",
            invariance.proved,
            f"verify's interval bound of h on the worst face ({invariance.worst.name} = "
            f"{float(invariance.worst.value):.6g}) is {invariance.worst.sup_h}, "
            + ("below" if invariance.proved else "not below")
            + f" -c = {-float(c):.6g}",
            "conditions[workspace_invariance]",
        )
    expected = explain.scope_sentence(invariance)
    if claimed is None and invariance.proved:  # certify proved less than verify: allowed
        ck.record("workspace_invariance", True, "verify proves Y invariant; not claimed")
        expected = ck.cert.scope if ck.cert.scope.startswith(explain.SCOPE_WHILE_IN_Y) else ""
    sentence = expected
    ck.require(
        "scope",
        ck.cert.scope == sentence,
        "the scope is rebuilt from verify's face bounds"
        if ck.cert.scope == sentence
        else f"the scope differs from the one rebuilt from verify's face bounds: {sentence!r}",
        "scope",
    )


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
        _check_depth(ck, k.h, ws, d, c)
    level = scope.strength_level(c, tuple(Fraction(d.depth_lower) for d in record.constraints))
    ck.require(
        "strength_level",
        record.level == level and Fraction(record.weak_fraction) == scope.WEAK_FRACTION,
        f"c = {float(c):.6g} against the depth lower bounds gives '{level}' "
        f"(the certificate says '{record.level}')",
        "strength.level",
    )


def _check_depth(ck: Session, h, ws, d, c: Fraction) -> None:
    lo, hi = scope.exact_box(ws)
    point = tuple(fraction_or_none(w) for w in d.witness)
    inside = len(point) == len(lo) and all(
        p is not None and a <= p <= b for p, a, b in zip(point, lo, hi, strict=False)
    )
    at = scope.h_upper_at(h, ws.symbols, point) if inside else None
    ok = at is not None and Fraction(d.depth_lower) <= -at
    ck.require(
        f"depth_{d.name}",
        ok,
        f"h_{d.name} at the witness (in Y) is at most {float(at):.6g}, so its depth over Y is at "
        f"least {float(-at):.6g} >= recorded {d.depth_lower:.6g}"
        if ok
        else f"the recorded depth lower bound {d.depth_lower:.6g} of '{d.name}' is not attained "
        "at its witness in Y",
        f"strength.constraints[{d.name}]",
    )
    _check_upper(ck, h, ws, d)
    clearance = scope.clearance_of(h, ws.symbols, c)
    mine = None if clearance is None else scope.clearance_dict(clearance)
    theirs = None if d.clearance is None else d.clearance.model_dump()
    ck.require(
        f"clearance_{d.name}",
        mine == theirs,
        f"the clearance of '{d.name}' is rebuilt from its shape and c"
        if mine == theirs
        else f"the clearance of '{d.name}' differs from the rebuilt {mine}",
        f"strength.constraints[{d.name}].clearance",
    )


def _check_upper(ck: Session, h, ws, d) -> None:
    from romsynth.bounds import Box, inf

    lo, hi = scope.exact_box(ws)
    found = inf(h, Box(tuple(ws.symbols), tuple(lo), tuple(hi)), **scope.DEPTH_BUDGET)
    mine = None if found.rigorous is None else -found.rigorous
    ok = d.depth_upper is None or (mine is not None and d.depth_upper >= mine)
    ck.require(
        f"depth_upper_{d.name}",
        ok,
        f"verify's interval bound gives depth <= {mine}; recorded {d.depth_upper}",
        f"strength.constraints[{d.name}].depth_upper",
    )
