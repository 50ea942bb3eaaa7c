"""An independent, deliberately simple sound evaluator for ``romsynth verify``.

``romsynth verify`` must not trust the bounder that produced a certificate
(:mod:`romsynth.bounds`): a bug there would otherwise be confirmed by the very code that
is supposed to check it. This module re-implements what verify needs from scratch, with no
import from ``romsynth.bounds`` (nor from synthesis, certify, theorem, exact or any
solver), and is kept small enough to be read in one sitting:

1. :func:`compile_exprs` turns sympy expressions into one Python function over arb balls
   (python-flint), after common-subexpression elimination. Every operation is arb's
   rigorous ball operation, or is built here from exact ball endpoints (integer powers,
   ``Abs``, square roots), so the returned ball contains the value of the expression at
   every point of the input balls. Where the expression is undefined on part of a ball
   (a denominator ball containing 0, a ``log`` argument ball not positive) the ball is
   indeterminate (``nan``) and the box gets no bound.
2. The same compiled code runs over Taylor models on boxes (``compile_exprs(...,
   affine=True)``, the Taylor-model section): each quantity is a polynomial of degree 2
   (degree 1 beyond three box dimensions) in the box's normalised variables with ball
   coefficients, every truncation, linearisation (Taylor's theorem with a Lagrange
   remainder from arb's rigorous power series) and rounding error folded into its
   constant ball, and a plain ball range carried alongside and intersected with the
   model's range. The overestimation of the huge expressions verify meets (a smooth
   safety filter and its Jacobian) then shrinks with the cube of the box width
   (first-order dependency effects cancel exactly) instead of linearly. Norms are bounded
   from the model of sum_i v_i^2, spectral norms of 2-column (2-row) matrices from the
   model of the largest eigenvalue of the 2x2 Gram matrix, so the entries' correlation
   is kept.
3. A best-first branch and bound over boxes (:func:`sup`, :func:`inf`, :func:`sup_abs`,
   :func:`sup_norm`, :func:`sup_spectral_norm`): the box with the largest rigorous upper
   bound is bisected along its widest dimension (relative to the initial width); the
   result is the maximum of the remaining boxes' upper bounds, rounded up to a rational.
   With a ``target`` the alternative forms of a box are tried in turn only until its
   bound is below the target.

Sets. ``box`` maps each symbol to ``(lo, hi)`` with exact (rational) endpoints.
``region=(h, cbar)`` restricts to ``{y in box : h(y) >= -cbar}``: a box is dropped only
when the rigorous upper bound of ``h`` over it is below ``-cbar``. ``ellipsoid=(z, P,
level)`` adds the variables ``z`` ranging over ``{z'Pz <= level}``: with the exact
rational factorisation ``P = L D L'`` and ``v = L'z``, the set is ``{sum D_i v_i^2 <=
level}``, covered by the rational box ``|v_i| <= s_i``, ``s_i >= sqrt(level / D_i)``;
``z = L'^{-1} v`` is applied to the balls (exact rational coefficients), and a box is
dropped when the exact rational lower bound of ``sum D_i v_i^2`` over it exceeds
``level``.

Sampled values. Besides the rigorous upper bound the search reports ``sampled``: the best
value at a sample point (box centres, a few random rational points) that lies in the set
(membership checked rigorously: exact rationals for the ellipsoid, the arb lower bound of
``h`` at the point for the region). For :func:`sup`/:func:`sup_abs`/:func:`sup_norm` it is
the lower end of the point's ball, so ``sampled <= sup`` rigorously (up to the final
float rounding); for the spectral norm it is a float SVD of the point's midpoint matrix.

Square roots and fractional powers use the real-domain convention: ``sqrt`` of a ball
that straddles 0 encloses the square roots of its non-negative part (the expressions come
from real-valued problems, where a radicand is non-negative wherever the quantity is
defined; the ball's negative part is an artefact of ball arithmetic, e.g. ``x*x`` on
``[-1, 1]``). A ball entirely below 0 gives no bound. ``log`` needs a positive ball.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp
from flint import arb, arb_series, ctx, fmpq, fmpq_mat

from romsynth.verify.rational import fq as _fq
from romsynth.verify.rational import positive_definite

__all__ = [
    "Bound",
    "LowerBound",
    "Program",
    "compile_exprs",
    "enclosing_interval",
    "inf",
    "sup",
    "sup_abs",
    "sup_norm",
    "sup_spectral_norm",
]

PREC = 64  # working precision in bits; soundness comes from arb's radii, not from this
DEFAULT_MAX_BOXES = 6000
DEFAULT_REL_TOL = 1e-3
DEFAULT_ABS_TOL = 1e-12  # the gap test: upper - sampled <= max(rel_tol |sampled|, abs_tol)
_RANDOM_SAMPLES = 32
_RANDOM_BITS = 20
_MIN_RELATIVE_WIDTH = fmpq(1, 2**40)  # boxes narrower than this (relative) are final


def _expr(value: object) -> sp.Basic:
    """A sympy object from a sympy object or a Python number: never from text (the
    expressions verify bounds are built by the problem reader, not parsed here)."""
    if isinstance(value, str):
        raise TypeError("enclose takes sympy expressions or numbers, never text")
    if isinstance(value, sp.Basic | sp.MatrixBase):
        return value
    return sp.sympify(value, strict=True)


@contextmanager
def _precision(bits: int = PREC):
    old = ctx.prec
    ctx.prec = bits
    try:
        yield
    finally:
        ctx.prec = old


# --------------------------------------------------------------------------- numbers
def _fraction(value: object) -> Fraction:
    """An exact rational from a Fraction, int, float (binary value), fmpq or sympy number."""
    if isinstance(value, Fraction):
        return value
    if isinstance(value, bool):
        raise TypeError(f"not a number: {value!r}")
    if isinstance(value, int):
        return Fraction(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"not a finite number: {value!r}")
        return Fraction(value)
    if isinstance(value, fmpq):
        return Fraction(int(value.p), int(value.q))
    expr = _expr(value)
    if expr.is_Rational:
        return Fraction(int(expr.p), int(expr.q))
    if expr.is_Float:
        r = sp.Rational(expr)  # exact: the Float's binary value
        return Fraction(int(r.p), int(r.q))
    raise ValueError(f"not an exact rational number: {value!r}")


def _frac(value: fmpq) -> Fraction:
    return Fraction(int(value.p), int(value.q))


def _exact(a: arb) -> fmpq:
    """The exact value of an exact finite arb (an endpoint)."""
    man, exp = a.man_exp()
    exp = int(exp)
    return fmpq(man * 2**exp) if exp >= 0 else fmpq(man, 2**-exp)


def _upper(a: arb) -> fmpq | None:
    """A rational >= every point of the ball, None when the ball is not finite."""
    if not a.is_finite():
        return None
    return _exact(a.upper())


def _lower(a: arb) -> fmpq | None:
    if not a.is_finite():
        return None
    return _exact(a.lower())


def _sqrt_up(value: fmpq, bits: int = 64) -> fmpq:
    """A rational >= sqrt(value) (value >= 0), within 2^-bits."""
    if value <= 0:
        return fmpq(0)
    scale = 2**bits
    root = fmpq(math.isqrt(int(value.p) * scale * scale // int(value.q)) + 1, scale)
    assert root * root >= value
    return root


def enclosing_interval(value: object, bits: int = PREC) -> tuple[Fraction, Fraction]:
    """Rationals lo <= value <= hi for a real constant (lo = hi = value when rational).

    For box endpoints given as exact sympy constants (sqrt(2), pi/4, ...): the box that
    uses them is then a (slightly) larger box, so a sup over it is still an upper bound.
    """
    try:
        exact = _fraction(value)
    except (ValueError, TypeError, sp.SympifyError):
        exact = None
    if exact is not None:
        return exact, exact
    with _precision(bits):  # the endpoints are read at the same precision (exact dyadics)
        ball = _constant(_expr(value))
        if not ball.is_finite():
            raise ValueError(f"cannot enclose {value!r}")
        return _frac(_exact(ball.lower())), _frac(_exact(ball.upper()))


# ------------------------------------------------------------------ ball primitives
_NAN = arb("nan")


def _hull(lo: arb, hi: arb) -> arb:
    """A ball containing both balls (hence every point between them)."""
    return lo.union(hi)


def _abs(x: arb) -> arb:
    if not x.is_finite():
        return _NAN
    return _hull(x.abs_lower(), x.abs_upper())


def _ipow(x: arb, n: int) -> arb:
    """x**n for an integer n >= 0 from the exact endpoints (monotone pieces)."""
    if n == 0:
        return arb(1)
    if n == 1:
        return x
    if not x.is_finite():
        return _NAN
    if n % 2 == 0:
        return _hull(x.abs_lower() ** n, x.abs_upper() ** n)
    return _hull(x.lower() ** n, x.upper() ** n)


def _pow_int(x: arb, n: int) -> arb:
    if n >= 0:
        return _ipow(x, n)
    return 1 / _ipow(x, -n)  # arb gives nan for a denominator ball containing 0


def _sqrt(x: arb) -> arb:
    """Real-domain square root (module docstring): the non-negative part of the ball."""
    if not x.is_finite() or x.upper() < 0:
        return _NAN
    if x.lower() >= 0:
        return x.sqrt()
    return _hull(arb(0), x.upper().sqrt())


def _pow_rational(x: arb, p: int, q: int) -> arb:
    """x**(p/q), q >= 2, real-domain convention for a ball touching 0 (module docstring)."""
    if q == 2:
        return _pow_int(_sqrt(x), p)
    if not x.is_finite() or x.upper() < 0:
        return _NAN
    e = arb(fmpq(p, q))
    if x.lower() > 0:
        return (e * x.log()).exp()
    if p < 0:
        return _NAN  # the ball reaches 0: a negative power is unbounded there
    top = x.upper()
    return _hull(arb(0), (e * top.log()).exp()) if top > 0 else arb(0)


def _sqrt_strict(x: arb) -> arb:
    """sqrt on a ball inside (0, inf) only (``compile_exprs(strict=True)``)."""
    if not x.is_finite() or not x.lower() > 0:
        return _NAN
    return x.sqrt()


def _pow_rational_strict(x: arb, p: int, q: int) -> arb:
    if not x.is_finite() or not x.lower() > 0:
        return _NAN
    return _pow_rational(x, p, q)


def _pow_general(x: arb, e: arb) -> arb:
    return (e * _log(x)).exp()


def _log(x: arb) -> arb:
    if not x.is_finite() or not x.lower() > 0:
        return _NAN
    return x.log()


def _max(*args: arb) -> arb:
    out = args[0]
    for a in args[1:]:
        out = out.max(a)
    return out


def _min(*args: arb) -> arb:
    out = args[0]
    for a in args[1:]:
        out = out.min(a)
    return out


def _heaviside(x: arb, at_zero: arb) -> arb:
    if not x.is_finite():
        return _NAN
    if x.lower() > 0:
        return arb(1)
    if x.upper() < 0:
        return arb(0)
    out = _hull(arb(0), arb(1))
    return _hull(out, at_zero) if at_zero.is_finite() else _NAN


def _sign(x: arb) -> arb:
    if not x.is_finite():
        return _NAN
    if x.lower() > 0:
        return arb(1)
    if x.upper() < 0:
        return arb(-1)
    return _hull(arb(-1), arb(1))


def _atan2(y: arb, x: arb) -> arb:
    return arb.atan2(y, x)


_METHODS: dict[type, str] = {
    sp.exp: "exp",
    sp.sin: "sin",
    sp.cos: "cos",
    sp.tan: "tan",
    sp.atan: "atan",
    sp.asin: "asin",
    sp.acos: "acos",
    sp.sinh: "sinh",
    sp.cosh: "cosh",
    sp.tanh: "tanh",
    sp.asinh: "asinh",
    sp.acosh: "acosh",
    sp.atanh: "atanh",
    sp.erf: "erf",
    sp.erfc: "erfc",
}
_HELPERS = {
    "_abs": _abs,
    "_ipow": _pow_int,
    "_sqrt": _sqrt,
    "_rpow": _pow_rational,
    "_gpow": _pow_general,
    "_log": _log,
    "_max": _max,
    "_min": _min,
    "_heaviside": _heaviside,
    "_sign": _sign,
    "_atan2": _atan2,
}
# compile_exprs(strict=True): fractional powers only on positive balls
_STRICT_HELPERS = dict(_HELPERS, _sqrt=_sqrt_strict, _rpow=_pow_rational_strict)


def _meet(a: arb, b: arb) -> arb:
    """The intersection of two enclosures of the same value (a non-finite one is ignored)."""
    if not b.is_finite():
        return a
    if not a.is_finite():
        return b
    try:
        return a.intersection(b)
    except ValueError as exc:  # both enclose the same value: disjoint is a contradiction
        raise ValueError(
            "two enclosures of the same value are disjoint: alternative forms are provably "
            "different"
        ) from exc


# ------------------------------------------------------------------ Taylor models
# A Taylor model over a box: the box is x_j = m_j + h_j t_j with t in [-1, 1]^n (m, h exact
# rationals); a quantity q is a polynomial of degree 2 (degree 1 when n > _QUAD_MAX_DIMS)
# in t with ball coefficients,
#
#     q(x(t)) in C + sum_j L_j t_j + sum_{j <= k} Q_jk t_j t_k   for every t in [-1, 1]^n,
#
# read pointwise: at each point the value is that polynomial for SOME members of the balls
# (which may depend on t). Every truncation, linearisation and rounding error is folded
# into the radius of the constant ball C. Each node also carries ``b``, a ball enclosing q
# over the whole box by plain ball arithmetic; the range of the model is intersected with
# it before every nonlinear operation and at the outputs.
#
# Operations (each sound pointwise, by the membership rule of ball arithmetic):
#   sum, scaling by a ball: coefficient-wise.
#   product: the exact product of the two polynomials, its terms of degree > 2 (> 1) bounded
#     on the box and added to C: |L| <= sum |L_j|, |Q| <= sum |Q_jk| (|t_j| <= 1), so the
#     degree 3-4 part lies in [-R, R], R = |L||Q'| + |L'||Q| + |Q||Q'|; at degree 1 the part
#     L L' lies in sum_j L_j L'_j [0, 1] + [-1, 1] sum_{j != k} |L_j| |L'_k|.
#   phi(q), phi smooth on X (X = the intersection of b with the range of the model, which
#     contains every value of q on the box): Taylor's theorem at x0 = the exact midpoint of
#     X with the Lagrange remainder,
#         phi(q) = sum_{i <= d} phi_i(x0) (q - x0)^i + phi_{d+1}(xi) (q - x0)^{d+1},  xi in X,
#     (phi_i = phi^(i)/i!, from arb's rigorous power series at the point x0 and at the
#     ball X), with (q - x0)^2 the model product and (q - x0)^{d+1} in [-rho^{d+1},
#     rho^{d+1}] ([0, rho^2] for d = 1), rho = rad X. Used only where phi is smooth on all
#     of X (X inside the open domain, every series coefficient finite); otherwise, and for
#     Abs/Max/Min/sign/Heaviside/atan2 away from a smooth piece, the result is the constant
#     model C = phi(X).
# The inputs are exact: C = m_j, L_j = h_j (ellipsoid variables z = L'^{-1} v are the
# corresponding exact linear combinations of the models of v).

_QUAD_MAX_DIMS = 3  # degree-2 models up to this many box dimensions, degree 1 beyond
_UNIT = arb(0).union(arb(1))  # the ball [0, 1] (exact: midpoint and radius 1/2)
_PAIRS: dict[int, tuple[tuple[int, int], ...]] = {}


def _pairs(n: int) -> tuple[tuple[int, int], ...]:
    """The degree-2 monomials t_j t_k (j <= k) of n variables, in the order of ``Q``."""
    if n not in _PAIRS:
        _PAIRS[n] = tuple((j, k) for j in range(n) for k in range(j, n))
    return _PAIRS[n]


def _sum_abs(coefs) -> arb:
    total = arb(0)
    for a in coefs:
        total += a.abs_upper()
    return total


class _TM:
    """A node of the Taylor-model evaluator (section comment): ``c + L t + t'Q t``
    pointwise; ``l`` None for a constant, ``q`` None at degree 1; ``b`` a ball range."""

    __slots__ = ("b", "c", "l", "q")

    def __init__(self, c: arb, l, q, b: arb):
        self.c = c
        self.l = l
        self.q = q
        self.b = b

    # -- ranges ------------------------------------------------------------------
    def span(self) -> arb:
        """A ball containing the range of the model alone over the box.

        Per variable the exact range of L_j t + Q_jj t^2 on [-1, 1] (ball endpoints, and
        the vertex -L_j^2 / (4 Q_jj) when it may lie inside), the mixed terms by |Q_jk|.
        """
        if self.l is None:
            return self.c
        if self.q is None:
            return self.c + arb(0, _sum_abs(self.l).upper())
        total = self.c
        off = arb(0)
        n = len(self.l)
        for (j, k), qjk in zip(_pairs(n), self.q, strict=True):
            if j != k:
                off += qjk.abs_upper()
        for j, lj in enumerate(self.l):
            qjj = self.q[j * n - j * (j - 1) // 2]  # the index of (j, j) in _pairs(n)
            crude = arb(0, lj.abs_upper().upper()) + qjj * _UNIT
            piece = _hull(qjj - lj, qjj + lj)  # the values at t_j = -1 and t_j = 1
            if lj.abs_lower() <= 2 * qjj.abs_upper():  # the vertex may lie in [-1, 1]
                vertex = -_ipow(lj, 2) / (4 * qjj)
                piece = _hull(piece, vertex) if vertex.is_finite() else crude
            total += _meet(piece, crude)
        return total + arb(0, off.upper())

    def enclosure(self) -> arb:
        """A ball containing every value of the quantity on the box."""
        return _meet(self.b, self.span())

    # -- arithmetic --------------------------------------------------------------
    def __add__(self, o):
        if type(o) is not _TM:
            return _TM(self.c + o, self.l, self.q, self.b + o)
        if self.l is None:
            l, q = o.l, o.q
        elif o.l is None:
            l, q = self.l, self.q
        else:
            l = tuple(p + r for p, r in zip(self.l, o.l, strict=True))
            q = None if self.q is None else tuple(p + r for p, r in zip(self.q, o.q, strict=True))
        return _TM(self.c + o.c, l, q, self.b + o.b)

    __radd__ = __add__

    def _scale(self, k) -> _TM:
        if self.l is None:
            return _TM(self.c * k, None, None, self.b * k)
        q = None if self.q is None else tuple(p * k for p in self.q)
        return _TM(self.c * k, tuple(p * k for p in self.l), q, self.b * k)

    def __neg__(self):
        return self._scale(-1)

    def __sub__(self, o):
        return self + (-o)

    def __rsub__(self, o):
        return (-self) + o

    def __mul__(self, o):
        if type(o) is not _TM:
            return self._scale(o)
        if o.l is None:
            out = self._scale(o.c)
            out.b = self.b * o.b
            return out
        if self.l is None:
            out = o._scale(self.c)
            out.b = self.b * o.b
            return out
        a0, b0, la, lb = self.c, o.c, self.l, o.l
        l = tuple(a0 * y + b0 * x for x, y in zip(la, lb, strict=True))
        qa, qb = self.q, o.q
        if qa is None:  # degree 1
            diag = arb(0)
            cross = arb(0)
            for x, y in zip(la, lb, strict=True):
                diag += x * y
                cross += x.abs_upper() * y.abs_upper()
            off = (_sum_abs(la) * _sum_abs(lb) - cross).upper()  # sum_{j != k} |L_j||L'_k|
            return _TM(a0 * b0 + diag * _UNIT + arb(0, off), l, None, self.b * o.b)
        q = []
        for (j, k), x, y in zip(_pairs(len(la)), qa, qb, strict=True):
            cross = la[j] * lb[k] + la[k] * lb[j] if j != k else la[j] * lb[j]
            q.append(a0 * y + b0 * x + cross)
        sla, slb, sqa, sqb = _sum_abs(la), _sum_abs(lb), _sum_abs(qa), _sum_abs(qb)
        high = (sla * sqb + slb * sqa + sqa * sqb).upper()
        return _TM(a0 * b0 + arb(0, high), l, tuple(q), self.b * o.b)

    __rmul__ = __mul__

    def __truediv__(self, o):
        if type(o) is not _TM:
            return self._scale(1 / o)
        return self * _t_ipow(o, -1)

    def __rtruediv__(self, o):
        return _t_ipow(self, -1)._scale(o)

    # -- elementary functions (the names the compiler emits as methods) -----------
    def exp(self):
        return _t_smooth(self, "exp")

    def sin(self):
        return _t_smooth(self, "sin")

    def cos(self):
        return _t_smooth(self, "cos")

    def tan(self):
        return _t_smooth(self, "tan")

    def atan(self):
        return _t_smooth(self, "atan")

    def asin(self):
        return _t_smooth(self, "asin")

    def acos(self):
        return _t_smooth(self, "acos")

    def sinh(self):
        return _t_smooth(self, "sinh")

    def cosh(self):
        return _t_smooth(self, "cosh")

    def tanh(self):
        return _t_smooth(self, "tanh")

    def asinh(self):
        return _t_smooth(self, "asinh")

    def acosh(self):
        return _t_smooth(self, "acosh")

    def atanh(self):
        return _t_smooth(self, "atanh")

    def erf(self):
        return _t_smooth(self, "erf")

    def erfc(self):
        return _t_smooth(self, "erfc")


def _constant_node(value: arb) -> _TM:
    return _TM(value, None, None, value)


def _enc(x) -> arb:
    return x.enclosure() if type(x) is _TM else x


def _series(name: str, x: arb, n: int, arg=None) -> list[arb]:
    """phi^(i)(x)/i! for i < n, rigorous for every point of the ball x (arb power series)."""
    s = arb_series([x, 1], prec=n)
    if name in ("exp", "log", "sqrt", "sin", "cos", "tan", "atan", "asin", "acos", "erf", "erfc"):
        r = getattr(s, name)()
    elif name == "pow":  # s ** arg, arg an int or a ball (x > 0 then)
        r = s**arg
    elif name == "sinh":
        e = s.exp()
        r = (e - 1 / e) / 2
    elif name == "cosh":
        e = s.exp()
        r = (e + 1 / e) / 2
    elif name == "tanh":
        r = 1 - 2 / ((2 * s).exp() + 1)
    elif name == "asinh":
        r = (s + (s * s + 1).sqrt()).log()
    elif name == "acosh":
        r = (s + (s * s - 1).sqrt()).log()
    elif name == "atanh":
        r = ((1 + s).log() - (1 - s).log()) / 2
    else:
        raise NotImplementedError(name)
    coefs = list(r.coeffs())[:n]
    return coefs + [arb(0)] * (n - len(coefs))


def _in_domain(name: str, X: arb, arg=None) -> bool:
    """X inside the open set where phi is smooth (the series is then finite on X)."""
    if name in ("log", "sqrt"):
        return X.lower() > 0
    if name == "pow":
        if isinstance(arg, int):
            return arg >= 0 or X.lower() > 0 or X.upper() < 0
        return X.lower() > 0
    if name in ("asin", "acos", "atanh"):
        return X.lower() > -1 and X.upper() < 1
    if name == "acosh":
        return X.lower() > 1
    return True


def _taylor(x: _TM, X: arb, name: str, value: arb, arg=None) -> _TM:
    """phi(x) by Taylor's theorem at x0 = mid X (section comment); constant on failure."""
    if x.l is None or not value.is_finite() or not _in_domain(name, X, arg):
        return _constant_node(value)
    degree = 1 if x.q is None else 2
    x0 = X.mid()
    try:
        k = _series(name, x0, degree + 1, arg)
        d = _series(name, X, degree + 2, arg)[degree + 1]
    except (ValueError, ZeroDivisionError):  # e.g. a series division by a non-finite ball
        return _constant_node(value)
    if not (d.is_finite() and all(c.is_finite() for c in k)):
        return _constant_node(value)
    rho = X.rad()
    u = _TM(x.c - x0, x.l, x.q, X - x0)
    if degree == 1:
        out = u._scale(k[1]) + k[0]
        out.c += d * _hull(arb(0), rho * rho)
    else:
        out = u._scale(k[1]) + (u * u)._scale(k[2]) + k[0]
        out.c += d * arb(0, (rho * rho * rho).upper())
    out.b = value
    return out


