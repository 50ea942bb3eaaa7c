"""Rigorous affine arithmetic on top of arb balls.

An :class:`Affine` form over a box with centre ``m`` and half-widths ``r`` stands for

    u(x) = c0 + sum_i c_i eps_i + delta(x),   eps_i = (x_i - m_i) / r_i in [-1, 1],
    |delta(x)| <= err,

where ``c0`` and ``c_i`` are exact real numbers (unknown to us, but fixed: the results of
exact arithmetic on the previous exact coefficients) enclosed by the stored balls, and ``err``
is an upper bound. Every operation keeps this invariant, with every rounding absorbed by arb.
Each form also carries ``rng``, a ball enclosing the range of ``u`` over the box: the
intersection of the natural ball evaluation and the range of the affine form.

Linear dependencies between sub-expressions cancel exactly (``sqrt(N**2 + E) - N`` keeps the
linear part of ``N`` on both sides), so enclosures converge quadratically as boxes shrink and
are far tighter than plain intervals on moderately wide boxes. Nonlinear functions are
linearised at ``c0`` with a mean-value remainder: ``f(u) = f(c0) + f'(c0) (u - c0) + R`` with
``|R| <= max |f'(H) - f'(c0)| * rad(u)``, ``H`` the hull of ``rng`` and ``c0``. When the
derivative cannot be enclosed (a kink, a pole, ``sqrt`` at 0) the form collapses to its ball.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence

from flint import arb

from romsynth.bounds import _arbmath as am

__all__ = ["Affine"]

Unary = Callable[[arb], arb]

_ZERO = arb(0)
_UNIT = arb(0, 1)  # a ball containing [-1, 1]


def _mag(x: arb) -> arb:
    """Exact upper bound of ``|x|``."""
    return x.abs_upper()


def input_scale(a: float, b: float) -> tuple[arb, arb]:
    """Exact centre ``m`` and half-width ``r`` (floats as balls) with ``[a, b]`` in ``m +- r``.

    The noise symbol of a box coordinate is ``eps = (x - m) / r`` in ``[-1, 1]``.
    """
    m = 0.5 * a + 0.5 * b
    m = min(max(m, a), b)
    centre = arb(m)
    return centre, arb(am.float_up((arb(b) - centre).max(centre - arb(a))))


class Affine:
    """An affine form with ball coefficients, an error bound and a range enclosure."""

    __slots__ = ("_radius", "c0", "coefs", "const", "err", "rng")

    def __init__(
        self, c0: arb, coefs: tuple[arb, ...], err: arb, rng: arb, const: bool = False
    ) -> None:
        self.c0 = c0
        self.coefs = coefs
        self.err = err
        self.rng = rng
        # a constant: no linear part and no error (``c0`` encloses one exact number)
        self.const = const
        self._radius: arb | None = None

    @classmethod
    def constant(cls, value: arb, d: int) -> Affine:
        """The constant ``value`` (a ball enclosing one exact number)."""
        return cls(value, (_ZERO,) * d, _ZERO, value, True)

    # -- constructors ---------------------------------------------------------------------
    @classmethod
    def from_ball(cls, value: arb, d: int) -> Affine:
        """A form with no linear part: ``mid(value) +- rad(value)``."""
        if not value.is_finite():
            return cls.nan(d)
        return cls(value.mid(), (_ZERO,) * d, value.rad(), value)

    @classmethod
    def nan(cls, d: int) -> Affine:
        """The non-finite form."""
        bad = am.nan()
        return cls(bad, (_ZERO,) * d, bad, bad)

    @classmethod
    def inputs(cls, lower: Sequence[float], upper: Sequence[float]) -> list[Affine]:
        """Forms ``x_i = m_i + r_i eps_i`` for the box coordinates (see :func:`input_scale`)."""
        d = len(lower)
        forms = []
        for i, (a, b) in enumerate(zip(lower, upper, strict=True)):
            centre, half = input_scale(a, b)
            coefs = tuple(half if k == i else _ZERO for k in range(d))
            forms.append(cls(centre, coefs, _ZERO, am.ball(a, b)))
        return forms

    # -- queries --------------------------------------------------------------------------
    def is_finite(self) -> bool:
        """True when the range enclosure is finite."""
        return bool(self.rng.is_finite())

    def radius(self) -> arb:
        """Exact upper bound of ``|u(x) - c0|`` over the box (computed once)."""
        if self._radius is None:
            total = self.err
            for c in self.coefs:
                total += c.abs_upper()
            self._radius = total.abs_upper()
        return self._radius

    def form_range(self) -> arb:
        """Ball enclosing the range of the affine form itself."""
        return self.c0 + self.radius() * _UNIT

    def tightened(self) -> Affine:
        """Intersect ``rng`` with the form's own range (or drop a non-finite form)."""
        rng = self.rng
        if not rng.is_finite():
            return Affine.nan(len(self.coefs))
        # the radius is finite exactly when err and every coefficient are
        form = self.c0 + self.radius() * _UNIT
        if not form.is_finite():
            return Affine.from_ball(rng, len(self.coefs))
        # Both enclose the range, so they overlap; if rounding ever says otherwise keep rng.
        # (try/except, not contextlib.suppress: this is the hottest method of the bounder)
        try:  # noqa: SIM105
            self.rng = rng.intersection(form)
        except ValueError:
            pass
        return self


