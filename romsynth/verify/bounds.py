"""The bounds behind wbar and the ISSf separation, re-bounded with verify's own arithmetic.

Every bound is re-bounded by ``romsynth.verify.enclose`` over the recorded region
Y_cbar = {y in Y : h(y) >= -cbar} and must not exceed the claim (docs/method.md,
section 4; Theorem 2). Claims re-checked:

- ``bound_delta``: delta >= sup ||d|| (Theorem 2's delta), exactly 0 when d = 0 is proved
  symbolically; when d reads FOM states outside pi(x), over Y_cbar x {z'Pz <= beta_cap}
  with x = Phi(y, z, r) rebuilt here, the certificate's exact P and beta_cap, and
  ``beta_within_cap`` (beta <= beta_cap) required;
- ``bound_A0``, ``bound_A1``, ``bound_A2``: sup ||J_kappa (f + g kappa)||,
  sup ||J_kappa g||_2, sup ||J_kappa||_2 over Y_cbar; ``bounds_present``: every bound wbar
  needs for the kind of w is claimed;
- ``issf`` (eq. (issf-rom)): the claimed separation is a sound lower bound of
  inf over Y_cbar of max(||L_g h||^2, -b), and positive.

Mirrors ``romsynth.theorem.region`` (``bounds_over``, ``delta_on_y``, ``delta_on_z``,
``delta_over_ellipsoid``), which bounds with ``romsynth.bounds``.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

import sympy as sp

from romsynth.model.symbolic import SymbolicModel
from romsynth.verify.problem import filter_of
from romsynth.verify.rational import rational
from romsynth.verify.session import VERIFY_BOXES, VERIFY_TIME, Session

if TYPE_CHECKING:
    from romsynth.verify.dynamics import Dynamics

__all__ = ["BoundClaims", "check_bounds", "claimed_bounds"]


@dataclass(frozen=True)
class BoundClaims:
    """The certificate's bound claims, as Theorem 2's arithmetic uses them."""

    delta: Fraction
    a0: Fraction
    a1: Fraction
    a2: Fraction


@dataclass(frozen=True)
class _Region:
    """Where every bound is taken: the workspace box, Y_cbar, the budget, the filter."""

    box: dict
    region: tuple
    budget: dict
    filter: object

    def over(self, forms: list, claim: Fraction) -> dict:
        """The keyword arguments of a re-bound of ``forms[0]`` (its alternatives beside)."""
        extra = {"alternatives": list(forms[1:])} if len(forms) > 1 else {}
        return {"region": self.region, "target": claim, **extra, **self.budget}


def claimed_bounds(ck: Session) -> BoundClaims:
    """The certificate's bound claims (confirmed later by verify's own evaluator)."""

    def claim(name: str) -> Fraction:
        value = ck.optional(name)
        return Fraction(0) if value is None else value

    return BoundClaims(claim("delta"), claim("A0"), claim("A1"), claim("A2"))


def _region(ck: Session, p) -> _Region:
    from romsynth.verify.enclose import enclosing_interval

    ws = p.certificate.workspace
    box = {
        s: (enclosing_interval(lo)[0], enclosing_interval(hi)[1])
        for s, lo, hi in zip(ws.symbols, ws.lower, ws.upper, strict=True)
    }
    cbar = ck.constant("cbar")
    rom_filter = filter_of(p)
    region = (rom_filter.h, sp.Rational(cbar.numerator, cbar.denominator))
    # the claim is the target: the search stops once below it, so the gap test must not
    # stop it first (certify's bound may be tighter than 1e-3 of the sampled value)
    budget = {"time_limit": VERIFY_TIME, "max_boxes": VERIFY_BOXES, "rel_tol": 1e-6}
    return _Region(box, region, budget, rom_filter)


def check_bounds(ck: Session, model: SymbolicModel, dyn: Dynamics) -> BoundClaims:
    """Re-bound delta, A0, A1, A2 and the ISSf separation; every claim must hold."""
    where = _region(ck, model.problem)
    delta = _confirm_delta(ck, model, dyn, where)
    a0, a1, a2 = _confirm_gains(ck, model.problem, where)
    _require_present(ck, dyn, delta)
    _confirm_separation(ck, where)
    return BoundClaims(delta, a0, a1, a2)


def _confirm_claim(ck: Session, name: str, compute) -> Fraction:
    """``compute(claim)`` re-bounds the quantity; the claim must be >= its sound bound."""
    claim = ck.optional(name)
    if claim is None:
        return Fraction(0)
    result = compute(claim)  # stops as soon as the claim is confirmed (or violated)
    upper = None if result.upper is None else float(result.upper)
    lower = result.sampled
    if lower is not None and lower > float(claim) * (1 + 1e-12):
        ck.require(
            f"bound_{name}",
            False,
            f"the claimed {name} = {float(claim):.6g} is violated: the quantity "
            f"reaches {lower:.6g} at {result.witness}",
        )
    holds = result.upper is not None and result.upper <= claim
    ck.require(
        f"bound_{name}",
        holds,
        f"re-bounded: sup <= {upper:.6g} <= claimed {float(claim):.6g}"
        if holds
        else f"cannot confirm the claimed {name} = {float(claim):.6g}: the recomputed "
        f"sound bound is {'none' if upper is None else f'{upper:.6g}'}",
    )
    return claim


def _confirm_gains(ck: Session, p, where: _Region) -> tuple[Fraction, Fraction, Fraction]:
    """A0, A1, A2 (each 0 when not claimed), in that order."""
    from romsynth.verify.enclose import sup_norm, sup_spectral_norm

    jacobians = [sp.ImmutableMatrix(J) for J in where.filter.jacobian_forms]
    kappas = list(where.filter.kappa_forms)
    quantities = (
        (
            "A0",
            sup_norm,
            lambda: [
                sp.ImmutableMatrix(J * (p.rom.drift + p.rom.actuation * k))
                for J, k in zip(jacobians, kappas, strict=True)
            ],
        ),
        (
            "A1",
            sup_spectral_norm,
            lambda: [sp.ImmutableMatrix(J * p.rom.actuation) for J in jacobians],
        ),
        ("A2", sup_spectral_norm, lambda: jacobians),
    )
    found = []
    for name, bound, build in quantities:
        if ck.optional(name) is None:
            found.append(Fraction(0))
            continue
        forms = build()
        found.append(
            _confirm_claim(
                ck, name, lambda claim, b=bound, f=forms: b(f[0], where.box, **where.over(f, claim))
            )
        )
    return found[0], found[1], found[2]


def _require_present(ck: Session, dyn: Dynamics, delta: Fraction) -> None:
    """Every bound that wbar needs for the kind of w is claimed."""
    needs = {"jkd": (not dyn.vanishes, False), "rdot": (True, True), "rdot_and_rff": (True, True)}
    need_a2, need_a01 = needs[dyn.kind]
    missing = []
    if need_a01 and (ck.optional("A0") is None or ck.optional("A1") is None):
        missing.append("A0/A1")
    if need_a2 and delta > 0 and ck.optional("A2") is None:
        missing.append("A2")
    ck.require(
        "bounds_present",
        not missing,
        "every bound wbar needs is present" if not missing else f"missing bounds: {missing}",
    )


def _confirm_separation(ck: Session, where: _Region) -> None:
    """The claimed ISSf separation is a sound lower bound of the infimum, and positive."""
    from romsynth.verify.enclose import inf

    rom_filter = where.filter
    separations = [
        sp.Max(s_, -b_) for s_, b_ in zip(rom_filter.s_forms, rom_filter.b_forms, strict=True)
    ]
    claim = ck.constant("issf_separation")  # a sound lower bound of the infimum, > 0
    alternatives = {"alternatives": list(separations[1:])} if len(separations) > 1 else {}
    separation = inf(
        separations[0],
        where.box,
        region=where.region,
        time_limit=VERIFY_TIME,
        max_boxes=20_000,  # the shared bounder's default: re-bounds are never coarser
        rel_tol=1e-3,
        target=claim,
        **alternatives,
    )
    lower = separation.lower
    ok = claim > 0 and lower is not None and lower >= claim
    shown = None if lower is None else float(lower)
    ck.require(
        "issf",
        ok,
        f"inf over Y_cbar of max(||L_g h||^2, -b) >= {shown} >= claimed {float(claim):.6g} > 0"
        ": Y_cbar misses {a = 0, b >= 0}, so a . kappa > b strictly there"
        if ok
        else f"cannot confirm the claimed ISSf separation {float(claim):.6g} > 0 (verify's "
        f"rigorous lower bound of the infimum over Y_cbar: {shown}; sampled "
        f"{separation.sampled})",
        "constants[issf_separation]",
    )


# ----------------------------------------------------------------------------- delta
def _confirm_delta(ck: Session, model: SymbolicModel, dyn: Dynamics, where: _Region) -> Fraction:
    from romsynth.verify.enclose import sup_norm

    claim = ck.optional("delta")
    if model.discrepancy.verdict.exact:
        ck.require(
            "bound_delta",
            claim == 0,
            "d = 0 proved symbolically (re-derived): delta = 0"
            if claim == 0
            else f"d = 0 is proved symbolically, so delta is 0, not {claim}",
            "constants[delta]",
        )
        return claim
    if claim is None:
        ck.require("bound_delta", False, "d is not zero but the certificate has no delta")
    p = model.problem
    on_y = {
        proj: s
        for s, proj in zip(p.rom.states, p.rom.state_projection, strict=True)
        if proj.is_Symbol
    }
    d = (
        model.discrepancy.closed_loop
        if model.discrepancy.closed_loop is not None
        else model.discrepancy.open_loop
    )
    d = sp.ImmutableMatrix(sp.Matrix(d).subs(on_y))
    if not d.free_symbols <= set(p.rom.states):
        return _confirm_delta_on_z(ck, model, dyn, where)
    result = sup_norm(d, where.box, region=where.region, target=claim, **where.budget)
    holds = result.upper is not None and result.upper <= claim
    upper = None if result.upper is None else float(result.upper)
    ck.require(
        "bound_delta",
        holds,
        f"re-bounded: sup ||d|| <= {upper} <= claimed {float(claim):.6g}"
        if holds
        else f"cannot confirm delta = {float(claim):.6g} (sound bound {upper})",
    )
    return claim


def _confirm_delta_on_z(ck: Session, model: SymbolicModel, dyn: Dynamics, where) -> Fraction:
    """d reads FOM states outside pi(x): re-bound it over Y_cbar x {z'Pz <= beta_cap}.

    Rebuilt here from the problem: x = Phi(y, z, r) by linsolve of pi(x) = y, T(x, r) = z
    (the declared chart, re-checked invariant, substituted first), then r = kappa(y) and
    r_ff = J_kappa(y) (f(y) + g(y) psi(x)), each identical form of kappa (the filter's
    ``kappa_forms``/``jacobian_forms``) offered to the bounder. The set is the
    certificate's exact P at the recorded level beta_cap (the bounder's exact rational
    map of the unit ball covers it), and beta <= beta_cap is required, so Omega_beta lies in
    the set over which delta is confirmed.
    """
    claim = ck.optional("delta")
    z = [sp.Symbol(f"_z{i}", real=True) for i in range(len(dyn.names))]
    forms = _d_on_z(ck, model, dyn, where.filter, z)
    result, label = _bound_d_on_z(ck, forms, z, claim, where)
    if result.sampled is not None and result.sampled > float(claim) * (1 + 1e-12):
        ck.require(
            "bound_delta",
            False,
            f"the claimed delta = {float(claim):.6g} is violated: ||d|| reaches "
            f"{result.sampled:.6g} in {label} at {result.witness}",
        )
    holds = result.upper is not None and result.upper <= claim
    upper = None if result.upper is None else float(result.upper)
    ck.require(
        "bound_delta",
        holds,
        f"re-bounded over {label}: sup ||d|| <= {upper:.6g} <= claimed {float(claim):.6g}"
        if holds
        else f"cannot confirm delta = {float(claim):.6g} over {label} (sound bound {upper})",
    )
    return claim


def _d_on_z(ck: Session, model: SymbolicModel, dyn: Dynamics, rom_filter, z: list) -> list:
    """d(Phi(y, z, kappa(y))), one matrix per identical form of kappa."""
    from romsynth.verify.dynamics import local_inverse

    p = model.problem
    try:
        inverse = local_inverse(ck, p, dyn.T, z)
    except (ValueError, TypeError) as exc:  # linsolve: no unique solution
        ck.require(
            "bound_delta",
            False,
            f"d depends on states outside pi(x) and x -> (pi(x), T(x, r)) cannot be inverted "
            f"({exc}): delta cannot be re-bounded over Omega_beta",
        )
    d = model.discrepancy.closed_loop
    if d is None:
        ck.require("bound_delta", False, "d depends on the input of a black-box interface")
    r = list(p.interface.reference)
    r_ff = list(p.interface.feedforward or ())
    psi = sp.Matrix(p.rom.control_projection).xreplace(inverse)
    d = sp.Matrix(d).xreplace(inverse)
    forms = []
    for kappa, J in zip(rom_filter.kappa_forms, rom_filter.jacobian_forms, strict=True):
        at = dict(zip(r, kappa, strict=True))
        form = d
        if r_ff:
            ff = sp.Matrix(J) * (
                sp.Matrix(p.rom.drift) + sp.Matrix(p.rom.actuation) * psi.xreplace(at)
            )
            form = form.xreplace(dict(zip(r_ff, ff, strict=True)))
        forms.append(sp.ImmutableMatrix(form.xreplace(at)))
    left = forms[0].free_symbols - set(p.rom.states) - set(z)
    if left:
        ck.require(
            "bound_delta",
            False,
            f"d(Phi(y, z, kappa(y))) still depends on {sorted(map(str, left))}: not re-boundable",
        )
    return forms


def _bound_d_on_z(ck: Session, forms: list, z: list, claim: Fraction, where: _Region):
    """verify's bound of ||d|| over Y_cbar (x the ellipsoid when d depends on z), and the
    set's description."""
    from romsynth.verify.enclose import sup_norm

    if not forms[0].free_symbols & set(z):  # the other states enter only through y
        result = sup_norm(forms[0], where.box, **where.over(forms, claim))
        return result, "Y_cbar (d(Phi(y, z, kappa(y))) does not depend on z)"
    cap = _beta_cap(ck)
    P = ck.matrix("P")
    try:
        result = sup_norm(
            forms[0],
            where.box,
            ellipsoid=(tuple(z), P, rational(cap)),
            **where.over(forms, claim),
        )
    except ValueError as exc:  # P not exactly symmetric positive definite, no map
        ck.require("bound_delta", False, f"the ellipsoid z'Pz <= beta_cap is unusable: {exc}")
    label = f"Y_cbar x {{z'Pz <= beta_cap = {float(cap):.6g}}} (exact P, exact rational map)"
    return result, label


def _beta_cap(ck: Session) -> Fraction:
    """The recorded level beta_cap of the ellipsoid, with beta <= beta_cap (exact)."""
    cap = ck.optional("beta_cap")
    if cap is None:
        ck.require(
            "bound_delta",
            False,
            "d depends on the error coordinates z but the certificate records no beta_cap "
            "(the level of {z'Pz <= beta_cap} over which delta was bounded)",
        )
    beta = ck.constant("beta")
    ck.require(
        "beta_within_cap",
        0 < cap and beta <= cap,
        f"beta = {float(beta):.6g} <= beta_cap = {float(cap):.6g} (exact): Omega_beta lies in "
        "Y_cbar x {z'Pz <= beta_cap}"
        if 0 < cap and beta <= cap
        else f"beta = {float(beta):.6g} exceeds beta_cap = {float(cap):.6g} (or beta_cap "
        "<= 0): delta was not bounded over all of Omega_beta",
    )
    return cap