def _ball_function(name: str, X: arb) -> arb:
    if name == "log":
        return _log(X)
    if name == "sqrt":
        return _sqrt(X)
    return getattr(X, name)()


def _t_smooth(x: _TM, name: str) -> _TM:
    X = x.enclosure()
    if not X.is_finite():
        return _constant_node(_NAN)
    return _taylor(x, X, name, _ball_function(name, X))


def _t_log(x):
    return _t_smooth(x, "log") if type(x) is _TM else _log(x)


def _t_sqrt(x):
    return _t_smooth(x, "sqrt") if type(x) is _TM else _sqrt(x)


def _t_ipow(x, n: int):
    """x**n for an integer n (0 not in X for n < 0)."""
    if type(x) is not _TM:
        return _pow_int(x, n)
    if n == 0:
        return arb(1)
    if n == 1:
        return x
    X = x.enclosure()
    if not X.is_finite():
        return _constant_node(_NAN)
    if n == 2 and x.l is not None:  # the model product: exact up to degree 2
        out = x * x
        out.b = _ipow(X, 2)
        return out
    return _taylor(x, X, "pow", _pow_int(X, n), n)


def _t_rpow(x, p: int, q: int):
    """x**(p/q), q >= 2: Taylor on X inside (0, inf), else the ball convention of _rpow."""
    if type(x) is not _TM:
        return _pow_rational(x, p, q)
    X = x.enclosure()
    if not X.is_finite():
        return _constant_node(_NAN)
    if q == 2 and p == 1:
        return _taylor(x, X, "sqrt", _pow_rational(X, p, q))
    return _taylor(x, X, "pow", _pow_rational(X, p, q), arb(fmpq(p, q)))


