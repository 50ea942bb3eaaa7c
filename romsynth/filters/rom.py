"""ROM safety filters kappa and the sampled ISSf check.

This module is stage "filters" of the pipeline: it turns the ROM data
(state symbols ``y``, drift ``f``, actuation ``g``, constraint(s) ``h_i``,
desired controller ``kappa_d`` and the gains ``alpha, epsilon, sigma``) into a
controller ``kappa`` meeting the input-to-state safe CBF condition of the
paper, eq. (issf-rom)::

    L_f h(y) + L_g h(y) kappa(y) > -alpha h(y) + (1/eps) ||L_g h(y)||^2
                                             + (1/sigma) ||grad h(y)||^2

(Cohen et al., "Safety-Critical Controller Synthesis with Reduced-Order
Models", Section IV; docs/method.md, section 2 "ROM safety filter
kappa").  With ``a = L_g h`` (1 x m) and
``b = -L_f h - alpha h + (1/eps)||a||^2 + (1/sigma)||grad h||^2`` the
condition reads ``a . kappa > b``.  Every filter here has the *multiplier
form*::

    N = b - a . kappa_d          (the slack of the desired controller)
    s = ||a||^2
    u = N / s                    (the multiplier of the QP filter)
    kappa = kappa_d + phi(u) a^T

with ``phi`` one of

==============  ==========================================  =======  ==========================
kind            phi(u)                                      smooth   sup (phi(u) - max(0, u))
==============  ==========================================  =======  ==========================
``qp``          max(0, u)                                   no       0 (equality when active)
``softplus``    tau log(1 + exp(u / tau))                   yes      tau log 2 (at u = 0)
``gaussian``    tau pdf(u/tau) / Phi(-u/tau)                yes      tau sqrt(2/pi) (at u = 0)
``sontag``      u + sqrt(u^2 + tau)                         yes      unbounded (phi ~ 2u, u>>0)
``half_sontag`` (u + sqrt(u^2 + tau)) / 2                   yes      sqrt(tau)/2 (at u = 0)
==============  ==========================================  =======  ==========================

``pdf`` and ``Phi`` are the standard normal density and distribution
function; the Gaussian formula is the normal hazard rate (inverse Mills
ratio) used for "gaussian" by the author of CohenLCSS23 (M. H. Cohen,
ReducedOrderModelCBFs.jl, ``lambdaGaussian(a, b, s) = s pdf(a/(b s)) /
cdf(a/(b s))`` with that code's ``a = -N``, ``b = ||L_g h||^2``).  It is
*not* the Gaussian-smoothed ReLU ``u Phi(u/tau) + tau pdf(u/tau)``.  For
every smooth kind ``phi(u) > max(0, u) >= 0`` for all real u, so
``a . kappa - b = s phi(u) - N = s (phi(u) - u) > 0`` wherever ``a != 0``:
the condition holds strictly.  ``tau`` is the smoothing parameter (units of u
for softplus/gaussian, of u^2 for the Sontag kinds), not the ISSf gain sigma.

Division-free corrections
-------------------------
``u = N/s`` is undefined where ``a = 0``.  Where ``a -> 0`` with ``N < 0``
(e.g. the saddle of a log-sum-exp composition of two discs, where
``grad h = 0`` but ``h > 0``), every smooth correction tends to zero and
``kappa -> kappa_d`` smoothly; the forms used are (``R = sqrt(N^2 + tau s^2)``)

* half-Sontag: ``phi(u) a = tau s a / (2 (R - N))``  (exact for all N; the
  denominator is ``>= 2|N| > 0`` when N < 0).  Sontag: without the 2.
  The numeric code uses ``(N + R) a / (2 s)`` when ``N >= 0`` (identical
  value, no cancellation ``R - N`` for ``N >> tau s``).
* softplus: ``tau log(1 + exp(N / (tau s))) a``; s only appears in the
  denominator of an exponent.  Numerically the branch ``N <= -745 tau s``
  returns 0 without dividing (the true value is below ``tau * 5e-324``), and ``s = 0, N < 0``
  returns ``kappa_d`` (also with zero Jacobian of the correction).
* gaussian: ``tau r(N/(tau s)) a`` with ``r(z) = pdf(z)/Phi(-z)``, cut to
  exactly 0 for ``N <= -40 tau s`` (where r < 1e-340).

Tail bounds where ``N < 0`` (used by a sound bounder near ``a = 0``),
``||a|| = sqrt(s)``::

    softplus    ||corr|| <= tau ||a|| exp(-|N|/(tau s))          <= tau^2 ||a||^3 / (e |N|)
    gaussian    ||corr|| <= tau sqrt(2/pi) ||a|| exp(-N^2/(2 tau^2 s^2))
                                                          <= 2 sqrt(2/pi) tau^3 ||a||^5 / (e N^2)
    sontag      ||corr|| <= tau ||a||^3 / (2 |N|)
    half_sontag ||corr|| <= tau ||a||^3 / (4 |N|)

(from ``log(1+x) <= x``, ``Phi(-z) >= 1/2`` for ``z <= 0``, ``R - N >= 2|N|``
and ``exp(-w) <= 1/(e w)``).

Where ``a = 0`` and ``b >= 0`` (``N = b >= 0``; e.g. the centre of a disc
obstacle) no input satisfies the condition: the filter is undefined there.
The numeric functions return ``+inf`` in every component of kappa there
(never a silent NaN), the margin functions return ``-b <= 0``, and
:func:`issf_check` reports such points.

Equivalent symbolic forms
-------------------------
A single symbolic form of kappa is numerically bad on part of the domain, which makes
interval enclosures (romsynth.bounds) non-finite or very wide there.  ``RomFilter`` carries
algebraically identical forms (``kappa_forms``, ``jacobian_forms``, ``s_forms``,
``b_forms``, ``margin_excess_forms``; the attribute itself first).  Each form equals the
filter at every point where that form is defined (its expression tree evaluates), which is
what ``alternatives=`` of the bounds module requires.  The identities
(``R = sqrt(N^2 + tau s^2)``, ``z = N/(tau s)``):

* Sontag kinds (``k = 2`` half-Sontag, ``k = 1`` Sontag), coefficient of ``a^T``::

      tau s / (k (R - N)) = (N + R) / (k s)        wherever s != 0,

  since ``(R - N)(R + N) = R^2 - N^2 = tau s^2``: multiply the left side by
  ``(R + N)/(R + N)`` (``R + N > 0`` when ``s != 0``).  The left form is defined wherever
  ``R > N``, i.e. ``s != 0`` or ``N < 0`` (the saddles of a composition), but cancels
  catastrophically where ``N >> sqrt(tau) s``; the right form has no cancellation there but
  is ``0/0`` at ``s = 0``.  Likewise the half-Sontag margin
  ``(R - N)/2 = tau s^2 / (2 (R + N))``.
* softplus: ``log(1 + e^z) = z + log(1 + e^-z)`` for every real z, since
  ``1 + e^z = e^z (1 + e^-z)``; so ``tau log(1 + e^z) = N/s + tau log(1 + e^-z)``.  The
  left form overflows / widens for large positive z (the derivative ``e^z/(1 + e^z)`` is a
  ratio of huge balls), the right one for large negative z.  Both need ``s != 0``: a
  softplus filter has *no* elementary form defined at ``a = 0`` (its correction is flat
  there, like ``exp(-1/s)``), so it cannot be bounded on boxes that contain a point of
  ``Y_c`` with ``a = 0`` (a log-sum-exp saddle).
* gaussian: only the hazard-rate form ``tau r(z)``; its asymptotic form for large z
  (``r(z) = sqrt 2 / U(1/2, 1/2, z^2/2)`` for z > 0, or a Mills-ratio continued fraction) is not an
  elementary sympy expression, so no alternative is offered.
* log-sum-exp composition ``h = -(1/k) log(sum_l e^{-k h_l})`` with weights
  ``w_j = e^{-k h_j} / sum_l e^{-k h_l}``: dividing numerator and denominator by
  ``e^{-k h_j}``, ``w_j = 1 / (1 + sum_{l != j} e^{-k (h_l - h_j)})`` (the *self-shifted*
  weights; ``h_l - h_j`` is expanded when polynomial, affine for two discs).  Each is a
  monotone chain of one exponential per term, so its enclosure is tight, while the plain
  ratio of two exponentials loses roughly a factor ``e^{2 k |grad(h_l - h_j)| width}``.  The value
  ``h`` itself is kept in the plain form (a monotone chain too).
* ``J_kappa`` of the self-shifted forms is built by the chain rule rather than by
  differentiating the exponentials: with ``H`` and ``W_j`` placeholders for ``h`` and
  ``w_j``, sympy differentiates ``kappa(y, H(y), W(y))`` and the derivatives are replaced by
  the exact identities ``dH = sum_l W_l dh_l`` and ``dW_j = -k W_j (dh_j - sum_l W_l dh_l)``
  (differentiate ``log W_j = -k h_j - log sum_l e^{-k h_l}``), then ``H``, ``W_j`` by their
  (self-shifted) expressions.  ``jacobian_forms[i]`` is the Jacobian of ``kappa_forms[i]``
  (plain differentiation for the plain composition), so ``jacobian_forms[i] (f + g
  kappa_forms[i])`` are identical forms of ``J_kappa (f + g kappa)``.

The forms are tested numerically (mpmath, 30 digits) and, where sympy can, symbolically
(tests/filters/test_filters.py).  For a single constraint there are 2 forms (1 for gaussian and
qp); for a composition 4 (plain and self-shifted, times the two multiplier forms).

One construction, two backends
------------------------------
Each filter is written once (``_assemble``) against a tiny backend namespace
(``_SympyBackend``, ``_CasadiBackend``).  The sympy backend yields the exact
analytic expression (used for Jacobians and interval bounds); the casadi
backend yields the same formula with floating-point guards
(``branch(cond, if_true, if_false, exact=...)``): the branches are
algebraically identical to ``exact`` on their conditions and exist only to
avoid cancellation, overflow and 0/0.
"""

