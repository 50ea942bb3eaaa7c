"""Starts of the FOM from ROM coordinates: the exact inverse x = Phi(y, z, r).

Validation samples starts in W through (y, z) and the empirical route samples its runs
the same way; both map them back to the FOM state here.
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from romsynth.spec.problem import Problem

__all__ = ["StartMap"]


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
