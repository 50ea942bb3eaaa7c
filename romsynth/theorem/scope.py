"""What a certificate's guarantee covers: invariance of the workspace Y, and its strength.

Theorem 2 concludes ``h(pi(x(t))) >= -c`` for as long as ``pi(x(t))`` stays in the
workspace box Y (every bound of the proof holds over Y only). Two questions follow, and
this module answers both with sound bounds:

Invariance of Y (first-exit argument)
    If the combined barrier is below ``-c`` on the whole boundary of Y,
    ``sup_{dY} h < -c``, then ``pi(x(t))`` never leaves Y from a start in W: at a first
    exit time ``t*`` the guarantee still holds (continuity), so ``h(pi(x(t*))) >= -c``,
    while ``pi(x(t*))`` lies on dY where ``h < -c``. The bound is an interval upper bound
    of the combined h over each face of Y (a box with one coordinate fixed). Invariance of
    Y for the filtered ROM alone would prove nothing about the FOM: pi(x) moves with
    psi(x), not with kappa.

Strength
    For each declared constraint ``h_i`` the *depth* ``depth_i = -min_Y h_i`` is how far
    below zero h_i goes inside Y. Since h <= min_i h_i, the guarantee gives
    ``h_i >= -c`` for every i, which says something about constraint i only when
    ``c < depth_i``. Each depth is bracketed soundly: ``depth_lower = -h_i(w)`` at a point
    w of Y (an interval upper bound of h_i at w: a value h_i attains, so
    ``depth_lower <= depth_i``) and ``depth_upper = -inf_Y h_i`` (stated only within
    ``DEPTH_GAP`` of ``depth_lower``: a claim of tightness; an interval lower bound
    of the minimum). The level is decided on ``depth_lower`` (the smaller, so a label is
    never stronger than the truth):

    - ``vacuous`` when ``c >= depth_lower_i`` for every i: ``h >= -c`` already holds
      wherever the inequalities say anything, the guarantee adds nothing;
    - ``weak`` when ``c >= depth_lower_i / 2`` for some constraint with a positive depth;
    - ``strong`` otherwise.

    A constraint with ``depth_i <= 0`` holds on all of Y: it is counted for ``vacuous``
    (it says nothing in Y) and left out of ``weak`` (no inflation can weaken it).

Clearance (constraints of a known shape)
    A disc (ball) ``h = a ||y - o||^2 - k`` (a, k > 0) keeps ``||y - o|| >= sqrt((k - c)/a)``;
    a distance ``h = ||y - o|| - r`` keeps ``||y - o|| >= r - c``. Shown rounded down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

from romsynth.certificate.constants import WEAK_FRACTION, depth_upper_allowed
from romsynth.model.shapes import Clearance, clearance_dict, clearance_of

__all__ = [
    "STRONG",
    "VACUOUS",
    "WEAK",
    "Clearance",
    "Depth",
    "Face",
    "Invariance",
    "Strength",
    "clearance_of",
    "depth_of",
    "invariance_of",
    "strength_level",
    "strength_of",
]

VACUOUS = "vacuous"
WEAK = "weak"
STRONG = "strong"

#: The face bounds' budget: only the sign of sup h + c matters, a loose gap is enough.
_FACE_BUDGET = {"max_boxes": 4000, "time_limit": 20.0, "rel_tol": 1e-2}
DEPTH_BUDGET = {"max_boxes": 4000, "time_limit": 20.0, "rel_tol": 1e-3}


# ------------------------------------------------------------------------------ invariance
@dataclass(frozen=True)
class Face:
    """One face of Y: coordinate ``name`` fixed at ``value``; ``sup_h`` an interval upper
    bound of the combined h on it (None: not bounded)."""

    name: str
    side: str  # "lower" or "upper"
    value: Fraction
    sup_h: float | None

    def below(self, c: Fraction) -> bool:
        """Whether the bound proves h < -c on this face."""
        return self.sup_h is not None and Fraction(self.sup_h) < -c


@dataclass(frozen=True)
class Invariance:
    """The faces of Y with the bound of h on each; ``proved`` when every one is < -c."""

    faces: tuple[Face, ...]
    c: Fraction

    @property
    def proved(self) -> bool:
        return all(f.below(self.c) for f in self.faces)

    @property
    def worst(self) -> Face:
        """The face with the largest bound (unbounded faces first)."""
        return max(self.faces, key=lambda f: float("inf") if f.sup_h is None else f.sup_h)


def _faces(workspace) -> list[tuple[int, str, Fraction]]:
    out = []
    for i, (lo, hi) in enumerate(zip(workspace.lower, workspace.upper, strict=True)):
        out.append((i, "lower", Fraction(str(sp.Rational(lo)))))
        out.append((i, "upper", Fraction(str(sp.Rational(hi)))))
    return out


def _face_box(workspace, index: int, value: Fraction):
    from romsynth.bounds import Box

    lower = [Fraction(str(sp.Rational(v))) for v in workspace.lower]
    upper = [Fraction(str(sp.Rational(v))) for v in workspace.upper]
    lower[index] = upper[index] = value
    return Box(tuple(workspace.symbols), tuple(lower), tuple(upper))


def invariance_of(h: sp.Expr, workspace, c: Fraction) -> Invariance:
    """The interval bound of the combined ``h`` on every face of the workspace box Y.

    Parameters
    ----------
    h
        The combined barrier h(y) (the ROM filter's h).
    workspace
        The problem's workspace box Y (``symbols``, exact ``lower`` and ``upper``).
    c
        The certified inflation (exact).
    """
    from romsynth.bounds import sup

    faces = []
    for index, side, value in _faces(workspace):
        name = workspace.symbols[index].name
        box = _face_box(workspace, index, value)
        bound = sup(h, box, quantity=f"h on {name} = {value}", **_FACE_BUDGET).rigorous
        faces.append(Face(name, side, value, bound))
    return Invariance(tuple(faces), Fraction(c))


# -------------------------------------------------------------------------------- strength
@dataclass(frozen=True)
class Depth:
    """How far below zero one constraint goes in Y: ``depth_lower <= depth <= depth_upper``."""

    name: str
    depth_lower: Fraction
    depth_upper: float | None
    witness: tuple[Fraction, ...]
    clearance: Clearance | None = None


@dataclass(frozen=True)
class Strength:
    """The strength level of a certificate and the depths it was decided on."""

    level: str
    c: Fraction
    depths: tuple[Depth, ...]

    def record(self) -> dict[str, object]:
        """As the certificate's ``strength`` (StrengthRecord): depths rounded down to doubles,
        the witnesses exact."""
        return {
            "level": self.level,
            "c": float(self.c),
            "weak_fraction": float(WEAK_FRACTION),
            "constraints": [_depth_record(d) for d in self.depths],
        }


def float_down(value: Fraction) -> float:
    """The largest double <= value."""
    out = float(value)
    return math.nextafter(out, -math.inf) if Fraction(out) > value else out


def _depth_record(d: Depth) -> dict[str, object]:
    from romsynth.certificate.records import rational_text

    return {
        "name": d.name,
        "depth_lower": float_down(d.depth_lower),
        "depth_upper": d.depth_upper,
        "witness": [rational_text(w) for w in d.witness],
        "clearance": None if d.clearance is None else clearance_dict(d.clearance),
    }


def strength_level(c: Fraction, depths: tuple[Fraction, ...]) -> str:
    """``vacuous``, ``weak`` or ``strong`` from c and the constraints' depth lower bounds."""
    c = Fraction(c)
    if all(c >= d for d in depths):
        return VACUOUS
    if any(d > 0 and c >= WEAK_FRACTION * d for d in depths):
        return WEAK
    return STRONG


def exact_box(workspace):
    lo = [Fraction(str(sp.Rational(v))) for v in workspace.lower]
    hi = [Fraction(str(sp.Rational(v))) for v in workspace.upper]
    return lo, hi


def point_upper(h: sp.Expr, symbols, point: tuple[Fraction, ...]) -> float | None:
    """An interval upper bound of ``h`` at an exact point (a degenerate box)."""
    from romsynth.bounds import Box, sup

    box = Box(tuple(symbols), tuple(point), tuple(point))
    return sup(h, box, quantity="h at a point", max_boxes=4, time_limit=5.0).rigorous


def h_upper_at(h: sp.Expr, symbols, point: tuple[Fraction, ...]) -> Fraction | None:
    """An upper bound of ``h`` at an exact point: its exact value when h is rational there,
    else an interval upper bound (None: not bounded)."""
    exact = {
        s: sp.Rational(p.numerator, p.denominator) for s, p in zip(symbols, point, strict=True)
    }
    value = h.subs(exact)
    if value.is_Rational:
        return Fraction(int(value.p), int(value.q))
    at = point_upper(h, symbols, point)
    return None if at is None else Fraction(at)


def _candidates(witness, lo, hi) -> list[tuple[Fraction, ...]]:
    """The minimiser found, and its roundings to short decimals, clipped into Y (exact)."""
    raw = [Fraction(w) for w in witness] or [(a + b) / 2 for a, b in zip(lo, hi, strict=True)]
    out = []
    for digits in (None, 1, 2, 3, 6):
        point = raw if digits is None else [w.limit_denominator(10**digits) for w in raw]
        out.append(tuple(min(max(w, a), b) for w, a, b in zip(point, lo, hi, strict=True)))
    return out


def best_witness(h: sp.Expr, workspace, witness) -> tuple[tuple[Fraction, ...], Fraction]:
    """The exact point of Y with the smallest upper bound of h among the candidates."""
    lo, hi = exact_box(workspace)
    best = None
    for point in _candidates(witness, lo, hi):
        at = h_upper_at(h, workspace.symbols, point)
        if at is not None and (best is None or at < best[1]):
            best = (point, at)
    return best if best is not None else (tuple(lo), Fraction(0))


def depth_of(name: str, h: sp.Expr, workspace, c: Fraction) -> Depth:
    """The sound bracket of ``-min_Y h`` (module docstring) and the clearance of ``h``."""
    from romsynth.bounds import Box, inf

    lo, hi = exact_box(workspace)
    found = inf(h, Box(tuple(workspace.symbols), tuple(lo), tuple(hi)), **DEPTH_BUDGET)
    witness, at = best_witness(h, workspace, found.witness)
    upper = None if found.rigorous is None else -found.rigorous
    if upper is not None and not depth_upper_allowed(-at, Fraction(upper)):
        upper = None  # the bracket is too wide to be a claim of tightness: not stated
    return Depth(name, -at, upper, witness, clearance_of(h, workspace.symbols, c))


def strength_of(constraints, workspace, c: Fraction) -> Strength:
    """The strength of a certificate with inflation ``c`` (module docstring)."""
    depths = tuple(depth_of(k.name, k.h, workspace, c) for k in constraints)
    return Strength(strength_level(c, tuple(d.depth_lower for d in depths)), Fraction(c), depths)