from __future__ import annotations

import functools
import math
import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import casadi as ca
import numpy as np
import sympy as sp

from romsynth.model.symbolic import combine_barriers, log_sum_exp_min

__all__ = [
    "KINDS",
    "SMOOTH_KINDS",
    "FilterError",
    "Combination",
    "combine_constraints",
    "FilterParams",
    "RomFilter",
    "build_filter",
    "multiplier_phi",
    "tail_bound",
    "Region",
    "DegeneratePoint",
    "IssfCheck",
    "issf_check",
]

KINDS: tuple[str, ...] = ("qp", "softplus", "gaussian", "sontag", "half_sontag")
SMOOTH_KINDS: tuple[str, ...] = ("softplus", "gaussian", "sontag", "half_sontag")
# Kinds with an alternative multiplier form (module docstring, "Equivalent symbolic forms").
_ALTERNATIVE_KINDS: tuple[str, ...] = ("softplus", "sontag", "half_sontag")

# exp(-745) underflows to 0 in double precision: below this the softplus correction is 0.
_SOFTPLUS_TAIL = 745.0
# 2 pdf(-40) ~ 1e-348 underflows: below z = -40 the Gaussian correction is 0.
_GAUSS_TAIL = 40.0
# Switch from the erf formula to the Laplace continued fraction of the Mills ratio.
_GAUSS_CF_SWITCH = 3.0
_GAUSS_CF_TERMS = 50


class FilterError(ValueError):
    """Invalid filter input (shapes, undeclared symbols, gains, kinds)."""


# --------------------------------------------------------------------------------------
# Backends
# --------------------------------------------------------------------------------------
class _SympyBackend:
    """Exact symbolic backend: ``branch`` returns the exact analytic expression.

    An instance may select an algebraically identical *form* of the construction (module
    docstring, "Equivalent symbolic forms"):

    ``composition``
        ``"plain"``: the log-sum-exp composition as written, weights
        ``exp(-k h_j) / sum_l exp(-k h_l)``; ``"self"``: each weight shifted by its own
        ``h_j``, ``1 / sum_l exp(-k (h_l - h_j))``; ``"placeholder"``: ``h`` and the weights
        are undefined functions ``H(y)``, ``W_j(y)`` (for the chain-rule Jacobian; needs
        ``y``).
    ``alt``
        False: the division-free multiplier forms; True: the alternative forms
        (``(N + R)/(k s)`` for the Sontag kinds, ``z + log(1 + exp(-z))`` for softplus).
    """

    name = "sympy"

    def __init__(self, composition: str = "plain", alt: bool = False, y: Any = None) -> None:
        self.composition = composition
        self.alt = alt
        self.y = y

    @staticmethod
    def const(x: Any) -> Any:
        return x

    sqrt = staticmethod(sp.sqrt)
    exp = staticmethod(sp.exp)
    log = staticmethod(sp.log)

    @staticmethod
    def hypot(x: Any, y: Any) -> Any:
        return sp.sqrt(x**2 + y**2)

    @staticmethod
    def max0(x: Any) -> Any:
        return sp.Max(0, x)

    def softplus(self, x: Any) -> Any:
        # log(1 + e^x) = x + log(1 + e^-x), since 1 + e^x = e^x (1 + e^-x)
        if self.alt:
            return x + sp.log(1 + sp.exp(-x))
        return sp.log(1 + sp.exp(x))

    @staticmethod
    def hazard(z: Any) -> Any:
        # pdf(z) / Phi(-z) = 2 pdf(z) / erfc(z / sqrt 2)
        return sp.sqrt(2 / sp.pi) * sp.exp(-(z**2) / 2) / sp.erfc(z / sp.sqrt(2))

    @classmethod
    def hazard_excess(cls, z: Any) -> Any:
        return cls.hazard(z) - z

    @staticmethod
    def log_softplus_neg(z: Any) -> Any:
        return sp.log(sp.log(1 + sp.exp(-z)))

    @staticmethod
    def safe_pos(s: Any) -> Any:
        return s

    def branch(
        self,
        cond: Callable[[], Any],
        if_true: Any,
        if_false: Any,
        *,
        exact: Any,
        alt: Any = None,
    ) -> Any:
        return alt if self.alt and alt is not None else exact

    def softmin(self, parts: Sequence[Any], k: Any) -> tuple[Any, list[Any]]:
        if self.composition == "placeholder":
            return _placeholders(len(parts), self.y)
        h, terms, total = log_sum_exp_min(parts, k)
        if self.composition == "plain":
            return h, [t / total for t in terms]
        weights = []
        for j, hj in enumerate(parts):
            others = [sp.exp(-k * _difference(hl, hj)) for l, hl in enumerate(parts) if l != j]
            weights.append(1 / (1 + sp.Add(*others)))
        return h, weights

    @staticmethod
    def gradient(expr: Any, y: Any) -> sp.Matrix:
        return sp.Matrix([[sp.diff(expr, yi) for yi in y]])

    @staticmethod
    def zeros(r: int, c: int) -> sp.Matrix:
        return sp.zeros(r, c)

    @staticmethod
    def scalar(mat: Any) -> Any:
        return mat[0, 0]

    @staticmethod
    def transpose(mat: Any) -> Any:
        return mat.T

    @staticmethod
    def domain(c: Any, m: Any, logm: Any, N: Any, s: Any) -> tuple[Any, Any, Any]:
        return c, m, logm

    @staticmethod
    def finalize(kd: Any, c: Any, a: Any, N: Any, s: Any) -> Any:
        return kd + c * a.T


class _CasadiBackend:
    """Floating-point backend on casadi SX with guarded branches."""

    name = "casadi"

    @staticmethod
    def const(x: Any) -> float:
        return float(x)

    sqrt = staticmethod(ca.sqrt)
    exp = staticmethod(ca.exp)
    log = staticmethod(ca.log)
    hypot = staticmethod(ca.hypot)

    @staticmethod
    def max0(x: Any) -> Any:
        return ca.fmax(0, x)

    @staticmethod
    def softplus(x: Any) -> Any:
        return ca.if_else(x > 0, x + ca.log1p(ca.exp(-x)), ca.log1p(ca.exp(x)))

    @staticmethod
    def log_softplus_neg(z: Any) -> Any:
        """log(log(1 + exp(-z))) for z > 0, without underflow for large z."""
        t = ca.exp(-z)
        return ca.if_else(z > 30, -z - t / 2, ca.log(ca.log1p(t)))

    @staticmethod
    def _cf_tail(z: Any) -> Any:
        # Laplace continued fraction: Phi(-z)/pdf(z) = 1/(z + 1/(z + 2/(z + 3/(z + ...))))
        # hence r(z) - z = 1/(z + 2/(z + 3/(z + ...))).  Accurate to ~1e-16 for z >= 3.
        zz = ca.fmax(z, _GAUSS_CF_SWITCH)  # keep the unselected branch finite
        t = zz
        for k in range(_GAUSS_CF_TERMS, 1, -1):
            t = zz + k / t
        return 1 / t

    @classmethod
    def hazard(cls, z: Any) -> Any:
        zd = ca.fmin(z, _GAUSS_CF_SWITCH)
        direct = math.sqrt(2 / math.pi) * ca.exp(-(zd**2) / 2) / (1 - ca.erf(zd / math.sqrt(2)))
        return ca.if_else(z > _GAUSS_CF_SWITCH, z + cls._cf_tail(z), direct)

    @classmethod
    def hazard_excess(cls, z: Any) -> Any:
        zd = ca.fmin(z, _GAUSS_CF_SWITCH)
        direct = math.sqrt(2 / math.pi) * ca.exp(-(zd**2) / 2) / (1 - ca.erf(zd / math.sqrt(2)))
        return ca.if_else(z > _GAUSS_CF_SWITCH, cls._cf_tail(z), direct - zd)

    @staticmethod
    def safe_pos(s: Any) -> Any:
        return ca.if_else(s > 0, s, 1)

    @staticmethod
    def branch(
        cond: Callable[[], Any], if_true: Any, if_false: Any, *, exact: Any, alt: Any = None
    ) -> Any:
        return ca.if_else(cond(), if_true, if_false)

    @staticmethod
    def softmin(parts: Sequence[Any], k: Any) -> tuple[Any, list[Any]]:
        lo = parts[0]
        for hi in parts[1:]:
            lo = ca.fmin(lo, hi)
        terms = [ca.exp(-k * (hi - lo)) for hi in parts]  # each <= 1, one equals 1
        total = terms[0]
        for t in terms[1:]:
            total = total + t
        return lo - ca.log(total) / k, [t / total for t in terms]

    @staticmethod
    def gradient(expr: Any, y: Any) -> Any:
        return ca.jacobian(expr, y)

    @staticmethod
    def zeros(r: int, c: int) -> Any:
        return ca.SX.zeros(r, c)

    @staticmethod
    def scalar(mat: Any) -> Any:
        return mat[0, 0]

    @staticmethod
    def transpose(mat: Any) -> Any:
        return mat.T

    @staticmethod
    def domain(c: Any, m: Any, logm: Any, N: Any, s: Any) -> tuple[Any, Any, Any]:
        inf = float("inf")
        c = ca.if_else(s > 0, c, ca.if_else(N < 0, 0, inf))
        m = ca.if_else(s > 0, m, -N)
        logm = ca.if_else(s > 0, logm, ca.log(ca.fmax(-N, 0)))
        return c, m, logm

    @staticmethod
    def finalize(kd: Any, c: Any, a: Any, N: Any, s: Any) -> Any:
        ok = ca.logic_or(N < 0, ca.logic_and(s > 0, c < float("inf")))
        c_ok = ca.if_else(ok, c, 0)
        kappa = kd + c_ok * a.T
        return ca.if_else(ok, kappa, float("inf") * ca.DM.ones(kd.shape))


