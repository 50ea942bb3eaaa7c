"""Best-first branch and bound for a rigorous upper bound of a maximum over a box.

The queue is ordered by each sub-box's rigorous upper bound, so the global rigorous bound is
always the top of the queue (plus sub-boxes too small to split, kept aside). The domain is the
box intersected with every region: sub-boxes on which some region function is rigorously
below its ``-c`` are discarded; sub-boxes that straddle a region boundary are kept whole
(conservative), except that a unit-ball region (the image of an ellipsoid) shrinks each
sub-box to a box still containing its part of the ball. Non-finite enclosures sort first
and are split depth-first, so a genuine singularity is located quickly.
"""

from __future__ import annotations

import heapq
import itertools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import sympy
from flint import arb

from romsynth.bounds import _arbmath as am
from romsynth.bounds import _sampling
from romsynth.bounds.affine import Affine, input_scale
from romsynth.bounds.box import Box, midpoint
from romsynth.bounds.compiler import constant_ball, float_function
from romsynth.bounds.enclosure import vector_enclosure

OUTSIDE, STRADDLE, INSIDE = 0, 1, 2
Box_ = tuple[float, ...]
_BATCH = 64  # box centres evaluated per vectorised float call
# With ``prune_forms``, identical forms (``alternatives``) that were finite but not
# competitive on a box are skipped on its sub-boxes (any subset of the forms gives a
# rigorous enclosure); every form is evaluated again at depths that are multiples of this.
_MAX_ASPECT = 4.0  # the widest side at most this many times the side split by score
_REFRESH_FORMS = 4
# Enclose-and-cut passes on a box that straddles a region boundary (Region.check).
_CUT_PASSES = 3


class Objective(Protocol):
    """What the search maximises: a rigorous box bound and a float point evaluation."""

    def enclose(
        self, lower: Sequence[float], upper: Sequence[float], forms: int | None = None
    ) -> tuple[float, tuple[float, ...] | None, int | None]:
        """Rigorous upper bound over the box (``inf`` if not finite), split scores, and the
        identical forms worth evaluating on sub-boxes (a bit set; None: all).

        ``forms`` selects the identical forms to evaluate (None: all of them); any subset
        gives a rigorous bound.
        """
        ...

    def values(self, points: np.ndarray) -> np.ndarray:
        """Float objective at ``points`` of shape ``(N, d)`` (NaN where undefined)."""
        ...


@dataclass(frozen=True)
class Settings:
    """Budgets and tolerances of one search (see the public functions for meanings)."""

    max_boxes: int
    time_limit: float
    rel_tol: float
    abs_tol: float
    min_width: float
    n_samples: int
    n_starts: int
    seed: int
    affine: bool
    prune_forms: bool = False


@dataclass(frozen=True)
class SearchResult:
    """Raw outcome of a search for ``sup`` of an objective.

    ``upper`` is a rigorous float bound (``inf`` when none was found, ``-inf`` when the
    region was proved empty). ``lower``/``witness`` is the best sampled value and its point.
    """

    upper: float
    lower: float | None
    witness: tuple[float, ...]
    boxes: int
    elapsed: float
    converged: bool
    region_empty: bool
    samples: int
    reason: str