# -- arithmetic -----------------------------------------------------------------------------


def add(*xs: Affine) -> Affine:
    """Sum of forms."""
    first = xs[0]
    c0, coefs, err, rng = first.c0, list(first.coefs), first.err, first.rng
    for x in xs[1:]:
        c0 += x.c0
        if not x.const:
            coefs = [a + b for a, b in zip(coefs, x.coefs, strict=True)]
            err += x.err
        rng += x.rng
    return Affine(c0, tuple(coefs), err, rng).tightened()


def _mul2(x: Affine, y: Affine) -> Affine:
    if not (x.rng.is_finite() and y.rng.is_finite()):
        return Affine.nan(len(x.coefs))
    if y.const:
        return _scale(x, y.c0).tightened()
    if x.const:
        return _scale(y, x.c0).tightened()
    xc0, yc0 = x.c0, y.c0
    # (x - c0x)(y - c0y) lies in the product of the centred ranges: never wider than
    # rad(x) rad(y) (the range is inside the form's), often narrower and off-centre
    quad = (x.rng - xc0) * (y.rng - yc0)
    coefs = tuple([xc0 * b + yc0 * a for a, b in zip(x.coefs, y.coefs, strict=True)])
    err = xc0.abs_upper() * y.err + yc0.abs_upper() * x.err + quad.rad()
    return Affine(xc0 * yc0 + quad.mid(), coefs, err, x.rng * y.rng).tightened()


def mul(*xs: Affine) -> Affine:
    """Product of forms (quadratic terms go into the error)."""
    result = xs[0]
    for x in xs[1:]:
        result = _mul2(result, x)
    return result


def square(x: Affine) -> Affine:
    """``x**2``: linear part ``2 c0 L``, the term ``(x - c0)**2`` within ``(rng - c0)**2``."""
    if not x.is_finite():
        return Affine.nan(len(x.coefs))
    quad = am.int_pow(x.rng - x.c0, 2)
    c0 = x.c0 * x.c0 + quad.mid()
    coefs = tuple(2 * x.c0 * a for a in x.coefs)
    err = 2 * _mag(x.c0) * x.err + quad.rad()
    return Affine(c0, coefs, err, am.int_pow(x.rng, 2)).tightened()


