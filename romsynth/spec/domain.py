"""Expressions that are complex or undefined where they are used are bad input (exit 2).

Two checks run after loading (from :func:`romsynth.spec.build.load_problem_text`, so every
command and the library get them):

1. **Identically zero denominators, every expression.** Every base of a negative power
   (``1/D`` is ``D**-1``) of every field, FOM side too, is tested for being identically
   zero: sympy's own assumptions, then a numerical probe (a value clearly away from zero at
   one point proves it is not identically zero, and nothing more is done), then ``expand``,
   ``cancel`` and, below :data:`~romsynth.spec.expressions.MAX_SIMPLIFY_OPS` operations,
   ``simplify`` and ``trigsimp``. ``1/(sin(y)**2 + cos(y)**2 - 1)`` is refused.
2. **Complex values and poles on the workspace, ROM side.** The ROM-side expressions (each
   ``h_i``, ``kappa_d``, ``f``, ``g``) are used on the workspace box Y
   (``certificate.workspace``). For every radicand (``sqrt``, a fractional power: must be
   >= 0), ``log`` argument and base of a negative fractional power (must be > 0) and
   denominator (must be != 0) in them, the problem is refused when a violation is *proved*
   or *witnessed*:

   - proved: sympy's assumptions decide the sign for all real values (``-y1**2 - 1`` is
     negative), or the sound bounder :mod:`romsynth.bounds` encloses the quantity
     entirely on the wrong side over Y;
   - witnessed: at a point of Y (the centre, corners and fixed interior points, and the
     bounder's sampled minimiser/maximiser, also rounded to a nearby simple rational) the
     quantity is evaluated exactly (rational
     arithmetic, or sympy's ``evalf`` at 30 digits with a margin of 1e-20) and is negative
     (a radicand, a log argument: also zero), or a denominator is exactly zero; or a
     denominator built only from functions continuous everywhere takes both signs at two
     such points, so it is zero between them (intermediate values: Y is convex).

   A quantity that can only be *suspected* (its enclosure contains the bad values but no
   point is found) is not refused. The samples are evaluated within
   :data:`SAMPLE_SECONDS` per file; the bounder runs only for what sympy's assumptions and
   the exact samples leave open, with a budget of :data:`BOUND_SECONDS` per call and
   :data:`TOTAL_BOUND_SECONDS` per file. A spent budget means no verdict (the file loads).
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Iterator
from fractions import Fraction

import sympy as sp

from romsynth.core.errors import ProblemError
from romsynth.spec.expressions import MAX_SIMPLIFY_OPS
from romsynth.spec.yamlsafe import format_path

__all__ = ["check_domains", "BOUND_SECONDS", "TOTAL_BOUND_SECONDS", "SAMPLE_SECONDS"]

BOUND_SECONDS = 0.5
"""Time budget of one call of the sound bounder."""
TOTAL_BOUND_SECONDS = 3.0
"""Time budget of the sound bounder for one problem file."""
SAMPLE_SECONDS = 5.0
"""Time budget of the exact sample evaluations for one problem file."""
_MARGIN = sp.Float("1e-20", 30)
_RENAMED = {"combination": "combine", "synthesis": "synthesize"}
_CONTINUOUS = (sp.sin, sp.cos, sp.exp, sp.atan, sp.sinh, sp.cosh, sp.tanh, sp.Abs, sp.Max, sp.Min)

FieldPath = tuple[str | int, ...]


class _Refusal(Exception):
    def __init__(self, path: FieldPath, message: str) -> None:
        super().__init__(message)
        self.path = path
        self.message = message


def check_domains(problem, loaded, file: str) -> None:
    """Refuse identically zero denominators and complex values or poles proved or witnessed
    on the workspace (see the module docstring).

    Raises
    ------
    ProblemError
        Naming the file, the line and the field.
    """
    try:
        _Checker(problem).run()
    except _Refusal as exc:
        raise ProblemError(
            exc.message, format_path(exc.path), file, loaded.line_of(exc.path)
        ) from None


def _entries(value, path: FieldPath) -> Iterator[tuple[FieldPath, sp.Expr]]:
    if isinstance(value, sp.MatrixBase):
        for i in range(value.rows):
            for j in range(value.cols):
                yield path + ((i,) if value.cols == 1 else (i, j)), value[i, j]
    elif isinstance(value, sp.Basic):
        yield path, value


def _fields(value, path: FieldPath = ()) -> Iterator[tuple[FieldPath, sp.Expr]]:
    """Every scalar expression of the problem with its field path (as doubles.py names it)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            if f.name in ("source", "options", "symbols", "workspace"):
                continue
            yield from _fields(getattr(value, f.name), path + (_RENAMED.get(f.name, f.name),))
    elif isinstance(value, tuple):
        for i, item in enumerate(value):
            if isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], str | sp.Symbol):
                yield from _fields(item[1], path + (str(item[0]),))
            else:
                yield from _fields(item, path + (i,))
    elif isinstance(value, sp.Basic | sp.MatrixBase):
        yield from _entries(value, path)