class Region:
    """The relevant region ``{x in box : g(x) >= -c}``.

    Parameters
    ----------
    g : sympy.Expr
        Region function.
    c : float or sympy number
        Margin; points with ``g >= -c`` count.
    symbols : tuple of sympy.Symbol
        Box coordinates.
    affine : bool
        Use affine arithmetic for ``g``'s enclosure.
    """

    def __init__(
        self,
        g: sympy.Expr,
        c: float | sympy.Expr,
        symbols: tuple[sympy.Symbol, ...],
        affine: bool,
    ) -> None:
        self._enclosure = vector_enclosure((g,), symbols, affine)
        c_ball = constant_ball(c) if isinstance(c, sympy.Basic) else arb(float(c))
        if not c_ball.is_finite():
            raise ValueError(f"region margin c must be finite, got {c}")
        self._threshold = -c_ball
        self._neg_c = -am.float_up(c_ball)
        self._float = float_function((g,), symbols)

    def classify(self, lower: Sequence[float], upper: Sequence[float]) -> int:
        """OUTSIDE when ``g < -c`` on the whole box (proved), INSIDE when ``g >= -c`` (proved)."""
        return self.check(tuple(lower), tuple(upper))[0]

    def check(self, lower: Box_, upper: Box_) -> tuple[int, Box_, Box_]:
        """Classify the box and, when it straddles, cut it down (:func:`_linear_cut`).

        A cut box is enclosed and cut again (the affine form is tighter on it) while a
        pass still removes at least a tenth of some side, at most ``_CUT_PASSES`` times.
        """
        for _ in range(_CUT_PASSES):
            enc = self._enclosure(lower, upper)
            g = enc.values[0]
            if g < self._threshold:
                return OUTSIDE, lower, upper
            if g >= self._threshold:
                return INSIDE, lower, upper
            if enc.forms is None:
                break
            cut = _linear_cut(enc.forms[0], self._threshold, lower, upper)
            if cut is None:
                return OUTSIDE, lower, upper
            if not _shrunk(lower, upper, *cut):
                return STRADDLE, cut[0], cut[1]
            lower, upper = cut
        return STRADDLE, lower, upper

    def mask(self, points: np.ndarray) -> np.ndarray:
        """Float test ``g(x) >= -c`` at sample points (NaN and +-inf count as outside: a point
        where ``g`` is undefined, e.g. a division by zero, is not shown to lie in the region)."""
        g = self._float(points)[:, 0]
        with np.errstate(invalid="ignore"):
            return np.asarray(np.isfinite(g) & (g >= self._neg_c))

    def slack(self, x: np.ndarray) -> float:
        """``g(x) + c`` for the local optimiser's constraint (``-1`` where undefined)."""
        v = self._float(np.asarray(x)[None, :])[0, 0]
        return float(v - self._neg_c) if np.isfinite(v) else -1.0


def _shrunk(lower: Box_, upper: Box_, new_lower: Box_, new_upper: Box_) -> bool:
    """Whether some side lost at least a tenth of its width."""
    return any(
        (nb - na) < 0.9 * (b - a)
        for a, b, na, nb in zip(lower, upper, new_lower, new_upper, strict=True)
    )


def _linear_cut(form: Affine, threshold: arb, lower: Box_, upper: Box_) -> tuple[Box_, Box_] | None:
    """Cut a box to the part where ``g >= threshold`` may hold, from ``g``'s affine form.

    On the box ``g = c0 + sum_j c_j eps_j + delta`` with ``|delta| <= err`` and
    ``eps_j = (x_j - m_j) / r_j`` in ``[-1, 1]``. At a point where ``g >= threshold``,
    ``c_i eps_i >= threshold - c0 - err - sum_(j != i) |c_j|``, which bounds ``eps_i`` (and
    so ``x_i``) from one side when the sign of ``c_i`` is known. Every point of the box
    with ``g >= threshold`` lies in the returned box (None: no point does).
    """
    if not form.is_finite():
        return lower, upper
    total = form.radius()  # err + sum_j |c_j|, an exact upper bound
    lo, hi = list(lower), list(upper)
    for i, c in enumerate(form.coefs):
        if not (c > 0 or c < 0):
            continue
        need = threshold - form.c0 - (total - c.abs_lower())  # c_i eps_i >= need
        if not need > -c.abs_lower():
            continue  # no cut: eps_i = -sign(c_i) may be feasible
        centre, half = input_scale(lower[i], upper[i])
        if c > 0:
            eps = need / c  # eps_i >= eps
            lo[i] = max(lo[i], am.float_down(centre + half * eps))
        else:
            eps = need / c  # c < 0: eps_i <= need / c
            hi[i] = min(hi[i], am.float_up(centre + half * eps))
        if lo[i] > hi[i]:
            return None
    return tuple(lo), tuple(hi)


