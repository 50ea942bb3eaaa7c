"""Exact rational matrices with a rational enclosure of their irrational entries.

A problem may declare irrational constants (a gain ``sqrt(10)``, an angle ``pi/4``), so the
exact error dynamics A, E, C can hold entries that are not rationals. The a posteriori
checks stay exact: each such entry ``a`` is enclosed by rationals ``lo <= a <= hi`` (an
interval evaluation with outward rounding, supplied by the caller as ``enclose``), and the
matrix is carried as its rational midpoint ``mid`` with an entrywise rational ``radius``:
every matrix within ``radius`` of ``mid`` entrywise is covered, the true one included.

Products and sums propagate the radius exactly (``|X Y - Xm Ym| <= |Xm| Yr + Xr |Ym| +
Xr Yr``), and a definiteness check of a symmetric ``M`` in the enclosure uses

    lambda_max(M) <= lambda_max(M_mid) + || M - M_mid ||_2 <= lambda_max(M_mid) + spread,

with ``spread = max_i sum_j radius_ij`` (a symmetric entrywise bound ``|M - M_mid| <=
radius`` gives ``||M - M_mid||_2 <= ||radius||_2 <= ||radius||_inf``). So ``M_mid +
spread I <= -m I``, proved by exact elimination, proves ``M <= -m I``. A matrix whose
entries are all rational has radius 0 and spread 0: its check is the plain exact one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

from romsynth.core import exact

__all__ = ["Enclose", "EnclosedMatrix", "enclosed", "point", "block"]

Enclose = Callable[[object], tuple[Fraction, Fraction]]
"""lo <= value <= hi in rationals for a real constant (rounded outward)."""


@dataclass(frozen=True)
class EnclosedMatrix:
    """Every matrix M with ``|M - mid| <= radius`` entrywise (exact rationals)."""

    mid: exact.RationalMatrix
    radius: exact.RationalMatrix

    @property
    def is_exact(self) -> bool:
        """True when every entry is known exactly (radius 0)."""
        return not any(r for row in self.radius for r in row)

    @property
    def T(self) -> EnclosedMatrix:  # noqa: N802 - the matrix transpose
        return EnclosedMatrix(exact.transpose(self.mid), exact.transpose(self.radius))

    def __matmul__(self, other: EnclosedMatrix) -> EnclosedMatrix:
        mid = exact.matmul(self.mid, other.mid)
        if self.is_exact and other.is_exact:
            return EnclosedMatrix(mid, _zeros(mid))
        radius = exact.add(
            exact.add(
                exact.matmul(_abs(self.mid), other.radius),
                exact.matmul(self.radius, _abs(other.mid)),
            ),
            exact.matmul(self.radius, other.radius),
        )
        return EnclosedMatrix(mid, radius)

    def __add__(self, other: EnclosedMatrix) -> EnclosedMatrix:
        return EnclosedMatrix(exact.add(self.mid, other.mid), exact.add(self.radius, other.radius))

    def scale(self, c: Fraction) -> EnclosedMatrix:
        """c M for an exact rational c."""
        return EnclosedMatrix(exact.scale(c, self.mid), exact.scale(abs(c), self.radius))

    def symmetric(self) -> EnclosedMatrix:
        """(M + M') / 2: the same quadratic form, a symmetric midpoint and radius."""
        return EnclosedMatrix(exact.symmetrize(self.mid), exact.symmetrize(self.radius))

    def spread(self) -> Fraction:
        """An upper bound of ||M - mid||_2 over the enclosure (max row sum of the radius)."""
        rows = exact.symmetrize(self.radius)
        return max((sum(row, Fraction(0)) for row in rows), default=Fraction(0))


def _zeros(m: exact.RationalMatrix) -> exact.RationalMatrix:
    return [[Fraction(0)] * len(row) for row in m]


def _abs(m: exact.RationalMatrix) -> exact.RationalMatrix:
    return [[abs(v) for v in row] for row in m]


def point(m: exact.RationalMatrix) -> EnclosedMatrix:
    """An exact rational matrix (radius 0)."""
    return EnclosedMatrix(m, _zeros(m))


def enclosed(matrix: object, enclose: Enclose | None = None) -> EnclosedMatrix:
    """A sympy, numpy or nested-list matrix: rationals exactly, other constants enclosed.

    Parameters
    ----------
    matrix
        The matrix (entries: ints, floats, Fractions or constant sympy numbers).
    enclose
        Rational bounds of an irrational constant; without it an irrational entry raises
        ``ValueError`` (as :func:`romsynth.core.exact.to_fraction` does).
    """
    rows = (
        matrix.tolist()
        if isinstance(matrix, sp.MatrixBase)
        else np.asarray(matrix, dtype=object).tolist()
    )
    mid, radius = [], []
    for row in rows:
        pairs = [_entry(v, enclose) for v in row]
        mid.append([m for m, _ in pairs])
        radius.append([r for _, r in pairs])
    return EnclosedMatrix(mid, radius)


def _entry(value: object, enclose: Enclose | None) -> tuple[Fraction, Fraction]:
    try:
        return exact.to_fraction(value), Fraction(0)
    except ValueError:
        if enclose is None or not isinstance(value, sp.Basic) or value.free_symbols:
            raise
    lo, hi = enclose(value)
    if not lo <= hi:
        raise ValueError(f"the enclosure of {value} is empty: [{lo}, {hi}]")
    return (lo + hi) / 2, (hi - lo) / 2


def block(rows: Sequence[Sequence[EnclosedMatrix]]) -> EnclosedMatrix:
    """The block matrix of enclosed blocks."""
    return EnclosedMatrix(
        exact.block([[b.mid for b in row] for row in rows]),
        exact.block([[b.radius for b in row] for row in rows]),
    )
