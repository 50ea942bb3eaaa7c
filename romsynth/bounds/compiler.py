"""Compile sympy expressions into rigorous ball evaluators and float evaluators.

The sympy tree is walked once into a flat list of register operations (shared sub-expressions
are compiled once, constant sub-trees are folded into exact balls at compile time), so that
evaluating the program on thousands of boxes does no sympy work.

Numbers are enclosed exactly: an Integer is an exact ball, a Rational ``p/q`` is
``arb(p) / arb(q)``, ``pi`` is ``arb.pi()``, a sympy Float is converted to the exact rational
of its binary value. Nothing is ever parsed from a string.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction

import flint
import numpy as np
import sympy
from flint import arb

from romsynth.bounds import _arbmath as am
from romsynth.bounds import affine as aff
from romsynth.bounds.affine import Affine

__all__ = [
    "FloatFunction",
    "IntervalProgram",
    "UnsupportedExpressionError",
    "compile_interval",
    "constant_ball",
    "constant_interval",
    "float_function",
    "number_ball",
]

_ZERO = arb(0)
_TWO_OVER_SQRT_PI = 2 / arb.pi().sqrt()


class UnsupportedExpressionError(ValueError):
    """Raised when an expression contains a node the ball compiler cannot enclose."""


BallFn = Callable[..., arb]
AffineFn = Callable[..., Affine]
Op = tuple[int, BallFn, AffineFn, tuple[int, ...]]


def _neg(f: Callable[[arb], arb]) -> Callable[[arb], arb]:
    return lambda x: -f(x)


def _one_minus_square(x: arb) -> arb:
    return 1 - am.int_pow(x, 2)


def _one_plus_square(x: arb) -> arb:
    return 1 + am.int_pow(x, 2)


# Ball function and the ball enclosure of its derivative (None: no linearisation).
_UNARY: dict[type, tuple[Callable[[arb], arb], Callable[[arb], arb] | None]] = {
    sympy.sin: (am.sin, am.cos),
    sympy.cos: (am.cos, _neg(am.sin)),
    sympy.tan: (am.tan, lambda x: _one_plus_square(am.tan(x))),
    sympy.exp: (am.exp, am.exp),
    sympy.log: (am.log, lambda x: am.int_pow(x, -1)),
    sympy.sinh: (am.sinh, am.cosh),
    sympy.cosh: (am.cosh, am.sinh),
    sympy.tanh: (am.tanh, lambda x: _one_minus_square(am.tanh(x))),
    sympy.atan: (am.atan, lambda x: am.int_pow(_one_plus_square(x), -1)),
    sympy.asin: (am.asin, lambda x: am.rational_pow(_one_minus_square(x), -1, 2)),
    sympy.acos: (am.acos, _neg(lambda x: am.rational_pow(_one_minus_square(x), -1, 2))),
    sympy.asinh: (am.asinh, lambda x: am.rational_pow(_one_plus_square(x), -1, 2)),
    sympy.acosh: (am.acosh, lambda x: am.rational_pow(am.int_pow(x, 2) - 1, -1, 2)),
    sympy.atanh: (am.atanh, lambda x: am.int_pow(_one_minus_square(x), -1)),
    sympy.sign: (am.sign, None),
    sympy.erf: (am.erf, lambda x: _TWO_OVER_SQRT_PI * am.exp(-am.int_pow(x, 2))),
    sympy.erfc: (am.erfc, lambda x: -_TWO_OVER_SQRT_PI * am.exp(-am.int_pow(x, 2))),
}


def _sq(x: arb) -> arb:
    return am.int_pow(x, 2)


# Second derivative (ball function) and, where it has a closed form, the point t in [a, b]
# where f'(t) equals a given slope (floats; any t is sound, the right one is tight).
# Used by the secant linearisation of affine arithmetic where f'' has a sign.
Tangent = Callable[[float, float, float], float]
_CURVATURE: dict[type, tuple[Callable[[arb], arb], Tangent | None]] = {
    sympy.sin: (_neg(am.sin), None),
    sympy.cos: (_neg(am.cos), None),
    sympy.tan: (lambda x: 2 * am.tan(x) * _one_plus_square(am.tan(x)), None),
    sympy.exp: (am.exp, lambda s, a, b: math.log(s)),
    sympy.log: (lambda x: -am.int_pow(x, -2), lambda s, a, b: 1 / s),
    sympy.sinh: (am.sinh, lambda s, a, b: math.copysign(math.acosh(max(s, 1.0)), a + b)),
    sympy.cosh: (am.cosh, lambda s, a, b: math.asinh(s)),
    sympy.tanh: (
        lambda x: -2 * am.tanh(x) * _one_minus_square(am.tanh(x)),
        lambda s, a, b: math.copysign(math.atanh(math.sqrt(max(1 - s, 0.0))), a + b),
    ),
    sympy.atan: (
        lambda x: -2 * x * am.int_pow(_one_plus_square(x), -2),
        lambda s, a, b: math.copysign(math.sqrt(max(1 / s - 1, 0.0)), a + b),
    ),
    sympy.asin: (lambda x: x * am.rational_pow(_one_minus_square(x), -3, 2), None),
    sympy.acos: (lambda x: -x * am.rational_pow(_one_minus_square(x), -3, 2), None),
    sympy.asinh: (lambda x: -x * am.rational_pow(_one_plus_square(x), -3, 2), None),
    sympy.acosh: (lambda x: -x * am.rational_pow(_sq(x) - 1, -3, 2), None),
    sympy.atanh: (lambda x: 2 * x * am.int_pow(_one_minus_square(x), -2), None),
    sympy.erf: (lambda x: -2 * x * _TWO_OVER_SQRT_PI * am.exp(-_sq(x)), None),
    sympy.erfc: (lambda x: 2 * x * _TWO_OVER_SQRT_PI * am.exp(-_sq(x)), None),
}


def _power_tangent(e: float) -> Callable[[float, float, float], float]:
    """``t`` with ``e t**(e - 1) = s`` on the side of zero where ``[a, b]`` lies."""

    def tangent(s: float, a: float, b: float) -> float:
        root = abs(s / e) ** (1 / (e - 1))
        return root if a + b > 0 else -root

    return tangent


_NARY: dict[type, tuple[BallFn, AffineFn]] = {
    sympy.Add: (am.add, aff.add),
    sympy.Mul: (am.mul, aff.mul),
    sympy.Max: (am.max_, aff.max_),
    sympy.Min: (am.min_, aff.min_),
}

# Functions whose value is nonnegative wherever it is defined.
_NONNEG_RESULT = (sympy.exp, sympy.cosh, sympy.acos, sympy.erfc)

# Reciprocal trigonometric functions, compiled through their definitions.
_REWRITE: dict[type, Callable[[sympy.Expr], sympy.Expr]] = {
    sympy.sec: lambda u: 1 / sympy.cos(u),
    sympy.csc: lambda u: 1 / sympy.sin(u),
    sympy.cot: lambda u: sympy.cos(u) / sympy.sin(u),
}

_NUMBER_SYMBOLS: dict[type, Callable[[], arb]] = {
    type(sympy.pi): arb.pi,
    type(sympy.E): arb.const_e,
    type(sympy.EulerGamma): arb.const_euler,
    type(sympy.Catalan): arb.const_catalan,
}


def number_ball(value: sympy.Expr) -> arb:
    """Return a ball enclosing a sympy number exactly (no float round trip)."""
    if isinstance(value, sympy.Float):
        value = sympy.Rational(value)
    if isinstance(value, sympy.Rational):
        if value.q == 1:
            return arb(int(value.p))
        return arb(int(value.p)) / arb(int(value.q))
    factory = _NUMBER_SYMBOLS.get(type(value))
    if factory is None:
        raise UnsupportedExpressionError(f"cannot enclose the number {value!r}")
    return factory()


def _unary_affine(
    f: Callable[[arb], arb],
    df: Callable[[arb], arb] | None,
    d2f: Callable[[arb], arb] | None = None,
    tangent: Callable[[float, float, float], float] | None = None,
) -> AffineFn:
    return functools.partial(aff.unary, f, df, d2f=d2f, tangent=tangent)


def _affine_of(func: type) -> AffineFn:
    f, df = _UNARY[func]
    d2f, tangent = _CURVATURE.get(func, (None, None))
    return _unary_affine(f, df, d2f, tangent)


def _collapse(ball_fn: BallFn) -> AffineFn:
    """Affine version of a function evaluated on ranges only (discontinuous functions)."""

    def apply(*xs: Affine) -> Affine:
        return Affine.from_ball(ball_fn(*[x.rng for x in xs]), len(xs[0].coefs))

    return apply


def _int_pow_ops(n: int) -> tuple[BallFn, AffineFn]:
    ball = functools.partial(am.int_pow, n=n)
    if n == 2:
        return ball, aff.square
    if n in (0, 1):
        return ball, _unary_affine(ball, lambda x: n * am.int_pow(x, n - 1))
    return ball, _unary_affine(
        ball,
        lambda x: n * am.int_pow(x, n - 1),
        lambda x: n * (n - 1) * am.int_pow(x, n - 2),
        _power_tangent(float(n)),
    )


def _rational_pow_ops(p: int, q: int, clip: bool) -> tuple[BallFn, AffineFn]:
    def prepare(x: arb) -> arb:
        return am.nonnegative(x) if clip else x

    def ball(x: arb) -> arb:
        return am.rational_pow(prepare(x), p, q)

    def slope(x: arb) -> arb:
        return arb(p) / arb(q) * am.rational_pow(prepare(x), p - q, q)

    def curvature(x: arb) -> arb:
        # with the clip the function is max(x, 0)**(p/q): its curvature is that of the
        # power only where x >= 0, so a span reaching below zero gets no secant form
        if clip and not x.lower() >= 0:
            return am.nan()
        return arb(p) * arb(p - q) / arb(q * q) * am.rational_pow(x, p - 2 * q, q)

    return ball, _unary_affine(ball, slope, curvature, _power_tangent(p / q))


class _Builder:
    """Walks sympy trees into register operations, with memoisation and constant folding."""

    def __init__(self, symbols: Sequence[sympy.Symbol]) -> None:
        self.index = {s: i for i, s in enumerate(symbols)}
        self.template: list[arb | None] = [None] * len(symbols)
        self.nonneg: list[bool] = [False] * len(symbols)
        self.ops: list[Op] = []
        self.memo: dict[sympy.Basic, int] = {}

    def constant(self, value: arb, nonneg: bool) -> int:
        self.template.append(value)
        self.nonneg.append(nonneg)
        return len(self.template) - 1

    def emit(self, fns: tuple[BallFn, AffineFn], args: tuple[int, ...], nonneg: bool) -> int:
        ball_fn, affine_fn = fns
        if all(self.template[a] is not None for a in args):
            value = ball_fn(*[self.template[a] for a in args])
            return self.constant(value, nonneg or bool(value.is_finite() and value >= 0))
        self.template.append(None)
        self.nonneg.append(nonneg)
        dest = len(self.template) - 1
        self.ops.append((dest, ball_fn, affine_fn, args))
        return dest

    def build(self, expr: sympy.Basic) -> int:
        if expr in self.memo:
            return self.memo[expr]
        reg = self._build_node(expr)
        self.memo[expr] = reg
        return reg

    def _build_node(self, expr: sympy.Basic) -> int:
        if isinstance(expr, sympy.Symbol):
            if expr not in self.index:
                raise UnsupportedExpressionError(
                    f"symbol {expr} (assumptions {expr.assumptions0}) is not a box symbol"
                )
            return self.index[expr]
        if expr.is_Number or isinstance(expr, sympy.NumberSymbol):
            if expr.is_finite is False or expr is sympy.nan:
                raise UnsupportedExpressionError(f"expression contains {expr}")
            value = number_ball(expr)
            return self.constant(value, bool(value >= 0))
        if isinstance(expr, sympy.Pow):
            return self._build_pow(expr)
        if isinstance(expr, sympy.Heaviside):
            return self._build_heaviside(expr)
        return self._build_function(expr)

    def _build_function(self, expr: sympy.Basic) -> int:
        func, n_args = expr.func, len(expr.args)
        if func in _REWRITE and n_args == 1:
            return self.build(_REWRITE[func](expr.args[0]))
        supported = (
            ((func in _UNARY or func is sympy.Abs) and n_args == 1)
            or (func is sympy.atan2 and n_args == 2)
            or func in _NARY
        )
        if not supported:
            text = str(expr)
            text = text if len(text) <= 80 else text[:77] + "..."
            raise UnsupportedExpressionError(f"unsupported node {func.__name__} in {text}")
        args = tuple(self.build(a) for a in expr.args)
        if func is sympy.Abs:
            return self.emit((am.abs_, aff.abs_), args, True)
        if func in _UNARY:
            return self.emit((_UNARY[func][0], _affine_of(func)), args, func in _NONNEG_RESULT)
        if func is sympy.atan2:
            return self.emit((am.atan2, _collapse(am.atan2)), args, False)
        flags = [self.nonneg[a] for a in args]
        nonneg = {
            sympy.Add: all(flags),
            sympy.Mul: all(flags),
            sympy.Max: any(flags),
            sympy.Min: all(flags),
        }[func]
        return self.emit(_NARY[func], args, nonneg)

    def _build_heaviside(self, expr: sympy.Basic) -> int:
        at_zero = expr.args[1] if len(expr.args) > 1 else sympy.Rational(1, 2)
        if not at_zero.is_Number or not 0 <= at_zero <= 1:
            raise UnsupportedExpressionError(f"Heaviside value at zero {at_zero} unsupported")
        h0 = number_ball(at_zero)

        def ball(x: arb) -> arb:
            return am.heaviside(x, h0)

        arg = self.build(expr.args[0])
        return self.emit((ball, _collapse(ball)), (arg,), True)

    def _build_pow(self, expr: sympy.Pow) -> int:
        base_expr, exponent = expr.args
        base = self.build(base_expr)
        nonneg = self.nonneg[base]
        if isinstance(exponent, sympy.Integer):
            n = int(exponent)
            return self.emit(_int_pow_ops(n), (base,), nonneg or n % 2 == 0)
        if isinstance(exponent, sympy.Rational):
            p, q = int(exponent.p), int(exponent.q)
            return self.emit(_rational_pow_ops(p, q, clip=nonneg), (base,), True)
        # General power b**e = exp(e log b), defined here for b > 0 only.
        log_ops = (am.log, _affine_of(sympy.log))
        exp_ops = (am.exp, _affine_of(sympy.exp))
        log_base = self.emit(log_ops, (base,), False)
        product = self.emit(_NARY[sympy.Mul], (self.build(exponent), log_base), False)
        return self.emit(exp_ops, (product,), True)


@dataclass(frozen=True)
class IntervalProgram:
    """A compiled list of operations evaluating several expressions at once.

    Attributes
    ----------
    n_inputs : int
        Number of inputs (one per box symbol, in box order).
    template : tuple
        Initial register file: folded constants in their slots, ``None`` elsewhere.
    ops : tuple
        ``(destination, ball function, affine function, argument registers)``.
    outputs : tuple[int, ...]
        Registers holding the outputs, in the order of the compiled expressions.
    """

    n_inputs: int
    template: tuple[arb | None, ...]
    ops: tuple[Op, ...]
    outputs: tuple[int, ...]

    def __call__(self, inputs: Sequence[arb], ops: Sequence[Op] | None = None) -> list[arb | None]:
        """Evaluate on input balls (natural ball arithmetic); outputs enclose the ranges.

        ``ops`` restricts the evaluation to a subset of the operations (those that some
        outputs need, :meth:`ops_for`); the other outputs are then None.
        """
        regs = list(self.template)
        regs[: self.n_inputs] = inputs
        for dest, fn, _, args in self.ops if ops is None else ops:
            regs[dest] = fn(*[regs[a] for a in args])
        return [regs[o] for o in self.outputs]

    def affine(
        self, lower: Sequence[float], upper: Sequence[float], ops: Sequence[Op] | None = None
    ) -> list[Affine | None]:
        """Evaluate in affine arithmetic over the box ``[lower, upper]`` (``ops``: as above)."""
        d = self.n_inputs
        regs = list(self._constant_forms())
        regs[:d] = Affine.inputs(lower, upper)
        for dest, _, fn, args in self.ops if ops is None else ops:
            regs[dest] = fn(*[regs[a] for a in args])
        return [regs[o] for o in self.outputs]

    def _constant_forms(self) -> tuple[Affine | None, ...]:
        """The folded constants as affine forms (built once; forms are never mutated
        after construction, so they are shared between evaluations)."""
        cached = self.__dict__.get("_constants")
        if cached is None:
            d = self.n_inputs
            cached = tuple(None if c is None else Affine.constant(c, d) for c in self.template)
            object.__setattr__(self, "_constants", cached)
        return cached

    def ops_for(self, outputs: Sequence[int]) -> tuple[Op, ...]:
        """The operations (in program order) that the given outputs depend on."""
        needed = {self.outputs[k] for k in outputs}
        keep = [False] * len(self.ops)
        for k in range(len(self.ops) - 1, -1, -1):
            dest, _, _, args = self.ops[k]
            if dest in needed:
                keep[k] = True
                needed.update(args)
        return tuple(op for op, flag in zip(self.ops, keep, strict=True) if flag)


def compile_interval(
    exprs: Sequence[sympy.Expr], symbols: Sequence[sympy.Symbol]
) -> IntervalProgram:
    """Compile expressions into one program over ``symbols``.

    Parameters
    ----------
    exprs : sequence of sympy.Expr
        Already-built sympy expressions (never strings).
    symbols : sequence of sympy.Symbol
        Input symbols; every free symbol of ``exprs`` must be one of them.

    Returns
    -------
    IntervalProgram

    Raises
    ------
    UnsupportedExpressionError
        For nodes that cannot be enclosed or symbols outside ``symbols``.
    """
    for e in exprs:
        if not isinstance(e, sympy.Basic):
            raise TypeError(f"expected a sympy expression, got {type(e).__name__}")
    builder = _Builder(symbols)
    outputs = tuple(builder.build(e) for e in exprs)
    return IntervalProgram(
        n_inputs=len(symbols),
        template=tuple(builder.template),
        ops=tuple(builder.ops),
        outputs=outputs,
    )


def constant_ball(expr: sympy.Basic) -> arb:
    """Ball enclosing a constant sympy expression (``pi/4``, ``sqrt(2)``, ``Rational(1, 3)``).

    Raises
    ------
    UnsupportedExpressionError
        When ``expr`` has free symbols or unsupported nodes.
    """
    if not isinstance(expr, sympy.Basic):
        raise TypeError(f"expected a sympy expression, got {type(expr).__name__}")
    if expr.free_symbols:
        raise UnsupportedExpressionError(f"{expr} is not a constant")
    return compile_interval([expr], ())([])[0]


#: The relative accuracy (bits) a constant's enclosure must reach, and the precisions tried.
CONSTANT_ACCURACY = 200
_CONSTANT_PRECISIONS = (256, 1024, 4096)


def constant_interval(expr: sympy.Basic) -> tuple[Fraction, Fraction]:
    """Rationals ``lo <= expr <= hi`` for a real constant (``sqrt(10)``, ``pi/4``).

    The ball of :func:`constant_ball`, its endpoints read exactly (an arb endpoint is a
    dyadic rational), so the enclosure is rigorous. The precision is raised (256, 1024,
    4096 bits) until the ball is accurate to :data:`CONSTANT_ACCURACY` bits relative to
    the value, so an enclosure never reaches past 0 for a non-zero constant (a difference
    that cancels, such as pi minus 80 of its digits); a constant that does not reach it is
    refused. A rational gives ``lo == hi``.
    """
    if isinstance(expr, sympy.Rational):
        value = Fraction(int(expr.p), int(expr.q))
        return value, value
    old = flint.ctx.prec
    try:
        for bits in _CONSTANT_PRECISIONS:
            flint.ctx.prec = bits  # endpoints read at the same precision (exact dyadics)
            ball = constant_ball(expr)
            if ball.is_finite() and ball.rel_accuracy_bits() >= CONSTANT_ACCURACY:
                return _dyadic(ball.lower()), _dyadic(ball.upper())
    finally:
        flint.ctx.prec = old
    raise UnsupportedExpressionError(
        f"{expr} cannot be enclosed to {CONSTANT_ACCURACY} bits (zero, or too close to it)"
    )


def _dyadic(point: arb) -> Fraction:
    man, exp = point.man_exp()
    man, exp = int(man), int(exp)
    return Fraction(man * 2**exp) if exp >= 0 else Fraction(man, 2**-exp)


class FloatFunction:
    """Vectorised float evaluation of several expressions (for sampling, not for proofs).

    Parameters
    ----------
    exprs : sequence of sympy.Expr
        Expressions to evaluate.
    symbols : sequence of sympy.Symbol
        Input symbols, in the column order of the points passed to ``__call__``.
    """

    def __init__(self, exprs: Sequence[sympy.Expr], symbols: Sequence[sympy.Symbol]) -> None:
        self.n_outputs = len(exprs)
        # Common subexpression elimination: the printed code of a large expression DAG (a
        # Jacobian of a filter) is otherwise the expanded tree, slow to build and to run.
        # scipy supplies the special functions (erf, erfc) that plain numpy lacks.
        self._fn = sympy.lambdify(
            tuple(symbols), list(exprs), modules=["numpy", "scipy"], cse=True, dummify=True
        )

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Evaluate at ``points`` of shape ``(N, d)``; returns ``(N, k)``, NaN where undefined."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        n = points.shape[0]
        with np.errstate(all="ignore"):
            values = self._fn(*points.T)
            columns = [_as_real_column(v, n) for v in values]
        if not columns:
            return np.empty((n, 0))
        return np.stack(columns, axis=1)


@functools.lru_cache(maxsize=64)
def float_function(
    exprs: tuple[sympy.Expr, ...], symbols: tuple[sympy.Symbol, ...]
) -> FloatFunction:
    """Cached :class:`FloatFunction` constructor."""
    return FloatFunction(exprs, symbols)


def _as_real_column(value: object, n: int) -> np.ndarray:
    array = np.asarray(value)
    if np.iscomplexobj(array):
        array = np.where(np.abs(array.imag) == 0, array.real, np.nan)
    return np.broadcast_to(array.astype(float), (n,)).copy()
