"""Exact rational linear algebra for a posteriori checks (no solver, no floating point).

A solver's answer is a float matrix; it certifies nothing by itself. These functions
turn floats into exact rationals (every binary float is a rational) and decide
definiteness exactly: Gaussian elimination without pivoting on a symmetric matrix has
all pivots positive if and only if the matrix is positive definite (Sylvester's
criterion: pivot_k = det_k / det_(k-1)).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

__all__ = [
    "RationalMatrix",
    "to_fraction",
    "to_rational_matrix",
    "symmetrize",
    "matmul",
    "add",
    "scale",
    "transpose",
    "identity",
    "is_positive_definite",
    "DefinitenessProof",
    "prove_negative_semidefinite_with_margin",
    "prove_positive_semidefinite_with_margin",
    "fraction_text",
    "number_text",
]

RationalMatrix = list[list[Fraction]]


def to_fraction(value: object) -> Fraction:
    """An exact rational from a float, int, Fraction or exact sympy number."""
    if isinstance(value, Fraction):
        return value
    if isinstance(value, int | np.integer):
        return Fraction(int(value))
    if isinstance(value, float | np.floating):
        if not np.isfinite(value):
            raise ValueError(f"non-finite value {value}")
        return Fraction(float(value))
    if isinstance(value, sp.Basic):
        if value.is_Rational:
            return Fraction(int(value.p), int(value.q))
        raise ValueError(f"{value} is not an exact rational")
    raise TypeError(f"cannot make a rational from {type(value).__name__}")


def to_rational_matrix(matrix: object) -> RationalMatrix:
    """Exact copy of a numpy array, sympy matrix or nested list."""
    if isinstance(matrix, sp.MatrixBase):
        rows = matrix.tolist()
    else:
        rows = np.asarray(matrix, dtype=object).tolist()
    return [[to_fraction(v) for v in row] for row in rows]


def symmetrize(m: RationalMatrix) -> RationalMatrix:
    n = len(m)
    return [[(m[i][j] + m[j][i]) / 2 for j in range(n)] for i in range(n)]


def matmul(a: RationalMatrix, b: RationalMatrix) -> RationalMatrix:
    cols = list(zip(*b, strict=True)) if b else []
    return [
        [sum((x * y for x, y in zip(row, col, strict=True)), Fraction(0)) for col in cols]
        for row in a
    ]


def add(a: RationalMatrix, b: RationalMatrix) -> RationalMatrix:
    return [[x + y for x, y in zip(ra, rb, strict=True)] for ra, rb in zip(a, b, strict=True)]


def scale(c: Fraction, a: RationalMatrix) -> RationalMatrix:
    return [[c * x for x in row] for row in a]


def transpose(a: RationalMatrix) -> RationalMatrix:
    return [list(col) for col in zip(*a, strict=True)]


def identity(n: int) -> RationalMatrix:
    return [[Fraction(int(i == j)) for j in range(n)] for i in range(n)]


def block(rows: Sequence[Sequence[RationalMatrix]]) -> RationalMatrix:
    out: RationalMatrix = []
    for row in rows:
        for k in range(len(row[0])):
            out.append([x for part in row for x in part[k]])
    return out


def is_positive_definite(m: RationalMatrix) -> tuple[bool, int | None]:
    """Exact test; returns (True, None) or (False, index of the first non-positive pivot)."""
    a = [row[:] for row in m]
    n = len(a)
    for k in range(n):
        pivot = a[k][k]
        if pivot <= 0:
            return False, k
        for i in range(k + 1, n):
            factor = a[i][k] / pivot
            if factor:
                row_k = a[k]
                row_i = a[i]
                for j in range(k, n):
                    row_i[j] -= factor * row_k[j]
    return True, None


@dataclass(frozen=True)
class DefinitenessProof:
    """Outcome of an exact definiteness check with a margin.

    ``holds`` means that ``S = M - margin I`` (PSD form) or ``S = -M - margin I`` (NSD
    form) was shown positive definite by exact rational elimination, so ``M >= margin I``
    (resp. ``M <= -margin I``) holds, strictly. ``estimate`` is the floating-point
    extreme eigenvalue, for information only.
    """

    holds: bool
    margin: Fraction
    estimate: float
    detail: str
    spread: Fraction = Fraction(0)  # the enclosure of irrational entries accounted for


def _prove_pd_shift(m: RationalMatrix, estimate: float, sign: int) -> DefinitenessProof:
    n = len(m)
    signed = scale(Fraction(sign), m)
    # the margin recorded is the proved one, as close to the floating-point estimate as the
    # exact check allows (verify compares it with its own estimate: a margin shown is the margin)
    factors = (1 - 1e-7, 1 - 1e-5, 1 - 1e-3, 1 / 2, 1 / 8, 1 / 64)
    candidates = [estimate * f for f in factors] if estimate > 0 else []
    for value in candidates:
        margin = Fraction(value).limit_denominator(10**15)
        if margin <= 0:
            continue
        shifted = add(signed, scale(-margin, identity(n)))
        ok, _ = is_positive_definite(shifted)
        if ok:
            return DefinitenessProof(True, margin, estimate, "exact rational elimination")
    ok, index = is_positive_definite(signed)
    if ok:
        return DefinitenessProof(True, Fraction(0), estimate, "exact: strictly definite")
    return DefinitenessProof(
        False,
        Fraction(0),
        estimate,
        f"exact elimination found a non-positive pivot at index {index} "
        f"(floating-point eigenvalue estimate {estimate:.3e})",
    )


def prove_negative_semidefinite_with_margin(
    m: RationalMatrix, spread: Fraction = Fraction(0)
) -> DefinitenessProof:
    """Prove ``M <= -margin I`` exactly for the best margin found (symmetric M).

    ``spread`` > 0 proves it for every symmetric matrix within spectral distance
    ``spread`` of ``m`` (the rational enclosure of irrational entries,
    :class:`romsynth.core.enclosed.EnclosedMatrix`): ``m + spread I <= -margin I`` is checked.
    """
    shifted = add(m, scale(spread, identity(len(m)))) if spread else m
    values = np.linalg.eigvalsh(np.array([[float(v) for v in row] for row in shifted]))
    return _accounted(_prove_pd_shift(shifted, float(-values.max()), -1), spread)


def prove_positive_semidefinite_with_margin(
    m: RationalMatrix, spread: Fraction = Fraction(0)
) -> DefinitenessProof:
    """Prove ``M >= margin I`` exactly for the best margin found (symmetric M).

    ``spread`` as in :func:`prove_negative_semidefinite_with_margin`: ``m - spread I`` is
    checked.
    """
    shifted = add(m, scale(-spread, identity(len(m)))) if spread else m
    values = np.linalg.eigvalsh(np.array([[float(v) for v in row] for row in shifted]))
    return _accounted(_prove_pd_shift(shifted, float(values.min()), 1), spread)


def _accounted(proof: DefinitenessProof, spread: Fraction) -> DefinitenessProof:
    if not spread:
        return proof
    detail = (
        f"{proof.detail}, with the rational enclosure of the irrational entries accounted "
        f"for (every matrix within {float(spread):.1e} of the checked one)"
    )
    return DefinitenessProof(proof.holds, proof.margin, proof.estimate, detail, spread)


def number_text(value: object) -> str:
    """An exact number as text: ``p/q`` for a rational, sympy's own text for an irrational
    constant (``-sqrt(10)``, ``pi/4``), which the safe expression parser reads back."""
    if isinstance(value, sp.Basic) and not value.is_Rational:
        if value.free_symbols or not value.is_number:
            raise ValueError(f"{value} is not a constant")
        return sp.sstr(value)
    return fraction_text(to_fraction(value))


def fraction_text(value: Fraction) -> str:
    """An exact rational as text, ``p/q``."""
    return (
        f"{value.numerator}/{value.denominator}" if value.denominator != 1 else str(value.numerator)
    )


Interval = tuple[Fraction, Fraction]


def _times(a: Interval, b: Interval) -> Interval:
    products = [a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]]
    return min(products), max(products)


def _square(a: Interval) -> Interval:
    lo, hi = a
    top = max(lo * lo, hi * hi)
    return (Fraction(0), top) if lo <= 0 <= hi else (min(lo * lo, hi * hi), top)


def quadratic_form_upper(P: Sequence[Sequence[object]], z: Sequence[Interval]) -> Fraction:
    """An upper bound of z' P z over the box z_i in [lo_i, hi_i], in exact rationals.

    Interval arithmetic term by term (z_i^2 as a square, so never below 0): exact, hence a
    rigorous bound; on a box of width w it exceeds the supremum by O(w).
    """
    Q = to_rational_matrix(P)
    n = len(z)
    if len(Q) != n or any(len(row) != n for row in Q):
        raise ValueError(f"P is not {n} x {n}")
    total = Fraction(0)
    for i in range(n):
        total += Q[i][i] * (_square(z[i])[1] if Q[i][i] >= 0 else _square(z[i])[0])
        for j in range(i + 1, n):
            c = Q[i][j] + Q[j][i]
            lo, hi = _times(z[i], z[j])
            total += c * hi if c >= 0 else c * lo
    return total