_SYMPY = _SympyBackend()


def _difference(hj: sp.Expr, hi: sp.Expr) -> sp.Expr:
    """``hj - hi``, expanded when both are polynomials (two discs: an affine function)."""
    d = hj - hi
    return sp.expand(d) if d.is_polynomial() else d


def _placeholders(n: int, y: Sequence[sp.Symbol]) -> tuple[sp.Expr, list[sp.Expr]]:
    """``H(y)`` and ``W_j(y)``, undefined functions standing for the soft-min and its weights."""
    H = sp.Function("_lse_H", real=True)(*y)
    return H, [sp.Function(f"_lse_W{j}", real=True)(*y) for j in range(n)]


_CASADI = _CasadiBackend()


# --------------------------------------------------------------------------------------
# sympy -> casadi (object translation, never strings)
# --------------------------------------------------------------------------------------
_UNARY = {
    sp.exp: ca.exp,
    sp.log: ca.log,
    sp.sin: ca.sin,
    sp.cos: ca.cos,
    sp.tan: ca.tan,
    sp.asin: ca.asin,
    sp.acos: ca.acos,
    sp.atan: ca.atan,
    sp.sinh: ca.sinh,
    sp.cosh: ca.cosh,
    sp.tanh: ca.tanh,
    sp.asinh: ca.asinh,
    sp.acosh: ca.acosh,
    sp.atanh: ca.atanh,
    sp.Abs: ca.fabs,
    sp.sign: ca.sign,
    sp.floor: ca.floor,
    sp.ceiling: ca.ceil,
    sp.erf: ca.erf,
}


_FOLDS: tuple[tuple[type, Callable[[Any, Any], Any]], ...] = (
    (sp.Add, lambda p, q: p + q),
    (sp.Mul, lambda p, q: p * q),
    (sp.Max, ca.fmax),
    (sp.Min, ca.fmin),
    (sp.And, ca.logic_and),
    (sp.Or, ca.logic_or),
)
"""Operations of several arguments, folded left to right (the order of sympy's args)."""

_RELATIONS: dict[type, Callable[[Any, Any], Any]] = {
    sp.StrictLessThan: lambda p, q: p < q,
    sp.LessThan: lambda p, q: p <= q,
    sp.StrictGreaterThan: lambda p, q: p > q,
    sp.GreaterThan: lambda p, q: p >= q,
    sp.Eq: lambda p, q: p == q,
    sp.Ne: lambda p, q: p != q,
}


def _to_casadi(expr: Any, symmap: dict[sp.Symbol, Any], memo: dict[Any, Any]) -> Any:
    """Translate a sympy expression tree into casadi SX (memoised on subtrees)."""
    if expr in memo:
        return memo[expr]
    out = _leaf_to_casadi(expr, symmap)
    if out is None:
        out = _node_to_casadi(expr, lambda e: _to_casadi(e, symmap, memo))
    memo[expr] = out
    return out


def _leaf_to_casadi(expr: Any, symmap: dict[sp.Symbol, Any]) -> Any:
    """A symbol, a truth value or a real number as SX; None for any other expression."""
    if isinstance(expr, sp.Symbol):
        if expr not in symmap:
            raise FilterError(f"undeclared symbol {expr} in a filter expression")
        return symmap[expr]
    if expr is sp.true:
        return ca.SX(1)
    if expr is sp.false:
        return ca.SX(0)
    if expr.is_number and not expr.has(sp.I):
        v = complex(expr.evalf(30))
        if v.imag != 0:
            raise FilterError(f"complex constant {expr}")
        return ca.SX(v.real)
    return None


def _node_to_casadi(expr: Any, conv: Callable[[Any], Any]) -> Any:
    """An operation node as SX, its arguments translated by ``conv``."""
    for kind, op in _FOLDS:
        if isinstance(expr, kind):
            return functools.reduce(op, [conv(t) for t in expr.args])
    if isinstance(expr, sp.Pow):
        return _pow_to_casadi(expr, conv)
    if isinstance(expr, sp.erfc):
        return 1 - ca.erf(conv(expr.args[0]))
    if isinstance(expr, sp.atan2):
        num, den = (conv(t) for t in expr.args)
        return ca.atan2(num, den)
    if isinstance(expr, sp.Piecewise):
        out = ca.SX(float("nan"))
        for e, cnd in reversed(expr.args):
            ce = conv(e)
            out = ce if cnd is sp.true else ca.if_else(conv(cnd), ce, out)
        return out
    if isinstance(expr, sp.core.relational.Relational):
        lhs, rhs = conv(expr.lhs), conv(expr.rhs)
        return _RELATIONS[type(expr)](lhs, rhs)
    if isinstance(expr, sp.Not):
        return ca.logic_not(conv(expr.args[0]))
    if type(expr) in _UNARY and len(expr.args) == 1:
        return _UNARY[type(expr)](conv(expr.args[0]))
    raise FilterError(f"cannot translate {type(expr).__name__} ({expr}) to casadi")


def _pow_to_casadi(expr: sp.Pow, conv: Callable[[Any], Any]) -> Any:
    """``base**ex``: integer powers, square roots and their reciprocals exactly as such."""
    base, ex = expr.args
    cb = conv(base)
    if ex.is_Integer:
        k = int(ex)
        return cb**k if k >= 0 else 1 / (cb ** (-k))
    if ex == sp.S.Half:
        return ca.sqrt(cb)
    if ex == -sp.S.Half:
        return 1 / ca.sqrt(cb)
    return cb ** conv(ex)


def _matrix_to_casadi(mat: sp.MatrixBase, symmap: dict, memo: dict) -> Any:
    rows, cols = mat.shape
    out = ca.SX.zeros(rows, cols)
    for i in range(rows):
        for j in range(cols):
            out[i, j] = _to_casadi(mat[i, j], symmap, memo)
    return out


# --------------------------------------------------------------------------------------
# Input checks
# --------------------------------------------------------------------------------------
def _as_number(x: Any, name: str, *, positive: bool = True) -> sp.Expr:
    if isinstance(x, str):
        raise TypeError(f"{name} must be a number, not a string (strings are never parsed)")
    if isinstance(x, bool):
        raise TypeError(f"{name} must be a number, not bool")
    if isinstance(x, sp.Basic):
        if not x.is_number:
            raise FilterError(f"{name} must be a numeric constant, got {x}")
        v = x
    elif isinstance(x, Fraction):
        v = sp.Rational(x.numerator, x.denominator)
    elif isinstance(x, numbers.Integral):
        v = sp.Integer(int(x))
    elif isinstance(x, numbers.Real):
        if not math.isfinite(float(x)):
            raise FilterError(f"{name} must be finite, got {x}")
        v = sp.Float(float(x))
    else:
        raise TypeError(f"{name}: unsupported type {type(x).__name__}")
    if not v.is_real or (positive and not bool(v > 0)):
        raise FilterError(f"{name} must be a real number > 0, got {v}")
    return v


def _as_matrix(x: Any, name: str) -> sp.ImmutableMatrix:
    if not isinstance(x, sp.MatrixBase):
        raise TypeError(f"{name} must be a sympy Matrix, got {type(x).__name__}")
    for e in x:
        if not isinstance(e, sp.Basic):
            raise TypeError(f"{name} has a non-sympy entry {e!r}")
    return sp.ImmutableMatrix(x)


