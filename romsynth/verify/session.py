"""One run of ``romsynth verify``: the checks recorded so far and the readers of exact records.

Every claim group of verify re-checks through a :class:`Session`: it records one
:class:`Check` per condition (:meth:`Session.record`), stops the run when a check that
later ones depend on fails (:meth:`Session.require` raises :class:`Failed`), and reads the
certificate's exact values only through it (:meth:`~Session.constant`,
:meth:`~Session.optional`, :meth:`~Session.margin`, :meth:`~Session.matrix`,
:meth:`~Session.polynomial`), so a missing or malformed record fails with the JSON path at
fault. :attr:`Session.proof` is the entry of ``checker.PROOFS`` for the kind of proof the
certificate records: how its Lyapunov claims are re-checked.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import sympy as sp

from romsynth.certificate.records import Certificate
from romsynth.verify.rational import fraction_or_none, parse_fraction, rational

__all__ = ["VERIFY_BOXES", "VERIFY_TIME", "Check", "Failed", "Proof", "Session"]

VERIFY_TIME = 600.0  # seconds per re-bound: only a safety net, the box budget decides
VERIFY_BOXES = 6000  # twice certify's box budget: re-bounds are never coarser than the claim


@dataclass(frozen=True)
class Check:
    """One re-checked condition."""

    key: str
    holds: bool
    detail: str
    field: str = ""  # the JSON path of the certificate field at fault, when one is


@dataclass(frozen=True)
class Proof:
    """How one recorded kind of proof is re-checked (an entry of ``checker.PROOFS``)."""

    linearised: bool  # A, E are Jacobians at (0, 0) beside a remainder phi (else exact)
    sector: bool  # phi is bounded by a recorded sector (L, L_w or L_rows), re-bounded
    lyapunov: Callable  # (session, dynamics) -> P: lyap1 and lyap2 for the recorded data
    V: Callable  # (session, dynamics, P, z) -> V(z), the certificate's Lyapunov function
    requires: tuple[str, ...] = ()  # conditions required beyond those of every route


class Failed(Exception):
    """A check failed that the later ones depend on."""


class Session:
    """The state of one verify run (see the module docstring)."""

    def __init__(self, cert: Certificate, raw: bytes, problem_path: str, progress) -> None:
        self.cert = cert
        # verify re-checks the records as the file states them: JSON values, not the typed
        # models the pipeline reads (each record is checked field by field, defensively)
        self.records = cert.to_data()
        self.raw = raw
        self.problem_path = problem_path
        self.progress = progress
        self.checks: list[Check] = []
        self.negative = False
        self.certificate_path: Path | None = None
        self.derived: list[float] = []  # values verify derived that prose may quote
        self.proof: Proof | None = None

    def record(self, key: str, holds: bool, detail: str, field: str = "") -> bool:
        check = Check(key, bool(holds), detail, field)
        self.checks.append(check)
        where = f" [{field}]" if field and not holds else ""
        self.progress(f"  [{'holds' if holds else 'FAILS':5}] {key:24} {detail}{where}")
        return check.holds

    def require(self, key: str, holds: bool, detail: str, field: str = "") -> None:
        if not self.record(key, holds, detail, field):
            raise Failed

    # -- exact records of the certificate ---------------------------------------------
    def constant(self, name: str) -> Fraction:
        q = self.cert.constant(name)
        if q is None or q.exact is None:
            self.require(
                f"constant_{name}",
                False,
                f"the certificate has no exact {name}",
                f"constants[{name}].exact",
            )
        return parse_fraction(q.exact, name)

    def optional(self, name: str) -> Fraction | None:
        q = self.cert.constant(name)
        return None if q is None or q.exact is None else parse_fraction(q.exact, name)

    def margin(self, key: str) -> Fraction:
        condition = self.cert.condition(key)
        if condition is None or "margin" not in condition.exact:
            self.require(key, False, f"the certificate records no exact margin for {key}")
        value = parse_fraction(condition.exact["margin"], f"{key} margin")
        if value < 0:  # M <= -margin I with a negative margin proves nothing about M <= 0
            self.require(
                key, False, f"the recorded margin of {key} is negative ({float(value):.6g})"
            )
        return value

    def matrix(self, name: str) -> sp.Matrix:
        """The certificate's exact matrix ``name`` (``matrices.<name>.exact``)."""
        record = self.records["matrices"].get(name)
        if not record or "exact" not in record:
            self.require(f"matrix_{name}", False, f"the certificate has no exact matrix {name}")
        rows = record["exact"]
        return (
            sp.Matrix([[_exact_entry(v) for v in row] for row in rows]) if rows else sp.zeros(0, 0)
        )

    def polynomial(self, variables) -> sp.Poly:
        """V(z) from the certificate's monomials and exact coefficients (no text parsing)."""
        record = self.records["matrices"].get("V") or {}
        monomials, coefficients = record.get("monomials"), record.get("exact")
        ok = (
            isinstance(monomials, list)
            and isinstance(coefficients, list)
            and len(monomials) == len(coefficients)
            and all(
                isinstance(m, list)
                and len(m) == len(variables)
                and all(isinstance(e, int) and 0 <= e <= 64 for e in m)
                for m in monomials
            )
        )
        self.require("V_polynomial", ok, "V(z) is recorded as exact monomials and coefficients")
        terms = {
            tuple(m): rational(parse_fraction(c, "V"))
            for m, c in zip(monomials, coefficients, strict=True)
        }
        return sp.Poly.from_dict(terms, *variables, domain=sp.QQ)

    def same(self, name: str, rebuilt: Fraction, formula: str, key: str = "") -> None:
        """The certificate's constant ``name`` is exactly the rebuilt value."""
        claimed = self.constant(name)
        self.require(
            key or name,
            claimed == rebuilt,
            f"{name} = {float(rebuilt):.6g} = {formula}, rebuilt exactly"
            if claimed == rebuilt
            else f"the certificate's {name} = {float(claimed):.6g} ({_text(claimed)}) is not "
            f"{formula} = {float(rebuilt):.6g} ({_text(rebuilt)}) rebuilt from the exact values",
            f"constants[{name}]",
        )


    def within(self, name: str, low: Fraction, high: Fraction, formula: str, key: str = "") -> None:
        """The certificate's ``name`` lies in [low, high]: ``same`` for a formula of an
        irrational declared gain, which verify encloses with its own arithmetic."""
        if low == high:
            self.same(name, low, formula, key)
            return
        claimed = self.constant(name)
        ok = low <= claimed <= high
        self.require(
            key or name,
            ok,
            f"{name} = {float(claimed):.6g} = {formula} at the conservative ends of the enclosed "
            "irrational gains"
            if ok
            else f"the certificate's {name} = {float(claimed):.6g} is not {formula} at the "
            f"conservative ends of the irrational gains (in [{float(low):.6g}, {float(high):.6g}])",
            f"constants[{name}]",
        )


def _text(value: Fraction) -> str:
    text = f"{value.numerator}/{value.denominator}" if value.denominator != 1 else str(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _exact_entry(text: object) -> sp.Expr:
    """A matrix entry: ``p/q``, or an exact constant (``-sqrt(10)``, read by the safe parser)."""
    value = fraction_or_none(text)
    if value is not None:
        return sp.Rational(value.numerator, value.denominator)
    from romsynth.spec.expressions import exact_constant

    return exact_constant(text)