def _t_gpow(x, e):
    """x**e = exp(e log x) (x > 0), either possibly a node."""
    if type(x) is not _TM and type(e) is not _TM:
        return _pow_general(x, e)
    product = e * _t_log(x)
    return product.exp() if type(product) is _TM else _constant_node(product.exp())


def _t_abs(x):
    if type(x) is not _TM:
        return _abs(x)
    X = x.enclosure()
    if X.is_finite() and X.lower() >= 0:
        return x
    if X.is_finite() and X.upper() <= 0:
        return -x
    return _constant_node(_abs(X))


def _t_extreme(args, pick_max: bool):
    balls = [_enc(a) for a in args]
    if all(b.is_finite() for b in balls):
        for k, (a, b) in enumerate(zip(args, balls, strict=True)):
            others = balls[:k] + balls[k + 1 :]
            if pick_max and all(b.lower() >= o.upper() for o in others):
                return a
            if not pick_max and all(b.upper() <= o.lower() for o in others):
                return a
    return _constant_node(_max(*balls) if pick_max else _min(*balls))


def _t_max(*args):
    return _t_extreme(args, True)


def _t_min(*args):
    return _t_extreme(args, False)


def _t_heaviside(x, at_zero):
    return _constant_node(_heaviside(_enc(x), _enc(at_zero)))


