"""Exact rational arithmetic for ``romsynth verify`` (python-flint ``fmpq``/``fmpq_mat``).

The small exact toolkit every claim group of verify decides with: the conversions between
the certificate's ``p/q`` texts, :class:`fractions.Fraction`, sympy rationals and flint
matrices; block and diagonal matrices; and the two exact definiteness tests:

- :func:`positive_definite`: Sylvester's criterion, every leading principal minor > 0
  (the LMIs of eq. (lyap1) and eq. (lyap2), P > 0 of Definition 1, the enclosures of
  ``enclose``);
- :func:`psd_exact`: positive semidefiniteness by symmetric elimination (LDL' with a zero
  pivot allowed only on a zero row), for the SOS route's Gram matrices.

It mirrors ``romsynth.core.exact`` (``to_fraction``, ``block``, ``is_positive_definite``),
which verify must not import: a bug there would otherwise be confirmed by the code that
checks it.
"""

from __future__ import annotations

import math
from fractions import Fraction

import sympy as sp
from flint import fmpq, fmpq_mat

from romsynth.core.errors import ProblemError

__all__ = [
    "block",
    "diagonal",
    "flint",
    "fq",
    "fraction_or_none",
    "identity",
    "parse_fraction",
    "positive_definite",
    "psd_exact",
    "rational",
    "rational_any",
    "rational_below",
]


def fraction_or_none(text: object) -> Fraction | None:
    """The exact rational a certificate text (``p`` or ``p/q``) denotes, None if none."""
    try:
        return Fraction(str(text))
    except (ValueError, ZeroDivisionError):
        return None


def parse_fraction(text: object, what: str) -> Fraction:
    """The exact rational of ``text``; ProblemError (exit 2) naming ``what`` otherwise."""
    value = fraction_or_none(text)
    if value is None:
        raise ProblemError(f"{what}: expected an exact rational 'p/q', got {text!r}")
    return value


def fq(value: Fraction | sp.Rational) -> fmpq:
    """A flint rational from a Fraction or a sympy rational (exact)."""
    value = Fraction(str(value)) if not isinstance(value, Fraction) else value
    return fmpq(value.numerator, value.denominator)


def rational(f: Fraction) -> sp.Rational:
    return sp.Rational(f.numerator, f.denominator)


def rational_any(v) -> sp.Rational:
    """A sympy rational from a sympy rational or anything Fraction accepts."""
    return v if isinstance(v, sp.Rational) else rational(Fraction(v))


def rational_below(value: sp.Expr) -> Fraction:
    """A rational <= value, exact for rationals (wbar <= it implies wbar <= value)."""
    if value.is_Rational:
        return Fraction(int(value.p), int(value.q))
    return Fraction(math.nextafter(float(value), -math.inf))


def flint(m: sp.Matrix) -> fmpq_mat:
    """The exact flint matrix of a rational sympy matrix."""
    return (
        fmpq_mat([[fq(sp.Rational(v)) for v in row] for row in m.tolist()])
        if m.rows
        else fmpq_mat(0, 0)
    )


def identity(n: int) -> fmpq_mat:
    return fmpq_mat([[fmpq(int(i == j)) for j in range(n)] for i in range(n)])


def diagonal(values: list[Fraction]) -> fmpq_mat:
    n = len(values)
    return fmpq_mat([[fq(values[i]) if i == j else fmpq(0) for j in range(n)] for i in range(n)])


def block(a: fmpq_mat, b: fmpq_mat, c: fmpq_mat, d: fmpq_mat) -> fmpq_mat:
    """[[a, b], [c, d]]."""
    rows = []
    for i in range(a.nrows()):
        rows.append([a[i, j] for j in range(a.ncols())] + [b[i, j] for j in range(b.ncols())])
    for i in range(c.nrows()):
        rows.append([c[i, j] for j in range(c.ncols())] + [d[i, j] for j in range(d.ncols())])
    return fmpq_mat(rows)


def positive_definite(m: fmpq_mat) -> tuple[bool, int | None]:
    """Sylvester's criterion: every leading principal minor > 0 (exact).

    Returns
    -------
    tuple
        ``(True, None)``, or ``(False, k)`` with ``k`` the order of the first leading
        minor that is not positive.
    """
    n = m.nrows()
    if n <= 2:  # the hot path of the spectral-norm enclosures: no sub-matrices built
        if n >= 1 and not m[0, 0] > 0:
            return False, 1
        if n == 2 and not m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0] > 0:
            return False, 2
        return True, None
    for k in range(1, n + 1):
        minor = fmpq_mat(k, k, [m[i, j] for i in range(k) for j in range(k)]).det()
        if not minor > 0:
            return False, k
    return True, None


def psd_exact(G: fmpq_mat) -> bool:
    """Exact PSD test by symmetric elimination: a zero pivot needs a zero row (LDL')."""
    n = G.nrows()
    M = [[G[i, j] for j in range(n)] for i in range(n)]
    active = list(range(n))
    while active:
        k = max(active, key=lambda i: M[i][i])  # the largest diagonal entry as pivot
        pivot = M[k][k]
        if pivot < 0:
            return False
        if pivot == 0:
            return all(M[i][j] == 0 for i in active for j in active)
        active.remove(k)
        for i in active:
            factor = M[i][k] / pivot
            for j in active:
                M[i][j] -= factor * M[k][j]
    return True