def _check_expr(e: Any, name: str) -> sp.Expr:
    if isinstance(e, str):
        raise TypeError(f"{name} must be a sympy expression, not a string")
    if not isinstance(e, sp.Expr):
        raise TypeError(f"{name} must be a sympy Expr, got {type(e).__name__}")
    return e


def _check_symbols(y: Any) -> tuple[sp.Symbol, ...]:
    y = tuple(y)
    if not y:
        raise FilterError("y must contain at least one symbol")
    for yi in y:
        if not isinstance(yi, sp.Symbol):
            raise TypeError(f"ROM state entries must be sympy Symbols, got {yi!r}")
    if len(set(y)) != len(y):
        raise FilterError("ROM state symbols must be distinct")
    return y


def _check_free(exprs: Sequence[sp.Basic], y: tuple[sp.Symbol, ...], name: str) -> None:
    extra: set[sp.Symbol] = set()
    for e in exprs:
        extra |= e.free_symbols - set(y)
    if extra:
        names = ", ".join(sorted(str(v) for v in extra))
        raise FilterError(f"{name} depends on undeclared symbol(s) {names}; only y may appear")


# --------------------------------------------------------------------------------------
# Constraint composition
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Combination:
    """Smooth under-approximation of ``min_i h_i`` (TamasLCSS23).

    ``h = -(1/k) log(sum_i exp(-k h_i))`` satisfies
    ``min_i h_i - log(n)/k <= h <= min_i h_i`` (``n`` parts, sharpness ``k``),
    so ``h >= 0`` implies every ``h_i >= 0`` (docs/method.md, section 2,
    "Several constraints").  A single constraint passes through unchanged
    (``undercut = 0``).

    Attributes
    ----------
    parts : tuple of sympy.Expr
        The individual constraints ``h_i``.
    sharpness : sympy number or None
        ``k``; None for a single constraint.
    h : sympy.Expr
        The symbolic composition (exact form; evaluate numerically with
        :meth:`evaluate`, which shifts by ``min_i h_i`` inside the log-sum-exp).
    undercut : sympy.Expr
        ``log(n)/k`` (0 for one part): the largest amount by which ``h`` can
        fall below ``min_i h_i``.
    """

    parts: tuple[sp.Expr, ...]
    sharpness: sp.Expr | None
    h: sp.Expr
    undercut: sp.Expr

    @property
    def n_parts(self) -> int:
        return len(self.parts)

    def function(self, y: Sequence[sp.Symbol]) -> ca.Function:
        """casadi ``Function('h', [y], [h, min_i h_i])`` in the stable (shifted) form."""
        y = _check_symbols(y)
        ysx = ca.SX.sym("y", len(y))
        symmap = {yi: ysx[i] for i, yi in enumerate(y)}
        memo: dict = {}
        parts = [_to_casadi(p, symmap, memo) for p in self.parts]
        h, _ = _compose(_CASADI, parts, self.sharpness)
        lo = parts[0]
        for p in parts[1:]:
            lo = ca.fmin(lo, p)
        return ca.Function("h", [ysx], [h, lo], ["y"], ["h", "hmin"])

    def evaluate(self, y: Sequence[sp.Symbol], points: Any) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(h, min_i h_i)`` at ``points`` (shape (M, n)) as arrays of shape (M,)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        h, lo = self.function(y)(pts.T)
        return np.asarray(h).ravel(), np.asarray(lo).ravel()


def _compose(B: Any, parts: Sequence[Any], k: Any) -> tuple[Any, list[Any] | None]:
    if len(parts) == 1:
        return parts[0], None
    return B.softmin(parts, B.const(k))


def combine_constraints(hs: Sequence[sp.Expr] | sp.Expr, sharpness: Any = None) -> Combination:
    """Combine constraints ``h_i >= 0`` into one smooth ``h`` (log-sum-exp soft-min).

    Parameters
    ----------
    hs : sympy.Expr or sequence of sympy.Expr
        The constraints ``h_i(y)``.
    sharpness : positive number, optional
        ``k > 0``; required when there are two or more constraints.  Larger
        ``k`` means a smaller undercut ``log(n)/k`` but a faster-varying ``h``
        (hence filter).

    Returns
    -------
    Combination
        With ``h = -(1/k) log(sum_i exp(-k h_i))`` and the bound
        ``min_i h_i - log(n)/k <= h <= min_i h_i``.
    """
    if isinstance(hs, sp.Expr):
        hs = [hs]
    parts = tuple(_check_expr(e, f"h[{i}]") for i, e in enumerate(hs))
    if not parts:
        raise FilterError("at least one constraint is required")
    if len(parts) == 1:
        k = None if sharpness is None else _as_number(sharpness, "sharpness")
        return Combination(parts, k, parts[0], sp.S.Zero)
    if sharpness is None:
        raise FilterError("sharpness k is required to combine several constraints")
    k = _as_number(sharpness, "sharpness")
    h, undercut = combine_barriers(parts, k)
    return Combination(parts, k, h, undercut)


# --------------------------------------------------------------------------------------
# Multipliers phi and the per-kind corrections
# --------------------------------------------------------------------------------------
def multiplier_phi(kind: str, u: sp.Expr, tau: Any = None) -> sp.Expr:
    """The multiplier function ``phi(u)`` of a filter kind, as a sympy expression.

    ``kappa = kappa_d + phi(u) a^T`` with ``u = N/||a||^2``.  See the module
    docstring for the table; this is the definition the division-free forms of
    :func:`build_filter` are checked against.
    """
    kind = _normalize_kind(kind)
    if kind == "qp":
        return sp.Max(0, u)
    t = _as_number(tau, "tau")
    if kind == "softplus":
        return t * sp.log(1 + sp.exp(u / t))
    if kind == "gaussian":
        return t * _SYMPY.hazard(u / t)
    if kind == "sontag":
        return u + sp.sqrt(u**2 + t)
    return (u + sp.sqrt(u**2 + t)) / 2


def tail_bound(kind: str, N: float, norm_a: float, tau: float) -> float:
    """Upper bound on ``||kappa - kappa_d||`` where ``N < 0`` (see module docstring).

    Parameters
    ----------
    kind : str
        A smooth kind.
    N : float
        The slack ``b - a . kappa_d``; must be negative.
    norm_a : float
        ``||L_g h||``.
    tau : float
        The smoothing parameter.
    """
    kind = _normalize_kind(kind)
    if N >= 0:
        raise FilterError("the tail bound needs N < 0")
    s = norm_a**2
    if kind == "softplus":
        return tau * norm_a * math.exp(-abs(N) / (tau * s)) if s > 0 else 0.0
    if kind == "gaussian":
        if s == 0:
            return 0.0
        return tau * math.sqrt(2 / math.pi) * norm_a * math.exp(-(N**2) / (2 * tau**2 * s**2))
    if kind == "sontag":
        return tau * norm_a**3 / (2 * abs(N))
    if kind == "half_sontag":
        return tau * norm_a**3 / (4 * abs(N))
    raise FilterError(f"no tail bound for kind {kind!r}")


def _coef_qp(B: Any, N: Any, s: Any, tau: Any) -> tuple[Any, Any, Any]:
    c = B.branch(lambda: N > 0, N / B.safe_pos(s), B.const(0), exact=B.max0(N) / s)
    m = B.max0(-N)
    return c, m, B.log(m)


def _coef_softplus(B: Any, N: Any, s: Any, tau: Any) -> tuple[Any, Any, Any]:
    z = N / (tau * B.safe_pos(s))
    c_exact = tau * B.softplus(z)
    # N <= -745 tau s: the exact double is 0 (no division)
    c = B.branch(lambda: N + _SOFTPLUS_TAIL * tau * s <= 0, B.const(0), c_exact, exact=c_exact)
    m_pos = tau * s * B.softplus(-z)  # = s (phi(u) - u), exact for all N where s > 0
    m_neg = -N + tau * s * B.softplus(z)
    m = B.branch(lambda: N > 0, m_pos, m_neg, exact=m_pos)
    logm = B.branch(
        lambda: N > 0,
        B.log(tau) + B.log(B.safe_pos(s)) + B.log_softplus_neg(z),
        B.log(m_neg),
        exact=None,
    )
    return c, m, logm


def _coef_gaussian(B: Any, N: Any, s: Any, tau: Any) -> tuple[Any, Any, Any]:
    z = N / (tau * B.safe_pos(s))
    c_exact = tau * B.hazard(z)
    c = B.branch(lambda: N + _GAUSS_TAIL * tau * s <= 0, B.const(0), c_exact, exact=c_exact)
    m_pos = tau * s * B.hazard_excess(z)
    m_neg = -N + tau * s * B.hazard(z)
    m = B.branch(lambda: N > 0, m_pos, m_neg, exact=m_pos)
    logm = B.branch(
        lambda: N > 0,
        B.log(tau) + B.log(B.safe_pos(s)) + B.log(B.hazard_excess(z)),
        B.log(m_neg),
        exact=None,
    )
    return c, m, logm


