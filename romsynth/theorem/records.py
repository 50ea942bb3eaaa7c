"""The certificate's records of Theorem 2: its conditions and constants, from typed results.

Each function turns a result of the searches (:mod:`romsynth.theorem.search`) into the
:class:`~romsynth.certificate.records.Condition` or
:class:`~romsynth.certificate.records.Quantity` the certificate states, with how it was
established (the label). Order matters: the certificate lists them in the order
:func:`theorem_records` returns them.
"""

from __future__ import annotations

import dataclasses
from fractions import Fraction

import sympy as sp

from romsynth.certificate import explain
from romsynth.certificate.records import Condition, Quantity
from romsynth.core import exact
from romsynth.theorem.gains import Gains, gains_of
from romsynth.theorem.region import DELTA_METHOD, Bounds
from romsynth.theorem.search import CAP_FACTOR, Final, Outcome, box_comparison, w_box
from romsynth.theorem.start import start_condition

__all__ = [
    "Records",
    "bound_condition",
    "exact_of",
    "separation_condition",
    "theorem_records",
    "weakest",
]

#: The labels from the weakest to the strongest (the status is the weakest).
_STRENGTH = ("sampled", "empirical", "interval", "sdp+check", "symbolic")


def weakest(labels: list[str]) -> str:
    for label in _STRENGTH:
        if label in labels:
            return label
    return "symbolic"


@dataclasses.dataclass(frozen=True)
class Records:
    """What the theorem stage records: conditions, constants, matrices, the guarantee."""

    conditions: tuple[Condition, ...]
    constants: tuple[Quantity, ...]
    matrices: dict
    guarantee: str | None = None
    notes: tuple[str, ...] = ()


def theorem_records(s, final: Final) -> Records:
    """The records of the cbar fixed point's result, in the certificate's order."""
    bounds, outcome = final.bounds, final.outcome
    boxed = None
    if bounds.on_z is not None and outcome.delta is not None:
        q, boxed = box_comparison(s, final)
        bounds = dataclasses.replace(bounds, delta=q)
    constants = list(bounds.all()) + _region_constants(outcome, final.cbar)
    conditions = [separation_condition(bounds)]
    for q in bounds.all():
        if q.name == "delta" and outcome.beta_cap is not None:
            conditions.append(_delta_condition(q, outcome, boxed))
        elif q.name != "issf_separation":
            conditions.append(bound_condition(q))
    if outcome.beta_cap is not None and outcome.beta.feasible:
        conditions.append(_cap_condition(outcome))
    function = outcome.function
    conditions += function.conditions()
    conditions.append(_beta_condition(bounds, outcome))
    guarantee, notes = None, ()
    if outcome.beta.feasible and outcome.mu is not None and outcome.c is not None:
        conditions += _conclusion(s, bounds, final)
        guarantee = explain.guarantee_sentence(outcome.c)
        notes = explain.certificate_notes(s.problem, s.model.undercut, outcome.c)
    constants += _constants(s, outcome, bounds)
    return Records(tuple(conditions), tuple(constants), function.matrices(), guarantee, notes)


def _region_constants(outcome: Outcome, cbar: float) -> list[Quantity]:
    out = []
    if outcome.beta_cap is not None:
        out.append(
            Quantity(
                "beta_cap",
                float(outcome.beta_cap),
                "symbolic",
                "the level of {z'Pz <= beta_cap} over which delta was bounded (d depends on "
                "z); beta <= beta_cap is required",
                exact=exact.fraction_text(outcome.beta_cap),
            )
        )
    out.append(
        Quantity(
            "cbar",
            cbar,
            "symbolic",
            "the region Y_cbar = {y in Y : h(y) >= -cbar} over which every bound was taken",
            exact=exact.fraction_text(exact.to_fraction(float(cbar))),
        )
    )
    return out


def exact_of(q: Quantity) -> Fraction | float | None:
    """A quantity's value as its exact twin when it has one (the record keeps both)."""
    return Fraction(q.exact) if q.exact is not None and q.value is not None else q.value


def separation_condition(bounds: Bounds) -> Condition:
    """eq. (issf-rom) strictly on Y_c: inf max(||L_g h||^2, -b) > 0."""
    q = bounds.separation
    ok = bounds.separated
    words = explain.separation(ok, bounds.cbar, q.value)
    return Condition.stated("issf", words, ok, q.label, value=exact_of(q), margin=exact_of(q))