def _t_sign(x):
    return _constant_node(_sign(_enc(x)))


def _t_atan2(y, x):
    return _constant_node(_atan2(_enc(y), _enc(x)))


_TM_HELPERS = {
    "_abs": _t_abs,
    "_ipow": _t_ipow,
    "_sqrt": _t_sqrt,
    "_rpow": _t_rpow,
    "_gpow": _t_gpow,
    "_log": _t_log,
    "_max": _t_max,
    "_min": _t_min,
    "_heaviside": _t_heaviside,
    "_sign": _t_sign,
    "_atan2": _t_atan2,
}


def _box_nodes(lo: Sequence[fmpq], hi: Sequence[fmpq]) -> list[_TM]:
    """The exact models x_j = m_j + h_j t_j of a box (t over its non-degenerate sides)."""
    dims = [j for j, (a, b) in enumerate(zip(lo, hi, strict=True)) if a != b]
    n = len(dims)
    zero = arb(0)
    quad = (zero,) * len(_pairs(n)) if 0 < n <= _QUAD_MAX_DIMS else None
    out = []
    for j, (a, b) in enumerate(zip(lo, hi, strict=True)):
        if a == b:
            out.append(_constant_node(arb(a)))
            continue
        l = [zero] * n
        l[dims.index(j)] = arb((b - a) / 2)
        out.append(_TM(arb((a + b) / 2), tuple(l), quad, _hull(arb(a), arb(b))))
    return out


# ------------------------------------------------------------------------ compiler
class Program:
    """Compiled rigorous evaluator: ``program(balls) -> list of balls`` (one per output).

    ``symbols`` is the input order. Build with :func:`compile_exprs`.
    """

    def __init__(self, symbols: tuple[sp.Symbol, ...], function, n_out: int, n_ops: int):
        self.symbols = symbols
        self._function = function
        self.n_out = n_out
        self.n_ops = n_ops

    def __call__(self, balls: Sequence[arb]) -> list[arb]:
        return list(self._function(*balls))


class _Emitter:
    def __init__(self, symbols: Sequence[sp.Symbol]):
        self.lines: list[str] = []
        self.names: dict[sp.Basic, str] = {s: f"x{i}" for i, s in enumerate(symbols)}
        self.consts: dict[str, arb] = {}
        self.count = 0

    def fresh(self) -> str:
        self.count += 1
        return f"t{self.count}"

    def const(self, value: arb) -> str:
        name = f"c{len(self.consts)}"
        self.consts[name] = value
        return name

    def assign(self, code: str) -> str:
        name = self.fresh()
        self.lines.append(f"    {name} = {code}")
        return name

    def emit(self, node: sp.Basic) -> str:
        known = self.names.get(node)
        if known is not None:
            return known
        constant = not node.free_symbols
        name = self.const(_constant(node)) if constant else self._emit_node(node)
        self.names[node] = name
        return name

    def _emit_node(self, node: sp.Basic) -> str:
        if node.is_Symbol:
            raise ValueError(f"the symbol {node} is not an input of the evaluator")
        if isinstance(node, sp.Add):
            return self.assign(" + ".join(self.emit(a) for a in node.args))
        if isinstance(node, sp.Mul):
            numer, denom = [], []
            for a in node.args:
                if a.is_Pow and a.exp.is_Integer and a.exp < 0:
                    base = a.base if a.exp == -1 else sp.Pow(a.base, -a.exp, evaluate=False)
                    denom.append(self.emit(base))
                else:
                    numer.append(self.emit(a))
            code = " * ".join(numer) if numer else "1"
            if denom:
                code = f"({code}) / ({' * '.join(denom)})"
            return self.assign(code)
        if isinstance(node, sp.Pow):
            base, e = node.args
            b = self.emit(base)
            if e.is_Integer:
                return self.assign(f"_ipow({b}, {int(e)})")
            if e.is_Rational:
                return self.assign(f"_rpow({b}, {int(e.p)}, {int(e.q)})")
            return self.assign(f"_gpow({b}, {self.emit(e)})")
        func = node.func
        if func in _METHODS:
            (arg,) = node.args
            return self.assign(f"({self.emit(arg)}).{_METHODS[func]}()")
        if func is sp.log:
            if len(node.args) != 1:
                raise NotImplementedError(node)
            return self.assign(f"_log({self.emit(node.args[0])})")
        if func is sp.Abs:
            return self.assign(f"_abs({self.emit(node.args[0])})")
        if func in (sp.Max, sp.Min):
            helper = "_max" if func is sp.Max else "_min"
            return self.assign(f"{helper}({', '.join(self.emit(a) for a in node.args)})")
        if func is sp.atan2:
            y, x = node.args
            return self.assign(f"_atan2({self.emit(y)}, {self.emit(x)})")
        if func is sp.sign:
            return self.assign(f"_sign({self.emit(node.args[0])})")
        if func is sp.Heaviside:
            at_zero = node.args[1] if len(node.args) > 1 else sp.Rational(1, 2)
            return self.assign(f"_heaviside({self.emit(node.args[0])}, {self.emit(at_zero)})")
        raise NotImplementedError(node)