def _coef_sontag_family(half: bool) -> Callable[[Any, Any, Any, Any], tuple[Any, Any, Any]]:
    k = 2 if half else 1

    def coef(B: Any, N: Any, s: Any, tau: Any) -> tuple[Any, Any, Any]:
        R = B.hypot(N, B.sqrt(tau) * s)  # sqrt(N^2 + tau s^2)
        c_neg = tau * s / (k * (R - N))  # division-free in s; denominator >= 2|N| for N < 0
        c_pos = (N + R) / (k * B.safe_pos(s))
        c = B.branch(lambda: N < 0, c_neg, c_pos, exact=c_neg, alt=c_pos)
        if not half:
            return c, R, B.log(R)
        m_neg = (R - N) / 2
        m_pos = tau * s**2 / (2 * (R + N))
        m = B.branch(lambda: N < 0, m_neg, m_pos, exact=m_neg, alt=m_pos)
        logm = B.branch(
            lambda: N < 0,
            B.log(m_neg),
            B.log(tau) + 2 * B.log(B.safe_pos(s)) - B.log(2 * (R + N)),
            exact=None,
        )
        return c, m, logm

    return coef


_COEF = {
    "qp": _coef_qp,
    "softplus": _coef_softplus,
    "gaussian": _coef_gaussian,
    "sontag": _coef_sontag_family(half=False),
    "half_sontag": _coef_sontag_family(half=True),
}


def _normalize_kind(kind: str) -> str:
    if not isinstance(kind, str):
        raise TypeError("kind must be a string")
    k = kind.strip().lower().replace("-", "_")
    if k not in KINDS:
        raise FilterError(f"unknown filter kind {kind!r}; expected one of {', '.join(KINDS)}")
    return k


# --------------------------------------------------------------------------------------
# The single construction
# --------------------------------------------------------------------------------------
@dataclass
class _Assembled:
    h: Any
    grad_h: Any
    a: Any
    b: Any
    N: Any
    s: Any
    c: Any
    margin: Any
    log_margin: Any
    kappa: Any


def _assemble(
    B: Any,
    y: Any,
    f: Any,
    g: Any,
    parts: Sequence[Any],
    kd: Any,
    *,
    kind: str,
    sharpness: Any,
    alpha: Any,
    epsilon: Any,
    sigma: Any,
    tau: Any,
) -> _Assembled:
    """Filter construction, written once for both backends (eq. issf-rom)."""
    grads = [B.gradient(p, y) for p in parts]  # 1 x n rows
    h, weights = _compose(B, parts, sharpness)
    if weights is None:
        grad_h = grads[0]
    else:
        grad_h = weights[0] * grads[0]
        for w, gr in zip(weights[1:], grads[1:], strict=True):
            grad_h = grad_h + w * gr
    Lfh = B.scalar(grad_h @ f)
    a = grad_h @ g  # 1 x m
    s = B.scalar(a @ B.transpose(a))
    b = -Lfh - B.const(alpha) * h + s / B.const(epsilon)
    if sigma is not None:
        b = b + B.scalar(grad_h @ B.transpose(grad_h)) / B.const(sigma)
    N = b - B.scalar(a @ kd)
    t = None if tau is None else B.const(tau)
    c, m, logm = _COEF[kind](B, N, s, t)
    c, m, logm = B.domain(c, m, logm, N, s)
    kappa = B.finalize(kd, c, a, N, s)
    return _Assembled(h, grad_h, a, b, N, s, c, m, logm, kappa)


@dataclass(frozen=True)
class FilterParams:
    """Gains and smoothing of a filter (exact sympy numbers).

    ``sigma = None`` drops the ``(1/sigma)||grad h||^2`` term (allowed only
    when ``delta = 0`` is proved, docs/method.md section 0).
    """

    kind: str
    alpha: sp.Expr
    epsilon: sp.Expr
    sigma: sp.Expr | None
    tau: sp.Expr | None
    sharpness: sp.Expr | None


@dataclass(frozen=True, eq=False)
class RomFilter:
    """A ROM safety filter ``kappa = kappa_d + phi(u) a^T`` (eq. issf-rom).

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    tau : sympy number or None
        Smoothing parameter (None for ``qp``).
    smooth : bool
        False for ``qp`` (Lipschitz, not C^1: for simulation and code, not for
        certification, docs/method.md section 2), True otherwise.
    y, f, g, kappa_d : symbols and sympy matrices of the ROM.
    h : sympy.Expr
        The (possibly composed) constraint.
    combination : Combination
    a : sympy.ImmutableMatrix
        ``L_g h`` (1 x m).
    b : sympy.Expr
        ``-L_f h - alpha h + (1/eps)||a||^2 [+ (1/sigma)||grad h||^2]``.
    N : sympy.Expr
        Slack ``b - a . kappa_d``.
    s : sympy.Expr
        ``||a||^2``.
    coefficient : sympy.Expr
        ``phi(N/s)`` in its division-free form (``kappa = kappa_d + coefficient a^T``).
    kappa : sympy.ImmutableMatrix
        Symbolic filter (m x 1), exact analytic form.
    margin_expr : sympy.Expr
        ``a . kappa - b`` (the ISSf margin, by definition).  To be bounded
        rigorously by the bounds module.
    margin_excess_expr : sympy.Expr
        The same margin in closed form ``s (phi(u) - u)`` (``max(0, -N)`` for
        qp, ``sqrt(N^2 + tau s^2)`` for Sontag, ``(R - N)/2`` for half-Sontag,
        ``tau s log(1 + exp(-N/(tau s)))`` for softplus), algebraically equal to
        ``margin_expr`` wherever ``a != 0``; usually far easier to bound.
    params : FilterParams
    function : casadi.Function
        ``Function('kappa', [y], [kappa])`` (numerically guarded form).
    aux_function : casadi.Function
        ``y -> (h, a^T, b, N, s, margin, log_margin)``, margin in stable form.
    kappa_forms : tuple of sympy.ImmutableMatrix
        Algebraically identical symbolic forms of ``kappa``, ``kappa_forms[0] is kappa``;
        each is finite and well conditioned on a different part of the domain (module
        docstring, "Equivalent symbolic forms", for the identities and their proofs).
        Every form equals the filter at every point where that form is defined, so they
        may be passed together to the bounds module (``alternatives=``).  Order: for the
        plain composition, then (``n >= 2`` constraints) the self-shifted one, the
        division-free multiplier form and then its alternative (Sontag kinds and softplus).
    jacobian_forms : tuple of sympy.ImmutableMatrix
        Identical forms of ``J_kappa = kappa.jacobian(y)`` (first), aligned with
        ``kappa_forms``: ``jacobian_forms[i]`` is the Jacobian of ``kappa_forms[i]``, by
        plain differentiation for the plain composition and by the chain rule through the
        soft-min (exact derivative identities) for the self-shifted one.  For a bound of
        ``||J_kappa (f + g kappa)||`` use ``jacobian_forms[i] (f + g kappa_forms[i])``.
    margin_excess_forms : tuple of sympy.Expr
        Identical forms of ``margin_excess_expr`` (first), aligned with ``kappa_forms``.
    s_forms, b_forms : tuple of sympy.Expr
        Identical forms of ``s`` and ``b`` (first: the attributes themselves), one per
        composition form (plain, then self-shifted for ``n >= 2``); aligned, so
        ``Max(s_forms[i], -b_forms[i])`` are identical forms of the ISSf separation
        function ``max(||a||^2, -b)``.
    """

    kind: str
    tau: sp.Expr | None
    smooth: bool
    y: tuple[sp.Symbol, ...]
    f: sp.ImmutableMatrix
    g: sp.ImmutableMatrix
    kappa_d: sp.ImmutableMatrix
    h: sp.Expr
    combination: Combination
    a: sp.ImmutableMatrix
    b: sp.Expr
    N: sp.Expr
    s: sp.Expr
    coefficient: sp.Expr
    kappa: sp.ImmutableMatrix
    margin_expr: sp.Expr
    margin_excess_expr: sp.Expr
    params: FilterParams
    function: ca.Function = field(repr=False)
    aux_function: ca.Function = field(repr=False)
    kappa_forms: tuple[sp.ImmutableMatrix, ...] = field(default=(), repr=False)
    margin_excess_forms: tuple[sp.Expr, ...] = field(default=(), repr=False)
    s_forms: tuple[sp.Expr, ...] = field(default=(), repr=False)
    b_forms: tuple[sp.Expr, ...] = field(default=(), repr=False)

    def __post_init__(self) -> None:
        defaults = {
            "kappa_forms": (self.kappa,),
            "margin_excess_forms": (self.margin_excess_expr,),
            "s_forms": (self.s,),
            "b_forms": (self.b,),
        }
        for name, default in defaults.items():
            forms = tuple(getattr(self, name)) or default
            if forms[0] != default[0]:
                raise FilterError(f"{name}[0] must be the filter's own expression")
            object.__setattr__(self, name, forms)
        if len(self.s_forms) != len(self.b_forms):
            raise FilterError("s_forms and b_forms must be aligned")
        if any(F.shape != self.kappa.shape for F in self.kappa_forms):
            raise FilterError("every kappa form must have the shape of kappa")

    @functools.cached_property
    def jacobian_forms(self) -> tuple[sp.ImmutableMatrix, ...]:
        """Identical forms of ``J_kappa``, aligned with ``kappa_forms`` (computed once).

        ``jacobian_forms[0] == kappa.jacobian(y)``.  ``jacobian_forms[i]`` is the Jacobian of
        ``kappa_forms[i]``: plain differentiation for the plain composition, the chain rule
        through the soft-min (module docstring) for the self-shifted one.  For
        ``||J_kappa (f + g kappa)||`` use ``jacobian_forms[i] (f + g kappa_forms[i])``.
        For a composition the plain forms are rarely finite on boxes wider than about
        ``1 / (k |grad(h_l - h_j)|)`` away from the obstacles, and cost as much as the
        others to enclose: any identical form may be the bounder's main expression, so a
        caller may pass only the self-shifted ones (``[2:]``).
        """
        return _jacobian_forms(self)

    @property
    def n(self) -> int:
        return len(self.y)

    @property
    def m(self) -> int:
        return self.kappa_d.shape[0]

    def _columns(self, points: Any) -> tuple[np.ndarray, bool]:
        pts = np.asarray(points, dtype=float)
        single = pts.ndim == 1
        pts = np.atleast_2d(pts)
        if pts.shape[1] != self.n:
            raise FilterError(f"points must have {self.n} columns, got shape {pts.shape}")
        return pts.T, single

    def evaluate(self, points: Any) -> np.ndarray:
        """kappa at ``points`` ((M, n) -> (M, m); (n,) -> (m,)).

        Rows are ``+inf`` where the filter is undefined (``a = 0`` and
        ``b >= 0``, see :meth:`defined`); never NaN for finite inputs.
        """
        cols, single = self._columns(points)
        out = np.asarray(self.function(cols)).reshape(self.m, -1).T
        return out[0] if single else out

    def terms(self, points: Any) -> dict[str, np.ndarray]:
        """``h, a (M, m), b, N, s, margin, log_margin`` at ``points`` (stable numerics)."""
        cols, single = self._columns(points)
        res = self.aux_function(cols)
        names = ("h", "a", "b", "N", "s", "margin", "log_margin")
        out = {}
        for name, val in zip(names, res, strict=True):
            arr = np.asarray(val)
            arr = arr.reshape(self.m, -1).T if name == "a" else arr.ravel()
            out[name] = arr[0] if single else arr
        return out

    def margin(self, points: Any) -> np.ndarray:
        """ISSf margin ``a . kappa - b`` in stable form (``-b`` where ``a = 0``)."""
        return self.terms(points)["margin"]

    def log_margin(self, points: Any) -> np.ndarray:
        """Natural log of the margin, finite even where the margin underflows."""
        return self.terms(points)["log_margin"]

    def defined(self, points: Any) -> np.ndarray:
        """True where the filter is defined (``a != 0`` or ``N < 0``)."""
        t = self.terms(points)
        return (t["s"] > 0) | (t["N"] < 0)


