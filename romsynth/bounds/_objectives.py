"""Objectives for the branch and bound: scalar, absolute value, Euclidean and spectral norms.

Each objective pairs a rigorous per-box upper bound (ball arithmetic, rounded up to a float)
with a float point evaluation used for sampling.

Every objective accepts ``alternatives``: extra forms of its expressions, promised identical
by the caller (:class:`romsynth.bounds.enclosure.VectorEnclosure`). The box enclosures use
the intersection of the finite enclosures of all forms; the float evaluation (sampling) is
the smallest finite value of the objective among the forms at each point.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import sympy
from flint import arb

from romsynth.bounds import _arbmath as am
from romsynth.bounds import affine as aff
from romsynth.bounds.affine import Affine
from romsynth.bounds.compiler import float_function
from romsynth.bounds.enclosure import vector_enclosure

Scores = tuple[float, ...] | None
Enclosed = tuple[float, Scores, int | None]
Forms = tuple[tuple[sympy.Expr, ...], ...]
_SENSES = ("max", "min", "abs")


class _FloatForms:
    """Float evaluation of an objective through every form: the smallest finite value.

    A float evaluation of an ill-conditioned form (cancellation, a ratio of huge numbers)
    can exceed the true value by more than the gap between the rigorous bound, which uses
    the well-conditioned forms, and the true supremum. Taking, at each point, the smallest
    objective value among the forms finite there keeps the sampled value conservative;
    with no alternative it is the main form's value, as before. Points where no form is
    finite are NaN.
    """

    def __init__(
        self, exprs: tuple[sympy.Expr, ...], symbols: tuple[sympy.Symbol, ...], alternatives: Forms
    ) -> None:
        self._forms = [float_function(exprs, symbols)]
        self._forms += [float_function(form, symbols) for form in alternatives]

    def reduce(
        self, points: np.ndarray, objective: Callable[[np.ndarray], np.ndarray]
    ) -> np.ndarray:
        """Smallest finite ``objective(entries)`` over the forms at each point (NaN if none)."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        best = np.full(len(points), np.inf)
        for form in self._forms:
            with np.errstate(all="ignore"):
                values = np.asarray(objective(form(points)), dtype=float)
            best = np.where(np.isfinite(values) & (values < best), values, best)
        return np.where(np.isfinite(best), best, np.nan)


class ScalarObjective:
    """``f`` (sense "max"), ``-f`` (sense "min") or ``|f|`` (sense "abs")."""

    def __init__(
        self,
        expr: sympy.Expr,
        symbols: tuple[sympy.Symbol, ...],
        sense: str,
        affine: bool,
        alternatives: Sequence[sympy.Expr] = (),
    ) -> None:
        if sense not in _SENSES:
            raise ValueError(f"sense must be one of {_SENSES}, got {sense!r}")
        self.sense = sense
        forms = tuple((e,) for e in alternatives)
        self._enclosure = vector_enclosure((expr,), symbols, affine, forms)
        self._float = _FloatForms((expr,), symbols, forms)

    def enclose(
        self, lower: Sequence[float], upper: Sequence[float], forms: int | None = None
    ) -> Enclosed:
        """Rigorous upper bound over the box, split scores, useful forms (``forms``: which
        of the identical forms to evaluate, a bit set; None: all)."""
        enc = self._enclosure(lower, upper, forms)
        v = enc.values[0]
        if self.sense == "max":
            return am.float_up(v), enc.scores, enc.useful
        if self.sense == "min":
            return -am.float_down(v), enc.scores, enc.useful
        return max(am.float_up(v), -am.float_down(v)), enc.scores, enc.useful

    def values(self, points: np.ndarray) -> np.ndarray:
        """Float objective at points."""
        sign = {"max": 1.0, "min": -1.0}.get(self.sense)
        if sign is None:
            return self._float.reduce(points, lambda v: np.abs(v[:, 0]))
        return self._float.reduce(points, lambda v: sign * v[:, 0])