def _constant(node: sp.Basic) -> arb:
    """A ball enclosing a constant sympy expression (no free symbols)."""
    if node.is_Rational:
        return arb(fmpq(int(node.p), int(node.q)))
    if node.is_Float:
        r = sp.Rational(node)  # the Float's exact binary value
        return arb(fmpq(int(r.p), int(r.q)))
    if node is sp.pi:
        return arb.pi()
    if node is sp.E:
        return arb(1).exp()
    if node.is_Symbol or node.is_number is False:
        raise NotImplementedError(node)
    if node in (sp.oo, -sp.oo, sp.zoo, sp.nan) or node.has(sp.I):
        raise NotImplementedError(node)
    emitter = _Emitter(())
    out = emitter._emit_node(node) if not node.is_Atom else None
    if out is None:
        raise NotImplementedError(node)
    namespace = dict(_HELPERS, **emitter.consts, arb=arb)
    code = "def _c():\n" + "\n".join(emitter.lines) + f"\n    return {out}\n"
    exec(compile(code, "<romsynth.verify.enclose constant>", "exec"), namespace)  # noqa: S102
    return namespace["_c"]()


def compile_exprs(
    exprs: Iterable[object],
    symbols: Sequence[sp.Symbol],
    *,
    strict: bool = False,
    affine: bool = False,
) -> Program:
    """Compile sympy expressions over ``symbols`` into one rigorous ball evaluator.

    ``strict``: square roots and fractional powers of a ball not inside (0, inf) are
    indeterminate (instead of the real-domain convention of the module docstring).
    ``affine``: the same code over Taylor-model nodes (:class:`_TM`, inputs made by
    :func:`_box_nodes`) instead of balls; an output may then be a node or a constant ball.
    Raises NotImplementedError(node) for a node type this module does not enclose and
    ValueError for a free symbol not in ``symbols``.
    """
    symbols = tuple(symbols)
    items = [_expr(e) for e in exprs]
    extra = set().union(*(e.free_symbols for e in items)) - set(symbols) if items else set()
    if extra:
        raise ValueError(f"free symbols {sorted(map(str, extra))} are not box variables")
    with _precision():
        replacements, reduced = sp.cse(items, order="none")
        emitter = _Emitter(symbols)
        for name, sub in replacements:
            emitter.names[name] = emitter.emit(sub)
        outputs = [emitter.emit(e) for e in reduced]
    args = ", ".join(f"x{i}" for i in range(len(symbols)))
    body = "\n".join(emitter.lines) or "    pass"
    code = f"def _f({args}):\n{body}\n    return ({', '.join(outputs)},)\n"
    helpers = _TM_HELPERS if affine else _STRICT_HELPERS if strict else _HELPERS
    namespace = dict(helpers, **emitter.consts, arb=arb)
    exec(compile(code, "<romsynth.verify.enclose program>", "exec"), namespace)  # noqa: S102
    return Program(symbols, namespace["_f"], len(outputs), len(emitter.lines))


# ----------------------------------------------------------------------------- sets
def _ldl(P: sp.MatrixBase) -> tuple[list[list[Fraction]], list[Fraction]]:
    """Exact P = L D L' (L unit lower triangular), ValueError unless P is symmetric PD."""
    n = P.rows
    if P.cols != n:
        raise ValueError("the ellipsoid matrix P is not square")
    A = [[_fraction(P[i, j]) for j in range(n)] for i in range(n)]
    if any(A[i][j] != A[j][i] for i in range(n) for j in range(i)):
        raise ValueError("the ellipsoid matrix P is not exactly symmetric")
    L = [[Fraction(int(i == j)) for j in range(n)] for i in range(n)]
    D = [Fraction(0)] * n
    for i in range(n):
        D[i] = A[i][i] - sum(L[i][k] ** 2 * D[k] for k in range(i))
        if D[i] <= 0:
            raise ValueError("the ellipsoid matrix P is not positive definite")
        for j in range(i + 1, n):
            L[j][i] = (A[j][i] - sum(L[j][k] * L[i][k] * D[k] for k in range(i))) / D[i]
    return L, D


class _Ellipsoid:
    """{z'Pz <= level} through v = L'z: sum D_i v_i^2 <= level, z = L'^{-1} v."""

    def __init__(self, spec) -> None:
        z, P, level = spec
        self.symbols = tuple(z)
        P = sp.Matrix(P)
        if P.rows != len(self.symbols):
            raise ValueError("the ellipsoid matrix P does not match its variables")
        L, D = _ldl(P)
        self.level = _fq(_fraction(level))
        if self.level < 0:
            raise ValueError("the ellipsoid level is negative")
        n = len(D)
        Lt = fmpq_mat(n, n, [_fq(L[j][i]) for i in range(n) for j in range(n)])
        inv = Lt.inv()
        self.map = [[inv[i, j] for j in range(n)] for i in range(n)]
        self.D = [_fq(d) for d in D]
        self.half = [_sqrt_up(self.level / d) for d in self.D]  # s_i >= sqrt(level / D_i)
        with _precision():
            self._coef = [[arb(c) for c in row] for row in self.map]

    def z_models(self, v: Sequence[_TM]) -> list[_TM]:
        out = []
        for row in self._coef:
            acc = arb(0)
            for c, vi in zip(row, v, strict=True):
                if c != 0:
                    acc = acc + vi._scale(c)
            out.append(acc if type(acc) is _TM else _constant_node(acc))
        return out

    def z_balls(self, v: Sequence[arb]) -> list[arb]:
        out = []
        for row in self._coef:
            acc = arb(0)
            for c, vi in zip(row, v, strict=True):
                if c != 0:
                    acc += c * vi
            out.append(acc)
        return out

    def status(self, lo: Sequence[fmpq], hi: Sequence[fmpq]) -> int:
        """-1: the box misses the set (exact); 1: inside it; 0: may meet it."""
        low = high = fmpq(0)
        for d, a, b in zip(self.D, lo, hi, strict=True):
            m = fmpq(0) if a <= 0 <= b else min(abs(a), abs(b))
            low += d * m * m
            high += d * max(a * a, b * b)
        if low > self.level:
            return -1
        return 1 if high <= self.level else 0

    def contains(self, v: Sequence[fmpq]) -> bool:
        return sum((d * x * x for d, x in zip(self.D, v, strict=True)), fmpq(0)) <= self.level


