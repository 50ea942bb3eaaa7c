"""The start lies in W (Theorem 2), with verify's own enclosures.

Claims re-checked:

- ``start_in_W``: pi(x0) in Y, V(x0) <= beta and B(x0) + c >= 0 with the rebuilt c, where
  h(pi(x0)) and V(x0) (z0'Pz0, or the recorded polynomial V on the SOS route) are
  enclosed by ``romsynth.verify.enclose`` at z0 = T(x0, kappa(pi(x0)));
- ``start_h0_lower``, ``start_V0_upper``: the numbers shown are verify's enclosures to
  :data:`START_REL_TOL`, and the condition's value and margin are exactly B(x0) + c and
  min(B(x0) + c, beta - V(x0)) of them.

A start box X0 (``start.box``) is re-checked over the whole box: pi(X0) is enclosed
inside Y by verify's branch and bound, and the certificate's ``h0_lower`` and ``V0_upper``
are *confirmed* as bounds over X0 (``target``: inf over X0 of h(pi(x)) >= h0_lower and sup
over X0 of V(x) <= V0_upper, z = T(x, kappa(pi(x)))), so the numbers shown are proved,
not merely close to verify's; a sampled point beyond either number refutes the claim.
Then V0_upper <= beta and h0_lower - V0_upper / mu + c >= 0 exactly, the condition's value
and margin are that formula, and its title is the box's.

Mirrors ``romsynth.theorem.start`` (``start_condition``), which encloses with
``romsynth.bounds``.
"""

from __future__ import annotations

from fractions import Fraction
from typing import TYPE_CHECKING

import sympy as sp
from flint import fmpq_mat

from romsynth.model.symbolic import SymbolicModel
from romsynth.verify import claims
from romsynth.verify.problem import filter_of
from romsynth.verify.rational import parse_fraction
from romsynth.verify.session import Session

if TYPE_CHECKING:
    from romsynth.verify.dynamics import Dynamics

__all__ = ["START_REL_TOL", "check_start"]

#: The start's enclosures shown must agree with verify's own to this relative tolerance
#: (both are rigorous enclosures of one number at one point; they differ by rounding).
START_REL_TOL = Fraction(1, 10**9)


def _inside_workspace(p, y0: list) -> bool:
    """pi(x0) lies in the workspace box Y (rigorously: its enclosure does)."""
    from romsynth.verify.enclose import enclosing_interval

    ws = p.certificate.workspace
    return all(
        enclosing_interval(lo)[1] <= a and b <= enclosing_interval(hi)[0]
        for (a, b), lo, hi in zip(y0, ws.lower, ws.upper, strict=True)
    )


def check_start(ck: Session, model: SymbolicModel, dyn: Dynamics, P: fmpq_mat) -> None:
    """pi(x0) in Y, V(x0) <= beta and B(x0) + c >= 0, then the numbers shown."""
    from romsynth.verify.enclose import enclosing_interval, inf, sup

    p = model.problem
    if p.start.point is None:
        _check_start_box(ck, model, dyn, P)
        return
    _not_box_claim(ck)
    x0 = dict(zip(p.fom.states, p.start.point, strict=True))
    y0 = [enclosing_interval(e.subs(x0)) for e in p.rom.state_projection]
    inside = _inside_workspace(p, y0)
    rom_filter = filter_of(p)
    r0 = dict(zip(p.interface.reference, rom_filter.kappa, strict=True))
    z0 = sp.Matrix([e.subs(x0).subs(r0) for e in dyn.T])
    box = dict(zip(p.rom.states, y0, strict=True))
    v_up = sup(ck.proof.V(ck, dyn, P, z0), box, time_limit=4.0).upper
    h_low = inf(rom_filter.h, box, time_limit=4.0).lower
    if v_up is None or h_low is None:
        ck.require("start_in_W", False, "V(x0) or h(pi(x0)) could not be enclosed")
    beta, mu, c = ck.constant("beta"), ck.constant("mu"), ck.constant("c")
    margin = Fraction(h_low) - Fraction(v_up) / mu + c
    ok = inside and Fraction(v_up) <= beta and margin >= 0
    ck.record(
        "start_in_W",
        ok,
        f"pi(x0) in Y: {inside}; V(x0) <= {float(v_up):.6g} (beta = {float(beta):.6g}); "
        f"B(x0) + c >= {float(margin):.6g}",
    )
    _check_start_record(ck, Fraction(h_low), Fraction(v_up))