class BallRegion:
    """The unit ball ``{x : sum_(i in indices) x_i**2 <= 1}`` over some box coordinates.

    It is the image of an ellipsoid under the change of variables of
    :mod:`romsynth.bounds.ellipsoid`. Classification and contraction are exact up to the
    outward rounding of arb: the smallest and largest ``x_i**2`` over a box side are known
    in closed form.

    Parameters
    ----------
    indices : sequence of int
        Box coordinates of the ball.
    mask : callable, optional
        Float test used for sample points (default: ``sum x_i**2 <= 1``); the ellipsoid
        passes its own test in the original coordinates.
    shrink : float
        Radius used for sampling and local optimisation (slightly below 1 for an ellipsoid,
        so that sampled points pass its float test); the rigorous part uses radius 1.
    """

    def __init__(
        self,
        indices: Sequence[int],
        mask: Callable[[np.ndarray], np.ndarray] | None = None,
        shrink: float = 1.0,
    ) -> None:
        self.indices = tuple(indices)
        self._mask = mask
        self.shrink = shrink

    def _squares(self, lower: Sequence[float], upper: Sequence[float]) -> tuple[list, list]:
        lows, highs = [], []
        for i in self.indices:
            side = am.int_pow(am.ball(lower[i], upper[i]), 2)
            lows.append(side.lower())
            highs.append(side.upper())
        return lows, highs

    def classify(self, lower: Sequence[float], upper: Sequence[float]) -> int:
        """OUTSIDE when the box misses the ball (proved), INSIDE when it lies in it (proved)."""
        lows, highs = self._squares(lower, upper)
        if sum(lows, arb(0)) > 1:
            return OUTSIDE
        if sum(highs, arb(0)) <= 1:
            return INSIDE
        return STRADDLE

    def check(self, lower: Box_, upper: Box_) -> tuple[int, Box_, Box_]:
        """Classify the box and, when it straddles, cut it down to the ball."""
        status = self.classify(lower, upper)
        if status != STRADDLE:
            return status, lower, upper
        cut = self.contract(lower, upper)
        if cut is None:
            return OUTSIDE, lower, upper
        return STRADDLE, cut[0], cut[1]

    def contract(
        self, lower: tuple[float, ...], upper: tuple[float, ...]
    ) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
        """A sub-box containing the box's part of the ball (None when that part is empty).

        Side ``i`` is cut to ``|x_i| <= sqrt(1 - sum_(j != i) min x_j**2)``, rounded outward.
        """
        lows, _ = self._squares(lower, upper)
        total = sum(lows, arb(0))
        lo, hi = list(lower), list(upper)
        for k, i in enumerate(self.indices):
            room = 1 - (total - lows[k])
            if room < 0:
                return None
            reach = am.float_up(am.nonnegative(room).sqrt())
            lo[i] = max(lo[i], -reach)
            hi[i] = min(hi[i], reach)
            if lo[i] > hi[i]:
                return None
        return tuple(lo), tuple(hi)

    def mask(self, points: np.ndarray) -> np.ndarray:
        """Float test at sample points."""
        if self._mask is not None:
            return np.asarray(self._mask(points), dtype=bool)
        return np.sum(points[:, list(self.indices)] ** 2, axis=1) <= 1.0

    def slack(self, x: np.ndarray) -> float:
        """``shrink**2 - sum x_i**2`` for the local optimiser's constraint."""
        return float(self.shrink**2 - np.sum(np.asarray(x)[list(self.indices)] ** 2))

    def project(self, x: np.ndarray) -> np.ndarray:
        """Scale the ball coordinates of ``x`` back to radius ``shrink`` when outside."""
        x = np.array(x, dtype=float)
        idx = list(self.indices)
        norm = float(np.linalg.norm(x[idx]))
        if norm > self.shrink:
            x[idx] *= self.shrink / norm
        return x

    def samples(self, box: Box, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` points: uniform in the ball (half) and on its sphere (half), uniform elsewhere."""
        lo, hi = np.array(box.lower), np.array(box.upper)
        points = lo + rng.random((n, box.dim)) * (hi - lo)
        k = len(self.indices)
        directions = rng.standard_normal((n, k))
        directions /= np.maximum(np.linalg.norm(directions, axis=1, keepdims=True), 1e-300)
        radii = self.shrink * rng.random((n, 1)) ** (1.0 / k)
        radii[n // 2 :] = self.shrink
        points[:, list(self.indices)] = np.clip(
            directions * radii, lo[list(self.indices)], hi[list(self.indices)]
        )
        return points


class Regions:
    """The intersection of several regions (each a :class:`Region` or :class:`BallRegion`).

    A box is discarded when some region is proved not to meet it, and counts as inside when
    every region is proved to contain it; ``known`` bit ``k`` records that region ``k`` was
    proved to contain a box (then also every sub-box), so it is not tested again.
    """

    def __init__(self, regions: Sequence[Region | BallRegion]) -> None:
        self.regions = tuple(regions)
        self.full = (1 << len(self.regions)) - 1
        self._balls = [r for r in self.regions if isinstance(r, BallRegion)]

    def check(self, lower: Box_, upper: Box_, known: int) -> tuple[int, Box_, Box_] | None:
        """Updated ``known`` bits and the box cut down to the regions (None: proved outside).

        A region not yet known to contain the box is tested; a straddling box is cut to a
        sub-box that still holds every point of the box in that region.
        """
        for k, region in enumerate(self.regions):
            if known >> k & 1:
                continue
            status, lower, upper = region.check(lower, upper)
            if status == OUTSIDE:
                return None
            if status == INSIDE:
                known |= 1 << k
        return known, lower, upper

    def mask(self, points: np.ndarray) -> np.ndarray:
        """Float test of every region at sample points."""
        ok = np.ones(len(points), dtype=bool)
        for region in self.regions:
            ok &= region.mask(points)
        return ok

    def slacks(self, x: np.ndarray) -> np.ndarray:
        """Every region's slack (``>= 0`` inside) for the local optimiser."""
        return np.array([region.slack(x) for region in self.regions])

    def project(self, x: np.ndarray) -> np.ndarray:
        """Pull a local optimiser's answer back inside the ball regions (others unchanged)."""
        for ball in self._balls:
            x = ball.project(x)
        return x

    def samples(self, box: Box, n: int, rng: np.random.Generator) -> np.ndarray | None:
        """Extra sample points inside the ball regions (None when there is none)."""
        if not self._balls:
            return None
        return np.vstack([ball.samples(box, n, rng) for ball in self._balls])


@dataclass(order=True)
class _Node:
    key: tuple[float, int, int]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    depth: int
    known: int
    inside: bool
    bound: float
    scores: tuple[float, ...] | None
    forms: int | None


class _BranchAndBound:
    def __init__(
        self, objective: Objective, box: Box, regions: Regions | None, settings: Settings
    ) -> None:
        self.objective = objective
        self.box = box
        self.regions = regions if regions is not None and regions.regions else None
        self.full = self.regions.full if self.regions is not None else 0
        self.settings = settings
        self.heap: list[_Node] = []
        self.counter = itertools.count()
        self.boxes = 0
        self.small_bound = -math.inf
        self.singular: _Node | None = None
        self.start = time.perf_counter()
        self.incumbent = _sampling.Incumbent()
        self.pending: list[list[float]] = []

    # -- sampling ---------------------------------------------------------------------------
    def mask(self, points: np.ndarray) -> np.ndarray:
        if self.regions is None:
            return np.ones(len(points), dtype=bool)
        return self.regions.mask(points)

    def initial_samples(self) -> None:
        rng = np.random.default_rng(self.settings.seed)
        extra = None
        if self.regions is not None:
            extra = self.regions.samples(self.box, self.settings.n_samples, rng)
        inc, points, _ = _sampling.sample(
            self.objective.values, self.mask, self.box, self.settings.n_samples, rng, extra
        )
        self.incumbent = inc
        self.local_search(points[: self.settings.n_starts])

    def local_search(self, starts: np.ndarray) -> None:
        constraint = self.regions.slacks if self.regions is not None else None
        repair = self.regions.project if self.regions is not None else None
        _sampling.refine(
            self.objective.values,
            self.mask,
            constraint,
            self.box,
            starts,
            self.incumbent,
            repair,
        )

    # -- boxes ------------------------------------------------------------------------------
    def visit(
        self,
        lower: tuple[float, ...],
        upper: tuple[float, ...],
        depth: int,
        known: int,
        forms: int | None = None,
    ) -> None:
        self.boxes += 1
        if self.regions is not None and known != self.full:
            checked = self.regions.check(lower, upper, known)
            if checked is None:
                return
            known, lower, upper = checked
        inside = known == self.full
        if not self.settings.prune_forms or depth % _REFRESH_FORMS == 0:
            forms = None
        bound, scores, useful = self.objective.enclose(lower, upper, forms)
        key = (-bound, -depth if math.isinf(bound) else 0, next(self.counter))
        node = _Node(key, lower, upper, depth, known, inside, bound, scores, useful)
        heapq.heappush(self.heap, node)
        self.pending.append([midpoint(a, b) for a, b in zip(lower, upper, strict=True)])

    def flush(self) -> None:
        """Evaluate the queued box centres (batched: one vectorised float call)."""
        if self.pending:
            points = np.array(self.pending, dtype=float)
            self.pending = []
            self.incumbent.offer(points, self.objective.values(points), self.mask(points))

    def split(self, node: _Node) -> None:
        i = self.split_dimension(node)
        a, b = node.lower[i], node.upper[i]
        m = midpoint(a, b)
        left_upper = node.upper[:i] + (m,) + node.upper[i + 1 :]
        right_lower = node.lower[:i] + (m,) + node.lower[i + 1 :]
        self.visit(node.lower, left_upper, node.depth + 1, node.known, node.forms)
        self.visit(right_lower, node.upper, node.depth + 1, node.known, node.forms)

    def split_dimension(self, node: _Node) -> int:
        """Largest ``width * |gradient|`` inside the region, else the widest side.

        The score is the affine form's linear coefficient: it is 0 for a side over which the
        function is even about the midpoint (``z**4`` on ``[-1, 1]``), whose error then sits
        in the non-linear remainder that only a split of that side reduces. So a side is
        never left more than ``_MAX_ASPECT`` times wider than the one the score picks.
        """
        widths = [b - a for a, b in zip(node.lower, node.upper, strict=True)]
        dims = range(len(widths))
        widest = max(dims, key=lambda i: widths[i])
        scores = node.scores
        usable = node.inside and scores is not None and all(map(math.isfinite, scores))
        if usable and max(scores) > 0:
            best = max(dims, key=lambda i: scores[i])
            if widths[widest] <= _MAX_ASPECT * widths[best]:
                return best
        return widest

    def too_small(self, node: _Node) -> bool:
        widths = [b - a for a, b in zip(node.lower, node.upper, strict=True)]
        if not widths or max(widths) <= self.settings.min_width:
            return True
        i = max(range(len(widths)), key=lambda k: widths[k])
        m = midpoint(node.lower[i], node.upper[i])
        return m in (node.lower[i], node.upper[i])

    # -- main loop --------------------------------------------------------------------------
    def current_bound(self) -> float:
        top = self.heap[0].bound if self.heap else -math.inf
        return max(top, self.small_bound)

    def gap_met(self) -> bool:
        lower = self.incumbent.value
        if lower is None:
            return False
        target = max(self.settings.rel_tol * abs(lower), self.settings.abs_tol)
        return self.current_bound() - lower <= target

    def out_of_budget(self) -> str | None:
        if self.boxes >= self.settings.max_boxes:
            return f"the box budget ({self.settings.max_boxes}) was spent"
        if time.perf_counter() - self.start > self.settings.time_limit:
            return f"the time limit ({self.settings.time_limit:g} s) was reached"
        return None

    def run(self) -> SearchResult:
        self.initial_samples()
        self.visit(self.box.lower, self.box.upper, 0, 0)
        stop: str | None = None
        while self.heap and not self.gap_met():
            if len(self.pending) >= _BATCH:
                self.flush()
            stop = self.out_of_budget()
            if stop is not None:
                break
            node = heapq.heappop(self.heap)
            if self.too_small(node):
                if math.isinf(node.bound):
                    self.singular = node
                    break
                self.small_bound = max(self.small_bound, node.bound)
                continue
            self.split(node)
        self.flush()
        self.polish()
        return self.result(stop)

    def polish(self) -> None:
        """Local search from the centre of the box holding the current rigorous bound."""
        if self.heap and math.isfinite(self.heap[0].bound):
            top = self.heap[0]
            start = np.array([midpoint(a, b) for a, b in zip(top.lower, top.upper, strict=True)])
            self.local_search(start[None, :])

    def result(self, stop: str | None) -> SearchResult:
        bound = math.inf if self.singular is not None else self.current_bound()
        empty = not self.heap and self.small_bound == -math.inf and self.singular is None
        return SearchResult(
            upper=bound,
            lower=self.incumbent.value,
            witness=self.incumbent.point,
            boxes=self.boxes,
            elapsed=time.perf_counter() - self.start,
            converged=self.gap_met() and math.isfinite(bound),
            region_empty=empty,
            samples=self.incumbent.valid_points,
            reason=self.explain(bound, stop, empty),
        )

    def explain(self, bound: float, stop: str | None, empty: bool) -> str:
        if empty:
            return (
                "the region is empty: every sub-box was proved outside it (a rigorous upper "
                "bound of a region function below its -c, or no point of the ellipsoid)"
            )
        if self.singular is not None:
            return _singular_reason(self.singular, "after subdivision down to the minimum width")
        if math.isinf(bound):
            worst = min(self.heap)
            return _singular_reason(worst, f"when {stop}")
        lower = self.incumbent.value
        if lower is None:
            return (
                "rigorous bound found, but no sample point satisfied the region constraint "
                "with a finite value: the region looks empty to sampling"
            )
        gap = bound - lower
        target = max(self.settings.rel_tol * abs(lower), self.settings.abs_tol)
        if gap <= target:
            return (
                f"gap target met: upper - lower = {gap:.3g} <= {target:.3g} "
                f"after {self.boxes} boxes"
            )
        why = stop or "every remaining box reached the minimum width"
        return (
            f"gap target not met: {why}; upper - lower = {gap:.3g} (target {target:.3g}) "
            f"after {self.boxes} boxes"
        )


def _singular_reason(node: _Node, when: str) -> str:
    width = max((b - a for a, b in zip(node.lower, node.upper, strict=True)), default=0.0)
    centre = ", ".join(f"{midpoint(a, b):.6g}" for a, b in zip(node.lower, node.upper, strict=True))
    return (
        f"enclosure not finite on a box of width {width:.1e} around ({centre}) {when}: "
        "the function is unbounded or singular there, or undefined (a division by zero, "
        "a log or sqrt of a nonpositive value, a value outside an inverse-trig domain), "
        "or its values exceed the float range"
    )


def maximise(
    objective: Objective, box: Box, regions: Regions | None, settings: Settings
) -> SearchResult:
    """Rigorous upper bound and sampled lower bound of ``sup`` of ``objective`` over ``box``.

    The domain is ``box`` intersected with every region of ``regions`` (None: the box).
    """
    return _BranchAndBound(objective, box, regions, settings).run()