def _rom_fields(problem) -> Iterator[tuple[FieldPath, sp.Expr]]:
    for i, constraint in enumerate(problem.safety.constraints):
        yield ("safety", "constraints", i, "h"), constraint.h
    yield from _entries(problem.safety.desired, ("safety", "desired"))
    yield from _entries(problem.rom.drift, ("rom", "drift"))
    yield from _entries(problem.rom.actuation, ("rom", "actuation"))


def _hazards(expr: sp.Expr) -> list[tuple[str, str, sp.Expr]]:
    """(requirement, what, argument) of every non-constant hazard, innermost first."""
    out: list[tuple[str, str, sp.Expr]] = []
    seen: set[int] = set()
    stack: list[tuple[sp.Basic, bool]] = [(expr, False)]
    keep: list[sp.Basic] = []
    while stack:
        node, ready = stack.pop()
        if id(node) in seen:
            continue
        if not ready:
            stack.append((node, True))
            stack.extend((a, False) for a in node.args)
            continue
        seen.add(id(node))
        keep.append(node)
        if isinstance(node, sp.Pow):
            base, exponent = node.args
            if exponent.is_Integer:
                if exponent.is_negative:
                    out.append(("nonzero", "the denominator", base))
            elif exponent == sp.S.Half:
                out.append(("nonnegative", "the argument of sqrt", base))
            elif exponent.is_Rational and exponent.is_positive:
                out.append(("nonnegative", f"the base of the fractional power **{exponent}", base))
            else:
                out.append(("positive", f"the base of the power **({exponent})", base))
        elif isinstance(node, sp.log):
            out.append(("positive", "the argument of log", node.args[0]))
    return out


def _continuous(expr: sp.Expr) -> bool:
    """Built only from functions continuous on all of R^n (so intermediate values hold)."""
    for node in sp.preorder_traversal(expr):
        if isinstance(node, sp.Pow):
            if not (node.exp.is_Integer and node.exp.is_nonnegative):
                return False
        elif isinstance(node, sp.Function) and not isinstance(node, _CONTINUOUS):
            return False
    return True


def _sign(value: sp.Expr) -> int | None:
    """-1, 0 or 1 when the sign of a number is certain; None otherwise (or not real)."""
    if value.is_Rational:
        return (value.p > 0) - (value.p < 0)
    if value == 0:
        return 0
    try:
        number = value.evalf(30)
    except (TypeError, ValueError, ArithmeticError, RecursionError):
        return None
    if not number.is_Float:
        return None  # complex, or not evaluable
    if bool(number > _MARGIN):
        return 1
    if bool(number < -_MARGIN):
        return -1
    return None


def _point_text(symbols, point) -> str:
    names = ", ".join(str(s) for s in symbols)

    def text(value) -> str:
        if value.is_Rational and value.q <= 10**6:
            return sp.sstr(value)
        return f"{float(value):.9g}"

    return f"({names}) = ({', '.join(text(point[s]) for s in symbols)})"


