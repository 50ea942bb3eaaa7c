"""Bounds over an ellipsoid ``Omega = {z : z' P z <= beta}`` rather than its bounding box.

With ``P = L L'`` (Cholesky) the change of variables ``z = sqrt(beta) L^-T u`` maps the unit
ball ``||u|| <= 1`` onto ``Omega`` exactly: ``z' P z = beta u' L^-1 L L' L^-T u = beta ||u||^2``.
The branch and bound then runs over ``u`` in ``[-1, 1]^k``, discards the sub-boxes that miss
the unit ball and shrinks the ones that straddle it (:class:`romsynth.bounds._search.BallRegion`).
On an elongated ellipsoid that is far tighter than bounding over the box around ``Omega``,
which holds points (the box corners) that are not in ``Omega`` at all.

Soundness: the substitution is exact
------------------------------------
The factor is computed in floats, so ``sqrt(beta) L^-T`` is only approximate. The map that is
actually used is an *exact rational* matrix ``M`` (the float factor, scaled up by a factor
``1 + s`` with a small ``s``), and the substitution ``z = M u`` is exact sympy arithmetic. What
soundness needs is that the image of the unit ball contains ``Omega``:

    every z in Omega is M u for some ||u|| <= 1
    <=>  z' M^-T M^-1 z <= 1 whenever z' P z <= beta
    <=>  P / beta - M^-T M^-1 is positive semidefinite
    <=>  M' P M - beta I is positive semidefinite (congruence by the invertible M).

``M' P M - beta I`` is computed in exact rational arithmetic and proved positive definite by
an exact LDL' factorisation (every pivot a positive rational). Then a supremum over
``M({||u|| <= 1})`` is at least the supremum over ``Omega``: the bound stays a bound. The
image is larger than ``Omega`` by the factor ``1 + s`` only (``s`` is tried from ``1e-12``
upward until the proof succeeds), so nothing measurable is lost.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy

from romsynth.core import symbols

__all__ = ["Ellipsoid", "EllipsoidMap", "ellipsoid_map"]

_SCALES = (1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2)


def _exact(value: object, what: str) -> Fraction:
    """An exact rational from an int, Fraction, float or sympy number (a float: its value)."""
    if isinstance(value, bool):
        raise TypeError(f"{what} must be a number, not bool")
    if isinstance(value, int | Fraction):
        return Fraction(value)
    if isinstance(value, float | np.floating):
        if not math.isfinite(float(value)):
            raise ValueError(f"{what} must be finite, got {value}")
        return Fraction(float(value))
    if isinstance(value, np.integer):
        return Fraction(int(value))
    if isinstance(value, sympy.Basic):
        if isinstance(value, sympy.Float):
            value = sympy.Rational(value)
        if isinstance(value, sympy.Rational):
            return Fraction(int(value.p), int(value.q))
        raise TypeError(f"{what} must be a rational number, got {value}")
    raise TypeError(f"{what} must be a number, got {type(value).__name__}")


def _rows(matrix: object) -> list[list[Fraction]]:
    if isinstance(matrix, sympy.MatrixBase | np.ndarray):
        rows = matrix.tolist()
    elif isinstance(matrix, Sequence) and not isinstance(matrix, str):
        rows = [list(r) for r in matrix]
    else:
        raise TypeError("P must be a square matrix (sympy Matrix, numpy array or rows)")
    return [[_exact(v, "P entries") for v in row] for row in rows]


def _ldl_positive(matrix: list[list[Fraction]]) -> bool:
    """Exact test of positive definiteness: every pivot of the LDL' factorisation is > 0."""
    a = [row[:] for row in matrix]
    n = len(a)
    for j in range(n):
        pivot = a[j][j]
        if pivot <= 0:
            return False
        for i in range(j + 1, n):
            factor = a[i][j] / pivot
            if factor:
                for k in range(j + 1, n):
                    a[i][k] -= factor * a[j][k]
    return True


