"""What a route is, and the simulation function it returns.

A route (:class:`Route`) turns the error dynamics into candidate simulation functions
(Definition 1): V with Vdot <= -lambda V + gamma ||w||^2 (eq. (lyap2)) and
V >= rho ||psi - kappa||^2 (eq. (lyap1)), each checked exactly. It is chosen by its
``accepts`` (the problem's declared route, and whatever else it needs) and contributes
its stages to the pipeline (``stages``). A later route (``given``: V declared in the
problem file) is one more class with the same three members.

A simulation function is one of

- :class:`QuadraticFunction`: V(z) = z'Pz from a decay LMI (the ``lmi`` and ``local``
  routes), its check the exact LMI check;
- :class:`PolynomialFunction`: V(z) polynomial from an SOS program (the ``sos`` route),
  its check the exact Gram certificates.

Both offer the same members to the theorem's searches (``answer``, ``check`` with ``P``,
``decay``, ``gamma``, ``rho``; ``start_value``), the records of eqs. (lyap1)-(lyap2)
(``conditions``), the matrices the certificate stores (``matrices``), and V written in
the FOM coordinates (``invert``: z = T(x, r)).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from typing import Any, Protocol

import numpy as np
import sympy as sp

from romsynth.certificate import explain
from romsynth.certificate.records import Condition
from romsynth.core import exact
from romsynth.core.stage import Stage

__all__ = ["PolynomialFunction", "QuadraticFunction", "Route", "matrix_record"]


class Route(Protocol):
    """A route to a simulation function (module docstring)."""

    name: str

    def accepts(self, problem) -> bool: ...

    def stages(self) -> tuple[Stage, ...]: ...


def matrix_record(m) -> dict[str, object]:
    """A matrix (exact rationals, sympy or numpy) as the certificate stores it: float rows
    and their exact twins (``p/q``, or sympy's text of an irrational constant such as
    ``-sqrt(10)``)."""
    if not np.asarray(m).size:
        return {"rows": [], "exact": []}
    rows = m.tolist() if isinstance(m, sp.MatrixBase) else np.asarray(m, dtype=object).tolist()
    return {
        "rows": [[float(v) for v in row] for row in rows],
        "exact": [[exact.number_text(v) for v in row] for row in rows],
    }


def _rational_matrix(P) -> sp.ImmutableMatrix:
    return sp.ImmutableMatrix([[sp.Rational(v.numerator, v.denominator) for v in row] for row in P])


@dataclass(frozen=True)
class QuadraticFunction:
    """V(z) = z'Pz, P exact rational, checked by the exact LMI check (``check``)."""

    answer: Any
    check: Any

    def start_value(self, s) -> Fraction | None:
        """An upper bound of V(x0) = z0'P z0 over the enclosure of z0 (exact rationals).

        The enclosure of z0 = T(x0, kappa(pi(x0))) is computed once per run
        (``Setting.start_z``); z0'P z0 is evaluated for each answer by exact rational
        interval arithmetic.
        """
        z0 = s.start_z
        return None if z0 is None else exact.quadratic_form_upper(self.check.P, z0)

    def V(self, z) -> sp.Expr:
        zm = sp.ImmutableMatrix(list(z))
        return (zm.T * _rational_matrix(self.check.P) * zm)[0, 0]

    def invert(self, dynamics) -> sp.Expr:
        """V in the FOM coordinates: V(T(x, r))."""
        return self.V(dynamics.expressions)

    def matrices(self) -> dict[str, dict]:
        return {"P": matrix_record(self.check.P)}

    def conditions(self) -> list[Condition]:
        """eqs. (lyap2) and (lyap1) as the exact check established them."""
        check, answer = self.check, self.answer
        solver = getattr(answer, "source", None) or f"{answer.solver} ({answer.status})"
        title, extra = _lmi_form(check)
        lyap2 = Condition.stated(
            "lyap2",
            explain.decay_lmi(title, solver, check.lyap2.margin, check.lyap2.spread),
            check.lyap2.holds,
            "sdp+check",
            value=check.decay,
            margin=Fraction(check.lyap2.margin),
            exact={
                "lambda": exact.fraction_text(check.decay),
                "gamma": exact.fraction_text(check.gamma),
                "margin": exact.fraction_text(check.lyap2.margin),
                **extra,
                **_spread(check.lyap2),
            },
        )
        lyap1 = Condition.stated(
            "lyap1",
            explain.lmi_lyap1(check.lyap1.margin, check.lyap1.spread),
            check.lyap1.holds,
            "sdp+check",
            value=check.rho,
            margin=check.lyap1.margin,
            exact={
                "rho": exact.fraction_text(check.rho),
                "margin": exact.fraction_text(check.lyap1.margin),
                **_spread(check.lyap1),
            },
        )
        return [lyap2, lyap1]


def _spread(proof) -> dict[str, str]:
    """The enclosure radius a check accounted for (recorded only when irrational entries)."""
    spread = getattr(proof, "spread", 0)
    return {"enclosure_spread": exact.fraction_text(spread)} if spread else {}