def unary(
    f: Unary,
    df: Unary | None,
    x: Affine,
    d2f: Unary | None = None,
    tangent: Callable[[float, float, float], float] | None = None,
) -> Affine:
    """Apply ``f`` (ball function) with derivative ``df`` (ball function) by linearisation.

    When the second derivative ``d2f`` is given and has a proved sign on the range of
    ``x`` (``f`` convex or concave there), the linearisation is the secant one with a
    tangent bound (see :func:`_convex_form`), about four times tighter than the
    mean-value remainder. Otherwise the linearisation is at ``c0`` with the mean-value
    remainder. Falls back to the ball ``f(rng)`` when ``df`` is None or cannot be enclosed
    on the hull of ``rng`` and ``c0``.
    """
    d = len(x.coefs)
    if not x.is_finite():
        return Affine.nan(d)
    f_range = f(x.rng)
    if not f_range.is_finite():
        return Affine.nan(d)
    if df is None or not x.c0.is_finite():
        return Affine.from_ball(f_range, d)
    if d2f is not None:
        form = _convex_form(f, df, d2f, tangent, x, f_range)
        if form is not None:
            return form
    hull = x.rng.union(x.c0)
    slope_range = df(hull)
    at = f(x.c0)
    if not (slope_range.is_finite() and at.is_finite()):
        return Affine.from_ball(f_range, d)
    # f(u) = f(c0) + f'(xi) (u - c0) with xi in the hull, for any exact slope s:
    # f(u) = f(c0) + s (u - c0) + (f'(xi) - s)(u - c0); s = mid f'(hull) minimises the rest
    slope = slope_range.mid()
    coefs = tuple([slope * a for a in x.coefs])
    err = _mag(slope) * x.err + slope_range.rad() * x.radius()
    return Affine(at, coefs, err, f_range).tightened()


def _convex_form(
    f: Unary,
    df: Unary,
    d2f: Unary,
    tangent: Callable[[float, float, float], float] | None,
    x: Affine,
    f_range: arb,
) -> Affine | None:
    """Secant linearisation of ``f`` on ``[a, b]`` (the range of ``x``) where ``f'' `` has a sign.

    With ``L(u) = alpha u + beta`` (``alpha`` the secant slope, rounded to an exact number),
    ``g = f - L`` is convex (or concave) on ``[a, b]``; for convex ``g`` its maximum is at
    an endpoint and it lies above its tangent at any ``t`` in ``[a, b]``, so
    ``g([a, b])`` is within ``[min tangent, max(g(a), g(b))]`` (reversed for concave ``g``).
    ``t`` is where ``f'(t) = alpha`` (the closed form ``tangent`` when the function has
    one, else the crossing of the tangents at ``a`` and ``b``): any ``t`` gives a valid
    bound, a good one a tight bound. Returns None (caller falls back) when the sign of
    ``f''`` is not proved or a value cannot be enclosed.
    """
    lo, hi = am.float_down(x.rng), am.float_up(x.rng)
    if not lo < hi:
        return None
    a, b = arb(lo), arb(hi)
    span = a.union(b)
    convex = _is_convex(d2f, span)
    if convex is None:
        return None
    fa, fb = f(a), f(b)
    if not (fa.is_finite() and fb.is_finite()):
        return None
    alpha = ((fb - fa) / (b - a)).mid()
    beta = (fa - alpha * a).mid()
    t = _touch_point(df, tangent, alpha, a, b, lo, hi)
    if t is None:
        return None
    tb = arb(t)
    gt = f(tb) - alpha * tb - beta
    dgt = df(tb) - alpha
    line = gt + dgt * (span - tb)
    ends = (fa - alpha * a - beta).union(fb - alpha * b - beta)
    if not (line.is_finite() and ends.is_finite()):
        return None
    # convex g: ends above, tangent below; concave g: the reverse
    low, high = (line.lower(), ends.upper()) if convex else (ends.lower(), line.upper())
    if not low <= high:
        return None
    remainder = low.union(high)
    c0 = alpha * x.c0 + beta + remainder.mid()
    coefs = tuple(alpha * c for c in x.coefs)
    err = _mag(alpha) * x.err + remainder.rad()
    return Affine(c0, coefs, err, f_range).tightened()