def _check_start_record(ck: Session, h_low: Fraction, v_up: Fraction) -> None:
    """The start's numbers shown are verify's: h(pi(x0)) and V(x0) to START_REL_TOL, and
    B(x0) + c and the margin exactly the formula of those two."""
    condition = ck.cert.condition("start_in_W")
    if condition is None or "h0_lower" not in condition.exact:
        ck.require("start_in_W", False, "the certificate does not show h(pi(x0)) and V(x0)",
                   "conditions[start_in_W].exact")  # fmt: skip
    shown = {k: parse_fraction(condition.exact.get(k), k) for k in ("h0_lower", "V0_upper")}
    for name, mine in (("h0_lower", h_low), ("V0_upper", v_up)):
        close = abs(shown[name] - mine) <= START_REL_TOL * (1 + abs(mine))
        ck.require(
            f"start_{name}",
            close,
            f"{name} = {float(shown[name]):.9g} is verify's own enclosure {float(mine):.9g}"
            if close
            else f"{name} = {float(shown[name]):.9g} shown, but verify encloses it at "
            f"{float(mine):.9g} (h(pi(x0)); V(x0) = z0' P z0 with the certificate's P)",
            f"conditions[start_in_W].exact.{name}",
        )
    beta, mu, c = ck.constant("beta"), ck.constant("mu"), ck.constant("c")
    value = shown["h0_lower"] - shown["V0_upper"] / mu + c
    claims.compare_condition(ck, "start_in_W", value, min(value, beta - shown["V0_upper"]))


# ----------------------------------------------------------------------- a start box
#: Seconds of verify's branch and bound per confirmed bound over a start box.
BOX_TIME = 20.0


def _not_box_claim(ck: Session) -> None:
    """A start point's condition is not the box's claim (a certificate of another problem)."""
    from romsynth.certificate import explain

    condition = ck.cert.condition("start_in_W")
    if condition is not None and condition.title == explain.START_BOX:
        ck.require("start_in_W", False, "the certificate claims a start box; the problem "
                   "declares a start point", "conditions[start_in_W].title")  # fmt: skip


def _box_of(p, expr) -> dict:
    """X0 (rational ends, outward) over the FOM states ``expr`` reads (all when none)."""
    from romsynth.verify.enclose import enclosing_interval

    used = sp.sympify(expr).free_symbols
    box = {
        x: (enclosing_interval(lo)[0], enclosing_interval(hi)[1])
        for x, (lo, hi) in zip(p.fom.states, p.start.box, strict=True)
    }
    return {x: b for x, b in box.items() if x in used} or box


def _box_claim(ck: Session) -> dict[str, Fraction]:
    """The certificate's box claim: h0_lower and V0_upper, under the box's title."""
    from romsynth.certificate import explain

    condition = ck.cert.condition("start_in_W")
    if condition is None or not {"h0_lower", "V0_upper"} <= set(condition.exact):
        ck.require("start_in_W", False, "the certificate shows no bounds of h and V over "
                   "the start box", "conditions[start_in_W].exact")  # fmt: skip
    ck.require(
        "start_box_claim",
        condition.title == explain.START_BOX,
        "the condition claims the start box"
        if condition.title == explain.START_BOX
        else f"the problem declares a start box, but the condition claims {condition.title!r}",
        "conditions[start_in_W].title",
    )
    return {k: parse_fraction(condition.exact.get(k), k) for k in ("h0_lower", "V0_upper")}