def bound_condition(q: Quantity) -> Condition:
    """One sound bound (delta, A0, A1, A2) as a condition: it exists, and how."""
    words = explain.bound(q.name, q.how, q.label, q.value, q.lower, q.ratio)
    return Condition.stated(
        f"bound_{q.name}", words, q.value is not None, q.label, value=exact_of(q)
    )


def _delta_condition(q: Quantity, outcome: Outcome, boxed: float | None) -> Condition:
    """bound_delta when d depends on z: the set, the method, both values and the box bound."""
    ok = q.value is not None and q.label == "interval"
    cap = outcome.beta_cap
    exact_record = {"beta_cap": exact.fraction_text(cap)}
    if ok:
        exact_record["delta"] = q.exact or ""
    if boxed is not None:
        exact_record["box_bound"] = exact.fraction_text(exact.to_fraction(float(boxed)))
    words = explain.delta_on_ellipsoid(
        ok, q.value, q.lower, q.ratio, cap, DELTA_METHOD, boxed, q.how
    )
    return Condition.stated(
        "bound_delta", words, ok, q.label, value=exact_of(q), exact=exact_record
    )


def _cap_condition(outcome: Outcome) -> Condition:
    beta, cap = outcome.beta.beta, outcome.beta_cap
    return Condition.stated(
        "beta_within_cap",
        explain.beta_within_cap(beta, cap),
        beta <= cap,
        "symbolic",
        value=beta,
        margin=cap - beta,
        exact={"beta": exact.fraction_text(beta), "beta_cap": exact.fraction_text(cap)},
    )


def _beta_condition(bounds: Bounds, outcome: Outcome) -> Condition:
    """Definition 1's fixed point beta > iota / lambda."""
    check, beta = outcome.check, outcome.beta
    label = weakest([q.label for q in bounds.all()] + ["sdp+check"])
    ratio = None if not beta.feasible else outcome.iota / check.decay
    words = explain.beta_fixed_point(beta.reason, beta.beta, ratio, beta.small_gain)
    return Condition.stated(
        "beta_fixed_point",
        words,
        beta.feasible,
        label,
        value=beta.beta,
        margin=None if ratio is None else beta.beta - ratio,
    )


def _conclusion(s, bounds: Bounds, final: Final) -> list[Condition]:
    """The gain condition, the region's closure, the start in W and Omega_beta in D."""
    outcome = final.outcome
    check = outcome.check
    label = weakest([q.label for q in bounds.all()] + ["sdp+check"])
    out = [
        gain_condition(check.rho, check.decay, gains_of(s.problem), outcome.mu, "symbolic"),
        region_closure(outcome.c, final.cbar, final.closed, final.cap, label),
    ]
    out += start_condition(
        s, outcome.v0, outcome.beta.beta, outcome.c, outcome.mu, outcome.function
    )
    out += _domain_conditions(s.dynamics, outcome)
    return out


def gain_condition(rho, decay, gains: Gains, mu, label: str) -> Condition:
    """eq. (gain-conditions): lambda >= alpha + eps mu / (4 rho), in exact rationals
    (irrational gains at their conservative rational ends, :mod:`romsynth.theorem.gains`)."""
    gain = gains.gain_margin(rho, decay, mu)
    words = explain.gain_condition(decay, gains.alpha[1], gains.epsilon[1], mu, rho)
    return Condition.stated("gain_condition", words, gain >= 0, label, value=decay, margin=gain)


def region_closure(c: Fraction, cbar: float, closed: bool, cap: float, label: str) -> Condition:
    """c <= cbar: the bounds were taken over a region that holds the inflated safe set."""
    return Condition.stated(
        "region_closure",
        explain.region_closure(closed, c, cbar, cap),
        closed,
        label,
        value=c,
        margin=exact.to_fraction(float(cbar)) - c,
    )


