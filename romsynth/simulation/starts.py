"""Starts of the FOM from ROM coordinates: the exact inverse x = Phi(y, z, r).

Validation samples starts in W through (y, z) and the empirical route samples its runs
the same way; both map them back to the FOM state here. The declared start is here too:
:func:`nominal_start` (the point, or a start box's centre, where the nominal run starts)
and :func:`declared_starts` (the point, or a box's centre and corners: validation's extra
starts).
"""

from __future__ import annotations

import itertools

import numpy as np
import sympy as sp

from romsynth.spec.problem import Problem

__all__ = ["MAX_CORNERS", "StartMap", "declared_starts", "nominal_start"]

#: At most this many corners of a start box are simulated (the first in lexicographic
#: order of the lower/upper choices, so small boxes get all of them).
MAX_CORNERS = 64


def nominal_start(problem: Problem) -> np.ndarray:
    """The declared start point, or the centre of the start box."""
    start = problem.start
    if start.point is not None:
        return np.array([float(v) for v in start.point])
    return np.array([(float(lo) + float(hi)) / 2 for lo, hi in start.box])


def declared_starts(problem: Problem) -> tuple[np.ndarray, ...]:
    """The declared start point; for a start box its centre and corners (at most
    :data:`MAX_CORNERS` of them; a flat side counts once)."""
    start = problem.start
    if start.point is not None:
        return (nominal_start(problem),)
    sides = [sorted({float(lo), float(hi)}) for lo, hi in start.box]
    corners = itertools.islice(itertools.product(*sides), MAX_CORNERS)
    return (nominal_start(problem), *(np.array(c) for c in corners))


class StartMap:
    """x = Phi(y, z, r): the exact inverse of x -> (pi(x), T(x, r)), on a declared chart."""

    def __init__(self, problem: Problem, expressions: tuple[sp.Expr, ...]) -> None:
        from romsynth.model.charts import ChartError, inverse_map

        x = list(problem.fom.states)
        y = [sp.Symbol(f"_y{i}", real=True) for i in range(len(problem.rom.states))]
        z = [sp.Symbol(f"_z{i}", real=True) for i in range(len(expressions))]
        try:
            solution = inverse_map(problem, expressions, y, z)
        except ChartError as exc:
            self.ok, self.reason = False, f"{exc}: starts in W cannot be sampled"
            return
        self.ok, self.reason = True, None
        r = list(problem.interface.reference)
        r_ff = list(problem.interface.feedforward or ())
        if any(solution[s].free_symbols & set(r_ff) for s in x):
            self.ok, self.reason = False, "the start map depends on r_ff: not sampled"
            return
        self._f = sp.lambdify([y, z, r], [solution[s] for s in x], "numpy", dummify=True)

    def __call__(self, y: np.ndarray, z: np.ndarray, r: np.ndarray) -> np.ndarray:
        return np.array(self._f(list(y), list(z), list(r)), dtype=float)