def _short(expr: sp.Expr, limit: int = 60) -> str:
    text = sp.sstr(expr)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class _Checker:
    def __init__(self, problem) -> None:
        self.problem = problem
        self.zero_cache: dict[sp.Expr, bool] = {}
        self.domain_cache: dict[tuple[str, sp.Expr], str | None] = {}
        self.bound_seconds = TOTAL_BOUND_SECONDS
        self.sample_deadline = time.perf_counter() + SAMPLE_SECONDS
        box = problem.certificate.workspace
        self.symbols = tuple(box.symbols)
        self.lower = tuple(box.lower)
        self.upper = tuple(box.upper)
        self._samples: list[dict] | None = None

    # -- 1: identically zero denominators, every field ---------------------------------
    def run(self) -> None:
        for path, expr in _fields(self.problem):
            for node in sp.preorder_traversal(expr):
                if (
                    isinstance(node, sp.Pow)
                    and node.exp.is_number
                    and node.exp.is_negative
                    and self.identically_zero(node.base)
                ):
                    raise _Refusal(
                        path,
                        f"the denominator {_short(node.base)} is identically zero "
                        "(it simplifies to 0): the expression is undefined everywhere",
                    )
        for path, expr in _rom_fields(self.problem):
            if not expr.free_symbols:
                continue
            for requirement, what, arg in _hazards(expr):
                if not arg.free_symbols:
                    continue
                key = (requirement, arg)
                if key not in self.domain_cache:
                    self.domain_cache[key] = self.violation(requirement, arg)
                why = self.domain_cache[key]
                if why:
                    raise _Refusal(path, f"{what}, {_short(arg)}, {why}")

    def identically_zero(self, expr: sp.Expr) -> bool:
        if expr not in self.zero_cache:
            self.zero_cache[expr] = _identically_zero(expr)
        return self.zero_cache[expr]

    # -- 2: the workspace --------------------------------------------------------------
    def samples(self) -> list[dict]:
        """Exact points of Y: the centre, up to 16 corners and 8 fixed interior points."""
        if self._samples is None:
            lo, hi = self.lower, self.upper
            points = [tuple((a + b) / 2 for a, b in zip(lo, hi, strict=True))]
            for corner in itertools.islice(itertools.product((0, 1), repeat=len(lo)), 16):
                points.append(tuple(hi[i] if c else lo[i] for i, c in enumerate(corner)))
            for k in range(8):
                points.append(
                    tuple(
                        a + (b - a) * sp.Rational((3 * k + 5 * i + 1) % 11 + 1, 13)
                        for i, (a, b) in enumerate(zip(lo, hi, strict=True))
                    )
                )
            self._samples = [dict(zip(self.symbols, p, strict=True)) for p in points]
        return self._samples

    def violation(self, requirement: str, arg: sp.Expr) -> str | None:
        """Why ``arg`` is proved or witnessed to break ``requirement`` on Y, else None."""
        decided = _by_assumptions(requirement, arg)
        if decided is True:
            return None
        if decided is False:
            return {
                "nonnegative": "is negative for every real value (not a real number anywhere)",
                "positive": "is never positive (undefined for every real value)",
                "nonzero": "is zero for every real value",
            }[requirement]
        if not arg.free_symbols <= set(self.symbols):
            return None  # not a function on Y alone (the loader's dependency checks say so)
        signs = []
        for point in self.samples():
            if time.perf_counter() > self.sample_deadline:
                return None  # the budget is spent: no verdict
            sign = _sign(arg.xreplace(point))
            if sign is None:
                continue
            if _breaks(requirement, sign):
                return self.witnessed(requirement, sign, point)
            signs.append((sign, point))
        if requirement == "nonzero" and _continuous(arg):
            found = _sign_change(signs)
            if found is not None:
                return self.sign_change(*found)
        return self.bounded(requirement, arg, signs)

    def witnessed(self, requirement: str, sign: int, point: dict) -> str:
        at = _point_text(self.symbols, point)
        if requirement == "nonzero":
            return f"is exactly zero at {at} in the workspace Y: a division by zero"
        what = "negative" if sign < 0 else "zero"
        result = "not a real number" if requirement == "nonnegative" else "undefined"
        return f"is {what} at {at} in the workspace Y: the expression is {result} there"

    def sign_change(self, a: dict, b: dict) -> str:
        return (
            f"takes both signs in the workspace Y (at {_point_text(self.symbols, a)} and "
            f"{_point_text(self.symbols, b)}), so it is zero between them: a division by zero"
        )

    def bounded(self, requirement: str, arg: sp.Expr, signs: list) -> str | None:
        """The sound bounder: a proof of the violation, or a witness from its samples."""
        if self.bound_seconds <= 0:
            return None
        try:
            from romsynth.bounds import Box, SearchOptions, inf, sup

            box = Box(self.symbols, self.lower, self.upper)
            low = self._run(inf, arg, box, SearchOptions)
            if requirement == "nonzero":
                if low.rigorous is not None and low.rigorous > 0:
                    return None
                high = self._run(sup, arg, box, SearchOptions)
                if high.rigorous is not None and high.rigorous < 0:
                    return None
                ends = [self._confirm(arg, r, requirement) for r in (low, high)]
                ends = [e for e in ends if e is not None]
                for sign, point in ends:
                    if sign == 0:
                        return self.witnessed(requirement, sign, point)
                if not _continuous(arg):
                    return None
                found = _sign_change(ends + signs)
                return self.sign_change(*found) if found is not None else None
            if low.rigorous is not None and not _breaks(requirement, _float_sign(low.rigorous)):
                return None  # proved: the requirement holds on all of Y
            confirmed = self._confirm(arg, low, requirement)
            if confirmed is not None and _breaks(requirement, confirmed[0]):
                return self.witnessed(requirement, *confirmed)
            if signs:
                return None
            high = self._run(sup, arg, box, SearchOptions)  # no sample could be evaluated
        except Exception:  # noqa: BLE001 - the bounder cannot handle it: no verdict
            return None
        if high.rigorous is not None and _breaks(requirement, _float_sign(high.rigorous)):
            result = "not a real number" if requirement == "nonnegative" else "undefined"
            return (
                f"is {'negative' if high.rigorous < 0 else 'at most zero'} on all of the "
                f"workspace Y (sound upper bound {high.rigorous:.6g}): the expression is "
                f"{result} there"
            )
        return None

    def _run(self, func, arg, box, options):
        start = time.perf_counter()
        try:
            return func(
                arg,
                box,
                time_limit=max(min(BOUND_SECONDS, self.bound_seconds), 0.05),
                max_boxes=2000,
                rel_tol=0.5,
                options=options(n_samples=200, n_starts=1),
            )
        finally:
            self.bound_seconds -= time.perf_counter() - start

    def _confirm(self, arg, result, requirement: str) -> tuple[int, dict] | None:
        """The sign of ``arg`` at the bounder's witness, evaluated exactly (or at 30 digits):
        first at the witness rounded to a nearby simple rational (where a pole at 7/10 is
        exactly zero), then at the witness itself."""
        if result is None or not result.witness:
            return None
        found = None
        for simple in (True, False):
            point = {}
            for s, w, lo, hi in zip(
                self.symbols, result.witness, self.lower, self.upper, strict=True
            ):
                q = Fraction(w).limit_denominator(10**6) if simple else Fraction(w)
                point[s] = min(max(sp.Rational(q.numerator, q.denominator), lo), hi)
            sign = _sign(arg.xreplace(point))
            if sign is None:
                continue
            if _breaks(requirement, sign):
                return sign, point
            found = found or (sign, point)
        return found


