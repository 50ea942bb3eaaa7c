"""The start lies in W (Theorem 2), with verify's own enclosures.

Claims re-checked:

- ``start_in_W``: pi(x0) in Y, V(x0) <= beta and B(x0) + c >= 0 with the rebuilt c, where
  h(pi(x0)) and V(x0) (z0'Pz0, or the recorded polynomial V on the SOS route) are
  enclosed by ``romsynth.verify.enclose`` at z0 = T(x0, kappa(pi(x0)));
- ``start_h0_lower``, ``start_V0_upper``: the numbers shown are verify's enclosures to
  :data:`START_REL_TOL`, and the condition's value and margin are exactly B(x0) + c and
  min(B(x0) + c, beta - V(x0)) of them.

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
        ck.require("start_in_W", False, "start boxes are not verified by this version")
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
