"""Sampled lower bounds: seeded random points, corners, centre, then local optimisation.

Every value reported from here is the float objective evaluated at a point that was actually
visited (inside the box, satisfying the region constraint in floating point). It is evidence
for how tight a rigorous bound is, never a bound itself.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from romsynth.bounds.box import Box

PointValues = Callable[[np.ndarray], np.ndarray]
PointMask = Callable[[np.ndarray], np.ndarray]

_MAX_CORNERS = 1024
_PENALTY = 1e300


@dataclass
class Incumbent:
    """Best sampled value so far (``value`` is None until a valid point is seen)."""

    value: float | None = None
    point: tuple[float, ...] = ()
    valid_points: int = 0

    def offer(self, points: np.ndarray, values: np.ndarray, mask: np.ndarray) -> None:
        """Consider ``points`` whose ``mask`` is True; keep the largest finite value."""
        ok = mask & np.isfinite(values)
        self.valid_points += int(ok.sum())
        if not ok.any():
            return
        idx = np.flatnonzero(ok)
        best = idx[np.argmax(values[idx])]
        if self.value is None or values[best] > self.value:
            self.value = float(values[best])
            self.point = tuple(float(v) for v in points[best])


def candidate_points(box: Box, n_samples: int, rng: np.random.Generator) -> np.ndarray:
    """Centre, corners (all of them up to 2**10, else a random subset) and uniform samples."""
    lo = np.array(box.lower)
    hi = np.array(box.upper)
    d = box.dim
    if d == 0:
        return np.zeros((1, 0))
    if 2**d <= _MAX_CORNERS:
        bits = np.array(list(itertools.product((0.0, 1.0), repeat=d)))
    else:
        bits = rng.integers(0, 2, size=(_MAX_CORNERS, d)).astype(float)
    corners = lo + bits * (hi - lo)
    uniform = lo + rng.random((n_samples, d)) * (hi - lo)
    centre = np.array(box.centre)[None, :]
    return np.vstack([centre, corners, uniform])


def sample(
    values: PointValues,
    mask: PointMask,
    box: Box,
    n_samples: int,
    rng: np.random.Generator,
    extra: np.ndarray | None = None,
) -> tuple[Incumbent, np.ndarray, np.ndarray]:
    """Evaluate the candidate points (and ``extra`` ones, e.g. inside an ellipsoid).

    Returns the incumbent and the valid points sorted by decreasing value.
    """
    points = candidate_points(box, n_samples, rng)
    if extra is not None and len(extra):
        points = np.vstack([points, extra])
    vals = values(points)
    ok = mask(points) & np.isfinite(vals)
    incumbent = Incumbent()
    incumbent.offer(points, vals, ok)
    order = np.argsort(-np.where(ok, vals, -np.inf))
    keep = order[: int(ok.sum())]
    return incumbent, points[keep], vals[keep]


def refine(
    values: PointValues,
    mask: PointMask,
    constraint: Callable[[np.ndarray], np.ndarray] | None,
    box: Box,
    starts: np.ndarray,
    incumbent: Incumbent,
    repair: Callable[[np.ndarray], np.ndarray] | None = None,
) -> None:
    """Locally maximise from each start (L-BFGS-B, or SLSQP under region constraints).

    ``constraint`` returns the region slacks (each ``>= 0`` inside) at a point; ``repair``
    pulls an answer that ends slightly outside back in (the point offered is then the
    repaired one, still tested by ``mask``).
    """
    if box.dim == 0 or len(starts) == 0:
        return
    lo = np.array(box.lower)
    hi = np.array(box.upper)
    bounds = list(zip(box.lower, box.upper, strict=True))

    def negative(x: np.ndarray) -> float:
        v = values(np.clip(x, lo, hi)[None, :])[0]
        return -float(v) if np.isfinite(v) else _PENALTY

    for start in starts:
        result = _minimise(negative, start, bounds, constraint)
        if result is None:
            continue
        x = np.clip(result, lo, hi)
        if repair is not None:
            x = np.clip(repair(x), lo, hi)
        x = x[None, :]
        ok = mask(x)
        if not ok[0]:
            # an optimiser ends on the region boundary, often a rounding step outside: offer
            # points of the segment back to the start, up to 2**-40 of its length from x
            t = 1.0 - 2.0 ** -np.arange(1, 41)
            x = np.clip(start + t[:, None] * (x[0] - start), lo, hi)
            ok = mask(x)
        incumbent.offer(x, values(x), ok)


def _minimise(
    fun: Callable[[np.ndarray], float],
    start: np.ndarray,
    bounds: list[tuple[float, float]],
    constraint: Callable[[np.ndarray], np.ndarray] | None,
) -> np.ndarray | None:
    try:
        with np.errstate(all="ignore"):
            if constraint is None:
                res = minimize(
                    fun, start, method="L-BFGS-B", bounds=bounds, options={"maxiter": 200}
                )
            else:
                res = minimize(
                    fun,
                    start,
                    method="SLSQP",
                    bounds=bounds,
                    constraints=[{"type": "ineq", "fun": constraint}],
                    options={"maxiter": 200},
                )
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        return None
    return np.asarray(res.x, dtype=float)