# --------------------------------------------------------------------- objectives
class _Forms:
    """All forms of the same vector of functions, compiled twice: over balls (points) and
    over Taylor models (boxes, see the Taylor-model section); per entry the enclosures of
    all forms are intersected."""

    def __init__(self, forms: list[list[sp.Expr]], symbols: tuple[sp.Symbol, ...]):
        n = len(forms[0])
        if any(len(f) != n for f in forms):
            raise ValueError("an alternative form has a different shape")
        self.n = n
        self.programs = [compile_exprs(f, symbols) for f in forms]
        self.models = [compile_exprs(f, symbols, affine=True) for f in forms]

    def balls(self, inputs: Sequence[arb]) -> list[arb]:
        """The intersected ball enclosures of every entry (inputs: balls)."""
        out: list[arb] | None = None
        for program in self.programs:
            values = program(inputs)
            out = values if out is None else [_meet(a, b) for a, b in zip(out, values, strict=True)]
        return out

    def upper(self, nodes: Sequence[_TM], objective, target: fmpq | None) -> fmpq | None:
        """The objective's bound over the box of ``nodes``: the forms in turn, each entry's
        enclosure intersected over the forms so far and its narrowest model kept; stops
        early once the bound is <= target (first trying plain balls alone)."""
        if target is not None:  # plain balls first: cheap, and often enough far from the sup
            bound = objective.upper(self.balls([node.b for node in nodes]))
            if bound is not None and bound <= target:
                return bound
        balls: list[arb] | None = None
        models: list[_TM] | None = None
        best = None
        for program in self.models:
            outs = [o if type(o) is _TM else _constant_node(o) for o in program(nodes)]
            encl = [o.enclosure() for o in outs]
            if balls is None:
                balls, models = encl, outs
            else:
                balls = [_meet(a, b) for a, b in zip(balls, encl, strict=True)]
                models = [
                    o if _narrower(e, m.enclosure()) else m
                    for o, e, m in zip(outs, encl, models, strict=True)
                ]
            bound = objective.upper(balls)
            modelled = objective.upper_models(models)
            if modelled is not None and (bound is None or modelled < bound):
                bound = modelled
            if bound is not None and (best is None or bound < best):
                best = bound
            if best is not None and target is not None and best <= target:
                break
        return best


def _narrower(a: arb, b: arb) -> bool:
    """a is a finite ball narrower than b (or b is not finite)."""
    if not a.is_finite():
        return False
    return not b.is_finite() or a.rad() < b.rad()


def _vector(value: object) -> list[sp.Expr]:
    if isinstance(value, sp.MatrixBase):
        return list(value)
    if isinstance(value, (list, tuple)):
        return [_expr(v) for v in value]
    return [_expr(value)]


class _Scalar:
    """sense * f (sense = -1 for inf) or |f|."""

    def __init__(self, sense: int = 1, absolute: bool = False):
        self.sense = sense
        self.absolute = absolute

    def upper(self, balls: list[arb]) -> fmpq | None:
        (b,) = balls
        if self.absolute:
            return _upper(b.abs_upper()) if b.is_finite() else None
        return _upper(b) if self.sense > 0 else _upper(-b)

    def point(self, balls: list[arb]) -> float | None:
        (b,) = balls
        if not b.is_finite():
            return None
        low = b.abs_lower() if self.absolute else (b if self.sense > 0 else -b).lower()
        return float(_exact(low))

    def upper_models(self, models: list[_TM]) -> fmpq | None:
        return None  # the entry's enclosure (the balls) already is the model's range


class _Norm:
    def upper(self, balls: list[arb]) -> fmpq | None:
        if not all(b.is_finite() for b in balls):
            return None
        total = sum((b.abs_upper() ** 2 for b in balls), arb(0))
        return _upper(total.sqrt())

    def upper_models(self, models: list[_TM]) -> fmpq | None:
        """sqrt of the range of the model of sum_i v_i^2 (keeps the entries' correlation)."""
        return _sqrt_upper_of(_sum_of_squares(models))

    def point(self, balls: list[arb]) -> float | None:
        if not all(b.is_finite() for b in balls):
            return None
        total = sum((b.abs_lower() ** 2 for b in balls), arb(0))
        low = total.lower()
        return float(_exact(low.sqrt().lower())) if low > 0 else 0.0


def _gram_bound(gram: fmpq_mat, estimate: float) -> fmpq | None:
    """A rational t2 with t2 I - gram positive definite (exact), so ||M0||_2^2 < t2."""
    n = gram.nrows()
    slack = 1e-12
    for _ in range(5):
        value = estimate * (1 + slack) + 1e-300
        man, exp = math.frexp(value)
        t2 = fmpq(math.ceil(man * 2**53), 2**53) * fmpq(2) ** exp
        if positive_definite(_scaled_identity(n, t2) - gram)[0]:  # Sylvester, exact
            return t2
        slack *= 1000
    return None


def _scaled_identity(n: int, value: fmpq) -> fmpq_mat:
    return fmpq_mat(n, n, [value if i == j else fmpq(0) for i in range(n) for j in range(n)])


def _largest_eigenvalue(gram: fmpq_mat) -> float:
    n = gram.nrows()
    if n == 1:
        return float(gram[0, 0])
    if n == 2:
        a, b, c = float(gram[0, 0]), float(gram[0, 1]), float(gram[1, 1])
        return (a + c) / 2 + math.hypot((a - c) / 2, b)
    G = np.array([[float(gram[i, j]) for j in range(n)] for i in range(n)])
    return float(np.linalg.eigvalsh(G)[-1])


def _sum_of_squares(models: Sequence[_TM]):
    total = arb(0)
    for m in models:
        total = total + _t_ipow(m, 2)
    return total


def _sqrt_upper_of(value) -> fmpq | None:
    """A rational >= sqrt of every value of a non-negative quantity (a model or a ball)."""
    ball = _enc(value)
    if not ball.is_finite():
        return None
    top = ball.upper()
    return _upper(top.sqrt()) if top > 0 else fmpq(0)


class _Spectral:
    """||M||_2 <= ||M0||_2 + ||Delta||_F with M0 the exact midpoint matrix (a 1-row or
    1-column M is a vector: its spectral norm is its Euclidean norm, see :class:`_Norm`).
    """

    def __init__(self, shape: tuple[int, int]):
        self.shape = shape

    def upper(self, balls: list[arb]) -> fmpq | None:
        if not all(b.is_finite() for b in balls):
            return None
        rows, cols = self.shape
        M0 = fmpq_mat(rows, cols, [_exact(b.mid()) for b in balls])
        gram = M0.transpose() * M0 if cols <= rows else M0 * M0.transpose()
        delta = sum((b.rad() ** 2 for b in balls), arb(0)).sqrt()
        frob = _upper(sum((b.abs_upper() ** 2 for b in balls), arb(0)).sqrt())
        t2 = _gram_bound(gram, _largest_eigenvalue(gram))
        if t2 is None:
            return frob
        return min(_upper(arb(t2).sqrt() + delta), frob)

    def upper_models(self, models: list[_TM]) -> fmpq | None:
        """With two columns (rows), ||M||^2 is the largest eigenvalue of the 2x2 Gram matrix
        G = M'M (MM'): (g11 + g22)/2 + sqrt(((g11 - g22)/2)^2 + g12^2), all in Taylor
        models (so the entries' correlation is kept). Other shapes: None."""
        rows, cols = self.shape
        if min(rows, cols) != 2:
            return None
        M = [models[i * cols : (i + 1) * cols] for i in range(rows)]
        if cols != 2:  # M M' instead: rows == 2
            M = [[M[i][j] for i in range(rows)] for j in range(cols)]
        g11 = _sum_of_squares([row[0] for row in M])
        g22 = _sum_of_squares([row[1] for row in M])
        g12 = arb(0)
        for row in M:
            g12 = g12 + row[0] * row[1]
        half_gap = (g11 - g22) * fmpq(1, 2)
        radicand = _t_ipow(half_gap, 2) + _t_ipow(g12, 2)
        root = _t_sqrt(radicand)  # the radicand is a sum of squares: real-domain sqrt
        return _sqrt_upper_of((g11 + g22) * fmpq(1, 2) + root)

    def point(self, balls: list[arb]) -> float | None:
        if not all(b.is_finite() for b in balls):
            return None
        rows, cols = self.shape
        A = np.array([float(b.mid()) for b in balls]).reshape(rows, cols)
        rad = math.sqrt(sum(float(b.rad()) ** 2 for b in balls))
        return max(0.0, float(np.linalg.norm(A, 2)) * (1 - 1e-12) - rad)


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Bound:
    """A sound upper bound of a supremum over the set.

    ``upper`` is a rational >= the supremum (None: no finite bound was found, or the
    set was proved empty: ``empty``); ``sampled`` the best value attained at a sample
    point in the set and ``witness`` that point (box variables, then ellipsoid
    variables); ``boxes`` the boxes evaluated; ``converged`` whether the gap/target test
    was met; ``reason`` why the search stopped.
    """

    upper: Fraction | None
    sampled: float | None
    witness: tuple[float, ...] | None
    boxes: int
    converged: bool = False
    reason: str = ""
    empty: bool = False