class NormObjective:
    """Euclidean norm ``||f(x)||_2`` of a vector of expressions.

    Per box the bound is the smaller of ``sqrt(sum_i mag(F_i)**2)`` (``mag`` the largest
    ``|F_i|`` over the box) and ``sqrt`` of the upper end of the affine enclosure of
    ``sum_i f_i**2`` (second order: tight near the maximiser).
    """

    def __init__(
        self,
        exprs: Sequence[sympy.Expr],
        symbols: tuple[sympy.Symbol, ...],
        affine: bool,
        alternatives: Sequence[Sequence[sympy.Expr]] = (),
    ) -> None:
        forms = tuple(tuple(form) for form in alternatives)
        self._enclosure = vector_enclosure(tuple(exprs), symbols, affine, forms)
        self._float = _FloatForms(tuple(exprs), symbols, forms)

    def enclose(
        self, lower: Sequence[float], upper: Sequence[float], forms: int | None = None
    ) -> Enclosed:
        """Rigorous upper bound of the norm over the box, split scores, useful forms."""
        key = ("norm", tuple(lower), tuple(upper), forms)
        return self._enclosure.memo(key, lambda: self._enclose(lower, upper, forms))

    def _enclose(
        self, lower: Sequence[float], upper: Sequence[float], forms: int | None
    ) -> Enclosed:
        enc = self._enclosure(lower, upper, forms)
        if not am.finite_all(list(enc.values)):
            return math.inf, enc.scores, enc.useful
        best = am.float_up(_euclidean(enc.values))
        if enc.forms:
            total = aff.add(*[aff.square(f) for f in enc.forms])
            if total.is_finite():
                best = min(best, am.float_up(am.nonnegative(total.rng).sqrt()))
        return best, enc.scores, enc.useful

    def values(self, points: np.ndarray) -> np.ndarray:
        """Float norm at points."""
        return self._float.reduce(points, lambda v: np.linalg.norm(v, axis=1))


class SpectralObjective:
    """Spectral norm ``||J(x)||_2`` of a matrix of expressions.

    Per box the bound is the smaller of two sound bounds:

    1. ``||J||_2 <= ||M||_2`` with ``M_ij`` the upper bound of ``|J_ij|`` over the box
       (monotonicity of the spectral norm on nonnegative matrices), where ``||M||_2**2`` is
       bounded by the Collatz-Wielandt inequality ``lambda_max(S) <= max_i (S v)_i / v_i``
       for ``S = M^T M`` and a positive ``v`` (numpy's Perron vector), computed in arb, and
       by the Frobenius norm. Exact for nonnegative or diagonal structures.
    2. (affine mode) the Gram matrix ``S(x) = J^T J`` (or ``J J^T``) in affine arithmetic,
       turned to ``T = Q^T S Q`` with ``Q`` numpy's eigenvectors of ``S`` at the centre;
       ``lambda_max(T) < mu`` is proved by a Cholesky factorisation of ``mu I - T`` in ball
       arithmetic (``mu`` found by bisection below a Gershgorin bound), and
       ``lambda_max(S) <= mu / sigma_min(Q^T Q)`` (congruence). Second order, also for
       matrices with mixed signs.
    """

    def __init__(
        self,
        matrix: sympy.MatrixBase,
        symbols: tuple[sympy.Symbol, ...],
        affine: bool,
        alternatives: Sequence[sympy.MatrixBase] = (),
    ) -> None:
        self.shape = matrix.shape
        entries = tuple(matrix)
        forms = tuple(tuple(m) for m in alternatives)
        self._enclosure = vector_enclosure(entries, symbols, affine, forms)
        self._float = _FloatForms(entries, symbols, forms)

    def _rows(self, flat: Sequence) -> list[list]:
        n, m = self.shape
        return [list(flat[i * m : (i + 1) * m]) for i in range(n)]

    def enclose(
        self, lower: Sequence[float], upper: Sequence[float], forms: int | None = None
    ) -> Enclosed:
        """Rigorous upper bound of the spectral norm over the box, scores, useful forms."""
        key = ("spectral", self.shape, tuple(lower), tuple(upper), forms)
        return self._enclosure.memo(key, lambda: self._enclose(lower, upper, forms))

    def _enclose(
        self, lower: Sequence[float], upper: Sequence[float], forms: int | None
    ) -> Enclosed:
        enc = self._enclosure(lower, upper, forms)
        if not am.finite_all(list(enc.values)):
            return math.inf, enc.scores, enc.useful
        best = am.float_up(_nonnegative_norm(_magnitudes(self._rows(enc.values))))
        if enc.forms:
            best = min(best, _affine_spectral_bound(self._rows(enc.forms)))
        return best, enc.scores, enc.useful

    def values(self, points: np.ndarray) -> np.ndarray:
        """Float spectral norm at points (NaN where an entry is undefined)."""
        n, m = self.shape
        return self._float.reduce(points, lambda v: _spectral_norms(v.reshape(-1, n, m)))