def _breaks(requirement: str, sign: int) -> bool:
    if requirement == "nonnegative":
        return sign < 0
    if requirement == "positive":
        return sign <= 0
    return sign == 0


def _float_sign(value: float) -> int:
    return (value > 0) - (value < 0)


def _sign_change(signs: list[tuple[int, dict]]) -> tuple[dict, dict] | None:
    negative = next((p for s, p in signs if s < 0), None)
    positive = next((p for s, p in signs if s > 0), None)
    if negative is None or positive is None:
        return None
    return negative, positive


def _by_assumptions(requirement: str, arg: sp.Expr) -> bool | None:
    """True: the requirement holds for all real values; False: it fails for all; None."""
    try:
        if requirement == "nonnegative":
            if arg.is_nonnegative:
                return True
            return False if arg.is_negative else None
        if requirement == "positive":
            if arg.is_positive:
                return True
            return False if arg.is_nonpositive else None
        if arg.is_zero is False:
            return True
        return False if arg.is_zero else None
    except (TypeError, ValueError, RecursionError):
        return None


def _identically_zero(expr: sp.Expr) -> bool:
    """Proved zero by simplification (within MAX_SIMPLIFY_OPS operations)."""
    try:
        if expr.is_zero is not None:
            return bool(expr.is_zero)
        symbols = sorted(expr.free_symbols, key=str)
        for k in (1, 2):  # a value clearly away from 0 proves "not identically zero"
            point = {s: sp.Rational(7 * k + 3 * i + 2, 11 + k) for i, s in enumerate(symbols)}
            value = expr.xreplace(point).evalf(20)
            if value.is_number and abs(value) > 1e-10:
                return False
        for attempt in (sp.expand, sp.cancel):
            if attempt(expr) == 0:
                return True
        if sp.count_ops(expr) <= MAX_SIMPLIFY_OPS:
            return sp.simplify(expr) == 0 or sp.trigsimp(sp.expand_trig(expr)) == 0
    except (TypeError, ValueError, ArithmeticError, RecursionError):
        return False
    return False