def build_filter(
    y: Sequence[sp.Symbol],
    f: sp.MatrixBase,
    g: sp.MatrixBase,
    h: sp.Expr | Combination,
    kappa_d: sp.MatrixBase,
    *,
    alpha: Any,
    epsilon: Any,
    sigma: Any = None,
    kind: str = "half_sontag",
    tau: Any = None,
) -> RomFilter:
    """Build the ROM safety filter of docs/method.md section 2.

    Parameters
    ----------
    y : sequence of sympy.Symbol
        ROM state (n symbols).
    f : sympy.Matrix
        Drift, n x 1.
    g : sympy.Matrix
        Actuation, n x m.
    h : sympy.Expr or Combination
        The constraint; use :func:`combine_constraints` for several.
    kappa_d : sympy.Matrix
        Desired controller, m x 1, a function of y only.
    alpha, epsilon : positive numbers
        Gains of eq. (issf-rom).
    sigma : positive number or None
        None drops the ``(1/sigma)||grad h||^2`` term.
    kind : {"qp", "softplus", "gaussian", "sontag", "half_sontag"}
        The multiplier ``phi`` (module docstring).  ``qp`` is not C^1
        (``smooth=False``): use it for simulation/code, not certification.
    tau : positive number
        Smoothing parameter; required for the smooth kinds, must be None for qp.

    Returns
    -------
    RomFilter
        Symbolic kappa, a, b, N, margin and the casadi function built from the
        same construction.

    Notes
    -----
    ``a . kappa - b = ||a||^2 (phi(u) - u) > 0`` wherever ``a != 0`` for the
    smooth kinds (strict eq. issf-rom); the QP filter meets it with equality
    where active.  Where ``a = 0`` and ``b >= 0`` no filter exists.
    """
    y = _check_symbols(y)
    kind = _normalize_kind(kind)
    f, g, kd = _checked_model(len(y), f, g, kappa_d)
    comb = h if isinstance(h, Combination) else combine_constraints([_check_expr(h, "h")])
    _check_free([f, g, kd, *comb.parts], y, "the filter input")
    params = _filter_params(kind, comb.sharpness, alpha, epsilon, sigma, tau)
    return _make_filter(y, f, g, kd, comb, params)


def _checked_model(
    n: int, f: sp.MatrixBase, g: sp.MatrixBase, kappa_d: sp.MatrixBase
) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """f (n x 1), g (n x m) and kappa_d (m x 1) as matrices, their shapes checked."""
    f = _as_matrix(f, "f")
    g = _as_matrix(g, "g")
    kd = _as_matrix(kappa_d, "kappa_d")
    if f.shape != (n, 1):
        raise FilterError(f"f must be {n} x 1, got {f.shape}")
    if g.shape[0] != n or g.shape[1] < 1:
        raise FilterError(f"g must be {n} x m, got {g.shape}")
    m = g.shape[1]
    if kd.shape != (m, 1):
        raise FilterError(f"kappa_d must be {m} x 1, got {kd.shape}")
    return f, g, kd


def _filter_params(
    kind: str, sharpness: Any, alpha: Any, epsilon: Any, sigma: Any, tau: Any
) -> FilterParams:
    """The gains as exact numbers; tau is required by the smooth kinds, refused by qp."""
    alpha_v = _as_number(alpha, "alpha")
    eps_v = _as_number(epsilon, "epsilon")
    sigma_v = None if sigma is None else _as_number(sigma, "sigma")
    if kind == "qp":
        if tau is not None:
            raise FilterError("tau is not used by the qp filter; pass tau=None")
        tau_v = None
    else:
        if tau is None:
            raise FilterError(f"kind {kind!r} needs a smoothing parameter tau > 0")
        tau_v = _as_number(tau, "tau")
    return FilterParams(kind, alpha_v, eps_v, sigma_v, tau_v, sharpness)


def _make_filter(
    y: tuple, f: sp.Matrix, g: sp.Matrix, kd: sp.Matrix, comb: Combination, params: FilterParams
) -> RomFilter:
    """The symbolic construction, its equivalent forms and the casadi functions."""
    common = _params_common(params)
    sym = _assemble(
        _SYMPY, y, sp.Matrix(f), sp.Matrix(g), list(comb.parts), sp.Matrix(kd), **common
    )
    forms = _equivalent_forms(sym, y, f, g, comb, kd, common)
    fun, aux = _casadi_functions(y, f, g, comb, kd, common)
    a_sym = sp.ImmutableMatrix(sym.a)
    kappa_sym = sp.ImmutableMatrix(sym.kappa)
    margin_expr = (a_sym * kappa_sym)[0, 0] - sym.b
    return RomFilter(
        kind=params.kind,
        tau=params.tau,
        smooth=params.kind in SMOOTH_KINDS,
        y=y,
        f=f,
        g=g,
        kappa_d=kd,
        h=sym.h,
        combination=comb,
        a=a_sym,
        b=sym.b,
        N=sym.N,
        s=sym.s,
        coefficient=sym.c,
        kappa=kappa_sym,
        margin_expr=margin_expr,
        margin_excess_expr=sym.margin,
        params=params,
        function=fun,
        aux_function=aux,
        **forms,
    )