@dataclass(frozen=True)
class Ellipsoid:
    """``{z : z' P z <= beta}`` over ``symbols`` (P symmetric positive definite, beta > 0).

    Entries are kept exact: ints, Fractions and sympy rationals as they are, floats as the
    exact rationals of their binary values.

    Attributes
    ----------
    symbols : tuple[sympy.Symbol, ...]
        The coordinates ``z``, distinct.
    P : tuple[tuple[Fraction, ...], ...]
        The shape matrix, exact, symmetric, positive definite (proved exactly).
    beta : Fraction
        The level, positive.
    """

    symbols: tuple[sympy.Symbol, ...]
    P: tuple[tuple[Fraction, ...], ...]
    beta: Fraction

    def __post_init__(self) -> None:
        symbols = tuple(self.symbols)
        rows = _rows(self.P)
        beta = _exact(self.beta, "beta")
        object.__setattr__(self, "symbols", symbols)
        object.__setattr__(self, "P", tuple(tuple(r) for r in rows))
        object.__setattr__(self, "beta", beta)
        if not symbols or not all(isinstance(s, sympy.Symbol) for s in symbols):
            raise TypeError("ellipsoid symbols must be a non-empty sequence of sympy.Symbol")
        if len(set(symbols)) != len(symbols):
            raise ValueError("ellipsoid symbols must be distinct")
        k = len(symbols)
        if len(rows) != k or any(len(r) != k for r in rows):
            raise ValueError(f"P must be {k} x {k} (one row and column per symbol)")
        if any(rows[i][j] != rows[j][i] for i in range(k) for j in range(i)):
            raise ValueError("P must be exactly symmetric")
        if not beta > 0:
            raise ValueError(f"beta must be positive, got {beta}")
        if not _ldl_positive(rows):
            raise ValueError("P must be positive definite (an exact LDL' pivot is <= 0)")

    @classmethod
    def from_spec(cls, spec: object) -> Ellipsoid:
        """An :class:`Ellipsoid`, or one built from a tuple ``(symbols, P, beta)``."""
        if isinstance(spec, Ellipsoid):
            return spec
        if isinstance(spec, tuple | list) and len(spec) == 3:
            symbols, P, beta = spec
            return cls(tuple(symbols), P, beta)
        raise TypeError("ellipsoid must be an Ellipsoid or a tuple (symbols, P, beta)")

    def contains(self, point: Sequence[float]) -> bool:
        """Exact test ``z' P z <= beta`` at a float point (the point's binary values)."""
        z = [Fraction(float(v)) for v in point]
        k = len(z)
        value = sum(z[i] * self.P[i][j] * z[j] for i in range(k) for j in range(k))
        return value <= self.beta

    def half_widths(self) -> tuple[float, ...]:
        """``sqrt(beta (P^-1)_ii)``: the half-widths of the box around the ellipsoid (floats)."""
        P = np.array([[float(v) for v in row] for row in self.P])
        return tuple(float(v) for v in np.sqrt(float(self.beta) * np.diag(np.linalg.inv(P))))


@dataclass(frozen=True)
class EllipsoidMap:
    """The exact substitution ``z = M u`` whose unit-ball image contains the ellipsoid.

    Attributes
    ----------
    ellipsoid : Ellipsoid
    u : tuple[sympy.Symbol, ...]
        New coordinates, one per ellipsoid symbol (ranging over ``[-1, 1]``).
    M : sympy.ImmutableMatrix
        Exact rational, upper triangular, ``M' P M - beta I`` proved positive definite.
    scale : float
        The ``s`` in ``M = (1 + s) sqrt(beta) L^-T`` (rounded): the image of the unit ball
        is the ellipsoid enlarged by at most about ``1 + s``.
    """

    ellipsoid: Ellipsoid
    u: tuple[sympy.Symbol, ...]
    M: sympy.ImmutableMatrix
    scale: float

    @property
    def substitution(self) -> dict[sympy.Symbol, sympy.Expr]:
        """``{z_i: (M u)_i}``."""
        u = sympy.Matrix(self.u)
        image = self.M * u
        return dict(zip(self.ellipsoid.symbols, image, strict=True))

    def substitute(self, expr: sympy.Basic) -> sympy.Basic:
        """``expr`` with every ``z_i`` replaced by ``(M u)_i`` (exact)."""
        return expr.xreplace(self.substitution)

    def to_original(self, u: np.ndarray) -> np.ndarray:
        """``z = M u`` in floats, for points of shape ``(N, k)`` or ``(k,)``."""
        return np.asarray(u, dtype=float) @ self.matrix().T

    def matrix(self) -> np.ndarray:
        """``M`` as a float array."""
        return np.array(self.M.tolist(), dtype=float)


def ellipsoid_map(ellipsoid: Ellipsoid | tuple, prefix: str = "_u") -> EllipsoidMap:
    """The exact change of variables of an ellipsoid onto the unit ball (module docstring).

    Parameters
    ----------
    ellipsoid : Ellipsoid or (symbols, P, beta)
    prefix : str
        Names of the new symbols are ``prefix + name`` of each ellipsoid symbol.

    Raises
    ------
    ValueError
        When no scale up to ``1e-2`` gives a proof (a badly conditioned ``P``).
    """
    ell = Ellipsoid.from_spec(ellipsoid)
    k = len(ell.symbols)
    P = [[ell.P[i][j] for j in range(k)] for i in range(k)]
    Pf = np.array([[float(v) for v in row] for row in P])
    L = np.linalg.cholesky(Pf)
    base = math.sqrt(float(ell.beta)) * np.linalg.inv(L.T)  # upper triangular
    for s in _SCALES:
        Mq = [
            [Fraction(float(base[i, j] * (1 + s))) if j >= i else Fraction(0) for j in range(k)]
            for i in range(k)
        ]
        if _covers(Mq, P, ell.beta):
            M = sympy.ImmutableMatrix(
                k, k, [sympy.Rational(v.numerator, v.denominator) for row in Mq for v in row]
            )
            u = tuple(
                symbols.internal(f"{prefix.lstrip('_')}{z.name}", real=True) for z in ell.symbols
            )
            return EllipsoidMap(ell, u, M, s)
    raise ValueError(
        "could not prove that the unit-ball image covers the ellipsoid (P is too badly "
        "conditioned for a float Cholesky factor)"
    )


def _covers(M: list[list[Fraction]], P: list[list[Fraction]], beta: Fraction) -> bool:
    """Exact proof that ``M' P M - beta I`` is positive definite."""
    k = len(M)
    PM = [[sum(P[i][l] * M[l][j] for l in range(k)) for j in range(k)] for i in range(k)]
    S = [
        [sum(M[l][i] * PM[l][j] for l in range(k)) - (beta if i == j else 0) for j in range(k)]
        for i in range(k)
    ]
    return _ldl_positive(S)