def _spectral_norms(mats: np.ndarray) -> np.ndarray:
    """Largest singular value of each matrix (NaN where an entry is not finite)."""
    out = np.full(len(mats), np.nan)
    ok = np.all(np.isfinite(mats), axis=(1, 2))
    if ok.any():
        out[ok] = np.linalg.svd(mats[ok], compute_uv=False)[:, 0]
    return out


def _euclidean(values: Sequence[arb]) -> arb:
    total = arb(0)
    for v in values:
        mag = v.abs_upper()
        total = total + mag * mag
    return total.sqrt()


def _magnitudes(entries: list[list[arb]]) -> list[list[arb]]:
    """Upper bounds of ``|J_ij|`` as exact balls."""
    return [[e.abs_upper() for e in row] for row in entries]


def _gram(mags: list[list[arb]]) -> list[list[arb]]:
    """``M^T M`` or ``M M^T``, whichever is smaller (same largest eigenvalue)."""
    if len(mags) < len(mags[0]):
        mags = [list(col) for col in zip(*mags, strict=True)]
    cols = list(zip(*mags, strict=True))
    return [[_dot(ci, cj) for cj in cols] for ci in cols]


def _dot(a: Sequence[arb], b: Sequence[arb]) -> arb:
    total = arb(0)
    for x, y in zip(a, b, strict=True):
        total = total + x * y
    return total


def _nonnegative_norm(mags: list[list[arb]]) -> arb:
    """Rigorous upper bound of ``||M||_2`` for a nonnegative matrix ``M`` (exact entries)."""
    if not mags or not mags[0]:
        return arb(0)
    gram = _gram(mags)
    frobenius = sum((m * m for row in mags for m in row), arb(0))
    collatz = _collatz_wielandt(gram)
    bound = frobenius if collatz is None else min(collatz, frobenius, key=am.float_up)
    return am.nonnegative(bound).sqrt()


def _collatz_wielandt(gram: list[list[arb]]) -> arb | None:
    """``max_i (S v)_i / v_i`` for the Perron vector ``v`` of the nonnegative matrix ``S``."""
    mid = np.array([[float(s.mid()) for s in row] for row in gram])
    if not np.all(np.isfinite(mid)) or not np.any(mid):
        return None
    _, vecs = np.linalg.eigh(mid)
    v = np.abs(vecs[:, -1])
    v = np.maximum(v, 1e-12 * v.max())
    weights = [arb(float(x)) for x in v]
    ratios = [_dot(row, weights) / w for row, w in zip(gram, weights, strict=True)]
    return max(ratios, key=am.float_up)


def _affine_gram(forms: list[list[Affine]]) -> list[list[Affine]]:
    """Affine forms of ``J^T J`` or ``J J^T`` (the smaller)."""
    if len(forms) < len(forms[0]):
        forms = [list(col) for col in zip(*forms, strict=True)]
    cols = list(zip(*forms, strict=True))
    size = len(cols)
    gram: list[list[Affine]] = [[None] * size for _ in range(size)]  # type: ignore[list-item]
    for i in range(size):
        for j in range(i, size):
            entry = aff.add(*[aff.mul(a, b) for a, b in zip(cols[i], cols[j], strict=True)])
            gram[i][j] = gram[j][i] = entry
    return gram