def _casadi_functions(
    y: tuple, f: sp.Matrix, g: sp.Matrix, comb: Combination, kd: sp.Matrix, common: dict
) -> tuple[ca.Function, ca.Function]:
    """The same construction in casadi: kappa(y), and (h, a, b, N, s, margins)(y)."""
    ysx = ca.SX.sym("y", len(y))
    symmap = {yi: ysx[i] for i, yi in enumerate(y)}
    memo: dict = {}
    num = _assemble(
        _CASADI,
        ysx,
        _matrix_to_casadi(f, symmap, memo),
        _matrix_to_casadi(g, symmap, memo),
        [_to_casadi(p, symmap, memo) for p in comb.parts],
        _matrix_to_casadi(kd, symmap, memo),
        **common,
    )
    fun = ca.Function("kappa", [ysx], [num.kappa], ["y"], ["kappa"])
    aux = ca.Function(
        "filter_aux",
        [ysx],
        [num.h, num.a.T, num.b, num.N, num.s, num.margin, num.log_margin],
        ["y"],
        ["h", "a", "b", "N", "s", "margin", "log_margin"],
    )
    return fun, aux


def _form_keys(n_parts: int, kind: str) -> list[tuple[str, bool]]:
    """(composition, alternative multiplier) of each form, in the order of ``kappa_forms``."""
    compositions = ["plain", "self"] if n_parts >= 2 else ["plain"]
    variants = [False, True] if kind in _ALTERNATIVE_KINDS else [False]
    return [(c, v) for c in compositions for v in variants]


def _common(filt: RomFilter) -> dict[str, Any]:
    return _params_common(filt.params)


def _params_common(p: FilterParams) -> dict[str, Any]:
    """The keyword arguments of ``_assemble`` for these gains."""
    return dict(
        kind=p.kind,
        sharpness=p.sharpness,
        alpha=p.alpha,
        epsilon=p.epsilon,
        sigma=p.sigma,
        tau=p.tau,
    )


def _assemble_form(
    backend: _SympyBackend,
    y: tuple[sp.Symbol, ...],
    f: sp.MatrixBase,
    g: sp.MatrixBase,
    comb: Combination,
    kd: sp.MatrixBase,
    common: dict[str, Any],
) -> _Assembled:
    return _assemble(
        backend, y, sp.Matrix(f), sp.Matrix(g), list(comb.parts), sp.Matrix(kd), **common
    )


def _equivalent_forms(
    sym: _Assembled,
    y: tuple[sp.Symbol, ...],
    f: sp.ImmutableMatrix,
    g: sp.ImmutableMatrix,
    comb: Combination,
    kd: sp.ImmutableMatrix,
    common: dict[str, Any],
) -> dict[str, tuple]:
    """The identical symbolic forms of kappa, s, b and the margin (module docstring)."""
    out: dict[str, list] = {
        "kappa_forms": [],
        "margin_excess_forms": [],
        "s_forms": [],
        "b_forms": [],
    }
    for composition, alt in _form_keys(comb.n_parts, common["kind"]):
        if (composition, alt) == ("plain", False):
            asm = sym
        else:
            asm = _assemble_form(_SympyBackend(composition, alt), y, f, g, comb, kd, common)
        out["kappa_forms"].append(sp.ImmutableMatrix(asm.kappa))
        out["margin_excess_forms"].append(asm.margin)
        if not alt:
            out["s_forms"].append(asm.s)
            out["b_forms"].append(asm.b)
    return {name: tuple(forms) for name, forms in out.items()}


def _jacobian_forms(filt: RomFilter) -> tuple[sp.ImmutableMatrix, ...]:
    """Identical forms of J_kappa aligned with ``filt.kappa_forms`` (module docstring)."""
    comb = filt.combination
    common = _common(filt)
    keys = _form_keys(comb.n_parts, filt.kind)
    if len(keys) != len(filt.kappa_forms):
        # a RomFilter built by hand with its own kappa_forms: plain differentiation only
        return tuple(sp.ImmutableMatrix(F.jacobian(filt.y)) for F in filt.kappa_forms)
    out = []
    for (composition, alt), kappa in zip(keys, filt.kappa_forms, strict=True):
        if composition == "plain":
            out.append(sp.ImmutableMatrix(kappa.jacobian(filt.y)))
            continue
        placeholder = _assemble_form(
            _SympyBackend("placeholder", alt, filt.y),
            filt.y, filt.f, filt.g, comb, filt.kappa_d, common,
        )  # fmt: skip
        jac = _chain_rule_jacobian(placeholder.kappa, filt.y, comb.parts, comb.sharpness, filt.h)
        out.append(sp.ImmutableMatrix(jac))
    return tuple(out)


def _chain_rule_jacobian(
    kappa_ph: sp.MatrixBase,
    y: tuple[sp.Symbol, ...],
    parts: Sequence[sp.Expr],
    k: sp.Expr,
    h: sp.Expr,
) -> sp.Matrix:
    """J_kappa from kappa written with placeholders ``H(y)``, ``W_j(y)`` for the soft-min.

    sympy differentiates ``kappa(y, H(y), W(y))`` by the chain rule, leaving
    ``Derivative(H, y_i)`` and ``Derivative(W_j, y_i)``; these are replaced by the exact
    identities ``dH = sum_l W_l dh_l`` and ``dW_j = -k W_j (dh_j - sum_l W_l dh_l)`` (module
    docstring), then ``H`` by ``h`` and ``W_j`` by the self-shifted weights, so the result
    never differentiates a ratio of exponentials.
    """
    H, W = _placeholders(len(parts), y)
    jac = sp.Matrix(kappa_ph).jacobian(y)
    grads = [[sp.diff(p, yi) for yi in y] for p in parts]
    mean = [sp.Add(*[W[l] * grads[l][i] for l in range(len(parts))]) for i in range(len(y))]
    rules: dict[sp.Expr, sp.Expr] = {}
    for i, yi in enumerate(y):
        rules[sp.Derivative(H, yi)] = mean[i]
        for j, Wj in enumerate(W):
            rules[sp.Derivative(Wj, yi)] = -k * Wj * (grads[j][i] - mean[i])
    jac = jac.xreplace(rules)
    weights = _SympyBackend("self").softmin(parts, k)[1]
    values = {H: h, **{Wj: wj for Wj, wj in zip(W, weights, strict=True)}}
    jac = jac.xreplace(values)
    leftover = set().union(*(e.atoms(sp.Derivative, sp.core.function.AppliedUndef) for e in jac))
    if leftover:
        raise FilterError(f"internal error: placeholders left in a chain-rule Jacobian: {leftover}")
    return jac


# --------------------------------------------------------------------------------------
# Sampled ISSf check
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Region:
    """``Y_c = {y in box : h(y) >= -c}`` (docs/method.md section 2).

    Parameters
    ----------
    bounds : sequence of (lo, hi)
        The box, one pair per ROM coordinate.
    c : float or None
        Inflation; None means the whole box.
    """

    bounds: tuple[tuple[float, float], ...]
    c: float | None = None

    def __post_init__(self) -> None:
        bnds = tuple((float(lo), float(hi)) for lo, hi in self.bounds)
        for lo, hi in bnds:
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise FilterError(f"invalid box bounds {bnds}")
        object.__setattr__(self, "bounds", bnds)
        if self.c is not None:
            cval = float(self.c)
            if not math.isfinite(cval) or cval < 0:
                raise FilterError(f"c must be finite and >= 0, got {self.c}")
            object.__setattr__(self, "c", cval)


@dataclass(frozen=True)
class DegeneratePoint:
    """A point of the region where ``a = L_g h = 0`` (to tolerance).

    ``b >= 0`` there means the ISSf condition cannot hold (infeasible point:
    e.g. an obstacle centre); ``b < 0`` means the filter is defined and equals
    ``kappa_d`` (e.g. a saddle of a log-sum-exp composition).
    """

    point: tuple[float, ...]
    b: float
    norm_a: float
    h: float


@dataclass(frozen=True)
class IssfCheck:
    """Result of :func:`issf_check` (sampled evidence, not proof).

    Attributes
    ----------
    worst_margin : float
        Smallest ``a . kappa - b`` found (stable numerics; may underflow to 0
        for softplus, see ``worst_log_margin``).
    worst_point : tuple of float
    holds_sampled : bool
        Every sampled/optimised margin > 0 and no infeasible point found.
    infeasible_points : tuple of DegeneratePoint
        Points of the region with ``a = 0`` and ``b >= 0``.
    samples : int
        Number of region points evaluated (dense sample).
    label : str
        Always ``"sampled"``.
    worst_log_margin : float
        ``log`` of the worst margin, finite where the margin is positive even if
        it underflows (``-inf`` where the margin is <= 0).
    degenerate_points : tuple of DegeneratePoint
        Points with ``a = 0`` and ``b < 0`` (harmless: kappa = kappa_d there).
    region : Region or None
    """

    worst_margin: float
    worst_point: tuple[float, ...]
    holds_sampled: bool
    infeasible_points: tuple[DegeneratePoint, ...]
    samples: int
    label: str = "sampled"
    worst_log_margin: float = float("nan")
    degenerate_points: tuple[DegeneratePoint, ...] = ()
    region: Region | None = None


def _spread_starts(pts: np.ndarray, key: np.ndarray, count: int, radius: float) -> list[np.ndarray]:
    order = np.argsort(key, kind="stable")
    chosen: list[np.ndarray] = []
    for idx in order:
        p = pts[idx]
        if all(np.linalg.norm(p - q) > radius for q in chosen):
            chosen.append(p)
            if len(chosen) >= count:
                break
    return chosen