def _pi_box_inside(ck: Session, p) -> bool:
    """pi(X0) inside Y: each pi_i enclosed over X0 by verify's branch and bound."""
    from romsynth.verify.enclose import inf, sup

    y = []
    for e in p.rom.state_projection:
        box = _box_of(p, e)
        lo, hi = inf(e, box, time_limit=BOX_TIME).lower, sup(e, box, time_limit=BOX_TIME).upper
        if lo is None or hi is None:
            ck.require("start_in_W", False, f"pi(X0) could not be enclosed ({e})")
        y.append((Fraction(lo), Fraction(hi)))
    return _inside_workspace(p, y)


def _check_start_box(ck: Session, model: SymbolicModel, dyn: Dynamics, P: fmpq_mat) -> None:
    """X0 in W: pi(X0) in Y, the shown bounds of h and V over X0 confirmed by verify's own
    branch and bound, then V0_upper <= beta and h0_lower - V0_upper / mu + c >= 0."""
    from romsynth.verify.enclose import inf, sup

    p = model.problem
    shown = _box_claim(ck)
    inside = _pi_box_inside(ck, p)
    rom_filter = filter_of(p)
    y_sub = dict(zip(p.rom.states, p.rom.state_projection, strict=True))
    r = dict(zip(p.interface.reference, rom_filter.kappa, strict=True))
    z = sp.Matrix([sp.sympify(e).subs(r).subs(y_sub) for e in dyn.T])
    V = ck.proof.V(ck, dyn, P, z)
    h = sp.sympify(rom_filter.h).subs(y_sub)
    h_box, v_box = _box_of(p, h), _box_of(p, V)
    low = inf(h, h_box, target=shown["h0_lower"], time_limit=BOX_TIME)
    high = sup(V, v_box, target=shown["V0_upper"], time_limit=BOX_TIME)
    _confirmed(ck, "h0_lower", shown["h0_lower"], low.lower, (low, h_box), "h(pi(x))")
    _confirmed(ck, "V0_upper", shown["V0_upper"], high.upper, (high, v_box), "V(x)")
    beta, mu, c = ck.constant("beta"), ck.constant("mu"), ck.constant("c")
    value = shown["h0_lower"] - shown["V0_upper"] / mu + c
    ok = inside and shown["V0_upper"] <= beta and value >= 0
    ck.record(
        "start_in_W",
        ok,
        f"pi(X0) in Y: {inside}; over the start box V <= {float(shown['V0_upper']):.6g} "
        f"(beta = {float(beta):.6g}); B + c >= {float(value):.6g}",
    )
    claims.compare_condition(ck, "start_in_W", value, min(value, beta - shown["V0_upper"]))


def _confirmed(ck: Session, name: str, claimed: Fraction, mine, search, what: str) -> None:
    """The shown bound ``claimed`` is proved (verify's bound ``mine`` is at least as good);
    ``search`` is verify's search result and the box it ran over."""
    found, box = search
    lower = name == "h0_lower"
    ok = mine is not None and (mine >= claimed if lower else mine <= claimed)
    if ok:
        bound = f"inf {what} >=" if lower else f"sup {what} <="
        detail = f"{name} = {float(claimed):.9g} confirmed: over X0, {bound} it"
    elif found.reason.startswith("violated"):
        at = ", ".join(f"{x} = {v:.6g}" for x, v in zip(box, found.witness or (), strict=False))
        detail = (
            f"{name} = {float(claimed):.9g} is false: {what} = {float(found.sampled):.9g} at "
            f"the point ({at}) of the start box"
        )
    else:
        detail = (
            f"{name} = {float(claimed):.9g} is not confirmed: verify bounds "
            f"{'inf' if lower else 'sup'} {what} over X0 by "
            f"{'none' if mine is None else f'{float(mine):.9g}'} ({found.reason})"
        )
    ck.require(f"start_{name}", ok, detail, f"conditions[start_in_W].exact.{name}")