def _is_convex(d2f: Unary, span: arb) -> bool | None:
    """True where ``f'' >= 0`` on ``span`` is proved, False where ``f'' <= 0`` is, else None."""
    curvature = d2f(span)
    if not curvature.is_finite():
        return None
    if curvature >= 0:
        return True
    if curvature <= 0:
        return False
    return None


def _touch_point(
    df: Unary,
    tangent: Callable[[float, float, float], float] | None,
    alpha: arb,
    a: arb,
    b: arb,
    lo: float,
    hi: float,
) -> float | None:
    """A point of ``[lo, hi]`` near where ``f' = alpha``: the closed form, else the crossing."""
    t = None
    if tangent is not None:
        with contextlib.suppress(ValueError, ArithmeticError):
            t = tangent(float(alpha), lo, hi)
    if t is None or not lo <= t <= hi:
        t = _tangent_crossing(df, alpha, a, b, lo, hi)
    return t


def _tangent_crossing(df: Unary, alpha: arb, a: arb, b: arb, lo: float, hi: float) -> float | None:
    """Where the tangents of ``g = f - alpha u`` at ``a`` and ``b`` cross (a float in range)."""
    da, db = df(a), df(b)
    if not (da.is_finite() and db.is_finite()):
        return None
    p = abs(float((alpha - da).mid()))
    q = abs(float((db - alpha).mid()))
    if not p + q > 0:
        return 0.5 * lo + 0.5 * hi
    t = (p * lo + q * hi) / (p + q)
    return min(max(t, lo), hi)


def abs_(x: Affine) -> Affine:
    """``|x|`` (Lipschitz: the slope enclosure ``sign(hull)`` covers every difference quotient)."""
    return unary(am.abs_, am.sign, x)


def max_(*xs: Affine) -> Affine:
    """``max(x, y) = (x + y + |x - y|) / 2``, folded over the arguments."""
    result = xs[0]
    for x in xs[1:]:
        result = _max2(result, x)
    return result


def min_(*xs: Affine) -> Affine:
    """``min(x, y) = (x + y - |x - y|) / 2``, folded over the arguments."""
    result = xs[0]
    for x in xs[1:]:
        result = _min2(result, x)
    return result


def _scale(x: Affine, k: arb) -> Affine:
    """``k x`` for a ball ``k`` enclosing one exact number."""
    return Affine(
        k * x.c0, tuple([k * a for a in x.coefs]), k.abs_upper() * x.err, k * x.rng, x.const
    )


def _max2(x: Affine, y: Affine) -> Affine:
    if not (x.is_finite() and y.is_finite()):
        return Affine.nan(len(x.coefs))
    gap = abs_(add(x, _scale(y, arb(-1))))
    form = _scale(add(x, y, gap), arb(0.5))
    return _with_range(form, x.rng.max(y.rng))


def _min2(x: Affine, y: Affine) -> Affine:
    if not (x.is_finite() and y.is_finite()):
        return Affine.nan(len(x.coefs))
    gap = abs_(add(x, _scale(y, arb(-1))))
    form = _scale(add(x, y, _scale(gap, arb(-1))), arb(0.5))
    return _with_range(form, x.rng.min(y.rng))


def _with_range(form: Affine, ball: arb) -> Affine:
    if not form.is_finite():
        return Affine.from_ball(ball, len(form.coefs))
    try:
        rng = form.rng.intersection(ball)
    except ValueError:
        rng = ball
    return Affine(form.c0, form.coefs, form.err, rng)


def linear_combination(weights: Sequence[arb], forms: Sequence[Affine]) -> Affine:
    """``sum_k w_k u_k`` for ball weights (used for changes of basis of matrix forms)."""
    terms = [_scale(u, w) for w, u in zip(weights, forms, strict=True)]
    return add(*terms)
