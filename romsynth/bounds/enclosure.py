"""Rigorous enclosures of vectors of expressions over boxes.

Two modes, both sound:

- ``affine=False``: natural ball arithmetic (each operation on balls).
- ``affine=True`` (default): affine arithmetic (see :mod:`romsynth.bounds.affine`), where
  each output is the intersection of its affine form's range and the ball evaluation of
  every node on the (already tightened) ranges of its arguments. It converges quadratically
  as boxes shrink and keeps linear dependencies, at a cost of ``O(d)`` per operation.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import sympy
from flint import arb

from romsynth.bounds import _arbmath as am
from romsynth.bounds.affine import Affine
from romsynth.bounds.compiler import IntervalProgram, compile_interval

# entries remembered per compiled enclosure (boxes and what was computed on them)
_MEMO_LIMIT = 200_000
# a form whose enclosure is within this many merged widths of the tightest one counts as
# useful on a box (is evaluated again on its sub-boxes)
_SLACK = 1.0

__all__ = [
    "BoxEnclosure",
    "InconsistentAlternativesError",
    "VectorEnclosure",
    "merge_balls",
    "merge_forms",
    "vector_enclosure",
]


@dataclass(frozen=True)
class BoxEnclosure:
    """Enclosures of every expression over one box.

    Attributes
    ----------
    values : tuple[arb, ...]
        Ball enclosing the range of each expression over the box (may be non-finite).
    forms : tuple[Affine, ...] | None
        The affine forms (affine mode only), for objectives that combine outputs.
    scores : tuple[float, ...] | None
        Split heuristic per coordinate: ``sum_j |c_ji|``, the sensitivity of the outputs
        to each coordinate over its half-width (affine mode only; approximate floats).
    useful : int | None
        With alternatives: bit ``f`` is set for every form ``f`` (0 the main one) that was
        evaluated and either gave the tightest end or radius of some output, or was not
        finite on this box (it may become finite on a smaller one). A hint for the
        sub-boxes (see :meth:`VectorEnclosure.__call__`); None without alternatives.
    """

    values: tuple[arb, ...]
    forms: tuple[Affine, ...] | None
    scores: tuple[float, ...] | None
    useful: int | None = None


class InconsistentAlternativesError(ValueError):
    """Two forms promised identical have provably different values on a box.

    Raised when the finite enclosures of the same output by two forms are disjoint: both
    enclose the same true range if the caller's promise holds, so disjoint enclosures prove
    the forms are not identical (a caller error). Only gross disagreements are caught this
    way; agreement of the enclosures proves nothing.
    """


class VectorEnclosure:
    """Compiled rigorous evaluator of several expressions over boxes.

    Parameters
    ----------
    exprs : sequence of sympy.Expr
        Expressions to enclose.
    symbols : sequence of sympy.Symbol
        Box coordinates, in order.
    affine : bool
        Use affine arithmetic (default) rather than plain ball arithmetic.
    alternatives : sequence of sequences of sympy.Expr
        Extra forms of ``exprs`` (each of the same length), that the caller promises are
        identical to ``exprs``: output ``i`` of every form equals the same function
        wherever that form is defined. Output ``i`` over a box is then enclosed by the
        intersection of the finite enclosures of output ``i`` by all the forms (see
        :func:`merge_enclosures` for why that is rigorous); it is non-finite only when
        every form's enclosure of it is. **The bound is only as true as that promise**:
        forms that are not identical give enclosures of no particular function.
    """

    def __init__(
        self,
        exprs: Sequence[sympy.Expr],
        symbols: Sequence[sympy.Symbol],
        affine: bool = True,
        alternatives: Sequence[Sequence[sympy.Expr]] = (),
    ) -> None:
        self.k = len(exprs)
        self.d = len(symbols)
        self.affine = affine
        alternatives = [list(form) for form in alternatives]
        for form in alternatives:
            if len(form) != self.k:
                raise ValueError(
                    f"every alternative needs {self.k} expressions like the main form, "
                    f"got {len(form)}"
                )
        self.n_forms = 1 + len(alternatives)
        self.all_forms = (1 << self.n_forms) - 1
        flat = list(exprs) + [e for form in alternatives for e in form]
        self.program: IntervalProgram = compile_interval(flat, symbols)
        self._ops: dict[int, tuple] = {}
        self._memo: dict[tuple, object] = {}

    def memo(self, key: tuple, compute: Callable[[], object]) -> object:
        """``compute()``, remembered under ``key`` (a box and what was computed on it).

        Enclosures are deterministic functions of the box, so a search that visits a box
        again (``certify`` bounds the same objective over shrinking regions, and the first
        levels of every search coincide) reuses the work. At most ``_MEMO_LIMIT`` entries
        are kept (the oldest half is dropped beyond).
        """
        try:
            return self._memo[key]
        except KeyError:
            pass
        value = compute()
        if len(self._memo) >= _MEMO_LIMIT:
            for old in list(self._memo)[: _MEMO_LIMIT // 2]:
                del self._memo[old]
        self._memo[key] = value
        return value

    def _ops_for(self, forms: int) -> tuple | None:
        """Operations needed by the forms in the bit set ``forms`` (None: all of them)."""
        if forms == self.all_forms:
            return None
        ops = self._ops.get(forms)
        if ops is None:
            outputs = [
                f * self.k + i for f in range(self.n_forms) if forms >> f & 1 for i in range(self.k)
            ]
            ops = self._ops[forms] = self.program.ops_for(outputs)
        return ops

    def __call__(
        self, lower: Sequence[float], upper: Sequence[float], forms: int | None = None
    ) -> BoxEnclosure:
        """Enclose every expression over the box ``[lower, upper]``.

        ``forms`` (a bit set, bit 0 the main form) evaluates only some of the identical
        forms, e.g. the ``useful`` ones of an enclosing box: any subset gives a valid
        enclosure (an intersection of fewer enclosures of the same function), only maybe
        a wider one. None (default) evaluates every form.
        """
        chosen = self.all_forms if forms is None else (forms & self.all_forms) or self.all_forms
        key = ("enclosure", tuple(lower), tuple(upper), chosen)
        return self.memo(key, lambda: self._enclose(lower, upper, chosen))  # type: ignore[return-value]

    def _enclose(self, lower: Sequence[float], upper: Sequence[float], chosen: int) -> BoxEnclosure:
        ops = self._ops_for(chosen)
        if not self.affine:
            balls = [am.ball(a, b) for a, b in zip(lower, upper, strict=True)]
            values = [am.nan() if v is None else v for v in self.program(balls, ops)]
            if self.n_forms == 1:
                return BoxEnclosure(tuple(values), None, None)
            groups = [values[i :: self.k] for i in range(self.k)]
            useful = _useful_balls(groups, chosen)
            return BoxEnclosure(tuple(merge_balls(g) for g in groups), None, None, useful)
        raw = self.program.affine(lower, upper, ops)
        if self.n_forms == 1:
            forms_ = tuple(raw)
            return BoxEnclosure(tuple(f.rng for f in forms_), forms_, _scores(forms_, self.d))
        nan = Affine.nan(self.d)
        groups = [[nan if f is None else f for f in raw[i :: self.k]] for i in range(self.k)]
        useful = _useful_forms(groups, chosen)
        merged = tuple(merge_forms(g) for g in groups)
        return BoxEnclosure(tuple(f.rng for f in merged), merged, _scores(merged, self.d), useful)


def merge_balls(candidates: Sequence[arb]) -> arb:
    """Intersection of the finite balls among ``candidates`` (non-finite if none is).

    Each finite ball encloses the range over the box of a form that is defined on the
    whole box; identical forms have the same range there, so that range lies in every one
    of them, hence in their intersection. A non-finite ball says nothing and is skipped.
    """
    finite = [c for c in candidates if c.is_finite()]
    if not finite:
        return am.nan()
    result = finite[0]
    for c in finite[1:]:
        try:
            result = result.intersection(c)
        except ValueError:
            raise InconsistentAlternativesError(
                f"the enclosures {result} and {c} of forms promised identical are disjoint "
                "on a box: the forms are not identical"
            ) from None
    return result


def merge_forms(candidates: Sequence[Affine]) -> Affine:
    """Combine affine enclosures of one output by identical forms (see :func:`merge_balls`).

    The range is the intersection of the finite ranges; the linear part is taken from the
    finite form with the smallest radius. Both are valid for the common function at every
    point of the box (all forms use the same noise symbols, the box coordinates, and each
    error term is bounded independently), so the combination is a valid affine form.
    """
    finite = [c for c in candidates if c.is_finite()]
    if not finite:
        return Affine.nan(len(candidates[0].coefs))
    rng = merge_balls([c.rng for c in finite])
    best = min(finite, key=lambda c: am.float_up(c.radius()))
    return Affine(best.c0, best.coefs, best.err, rng).tightened()


def _useful_balls(groups: Sequence[Sequence[arb]], chosen: int) -> int:
    """Forms (bits) that are competitive for some output, or not finite (see BoxEnclosure).

    Competitive: an end within ``_SLACK`` times the merged width of the tightest end.
    """
    useful = 0
    for group in groups:
        lows, highs, finite = {}, {}, []
        for f, ball in enumerate(group):
            if not chosen >> f & 1:
                continue
            if not ball.is_finite():
                useful |= 1 << f
                continue
            finite.append(f)
            lows[f], highs[f] = am.float_down(ball), am.float_up(ball)
        if not finite:
            continue
        best_low, best_high = max(lows.values()), min(highs.values())
        margin = _SLACK * max(best_high - best_low, 0.0)
        for f in finite:
            if lows[f] >= best_low - margin or highs[f] <= best_high + margin:
                useful |= 1 << f
    return useful


def _useful_forms(groups: Sequence[Sequence[Affine]], chosen: int) -> int:
    """As :func:`_useful_balls`, also counting forms of competitive radius."""
    useful = _useful_balls([[f.rng for f in group] for group in groups], chosen)
    for group in groups:
        radii = {
            f: am.float_up(form.radius())
            for f, form in enumerate(group)
            if chosen >> f & 1 and form.is_finite()
        }
        if radii:
            best = min(radii.values())
            useful |= sum(1 << f for f, r in radii.items() if r <= (1 + _SLACK) * best)
    return useful


def _scores(forms: Sequence[Affine], d: int) -> tuple[float, ...] | None:
    totals = [0.0] * d
    for form in forms:
        if not form.is_finite():
            return None
        for i, c in enumerate(form.coefs):
            totals[i] += float(c.abs_upper())
    return tuple(totals)


@functools.lru_cache(maxsize=64)
def vector_enclosure(
    exprs: tuple[sympy.Expr, ...],
    symbols: tuple[sympy.Symbol, ...],
    affine: bool,
    alternatives: tuple[tuple[sympy.Expr, ...], ...] = (),
) -> VectorEnclosure:
    """Cached :class:`VectorEnclosure` constructor (sympy expressions are hashable)."""
    return VectorEnclosure(exprs, symbols, affine, alternatives)
