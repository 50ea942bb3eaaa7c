"""Stage 1: the symbolic model derived from a problem (docs/method.md, section 1).

- the projection Jacobian dpi/dx and the projected dynamics (dpi/dx) F(x, u)
  (eq. projected-reduced-order-model);
- the discrepancy d(x, u) = (dpi/dx)(x) F(x, u) - f(pi(x)) - g(pi(x)) psi(x)
  (eq. true-reduced-order-model) with the verdict "exact ROM" when d is proved
  identically zero, and d(x) = d(x, k(x, r, r_ff)) along the interface (eq. d-X);
- grad h, L_f h and L_g h for every constraint and for the combined barrier (eq. h-dot);
- the closed-loop FOM F(x, k(x, r, r_ff)) with r and r_ff kept as free symbols.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass

import sympy as sp

from romsynth.spec.problem import Problem

__all__ = [
    "ExactnessVerdict",
    "Discrepancy",
    "LieDerivatives",
    "SymbolicModel",
    "derive_model",
    "combine_barriers",
    "log_sum_exp_min",
    "lie_derivatives",
    "prove_zero",
]

Matrix = sp.ImmutableMatrix

_SIMPLIFY_OPS_LIMIT = 600
_LIE_OPS_LIMIT = 60
_SAMPLES = 24


@dataclass(frozen=True)
class ExactnessVerdict:
    """Whether d is identically zero, and how that was established.

    Attributes
    ----------
    exact
        True when d was *proved* identically zero (symbolic simplification).
    proved
        True when the verdict is a proof either way: zero by simplification, or nonzero
        by an evaluation at a witness point (50 significant digits).
    reason
        The verdict in plain words.
    witness
        A FOM state/input point where d is nonzero, when one was found.
    """

    exact: bool
    proved: bool
    reason: str
    witness: tuple[tuple[str, float], ...] | None = None

    @property
    def label(self) -> str:
        """Soundness label of the verdict: ``symbolic`` or ``sampled``."""
        return "symbolic" if self.proved else "sampled"


@dataclass(frozen=True)
class Discrepancy:
    """The discrepancy between the projected FOM and the idealized ROM.

    Attributes
    ----------
    open_loop
        d(x, u), simplified (eq. true-reduced-order-model).
    closed_loop
        d(x) = d(x, k(x, r, r_ff)) along the declared interface (eq. d-X); None for a
        black-box interface when d depends on u.
    depends_on_input
        Whether d(x, u) depends on the FOM input u.
    verdict
        Exactness of the ROM.
    """

    open_loop: Matrix
    closed_loop: Matrix | None
    depends_on_input: bool
    verdict: ExactnessVerdict


@dataclass(frozen=True)
class LieDerivatives:
    """h(y) with grad h, L_f h = grad h . f and L_g h = grad h^T g (eq. h-dot)."""

    name: str
    h: sp.Expr
    gradient: Matrix
    drift: sp.Expr
    actuation: Matrix


@dataclass(frozen=True)
class SymbolicModel:
    """Everything stage 1 derives from a :class:`~romsynth.spec.problem.Problem`.

    Attributes
    ----------
    problem
        The validated problem.
    projection_jacobian
        dpi/dx, an ``n x N`` matrix.
    projected_dynamics
        (dpi/dx) F(x, u), ``n x 1``.
    discrepancy
        d and its exactness verdict.
    constraints
        Lie derivatives of every declared constraint h_i.
    barrier
        Lie derivatives of the combined barrier h (the single constraint when one).
    undercut
        The bound ``min_i h_i - h <= undercut`` of the combination (0 for one constraint,
        log(count)/k for log-sum-exp).
    closed_loop
        F(x, k(x, r, r_ff)) with r and r_ff free; None for a black-box interface.
    """

    problem: Problem
    projection_jacobian: Matrix
    projected_dynamics: Matrix
    discrepancy: Discrepancy
    constraints: tuple[LieDerivatives, ...]
    barrier: LieDerivatives
    undercut: sp.Expr
    closed_loop: Matrix | None


def derive_model(problem: Problem) -> SymbolicModel:
    """Derive the symbolic model of a problem (docs/method.md, section 1)."""
    fom, rom = problem.fom, problem.rom
    x = fom.states
    jacobian = Matrix(rom.state_projection.jacobian(x))
    projected = Matrix(jacobian * fom.dynamics)
    discrepancy = _discrepancy(problem, projected)
    lie = tuple(
        lie_derivatives(c.name, c.h, rom.states, rom.drift, rom.actuation)
        for c in problem.safety.constraints
    )
    if len(lie) == 1:
        barrier, undercut = lie[0], sp.Integer(0)
    else:
        h, undercut = combine_barriers([c.h for c in lie], problem.safety.combination.sharpness)
        barrier = lie_derivatives("h", h, rom.states, rom.drift, rom.actuation)
    closed = None
    if problem.interface.control is not None:
        closed = Matrix([_tidy(e) for e in _substitute_interface(problem, fom.dynamics)])
    return SymbolicModel(problem, jacobian, projected, discrepancy, lie, barrier, undercut, closed)


def lie_derivatives(
    name: str, h: sp.Expr, y: tuple[sp.Symbol, ...], f: Matrix, g: Matrix
) -> LieDerivatives:
    """grad h, L_f h and L_g h of ``h(y)`` for the ROM ydot = f(y) + g(y) v (eq. h-dot)."""
    gradient = Matrix([sp.diff(h, s) for s in y])
    drift = (gradient.T * f)[0, 0] if f.is_zero_matrix is not True else sp.Integer(0)
    actuation = Matrix(gradient.T * g).applyfunc(lambda e: _tidy(e, _LIE_OPS_LIMIT))
    return LieDerivatives(name, h, gradient, _tidy(drift, _LIE_OPS_LIMIT), actuation)


def log_sum_exp_min(
    hs: Sequence[sp.Expr], sharpness: sp.Expr
) -> tuple[sp.Expr, list[sp.Expr], sp.Expr]:
    """The log-sum-exp soft-min of the barriers h_i, with its terms (TamasLCSS23).

    The one definition of the smooth min (the ROM filter of :mod:`romsynth.filters.rom`
    uses it too). With ``k`` the sharpness, returns ``(h, terms, total)``:
    ``terms = [exp(-k h_i)]``, ``total = sum_i terms_i`` and ``h = -(1/k) log(total)``
    (the weights ``terms_i / total`` are the gradient of ``h`` in the h_i).
    """
    k = sharpness
    terms = [sp.exp(-k * hi) for hi in hs]
    total = sp.Add(*terms)
    return -sp.log(total) / k, terms, total


def combine_barriers(hs: Sequence[sp.Expr], sharpness: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """Smooth under-approximation of min_i h_i (TamasLCSS23).

    ``h = -(1/k) log(sum_i exp(-k h_i))`` (:func:`log_sum_exp_min`) satisfies
    ``min_i h_i - log(N)/k <= h <= min_i h_i``; returns ``(h, log(N)/k)``.
    """
    h, _, _ = log_sum_exp_min(hs, sharpness)
    return h, sp.log(len(hs)) / sharpness


def _substitute_interface(problem: Problem, expr: Matrix) -> Matrix:
    mapping = dict(zip(problem.fom.inputs, problem.interface.control, strict=True))
    return Matrix(expr.subs(mapping))


def _discrepancy(problem: Problem, projected: Matrix) -> Discrepancy:
    rom = problem.rom
    on_y = dict(zip(rom.states, rom.state_projection, strict=True))
    ideal = rom.drift.subs(on_y) + rom.actuation.subs(on_y) * rom.control_projection
    raw = Matrix(projected - ideal)
    simplified = Matrix([_tidy(e) for e in raw])
    inputs = set(problem.fom.inputs)
    depends_on_u = any(e.free_symbols & inputs for e in simplified)
    verdict = prove_zero(simplified, problem.fom.states + problem.fom.inputs)
    closed = None
    if problem.interface.control is not None:
        closed = Matrix([_tidy(e) for e in _substitute_interface(problem, simplified)])
    elif not depends_on_u:
        closed = simplified
    return Discrepancy(simplified, closed, depends_on_u, verdict)


def prove_zero(vector: Matrix, symbols: tuple[sp.Symbol, ...]) -> ExactnessVerdict:
    """Decide whether every entry of ``vector`` is identically zero.

    A zero verdict is a proof by simplification. A nonzero verdict comes with a
    witness: a rational point where an entry evaluates (to 50 digits) far from zero.
    When simplification fails but no witness is found, the verdict is *not proved* and
    the ROM is treated as non-exact (delta must then be bounded).
    """
    nonzero = [(i, e) for i, e in enumerate(vector) if not _is_zero(e)]
    if not nonzero:
        return ExactnessVerdict(True, True, "d simplifies to zero identically: the ROM is exact")
    rng = random.Random(20240917)
    for i, entry in nonzero:
        for _ in range(_SAMPLES):
            point = {s: sp.Rational(rng.randint(-2000, 2000), 997) for s in symbols}
            value = entry.subs(point).evalf(50)
            if value.is_number and value.is_finite is not False and abs(value) > sp.Float("1e-30"):
                witness = tuple((str(s), float(point[s])) for s in symbols)
                reason = (
                    f"d[{i}] = {_short(entry)} is not zero: it equals {float(value):.6g} at a "
                    "rational point (50-digit evaluation)"
                )
                return ExactnessVerdict(False, True, reason, witness)
    reason = (
        "sympy could not simplify d to zero, yet it vanished at every sampled point: "
        "treated as not exact, so delta = sup ||d|| must be bounded"
    )
    return ExactnessVerdict(False, False, reason)


def _is_zero(expr: sp.Expr) -> bool:
    if expr == 0:
        return True
    for attempt in (sp.expand, sp.cancel, sp.together):
        if attempt(expr) == 0:
            return True
    if sp.count_ops(expr) <= _SIMPLIFY_OPS_LIMIT:
        return sp.simplify(expr) == 0 or sp.trigsimp(sp.expand_trig(expr)) == 0
    return False


def _tidy(expr: sp.Expr, limit: int = _SIMPLIFY_OPS_LIMIT) -> sp.Expr:
    """A bounded simplification for display and later stages.

    Expressions above ``limit`` operations are left as they are: sympy's ``simplify``
    can take minutes on them and turn a stable log-sum-exp into overflowing exponentials.
    """
    if expr.is_number or expr.is_Symbol:
        return expr
    if sp.count_ops(expr) > limit:
        return expr
    candidate = sp.simplify(expr)
    return candidate if sp.count_ops(candidate) <= sp.count_ops(expr) else expr


def _short(expr: sp.Expr, limit: int = 120) -> str:
    text = sp.sstr(expr)
    return text if len(text) <= limit else text[: limit - 3] + "..."
