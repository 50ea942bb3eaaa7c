"""Constraints of a known shape, and the clearance a guarantee h >= -c keeps for them.

A disc (ball) ``h = a ||y - o||^2 - k`` (a, k > 0) keeps ``||y - o|| >= sqrt((k - c)/a)``;
a distance ``h = ||y - o|| - r`` keeps ``||y - o|| >= r - c``. Radii are shown rounded
down (never a larger clearance than proved). Recognition is symbolic (sympy), on the
constraint as declared.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

from romsynth.certificate.explain import round_down

__all__ = ["Clearance", "clearance_dict", "clearance_of"]


@dataclass(frozen=True)
class Clearance:
    """A disc/ball or distance constraint: its centre, radius and the radius kept at c."""

    shape: str  # "disc" (a ||y - o||^2 - k) or "distance" (||y - o|| - r)
    centre: tuple[float, ...]
    radius: float
    clearance_radius: float | None  # None when c reaches the centre


def _quadratic(h: sp.Expr, y) -> tuple[tuple[sp.Expr, ...], sp.Expr, sp.Expr] | None:
    """(o, a, k) when ``h = a ||y - o||^2 - k`` with a > 0 (any k), else None."""
    if not h.is_polynomial(*y) or sp.Poly(h, *y).total_degree() != 2:
        return None
    hess = sp.hessian(h, y)
    a = hess[0, 0] / 2
    if not (a.is_number and a > 0) or hess != 2 * a * sp.eye(len(y)):
        return None
    grad = [sp.diff(h, s) for s in y]
    centre = tuple(sp.solve(grad, y, dict=True)[0][s] for s in y)
    k = sp.nsimplify(-h.subs(dict(zip(y, centre, strict=True))))
    return (centre, a, k) if k.is_number else None


def _disc(h: sp.Expr, y) -> tuple[tuple[sp.Expr, ...], sp.Expr, sp.Expr] | None:
    """(o, a, k) when ``h = a ||y - o||^2 - k`` with a, k > 0, else None."""
    found = _quadratic(h, y)
    return found if found is not None and found[2] > 0 else None


def _distance(h: sp.Expr, y) -> tuple[tuple[sp.Expr, ...], sp.Expr] | None:
    """(o, r) when ``h = sqrt(||y - o||^2) - r`` with r > 0, else None."""
    roots = [t for t in sp.Add.make_args(h) if isinstance(t, sp.Pow) and t.exp == sp.S.Half]
    if len(roots) != 1:
        return None
    found = _quadratic(roots[0].base, y)
    rest = sp.simplify(h - roots[0])
    if found is None or found[1] != 1 or found[2] != 0 or not rest.is_number or not rest < 0:
        return None
    return found[0], -rest


def clearance_of(h: sp.Expr, y, c: Fraction) -> Clearance | None:
    """The clearance radius a known shape keeps at inflation c (rounded down), or None."""

    c = sp.Rational(c.numerator, c.denominator)
    disc = _disc(h, y)
    if disc is not None:
        centre, a, k = disc
        radius, kept = sp.sqrt(k / a), (sp.sqrt((k - c) / a) if c < k else None)
        shape = "disc"
    else:
        found = _distance(h, y)
        if found is None:
            return None
        centre, radius = found
        kept, shape = (radius - c if c < radius else None), "distance"

    def down(v):
        return None if v is None else float(round_down(Fraction(str(sp.N(v, 30))), 6))

    return Clearance(shape, tuple(float(v) for v in centre), down(radius), down(kept))


def clearance_dict(k: Clearance) -> dict[str, object]:
    """A clearance as the certificate records it (ClearanceRecord)."""
    return {
        "shape": k.shape,
        "centre": list(k.centre),
        "radius": k.radius,
        "clearance_radius": k.clearance_radius,
    }