def _domain_conditions(dynamics, outcome: Outcome) -> list[Condition]:
    """Omega_beta in D (exact: beta (P^-1)_ii <= bound_i^2), and wbar inside the w box."""
    out = [_omega_in_domain(dynamics, outcome)]
    box = w_box(dynamics)
    if box is not None and outcome.wbar is not None:
        out.append(
            Condition.stated(
                "w_in_box",
                explain.w_in_box(outcome.wbar, box),
                outcome.wbar <= box,
                "interval",
                value=outcome.wbar,
                margin=box - outcome.wbar,
            )
        )
    return out


def _omega_in_domain(dynamics, outcome: Outcome) -> Condition:
    if all(b is None for b in dynamics.bounds):
        return Condition.stated("omega_in_domain", explain.omega_in_whole_space(), True, "symbolic")
    ok, worst = _reach(dynamics, outcome)
    return Condition.stated(
        "omega_in_domain",
        explain.omega_in_domain(worst),
        ok,
        "symbolic",
        value=None if worst is None else worst[1],
    )


def _reach(dynamics, outcome: Outcome) -> tuple[bool, tuple[str, Fraction] | None]:
    """Whether beta (P^-1)_ii <= bound_i^2 for every bounded coordinate (exact rational
    elimination, up to 8 coordinates), and the worst ratio."""
    P = sp.Matrix(
        [[sp.Rational(v.numerator, v.denominator) for v in row] for row in outcome.check.P]
    )
    Pinv_diag = [sp.Rational(P.inv()[i, i]) for i in range(P.shape[0])] if P.shape[0] <= 8 else None
    beta = sp.Rational(outcome.beta.beta.numerator, outcome.beta.beta.denominator)
    worst, ok = None, True
    for i, (name, bound) in enumerate(zip(dynamics.names, dynamics.bounds, strict=True)):
        if bound is None:
            continue
        if Pinv_diag is None:
            return False, worst
        ratio = exact.to_fraction(sp.Rational(beta * Pinv_diag[i] / sp.Rational(bound) ** 2))
        ok = ok and ratio <= 1
        if worst is None or ratio > worst[1]:
            worst = (name, ratio)
    return ok, worst


def _declared(name: str, value) -> Quantity:
    """A declared gain: exact as written (``sqrt(2)`` stays ``sqrt(2)``)."""
    return Quantity(name, float(value), "symbolic", "declared", exact=exact.number_text(value))


def _constants(s, outcome: Outcome, bounds: Bounds) -> list[Quantity]:
    """rho, lambda, gamma, alpha, epsilon, sigma, wbar, iota, beta, mu, c, alpha_max."""
    check, safety = outcome.check, s.problem.safety
    out: list[Quantity] = []

    def q(name: str, value: Fraction | None, label: str, how: str) -> None:
        if value is not None:
            out.append(Quantity(name, float(value), label, how, exact=exact.fraction_text(value)))

    q("rho", check.rho, "symbolic", "normalised to 1 (only mu/rho matters)")
    q("lambda", check.decay, "sdp+check", "decay rate of V, checked exactly")
    q("gamma", check.gamma, "sdp+check", "gain of w in the decay LMI, checked exactly")
    for name in ("alpha", "epsilon", "sigma"):
        if getattr(safety, name) is not None:
            out.append(_declared(name, getattr(safety, name)))
    label = weakest([b.label for b in bounds.all()])
    q("wbar", outcome.wbar, label, "sound bound of sup ||w|| over Omega_beta and Y_c")
    q("iota", outcome.iota, label, "gamma * wbar^2")
    q("beta", outcome.beta.beta, label, _beta_rule(outcome))
    declared = s.problem.certificate.mu is not None
    q(
        "mu",
        outcome.mu,
        "symbolic",
        "declared" if declared else "mu_max = 4 rho (lambda - alpha) / eps",
    )
    q("c", outcome.c, label, "(sigma delta^2/4 + iota/mu) / alpha")
    if outcome.mu:
        top = gains_of(s.problem).alpha_max(check.rho, check.decay, outcome.mu)
        q(
            "alpha_max",
            top,
            "symbolic",
            "largest alpha for this V and mu: lambda - eps mu / (4 rho)",
        )
    return out


def _beta_rule(outcome: Outcome) -> str:
    iota_zero = outcome.wbar is not None and outcome.iota is not None and outcome.iota == 0
    return explain.beta_rule(outcome.beta_cap, CAP_FACTOR, iota_zero)