def _affine_spectral_bound(forms: list[list[Affine]]) -> float:
    """Bound 2 of :class:`SpectralObjective` (``inf`` when it cannot be established)."""
    gram = _affine_gram(forms)
    if not all(e.is_finite() for row in gram for e in row):
        return math.inf
    size = len(gram)
    if size == 1:
        return am.float_up(am.nonnegative(gram[0][0].rng).sqrt())
    centre = np.array([[float(e.c0.mid()) for e in row] for row in gram])
    if not np.all(np.isfinite(centre)):
        return math.inf
    _, q = np.linalg.eigh(centre)
    weights = [[arb(float(x)) for x in row] for row in q]
    rotated = [[_congruence_entry(gram, weights, k, l) for l in range(size)] for k in range(size)]
    mu = _lambda_max_bound(rotated)
    shrink = _gram_lower_bound(weights)
    if mu is None or shrink is None:
        return math.inf
    return am.float_up(am.nonnegative(mu / shrink).sqrt())


def _congruence_entry(gram: list[list[Affine]], q: list[list[arb]], k: int, l: int) -> arb:
    """Range of ``(Q^T S Q)_kl`` from the affine forms of ``S`` (linear parts cancel)."""
    size = len(gram)
    weights = [q[a][k] * q[b][l] for a in range(size) for b in range(size)]
    terms = [gram[a][b] for a in range(size) for b in range(size)]
    return aff.linear_combination(weights, terms).rng


def _gram_lower_bound(q: list[list[arb]]) -> arb | None:
    """A positive lower bound of ``sigma_min(Q^T Q)``: ``1 - ||Q^T Q - I||_F``."""
    size = len(q)
    total = arb(0)
    for k in range(size):
        for l in range(size):
            entry = _dot([q[a][k] for a in range(size)], [q[a][l] for a in range(size)])
            off = entry - (1 if k == l else 0)
            total = total + off * off
    lower = 1 - am.nonnegative(total).sqrt()
    return lower if lower > 0 else None


def _lambda_max_bound(matrix: list[list[arb]], steps: int = 30) -> arb | None:
    """Smallest proved ``mu`` with ``mu I - A`` positive definite, for symmetric ball ``A``."""
    size = len(matrix)
    gershgorin = max(
        am.float_up(
            matrix[i][i] + sum((matrix[i][j].abs_upper() for j in range(size) if j != i), arb(0))
        )
        for i in range(size)
    )
    if not math.isfinite(gershgorin):
        return None
    mid = np.array([[float(e.mid()) for e in row] for row in matrix])
    low = float(np.linalg.eigvalsh((mid + mid.T) / 2)[-1])
    high = gershgorin
    best = arb(gershgorin)
    for _ in range(steps):
        if high - low <= 1e-12 * max(abs(high), 1e-300):
            break
        trial = 0.5 * (low + high)
        if _positive_definite(matrix, arb(trial)):
            high = trial
            best = arb(trial)
        else:
            low = trial
    return best


def _positive_definite(matrix: list[list[arb]], shift: arb) -> bool:
    """Prove ``shift * I - A`` positive definite by a Cholesky factorisation in arb.

    Only the lower triangle of ``A`` is read; every symmetric matrix in the ball matrix has
    its Cholesky pivots inside the computed pivot balls, so positive pivots prove it.
    """
    n = len(matrix)
    chol: list[list[arb]] = [[arb(0)] * n for _ in range(n)]
    for j in range(n):
        pivot = shift - matrix[j][j] - _dot(chol[j][:j], chol[j][:j])
        if not pivot > 0:
            return False
        chol[j][j] = pivot.sqrt()
        for i in range(j + 1, n):
            chol[i][j] = (-matrix[i][j] - _dot(chol[i][:j], chol[j][:j])) / chol[j][j]
    return True
