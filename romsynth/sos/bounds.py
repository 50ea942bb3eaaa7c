"""Sound upper bounds of polynomials over boxes (and ellipsoids) by SOS (Putinar).

For p(z) on D = {g_j(z) >= 0}, solve

    minimise t  s.t.  t - p(z) - sum_j s_j(z) g_j(z)  SOS,   s_j SOS,

with g_i = (hi_i - z_i)(z_i - lo_i) for a box (one per coordinate) and g = beta - z'Pz for
an ellipsoid. Any feasible point proves p <= t on D: there sum_j s_j g_j >= 0, so
t - p >= SOS >= 0. The multipliers have degree 2k - 2 where 2k = 2 ceil(deg p / 2) (or the
``degree`` asked for: higher is tighter and larger). The solver's t is then rounded *up* to
a rational, the multipliers to exact PSD Gram matrices, and t - p - sum s_j g_j is checked
exactly (:mod:`romsynth.sos.check`); only a passed check makes the bound sound
(``sdp+check``), otherwise it is labelled ``numerical only``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

from romsynth.sos.check import (
    NUMERICAL,
    SDP_CHECK,
    GramProof,
    check_gram,
    exact_gram,
    gram_polynomial,
)
from romsynth.sos.polynomials import LinearPolynomial, RationalPolynomial
from romsynth.sos.program import (
    SosProgram,
    box_constraints,
    ellipsoid_constraint,
    multiplier_basis,
)

__all__ = ["UpperBound", "sos_upper_bound"]


@dataclass(frozen=True)
class UpperBound:
    """p <= bound on the domain, proved when ``label == "sdp+check"``.

    ``margin`` is the proven lambda_min lower bound of the main Gram matrix; ``value`` the
    solver's t (advice); ``solver`` the backend whose answer was checked.
    """

    bound: Fraction | None
    label: str
    margin: Fraction
    proof: GramProof | None
    multipliers: tuple[GramProof, ...]
    value: float | None
    solver: str
    status: str
    seconds: float

    @property
    def holds(self) -> bool:
        return self.label == SDP_CHECK


def _domain(symbols, box, ellipsoid) -> list[RationalPolynomial]:
    g = []
    if box is not None:
        if len(box) != len(symbols):
            raise ValueError(f"box has {len(box)} intervals for {len(symbols)} symbols")
        g += box_constraints(symbols, box)
    if ellipsoid is not None:
        P, beta = ellipsoid
        g.append(ellipsoid_constraint(symbols, P, beta))
    if not g:
        raise ValueError("give a box or an ellipsoid")
    return g


def sos_upper_bound(
    expr: object,
    symbols: Sequence[sp.Symbol],
    box: Sequence[tuple[object, object]] | None = None,
    degree: int | None = None,
    solver: str = "auto",
    ellipsoid: tuple[object, object] | None = None,
    slack: float = 1e-9,
) -> UpperBound:
    """A sound upper bound of ``expr`` over ``box`` (pairs (lo, hi)) or an ellipsoid
    (P, beta), exactly checked (module docstring).

    Parameters
    ----------
    expr
        A sympy polynomial with rational coefficients in ``symbols``.
    degree
        The even degree 2k of the certificate (default 2 ceil(deg p / 2), at least 2).
    slack
        The solver's t is raised by slack * max(1, |t|) before the exact check.
    """
    symbols = tuple(symbols)
    p = RationalPolynomial.from_sympy(expr, symbols)
    g = _domain(symbols, box, ellipsoid)
    two_k = degree if degree is not None else max(2, 2 * math.ceil(max(p.degree, 1) / 2))
    if two_k % 2 or two_k < max(p.degree, 2):
        raise ValueError(f"the certificate degree must be even and >= deg p, got {two_k}")
    program, names = _build(p, g, symbols, two_k)
    last = None
    for name in program.solver_order(solver):
        sol = program.solve(name)
        if not sol.found:
            last = UpperBound(
                None, NUMERICAL, Fraction(0), None, (), None, name, sol.status, sol.seconds
            )
            continue
        last = _check(p, g, symbols, sol, names, slack)
        if last.holds:
            return last
    return last


def _build(p, g, symbols, two_k) -> tuple[SosProgram, list[str]]:
    program = SosProgram()
    t = program.variable("t")
    one = RationalPolynomial.constant(symbols, 1)
    bases = [multiplier_basis(len(symbols), two_k - gj.degree) for gj in g]
    multiplied = program.s_procedure("s", g, symbols, bases)
    poly = LinearPolynomial.scalar(symbols, "t", one) - LinearPolynomial.constant(p)
    program.add_sos("bound", poly - multiplied)
    program.minimize(t[0])
    return program, [f"s{j}" for j in range(len(g))]


def _check(p, g, symbols, sol, names, slack) -> UpperBound:
    value = float(sol.values["t"][0])
    bound = _round_up(value + slack * max(1.0, abs(value)))
    rest = RationalPolynomial.constant(symbols, bound) - p
    proofs = []
    for name, gj in zip(names, g, strict=True):
        basis = sol.grams[name].basis
        S = sol.gram(name)
        s = gram_polynomial(symbols, basis, exact_gram(S))
        proofs.append(check_gram(s, basis, S))
        rest = rest - s * gj
    proof = check_gram(rest, sol.grams["bound"].basis, sol.gram("bound"))
    ok = proof.holds and all(m.holds for m in proofs)
    return UpperBound(
        bound,
        SDP_CHECK if ok else NUMERICAL,
        proof.margin,
        proof,
        tuple(proofs),
        value,
        sol.solver,
        sol.status,
        sol.seconds,
    )


def _round_up(value: float, bits: int = 40) -> Fraction:
    scale = 2 ** max(bits - (math.floor(math.log2(abs(value))) if value else 0), 1)
    return Fraction(math.ceil(value * scale), scale)