_Worst = tuple[float, float, np.ndarray]
"""(log margin, margin, point) of the worst margin found so far."""


@dataclass(frozen=True)
class _IssfSearch:
    """The numeric searches of :func:`issf_check` over one region of one filter.

    Casadi functions of the filter's stable closed form (with exact AD gradients) and the
    SLSQP bounds and constraint ``h >= -c`` of the region.
    """

    filt: RomFilter
    lo: np.ndarray
    hi: np.ndarray
    cval: Any
    f_lm: ca.Function
    f_m: ca.Function
    f_h: ca.Function
    f_s: ca.Function
    f_a: ca.Function

    @classmethod
    def of(cls, filt: RomFilter, region: Region) -> _IssfSearch:
        n = filt.n
        if len(region.bounds) != n:
            raise FilterError(
                f"region has {len(region.bounds)} bounds, the ROM has {n} coordinates"
            )
        lo = np.array([b[0] for b in region.bounds])
        hi = np.array([b[1] for b in region.bounds])
        ysx = ca.SX.sym("y", n)
        h_, a_, b_, N_, s_, m_, lm_ = filt.aux_function(ysx)
        lm_clip = ca.fmax(lm_, -1e4)

        def with_gradient(name: str, e: Any) -> ca.Function:
            return ca.Function(name, [ysx], [e, ca.jacobian(e, ysx)])

        return cls(
            filt,
            lo,
            hi,
            region.c,
            with_gradient("lm", lm_clip),
            with_gradient("m", m_),
            with_gradient("h", h_),
            with_gradient("s", s_),
            with_gradient("a", a_),
        )

    @property
    def diam(self) -> float:
        return float(np.linalg.norm(self.hi - self.lo))

    def samples(self, samples: int, seed: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """A scrambled Sobol sample of the box, kept where ``h >= -c``, with its terms."""
        from scipy.stats import qmc

        lo, hi, cval = self.lo, self.hi, self.cval
        sob = qmc.Sobol(d=self.filt.n, scramble=True, seed=seed)
        base = sob.random_base2(int(math.ceil(math.log2(max(2, samples)))))
        pts = lo + base * (hi - lo)
        t = self.filt.terms(pts)
        keep = np.ones(len(pts), dtype=bool) if cval is None else t["h"] >= -cval
        if not keep.any():
            raise FilterError("the region Y_c has no sampled point: check the box and c")
        return pts[keep], {k: v[keep] for k, v in t.items()}

    def in_region(self, x: np.ndarray, tol: float = 1e-9) -> bool:
        if np.any(x < self.lo - tol) or np.any(x > self.hi + tol):
            return False
        return self.cval is None or float(self.f_h(x)[0]) >= -self.cval - tol

    def minimize(self, objective: ca.Function, x0: np.ndarray, ftol: float) -> np.ndarray:
        """SLSQP from ``x0`` over the region, the result clipped to the box."""
        from scipy.optimize import minimize

        cons = []
        if self.cval is not None:
            cons = [
                {
                    "type": "ineq",
                    "fun": lambda x: float(self.f_h(x)[0]) + self.cval,
                    "jac": lambda x: np.asarray(self.f_h(x)[1]).ravel(),
                }
            ]
        res = minimize(
            lambda x: float(objective(x)[0]),
            x0,
            jac=lambda x: np.asarray(objective(x)[1]).ravel(),
            method="SLSQP",
            bounds=list(zip(self.lo, self.hi, strict=True)),
            constraints=cons,
            options={"maxiter": 200, "ftol": ftol},
        )
        return np.clip(res.x, self.lo, self.hi)

    def worst_margin(self, pts: np.ndarray, t: dict, starts: int) -> _Worst:
        """The least margin: the sampled one, then SLSQP on log m from the worst samples."""
        margins = t["margin"]
        logms = t["log_margin"]
        i0 = int(np.argmin(logms))
        worst = (float(logms[i0]), float(margins[i0]), pts[i0].copy())
        use_log = bool(np.all(logms > -np.inf))
        objective = self.f_lm if use_log else self.f_m
        key = logms if use_log else margins
        for x0 in _spread_starts(pts, key, starts, 0.02 * self.diam):
            try:
                x = self.minimize(objective, x0, 1e-14)
            except (ValueError, ArithmeticError):
                continue
            if not np.all(np.isfinite(x)) or not self.in_region(x):
                continue
            worst = _lower(worst, self.filt.terms(x), x)
        return worst

    def zero_of_a(self, x0: np.ndarray) -> np.ndarray:
        """Minimise ||a||^2 from ``x0``, then solve a(y) = 0 by least squares in the box."""
        from scipy.optimize import least_squares

        x = self.minimize(self.f_s, x0, 1e-16)
        ls = least_squares(
            lambda z: np.asarray(self.f_a(z)[0]).ravel(),
            x,
            jac=lambda z: np.asarray(self.f_a(z)[1]),
            bounds=(self.lo, self.hi),
            xtol=1e-15,
            ftol=1e-15,
            gtol=1e-15,
        )
        return ls.x

    def zeros_of_a(
        self, pts: np.ndarray, t: dict, starts: int, a_tol: float, worst: _Worst
    ) -> tuple[list[DegeneratePoint], _Worst]:
        """The distinct points of the region with a = 0, and the worst margin updated."""
        diam = self.diam
        scale = max(1.0, float(np.median(np.sqrt(t["s"]))))
        found: list[DegeneratePoint] = []
        for x0 in _spread_starts(pts, t["s"], starts, 0.05 * diam):
            try:
                x = self.zero_of_a(x0)
            except (ValueError, ArithmeticError):
                continue
            if not np.all(np.isfinite(x)) or not self.in_region(x, tol=1e-7):
                continue
            tx = self.filt.terms(x)
            na = float(np.sqrt(tx["s"]))
            if na > a_tol * scale:
                continue
            if any(np.linalg.norm(x - np.array(p.point)) < 1e-6 * max(1.0, diam) for p in found):
                continue
            point = tuple(float(v) for v in x)
            found.append(DegeneratePoint(point, float(tx["b"]), na, float(tx["h"])))
            worst = _lower(worst, tx, x)  # the margin at a = 0 is -b: it counts too
        return found, worst


def _lower(worst: _Worst, tx: dict, x: np.ndarray) -> _Worst:
    """The worst margin so far, replaced by the one at ``x`` when that is lower."""
    if tx["log_margin"] < worst[0]:
        return float(tx["log_margin"]), float(tx["margin"]), x.copy()
    return worst


def issf_check(
    filt: RomFilter,
    region: Region,
    *,
    samples: int = 4096,
    starts: int = 12,
    seed: int = 0,
    a_tol: float = 1e-7,
) -> IssfCheck:
    """Sampled check of the strict ISSf condition ``a . kappa > b`` over a region.

    The margin ``m(y) = a . kappa(y) - b(y)`` of the filter actually produced
    (eq. issf-rom, evaluated in the stable closed form of
    ``RomFilter.aux_function``) is evaluated on a scrambled Sobol sample of
    ``Y_c`` and then minimised locally (SLSQP on ``log m`` from the
    ``starts`` worst, spread-out samples).  Points where the condition cannot
    hold, ``{a = 0, b >= 0}``, are searched by minimising ``||a||^2`` over the
    region from ``starts`` spread-out starts, then solving ``a(y) = 0`` by least
    squares; a zero counts when ``||a|| <= a_tol * max(1, median ||a||)``.

    This is evidence ("sampled"), not proof: the rigorous version bounds
    ``filt.margin_expr`` (or ``filt.margin_excess_expr``) over ``Y_c``.

    Parameters
    ----------
    filt : RomFilter
    region : Region
        Box and inflation c; the region uses the filter's own (composed) h.
    samples : int
        Size of the dense sample of the box (rounded up to a power of two).
    starts : int
        Number of local optimisation starts for each search.
    seed : int
        Seed of the scrambled Sobol sequence.
    a_tol : float
        Relative tolerance for ``a = 0``.

    Returns
    -------
    IssfCheck
    """
    search = _IssfSearch.of(filt, region)
    pts, t = search.samples(samples, seed)
    worst = search.worst_margin(pts, t, starts)
    found, worst = search.zeros_of_a(pts, t, starts, a_tol, worst)
    worst_lm, worst_m, worst_pt = worst
    infeasible = tuple(p for p in found if p.b >= 0)
    degenerate = tuple(p for p in found if p.b < 0)
    holds = bool(worst_lm > -np.inf and worst_m >= 0 and not infeasible)
    return IssfCheck(
        worst_margin=worst_m,
        worst_point=tuple(float(v) for v in worst_pt),
        holds_sampled=holds,
        infeasible_points=infeasible,
        samples=int(len(pts)),
        label="sampled",
        worst_log_margin=worst_lm,
        degenerate_points=degenerate,
        region=region,
    )
