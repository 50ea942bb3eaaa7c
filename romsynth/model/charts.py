"""x = Phi(y, z, r): the inverse of x -> (pi(x), T(x, r)), on a declared manifold chart.

The error coordinates z = T(x, r, r_ff) and y = pi(x) determine the FOM state when they
are affine in it; states on an invariant manifold (a unit quaternion) are declared in
``certificate.chart`` as functions of the other states, e.g. qw = sqrt(1 - |q_vec|^2),
and substituted first (docs/method.md, section 3: "attitude as the vector part of an
attitude error, not the raw quaternion"). Shared by the local route, the validation
start sampling and the empirical route.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from romsynth.spec.problem import Problem

__all__ = ["ChartError", "inverse_map"]


class ChartError(ValueError):
    """x -> (pi(x), T(x, r)) cannot be inverted in closed form (the reason in words)."""


def inverse_map(
    problem: Problem, T: Sequence[sp.Expr], y: Sequence[sp.Symbol], z: Sequence[sp.Symbol]
) -> dict[sp.Symbol, sp.Expr]:
    """Every FOM state as an expression in (y, z, r, r_ff).

    Raises
    ------
    ChartError
        When pi and T are not affine in the uncharted states or do not determine them.
    """
    x = list(problem.fom.states)
    charted = dict(problem.certificate.chart or ())
    rest = [s for s in x if s not in charted]
    equations = [pi - yi for pi, yi in zip(problem.rom.state_projection, y, strict=True)]
    equations += [t - zi for t, zi in zip(T, z, strict=True)]
    equations = [sp.expand(sp.sympify(e).subs(charted)) for e in equations]
    if len(equations) != len(rest):
        raise ChartError(
            f"the FOM has {len(rest)} (uncharted) states but pi and the error coordinates "
            f"give {len(equations)} equations"
        )
    if any(sp.hessian(e, rest) != sp.zeros(len(rest)) for e in equations):
        raise ChartError("pi and the error coordinates are not affine in the (uncharted) states")
    solution = sp.solve(equations, rest, dict=True)
    if len(solution) != 1:
        raise ChartError("x -> (pi(x), T(x, r)) is not invertible")
    inverse = dict(solution[0])
    for key, value in charted.items():
        inverse[key] = value.subs(inverse)
    return inverse
