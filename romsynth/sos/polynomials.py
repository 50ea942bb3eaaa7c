"""Sparse polynomials for the SOS layer: exact ones, and ones affine in decision variables.

A polynomial in the variables ``z = (z_1, ..., z_n)`` is a map from exponent tuples
``alpha = (alpha_1, ..., alpha_n)`` to coefficients, ``p(z) = sum_alpha p_alpha z^alpha``.

- :class:`RationalPolynomial`: exact coefficients (:class:`fractions.Fraction`); built from a
  sympy expression that is a polynomial with rational coefficients in the given variables,
  and refused otherwise (a float coefficient, ``sqrt(2)``, ``sin(z)``, ``1/z`` or a free
  symbol that is not a variable is a :class:`ValueError`). This is what the exact checks use.
- :class:`LinearPolynomial`: coefficients that are affine in decision variables of an SOS
  program, optionally multiplied by one scalar parameter (``lambda * V``). Each coefficient is
  ``sum_(param, block) scale(param) * sum_k c_(alpha, k) x_block[k]`` with exact weights
  ``c``; the constant part is the block :data:`ONE` of size 1. The program layer turns it into
  sparse matrices (one coefficient-matching equality per SOS condition, cf. Parrilo, "Semidefinite
  programming relaxations for semialgebraic problems", Math. Program. 96, 2003).

Both are immutable values (frozen dataclasses); operations return new objects.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from functools import cached_property

import sympy as sp

__all__ = [
    "Monomial",
    "ONE",
    "RationalPolynomial",
    "LinearPolynomial",
    "monomial_degree",
    "add_monomials",
    "lift_monomial",
    "sum_linear",
]

Monomial = tuple[int, ...]
ONE = "1"  # the block name of the constant part of a LinearPolynomial


def monomial_degree(alpha: Monomial) -> int:
    """|alpha| = alpha_1 + ... + alpha_n."""
    return sum(alpha)


def add_monomials(alpha: Monomial, beta: Monomial) -> Monomial:
    """z^alpha z^beta = z^(alpha + beta)."""
    return tuple(a + b for a, b in zip(alpha, beta, strict=True))


def lift_monomial(alpha: Monomial, positions: Sequence[int], size: int) -> Monomial:
    """Embed ``alpha`` (over some variables) into a tuple over ``size`` variables, the k-th
    exponent going to ``positions[k]``."""
    out = [0] * size
    for k, e in zip(positions, alpha, strict=True):
        out[k] = e
    return tuple(out)


def _positions(source: Sequence[sp.Symbol], target: Sequence[sp.Symbol]) -> list[int]:
    index = {s: k for k, s in enumerate(target)}
    missing = [s for s in source if s not in index]
    if missing:
        raise ValueError(f"variables {missing} are not among {list(target)}")
    return [index[s] for s in source]


def _clean(terms: Mapping[Monomial, Fraction]) -> tuple[tuple[Monomial, Fraction], ...]:
    return tuple(sorted((m, Fraction(c)) for m, c in terms.items() if c != 0))


@dataclass(frozen=True)
class RationalPolynomial:
    """p(z) = sum_alpha p_alpha z^alpha with exact rational p_alpha (zero terms dropped)."""

    variables: tuple[sp.Symbol, ...]
    terms: tuple[tuple[Monomial, Fraction], ...] = ()

    # -- construction -----------------------------------------------------------------
    @classmethod
    def from_dict(
        cls, variables: Sequence[sp.Symbol], terms: Mapping[Monomial, object]
    ) -> RationalPolynomial:
        n = len(variables)
        for m in terms:
            if len(m) != n or any(e < 0 for e in m):
                raise ValueError(f"exponent {m} does not fit {n} variables")
        return cls(tuple(variables), _clean({m: _fraction(c) for m, c in terms.items()}))

    @classmethod
    def from_sympy(cls, expr: object, variables: Sequence[sp.Symbol]) -> RationalPolynomial:
        """Convert a sympy expression that is a polynomial with rational coefficients.

        Raises
        ------
        ValueError
            When ``expr`` has a free symbol outside ``variables``, is not polynomial in them
            (``sin``, negative or fractional powers) or has a non-rational coefficient (a
            float, ``sqrt(2)``, ``pi``). No text is parsed: ``expr`` must already be built.
        """
        variables = tuple(variables)
        if not isinstance(expr, sp.Basic):
            if isinstance(expr, int | Fraction):
                expr = sp.Rational(expr.numerator, expr.denominator)
            else:
                raise ValueError(f"expected a sympy expression, got {type(expr).__name__}")
        extra = expr.free_symbols - set(variables)
        if extra:
            raise ValueError(
                f"{expr} has symbols {sorted(map(str, extra))} that are not variables "
                f"{[str(v) for v in variables]}"
            )
        if not variables:
            if not expr.is_Rational:
                raise ValueError(f"{expr} is not a rational constant")
            return cls((), _clean({(): Fraction(int(expr.p), int(expr.q))}))
        try:
            poly = sp.Poly(expr, *variables)
        except sp.PolynomialError as exc:
            raise ValueError(f"{expr} is not a polynomial in {list(variables)}: {exc}") from exc
        if poly.domain not in (sp.ZZ, sp.QQ):
            raise ValueError(
                f"{expr} does not have rational coefficients (sympy domain {poly.domain}); "
                "write floats as exact rationals"
            )
        terms = {tuple(int(e) for e in m): _fraction(c) for m, c in poly.terms()}
        return cls(variables, _clean(terms))

    @classmethod
    def constant(cls, variables: Sequence[sp.Symbol], value: object) -> RationalPolynomial:
        return cls.from_dict(variables, {(0,) * len(variables): value})

    @classmethod
    def variable(cls, variables: Sequence[sp.Symbol], k: int) -> RationalPolynomial:
        """The polynomial z_k."""
        n = len(variables)
        return cls.from_dict(variables, {tuple(int(i == k) for i in range(n)): 1})

    # -- inspection -------------------------------------------------------------------
    @cached_property
    def coefficients(self) -> dict[Monomial, Fraction]:
        return dict(self.terms)

    @property
    def support(self) -> frozenset[Monomial]:
        return frozenset(m for m, _ in self.terms)

    @property
    def degree(self) -> int:
        """Total degree (-1 for the zero polynomial)."""
        return max((monomial_degree(m) for m, _ in self.terms), default=-1)

    @property
    def min_degree(self) -> int:
        return min((monomial_degree(m) for m, _ in self.terms), default=-1)

    def is_zero(self) -> bool:
        return not self.terms

    def coefficient(self, alpha: Monomial) -> Fraction:
        return self.coefficients.get(tuple(alpha), Fraction(0))

    # -- arithmetic -------------------------------------------------------------------
    def _same(self, other: RationalPolynomial) -> None:
        if self.variables != other.variables:
            raise ValueError(f"variables differ: {self.variables} vs {other.variables}")

    def __add__(self, other: RationalPolynomial) -> RationalPolynomial:
        self._same(other)
        out = dict(self.terms)
        for m, c in other.terms:
            out[m] = out.get(m, Fraction(0)) + c
        return RationalPolynomial(self.variables, _clean(out))

    def __neg__(self) -> RationalPolynomial:
        return RationalPolynomial(self.variables, tuple((m, -c) for m, c in self.terms))

    def __sub__(self, other: RationalPolynomial) -> RationalPolynomial:
        return self + (-other)

    def scale(self, c: object) -> RationalPolynomial:
        c = _fraction(c)
        return RationalPolynomial(self.variables, _clean({m: c * v for m, v in self.terms}))

    def __mul__(self, other: RationalPolynomial) -> RationalPolynomial:
        self._same(other)
        out: dict[Monomial, Fraction] = {}
        for m1, c1 in self.terms:
            for m2, c2 in other.terms:
                m = add_monomials(m1, m2)
                out[m] = out.get(m, Fraction(0)) + c1 * c2
        return RationalPolynomial(self.variables, _clean(out))

    def diff(self, k: int) -> RationalPolynomial:
        """d p / d z_k."""
        out: dict[Monomial, Fraction] = {}
        for m, c in self.terms:
            if m[k]:
                d = list(m)
                d[k] -= 1
                out[tuple(d)] = c * m[k]
        return RationalPolynomial(self.variables, _clean(out))

    def lift(self, variables: Sequence[sp.Symbol]) -> RationalPolynomial:
        """The same polynomial over a larger variable tuple (e.g. z -> (z, w))."""
        variables = tuple(variables)
        pos = _positions(self.variables, variables)
        n = len(variables)
        return RationalPolynomial(
            variables, _clean({lift_monomial(m, pos, n): c for m, c in self.terms})
        )

    def evaluate(self, point: Sequence[object]) -> Fraction:
        """Exact value at a rational point."""
        x = [_fraction(v) for v in point]
        total = Fraction(0)
        for m, c in self.terms:
            term = c
            for xi, e in zip(x, m, strict=True):
                if e:
                    term *= xi**e
            total += term
        return total

    def to_sympy(self) -> sp.Expr:
        out = sp.Integer(0)
        for m, c in self.terms:
            term = sp.Rational(c.numerator, c.denominator)
            for v, e in zip(self.variables, m, strict=True):
                if e:
                    term *= v**e
            out += term
        return out


def _fraction(value: object) -> Fraction:
    if isinstance(value, Fraction):
        return value
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, sp.Basic):
        if value.is_Rational:
            return Fraction(int(value.p), int(value.q))
        raise ValueError(f"{value} is not an exact rational")
    if hasattr(value, "p") and hasattr(value, "q"):  # flint.fmpq, sympy's PythonRational
        return Fraction(int(value.p), int(value.q))
    if hasattr(value, "numerator") and hasattr(value, "denominator"):
        return Fraction(int(value.numerator), int(value.denominator))
    if isinstance(value, float):
        return Fraction(value)
    raise TypeError(f"cannot make an exact rational from {type(value).__name__}")


# ---------------------------------------------------------------------------------------
# Polynomials affine in decision variables

Weights = dict[int, Fraction]  # index in the block -> exact weight
Key = tuple[str | None, str]  # (parameter name or None, block name)


def _merge(
    a: Mapping[Key, Mapping[Monomial, Weights]],
    b: Mapping[Key, Mapping[Monomial, Weights]],
    sign: int = 1,
) -> dict[Key, dict[Monomial, Weights]]:
    out = {k: {m: dict(w) for m, w in v.items()} for k, v in a.items()}
    for key, monos in b.items():
        target = out.setdefault(key, {})
        for m, weights in monos.items():
            row = target.setdefault(m, {})
            for i, c in weights.items():
                row[i] = row.get(i, Fraction(0)) + sign * c
    return _prune(out)


def _prune(parts: Mapping[Key, Mapping[Monomial, Weights]]) -> dict[Key, dict[Monomial, Weights]]:
    out: dict[Key, dict[Monomial, Weights]] = {}
    for key, monos in parts.items():
        kept = {}
        for m, weights in monos.items():
            w = {i: c for i, c in weights.items() if c != 0}
            if w:
                kept[m] = w
        if kept:
            out[key] = kept
    return out


@dataclass(frozen=True)
class LinearPolynomial:
    """A polynomial whose coefficients are affine in decision variables (module docstring).

    ``parts[(param, block)][alpha][k]`` is the exact weight of ``x_block[k]`` (times the
    parameter ``param`` when it is not None) in the coefficient of ``z^alpha``. The block
    :data:`ONE` (size 1) holds the constant part. Treat the mappings as read-only.
    """

    variables: tuple[sp.Symbol, ...]
    parts: Mapping[Key, Mapping[Monomial, Weights]] = field(default_factory=dict)

    @classmethod
    def constant(cls, p: RationalPolynomial) -> LinearPolynomial:
        """A fixed polynomial (no decision variables)."""
        return cls(p.variables, _prune({(None, ONE): {m: {0: c} for m, c in p.terms}}))

    @classmethod
    def from_block(
        cls, variables: Sequence[sp.Symbol], block: str, monomials: Sequence[Monomial]
    ) -> LinearPolynomial:
        """sum_k x_block[k] z^(monomials[k]): a decision polynomial with free coefficients."""
        parts: dict[Monomial, Weights] = {}
        for k, m in enumerate(monomials):
            parts.setdefault(tuple(m), {})[k] = Fraction(1)
        return cls(tuple(variables), {(None, block): parts})

    @classmethod
    def scalar(cls, variables: Sequence[sp.Symbol], block: str, p: RationalPolynomial):
        """x_block[0] * p(z) for a scalar decision variable (e.g. gamma ||w||^2)."""
        if p.variables != tuple(variables):
            raise ValueError("variables differ")
        return cls(tuple(variables), _prune({(None, block): {m: {0: c} for m, c in p.terms}}))

    @classmethod
    def gram(
        cls, variables: Sequence[sp.Symbol], block: str, basis: Sequence[Monomial]
    ) -> LinearPolynomial:
        """m(z)' Q m(z) for a symmetric N x N block Q stored column-major (``vec(Q)``):
        the coefficient of z^alpha is sum over (i, j) with m_i + m_j = alpha of Q_ij."""
        n = len(basis)
        parts: dict[Monomial, Weights] = {}
        for i in range(n):
            for j in range(n):
                m = add_monomials(basis[i], basis[j])
                row = parts.setdefault(m, {})
                k = i + j * n
                row[k] = row.get(k, Fraction(0)) + 1
        return cls(tuple(variables), {(None, block): parts})

    # -- inspection -------------------------------------------------------------------
    @property
    def support(self) -> frozenset[Monomial]:
        """Structural support: monomials whose coefficient is not identically zero."""
        return frozenset(m for monos in self.parts.values() for m in monos)

    @property
    def degree(self) -> int:
        return max((monomial_degree(m) for m in self.support), default=-1)

    @property
    def blocks(self) -> frozenset[str]:
        return frozenset(b for _, b in self.parts)

    @property
    def parameters(self) -> frozenset[str]:
        return frozenset(p for p, _ in self.parts if p is not None)

    # -- arithmetic -------------------------------------------------------------------
    def _same(self, other: LinearPolynomial) -> None:
        if self.variables != other.variables:
            raise ValueError(f"variables differ: {self.variables} vs {other.variables}")

    def __add__(self, other: LinearPolynomial | RationalPolynomial) -> LinearPolynomial:
        other = _as_linear(other)
        self._same(other)
        return LinearPolynomial(self.variables, _merge(self.parts, other.parts))

    def __sub__(self, other: LinearPolynomial | RationalPolynomial) -> LinearPolynomial:
        other = _as_linear(other)
        self._same(other)
        return LinearPolynomial(self.variables, _merge(self.parts, other.parts, -1))

    def __neg__(self) -> LinearPolynomial:
        return self.scale(-1)

    def scale(self, c: object) -> LinearPolynomial:
        c = _fraction(c)
        parts = {
            k: {m: {i: c * v for i, v in w.items()} for m, w in monos.items()}
            for k, monos in self.parts.items()
        }
        return LinearPolynomial(self.variables, _prune(parts))

    def times(self, p: RationalPolynomial) -> LinearPolynomial:
        """The product with a fixed polynomial (still affine in the decision variables)."""
        if p.variables != self.variables:
            raise ValueError(f"variables differ: {self.variables} vs {p.variables}")
        parts: dict[Key, dict[Monomial, Weights]] = {}
        for key, monos in self.parts.items():
            out: dict[Monomial, Weights] = {}
            for m1, weights in monos.items():
                for m2, c in p.terms:
                    row = out.setdefault(add_monomials(m1, m2), {})
                    for i, v in weights.items():
                        row[i] = row.get(i, Fraction(0)) + v * c
            parts[key] = out
        return LinearPolynomial(self.variables, _prune(parts))

    def times_parameter(self, name: str) -> LinearPolynomial:
        """``name * self`` for a scalar parameter (one parameter factor at most, so that the
        program stays DPP: parameter times affine)."""
        if self.parameters:
            raise ValueError(f"already multiplied by a parameter {sorted(self.parameters)}")
        return LinearPolynomial(
            self.variables, {(name, block): monos for (_, block), monos in self.parts.items()}
        )

    def diff(self, k: int) -> LinearPolynomial:
        parts: dict[Key, dict[Monomial, Weights]] = {}
        for key, monos in self.parts.items():
            out: dict[Monomial, Weights] = {}
            for m, weights in monos.items():
                if m[k]:
                    d = list(m)
                    d[k] -= 1
                    out[tuple(d)] = {i: v * m[k] for i, v in weights.items()}
            parts[key] = out
        return LinearPolynomial(self.variables, _prune(parts))

    def lift(self, variables: Sequence[sp.Symbol]) -> LinearPolynomial:
        variables = tuple(variables)
        pos = _positions(self.variables, variables)
        n = len(variables)
        parts = {
            key: {lift_monomial(m, pos, n): w for m, w in monos.items()}
            for key, monos in self.parts.items()
        }
        return LinearPolynomial(variables, parts)

    def evaluate(
        self,
        values: Mapping[str, Sequence[Fraction]],
        parameters: Mapping[str, Fraction] | None = None,
    ) -> RationalPolynomial:
        """The exact polynomial at rational values of the blocks (and parameters)."""
        parameters = dict(parameters or {})
        values = {ONE: [Fraction(1)], **values}
        out: dict[Monomial, Fraction] = {}
        for (param, block), monos in self.parts.items():
            factor = Fraction(1) if param is None else _fraction(parameters[param])
            x = values[block]
            for m, weights in monos.items():
                s = sum((v * _fraction(x[i]) for i, v in weights.items()), Fraction(0))
                out[m] = out.get(m, Fraction(0)) + factor * s
        return RationalPolynomial(self.variables, _clean(out))


def _as_linear(p: LinearPolynomial | RationalPolynomial) -> LinearPolynomial:
    return LinearPolynomial.constant(p) if isinstance(p, RationalPolynomial) else p


def sum_linear(
    items: Iterable[LinearPolynomial], variables: Sequence[sp.Symbol]
) -> LinearPolynomial:
    """The sum of decision polynomials (zero when empty)."""
    total = LinearPolynomial(tuple(variables))
    for item in items:
        total = total + item
    return total