@dataclass(frozen=True)
class LowerBound:
    """A sound lower bound of an infimum (``lower``), with the sampled minimum."""

    lower: Fraction | None
    sampled: float | None
    witness: tuple[float, ...] | None
    boxes: int
    converged: bool = False
    reason: str = ""
    empty: bool = False


# ---------------------------------------------------------------------------- search
class _Frontier:
    """The boxes still open (a heap by upper bound) and those too narrow to split."""

    def __init__(self) -> None:
        self.heap: list = []
        self.final: list[fmpq | None] = []  # boxes too narrow to split
        self.final_top = -math.inf
        self.counter = 0

    def push(self, lo, hi, upper, flags) -> None:
        self.counter += 1
        key = -math.inf if upper is None else -float(upper)
        heapq.heappush(self.heap, (key, self.counter, upper, lo, hi, flags))


class _Search:
    def __init__(
        self,
        forms: list[list[sp.Expr]],
        objective,
        box: Mapping,
        region,
        ellipsoid,
        max_boxes: int,
        rel_tol: float,
        abs_tol: float,
        target: Fraction | None,
        time_limit: float | None,
        seed: int,
    ) -> None:
        self.box_symbols = tuple(box)
        self.lo0 = [_fq(_fraction(box[s][0])) for s in self.box_symbols]
        self.hi0 = [_fq(_fraction(box[s][1])) for s in self.box_symbols]
        for s, a, b in zip(self.box_symbols, self.lo0, self.hi0, strict=True):
            if a > b:
                raise ValueError(f"empty interval for {s}: [{a}, {b}]")
        self.ell = _Ellipsoid(ellipsoid) if ellipsoid is not None else None
        z = self.ell.symbols if self.ell else ()
        if set(z) & set(self.box_symbols):
            raise ValueError("an ellipsoid variable is also a box variable")
        if len(set(self.box_symbols)) != len(self.box_symbols) or len(set(z)) != len(z):
            raise ValueError("repeated variables")
        self.symbols = self.box_symbols + z
        self.nbox = len(self.box_symbols)
        if self.ell:
            self.lo0 += [-s for s in self.ell.half]
            self.hi0 += list(self.ell.half)
        self.width0 = [b - a for a, b in zip(self.lo0, self.hi0, strict=True)]
        self.forms = _Forms(forms, self.symbols)
        self.objective = objective
        if region is not None:
            h, cbar = region
            self.h = compile_exprs([h], self.symbols)
            self.h_model = compile_exprs([h], self.symbols, affine=True)
            self.cbar = _fq(_fraction(cbar))
        else:
            self.h = None
        self.max_boxes = max_boxes
        self.rel_tol = rel_tol
        self.abs_tol = abs_tol
        self.target = None if target is None else _fq(target)
        self.deadline = None if time_limit is None else time.monotonic() + time_limit
        self.rng = np.random.default_rng(seed)
        self.boxes = 0
        self.best: float | None = None
        self.witness: tuple[float, ...] | None = None

    # -- balls -------------------------------------------------------------------
    def inputs(self, lo: Sequence[fmpq], hi: Sequence[fmpq]) -> list[arb]:
        balls = [arb(a) if a == b else _hull(arb(a), arb(b)) for a, b in zip(lo, hi, strict=True)]
        if self.ell:
            balls = balls[: self.nbox] + self.ell.z_balls(balls[self.nbox :])
        return balls

    def region_status(self, nodes: list[_TM]) -> int:
        """-1: rigorously outside {h >= -cbar}; 1: rigorously inside; 0: unknown."""
        (hn,) = self.h_model(nodes)
        hb = _enc(hn)
        if not hb.is_finite():
            return 0
        if _upper(hb) < -self.cbar:
            return -1
        return 1 if _lower(hb) >= -self.cbar else 0

    # -- samples -----------------------------------------------------------------
    def sample(self, point: Sequence[fmpq], inside: bool) -> None:
        if self.ell and not self.ell.contains(point[self.nbox :]):
            return
        balls = self.inputs(point, point)
        if self.h is not None and not inside:
            (hb,) = self.h(balls)
            if not hb.is_finite() or _lower(hb) < -self.cbar:
                return
        value = self.objective.point(self.forms.balls(balls))
        if value is None or not math.isfinite(value):
            return
        if self.best is None or value > self.best:
            self.best = value
            self.witness = tuple(float(b.mid()) for b in balls)

    def random_points(self, n: int) -> None:
        scale = 2**_RANDOM_BITS
        for _ in range(n):
            ks = self.rng.integers(0, scale + 1, size=len(self.lo0))
            point = [
                a + (b - a) * fmpq(int(k), scale)
                for a, b, k in zip(self.lo0, self.hi0, ks, strict=True)
            ]
            self.sample(point, False)

    # -- boxes -------------------------------------------------------------------
    def nodes(self, lo: Sequence[fmpq], hi: Sequence[fmpq]) -> list[_TM]:
        """The Taylor models of the inputs over the box (z = L'^{-1} v for the ellipsoid)."""
        nodes = _box_nodes(lo, hi)
        if self.ell:
            nodes = nodes[: self.nbox] + self.ell.z_models(nodes[self.nbox :])
        return nodes

    def visit(self, lo: list[fmpq], hi: list[fmpq], inside: int):
        """(upper or None, inside flag) or None when the box misses the set."""
        self.boxes += 1
        if self.ell:
            status = self.ell.status(lo[self.nbox :], hi[self.nbox :])
            if status < 0:
                return None
            ell_inside = status > 0
        else:
            ell_inside = True
        nodes = self.nodes(lo, hi)
        region_inside = inside & 2
        if self.h is not None and not region_inside:
            status = self.region_status(nodes)
            if status < 0:
                return None
            region_inside = 2 if status > 0 else 0
        elif self.h is None:
            region_inside = 2
        flags = region_inside | (1 if ell_inside else 0)
        return self.forms.upper(nodes, self.objective, self.target), flags

    def split_dim(self, lo, hi) -> int | None:
        best, dim = fmpq(0), None
        for i, (a, b, w0) in enumerate(zip(lo, hi, self.width0, strict=True)):
            if w0 == 0:
                continue
            rel = (b - a) / w0
            if rel > best:
                best, dim = rel, i
        if dim is None or best < _MIN_RELATIVE_WIDTH:
            return None
        return dim

    def run(self) -> tuple[fmpq | None, bool, str, bool]:
        """(upper bound, converged, reason, the set is empty): best-first branch and bound."""
        frontier = _Frontier()
        lo, hi = list(self.lo0), list(self.hi0)
        with _precision():
            self.sample([(a + b) / 2 for a, b in zip(lo, hi, strict=True)], False)
            self.random_points(_RANDOM_SAMPLES)
            first = self.visit(lo, hi, 0)
            if first is not None:
                frontier.push(lo, hi, *first)
            reason, converged = self.search(frontier)
        if not frontier.heap and not frontier.final:
            return None, converged, "the set is empty", True
        return self.exact_max(frontier.heap, frontier.final), converged, reason, False

    def search(self, frontier: _Frontier) -> tuple[str, bool]:
        """Bisect the box with the largest upper bound until a stopping rule holds."""
        while frontier.heap:
            _, _, upper, lo, hi, flags = frontier.heap[0]
            stop = self.stop(frontier, upper)
            if stop is not None:
                return stop
            heapq.heappop(frontier.heap)
            self.branch(frontier, upper, lo, hi, flags)
        return "all boxes final", True

    def stop(self, frontier: _Frontier, upper: fmpq | None) -> tuple[str, bool] | None:
        """(reason, converged) when the search stops at the top box, else None."""
        top = max(math.inf if upper is None else float(upper), frontier.final_top)
        if (
            self.target is not None
            and self.best is not None
            and (_fq(Fraction(self.best)) > self.target)
        ):
            return "violated: a sampled value exceeds the target", False
        if self.target is not None and top <= float(self.target) * (1 + 1e-15):
            exact = self.exact_max(frontier.heap, frontier.final)
            if exact is not None and exact <= self.target:
                return "target confirmed", True
        if self.best is not None and top - self.best <= max(
            self.rel_tol * abs(self.best), self.abs_tol
        ):
            return "gap met", True
        if self.boxes >= self.max_boxes:
            return "box budget exhausted", False
        if self.deadline is not None and time.monotonic() > self.deadline:
            return "time limit", False
        return None

    def branch(self, frontier: _Frontier, upper, lo: list, hi: list, flags: int) -> None:
        """Bisect the box along its widest dimension (or keep it as final when too narrow)."""
        dim = self.split_dim(lo, hi)
        if dim is None:
            frontier.final.append(upper)
            frontier.final_top = max(
                frontier.final_top, math.inf if upper is None else float(upper)
            )
            return
        mid = [(a + b) / 2 for a, b in zip(lo, hi, strict=True)]
        self.sample(mid, bool(flags & 2))
        m = mid[dim]
        left_hi, right_lo = list(hi), list(lo)
        left_hi[dim] = m
        right_lo[dim] = m
        for a, b in ((lo, left_hi), (right_lo, hi)):
            out = self.visit(a, b, flags)
            if out is not None:
                frontier.push(a, b, *out)

    @staticmethod
    def exact_max(heap, final) -> fmpq | None:
        uppers = [item[2] for item in heap] + list(final)
        if any(u is None for u in uppers):
            return None
        return max(uppers)


