"""Numbers without a finite real double value are bad input (exit 2).

The loader keeps every number exact; the later stages (filters, bounds, the solver, the
emitted code) compute in double precision, where exp(800) is inf and sqrt(-1) has no value.
Every numeric subexpression is checked, not only the largest: exp(1000)/(1 + exp(1000)) is 1,
but its parts overflow when evaluated.
"""

from __future__ import annotations

import dataclasses
import sys

import sympy as sp

__all__ = ["unrepresentable", "no_double"]

_RENAMED = {"combination": "combine", "synthesis": "synthesize"}


def unrepresentable(problem):
    """(field path, number, reason) of the first number in the problem without a finite
    real double value, or None. Every numeric subexpression is checked, not only the
    largest: exp(1000)/(1 + exp(1000)) is 1, but its parts overflow when evaluated."""

    def numbers(expr, path):
        if isinstance(expr, sp.MatrixBase):
            for i in range(expr.rows):
                for j in range(expr.cols):
                    yield from numbers(expr[i, j], path + ((i,) if expr.cols == 1 else (i, j)))
            return
        if not isinstance(expr, sp.Basic):
            return
        for node in sp.preorder_traversal(expr):
            if isinstance(node, sp.Basic) and node.is_number:
                yield path, node

    def walk(value, path):
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            for f in dataclasses.fields(value):
                if f.name in ("source", "options", "symbols"):
                    continue
                yield from walk(getattr(value, f.name), path + (_RENAMED.get(f.name, f.name),))
        elif isinstance(value, tuple):
            for i, item in enumerate(value):
                if (
                    isinstance(item, tuple)
                    and len(item) == 2
                    and isinstance(item[0], str | sp.Symbol)
                ):
                    yield from walk(item[1], path + (str(item[0]),))
                else:
                    yield from walk(item, path + (i,))
        elif isinstance(value, sp.Basic | sp.MatrixBase):
            yield from numbers(value, path)

    for path, node in walk(problem, ()):
        if path[:2] == ("certificate", "workspace"):
            continue  # already checked as finite constants by the loader
        why = no_double(node)
        if why:
            return path, node, why
    return None


def no_double(number) -> str:
    """Why ``number`` has no finite real double value ('' when it has one)."""
    if number.is_Rational:
        big = max(abs(number.p), number.q) > 10**308
        return "lies beyond the floating-point range (+-1.8e308)" if big else ""
    if number.is_real is False:
        return "is not a real number"
    try:
        value = sp.N(number, 15)
    except (TypeError, ValueError, ArithmeticError, RecursionError):
        return "cannot be evaluated"
    re_part, im_part = value.as_real_imag()
    if im_part != 0 and abs(im_part) > 1e-12 * max(abs(re_part), 1):
        return "is not a real number"
    if not re_part.is_finite or abs(re_part) > sys.float_info.max:
        return "lies beyond the floating-point range (+-1.8e308)"
    return ""