def _lmi_form(check) -> tuple[str, dict[str, str]]:
    """The decay LMI that was checked (plain, sector, row-wise or joint) and its multipliers."""
    title = "the decay LMI [[A'P + PA + lambda P, PE], [E'P, -gamma I]] <= 0 holds"
    extra: dict[str, str] = {}
    if getattr(check, "tau", None) is not None:
        extra = {"tau": exact.fraction_text(check.tau), "L": exact.fraction_text(check.sector)}
        title = (
            "the sector decay LMI [[A'P + PA + lambda P + tau L^2 I, PE, P], "
            "[E'P, -gamma I, 0], [P, 0, -tau I]] <= 0 holds"
        )
    if getattr(check, "taus", None):
        extra = {"taus": ", ".join(exact.fraction_text(t) for t in check.taus)}
        title = (
            "the row-wise sector decay LMI [[A'P + PA + lambda P + Dz, PE, P], "
            "[E'P, Dw - gamma I, 0], [P, 0, -diag(tau)]] <= 0 holds"
        )
    if getattr(check, "sector_w", None) is not None:
        extra["L_w"] = exact.fraction_text(check.sector_w)
        title = (
            "the joint sector decay LMI [[A'P + PA + lambda P + 2 tau L^2 I, PE, P], "
            "[E'P, (2 tau L_w^2 - gamma) I, 0], [P, 0, -tau I]] <= 0 holds"
        )
    return title, extra


@dataclass(frozen=True)
class PolynomialFunction:
    """V(z) polynomial (``check.V`` in ``symbols``), checked by exact Gram certificates."""

    answer: Any
    check: Any
    symbols: tuple[sp.Symbol, ...]

    def start_value(self, s) -> Fraction | None:
        """A rigorous upper bound of V(z0), z0 = T(x0, kappa(pi(x0))), by the bounder."""
        from romsynth.bounds import sup

        z0 = s.start_z0()
        V = self.check.V.subs(dict(zip(self.symbols, z0, strict=True)), simultaneous=True)
        result = sup(V, s.start_box_of(V), quantity="V(x0)", time_limit=2.0)
        return None if result.rigorous is None else exact.to_fraction(result.rigorous)

    def V(self, z) -> sp.Expr:
        return self.check.V.subs(dict(zip(self.symbols, z, strict=True)), simultaneous=True)

    def invert(self, dynamics) -> sp.Expr:
        """V in the FOM coordinates: V(T(x, r))."""
        return self.V(dynamics.expressions)

    def matrices(self) -> dict[str, dict]:
        from romsynth.sos.polynomials import RationalPolynomial

        check = self.check
        terms = sorted(RationalPolynomial.from_sympy(check.V, self.symbols).terms)
        multipliers = zip(check.bounded, check.multipliers, strict=True)
        return {
            "P": matrix_record(check.P),
            "V": {
                "monomials": [list(m) for m, _ in terms],
                "exact": [exact.fraction_text(c) for _, c in terms],
                "rows": [float(c) for _, c in terms],
            },
            "sos": {
                "lyap1": _gram_record(check.lyap1),
                "lyap2": _gram_record(check.lyap2),
                "multipliers": {str(k): _gram_record(m) for k, m in multipliers},
            },
        }

    def conditions(self) -> list[Condition]:
        """eqs. (lyap2) and (lyap1), each with its exact Gram certificate."""
        check, answer = self.check, self.answer
        degree = max(sum(m) for m in self.matrices()["V"]["monomials"])
        how = f"answered by {answer.solver} ({answer.status}); " + "; ".join(answer.attempts)
        methods = ", ".join(
            f"{name}: {g.method}" for name, g in [("lyap1", check.lyap1), ("lyap2", check.lyap2)]
        )
        margin = _gram_margin(check.lyap2)
        lyap2 = Condition.stated(
            "lyap2",
            explain.sos_decay(degree, how, methods, margin),
            check.lyap2.holds and all(m.holds for m in check.multipliers),
            "sdp+check",
            value=check.decay,
            margin=margin,
            exact={
                "lambda": exact.fraction_text(check.decay),
                "gamma": exact.fraction_text(check.gamma),
            },
        )
        lyap1 = Condition.stated(
            "lyap1",
            explain.sos_lyap1(check.lyap1.method, check.lyap1_matrix.margin),
            check.lyap1.holds and check.lyap1_matrix.holds,
            "sdp+check",
            value=check.rho,
            margin=check.lyap1_matrix.margin,
            exact={
                "rho": exact.fraction_text(check.rho),
                "margin": exact.fraction_text(check.lyap1_matrix.margin),
            },
        )
        return [lyap2, lyap1]


def _gram_record(proof) -> dict[str, object]:
    return {
        "basis": [list(m) for m in proof.basis],
        "exact": [[exact.fraction_text(Fraction(v)) for v in row] for row in proof.gram or []],
        "method": proof.method,
        "margin": exact.fraction_text(_gram_margin(proof)),
    }


def _gram_margin(proof) -> Fraction:
    """The proved m with G >= m I for the recorded Gram matrix G itself (the margin shown),
    as close to lambda_min(G) as the exact check allows; 0 for a singular G."""
    if not proof.gram:
        return Fraction(0)
    G = [[Fraction(v) for v in row] for row in proof.gram]
    found = exact.prove_positive_semidefinite_with_margin(G)
    return found.margin if found.holds else Fraction(0)