def _search(
    forms, objective, box, region, ellipsoid, max_boxes, rel_tol, abs_tol, target, time_limit, seed
):
    search = _Search(
        forms,
        objective,
        box,
        region,
        ellipsoid,
        max_boxes,
        rel_tol,
        abs_tol,
        None if target is None else _fraction(target),
        time_limit,
        seed,
    )
    upper, converged, reason, empty = search.run()
    upper = None if upper is None else _frac(upper)
    return upper, search.best, search.witness, search.boxes, converged, reason, empty


def _bound(forms, objective, box, **kw) -> Bound:
    upper, best, witness, boxes, converged, reason, empty = _search(forms, objective, box, **kw)
    return Bound(upper, best, witness, boxes, converged, reason, empty)


def _scalar_forms(expr: object, alternatives: Sequence[object]) -> list[list[sp.Basic]]:
    """The main form and its identical alternatives, one expression each."""
    return [[_expr(expr)]] + [[_expr(a)] for a in alternatives]


def _options(region, ellipsoid, max_boxes, rel_tol, abs_tol, target, time_limit, seed) -> dict:
    return {
        "region": region,
        "ellipsoid": ellipsoid,
        "max_boxes": max_boxes,
        "rel_tol": rel_tol,
        "abs_tol": abs_tol,
        "target": target,
        "time_limit": time_limit,
        "seed": seed,
    }


def sup(
    expr: object,
    box: Mapping,
    *,
    region=None,
    ellipsoid=None,
    alternatives: Sequence[object] = (),
    max_boxes: int = DEFAULT_MAX_BOXES,
    rel_tol: float = DEFAULT_REL_TOL,
    abs_tol: float = DEFAULT_ABS_TOL,
    target: Fraction | None = None,
    time_limit: float | None = None,
    seed: int = 0,
) -> Bound:
    """A sound rational upper bound of sup f over the set (box, region, ellipsoid)."""
    forms = _scalar_forms(expr, alternatives)
    opts = _options(region, ellipsoid, max_boxes, rel_tol, abs_tol, target, time_limit, seed)
    return _bound(forms, _Scalar(1), box, **opts)


def inf(
    expr: object,
    box: Mapping,
    *,
    region=None,
    ellipsoid=None,
    alternatives: Sequence[object] = (),
    max_boxes: int = DEFAULT_MAX_BOXES,
    rel_tol: float = DEFAULT_REL_TOL,
    abs_tol: float = DEFAULT_ABS_TOL,
    target: Fraction | None = None,
    time_limit: float | None = None,
    seed: int = 0,
) -> LowerBound:
    """A sound rational lower bound of inf f over the set (``target``: confirm inf >= it)."""
    forms = _scalar_forms(expr, alternatives)
    neg_target = None if target is None else -_fraction(target)
    opts = _options(region, ellipsoid, max_boxes, rel_tol, abs_tol, neg_target, time_limit, seed)
    upper, best, witness, boxes, converged, reason, empty = _search(forms, _Scalar(-1), box, **opts)
    return LowerBound(
        None if upper is None else -upper,
        None if best is None else -best,
        witness,
        boxes,
        converged,
        reason,
        empty,
    )


def sup_abs(
    expr: object,
    box: Mapping,
    *,
    region=None,
    ellipsoid=None,
    alternatives: Sequence[object] = (),
    max_boxes: int = DEFAULT_MAX_BOXES,
    rel_tol: float = DEFAULT_REL_TOL,
    abs_tol: float = DEFAULT_ABS_TOL,
    target: Fraction | None = None,
    time_limit: float | None = None,
    seed: int = 0,
) -> Bound:
    """A sound rational upper bound of sup |f| over the set."""
    forms = _scalar_forms(expr, alternatives)
    opts = _options(region, ellipsoid, max_boxes, rel_tol, abs_tol, target, time_limit, seed)
    return _bound(forms, _Scalar(1, absolute=True), box, **opts)


def sup_norm(
    vector: object,
    box: Mapping,
    *,
    region=None,
    ellipsoid=None,
    alternatives: Sequence[object] = (),
    max_boxes: int = DEFAULT_MAX_BOXES,
    rel_tol: float = DEFAULT_REL_TOL,
    abs_tol: float = DEFAULT_ABS_TOL,
    target: Fraction | None = None,
    time_limit: float | None = None,
    seed: int = 0,
) -> Bound:
    """A sound rational upper bound of sup ||v||_2 (v a row/column vector) over the set."""
    if isinstance(vector, sp.MatrixBase) and min(vector.shape) > 1:
        raise ValueError("sup_norm takes a vector; use sup_spectral_norm for a matrix")
    forms = [_vector(vector)] + [_vector(a) for a in alternatives]
    opts = _options(region, ellipsoid, max_boxes, rel_tol, abs_tol, target, time_limit, seed)
    return _bound(forms, _Norm(), box, **opts)


def sup_spectral_norm(
    matrix: object,
    box: Mapping,
    *,
    region=None,
    ellipsoid=None,
    alternatives: Sequence[object] = (),
    max_boxes: int = DEFAULT_MAX_BOXES,
    rel_tol: float = DEFAULT_REL_TOL,
    abs_tol: float = DEFAULT_ABS_TOL,
    target: Fraction | None = None,
    time_limit: float | None = None,
    seed: int = 0,
) -> Bound:
    """A sound rational upper bound of sup ||M||_2 (largest singular value) over the set."""
    M = sp.Matrix(matrix)
    forms = [list(M)]
    for a in alternatives:
        A = sp.Matrix(a)
        if A.shape != M.shape:
            raise ValueError("an alternative form has a different shape")
        forms.append(list(A))
    opts = _options(region, ellipsoid, max_boxes, rel_tol, abs_tol, target, time_limit, seed)
    objective = _Norm() if min(M.shape) == 1 else _Spectral(M.shape)
    return _bound(forms, objective, box, **opts)
