"""Expressions as presentation MathML (sympy's printer) and as plain text.

Nothing here simplifies or evaluates: the expressions are printed as the model holds them.
"""

from __future__ import annotations

import re
from html import escape
from html.entities import html5

import sympy as sp
from sympy.printing.mathml import mathml

from romsynth.report.doc import Equation

__all__ = [
    "to_mathml",
    "to_plain",
    "mi",
    "call",
    "equation",
    "matrix_from_exact",
    "LARGE_OPS",
]

LARGE_OPS = 300  # equations above this many operations are folded in the HTML


_ENTITY = re.compile(r"&([A-Za-z][A-Za-z0-9]*);")
_XML_ENTITIES = frozenset({"lt", "gt", "amp", "quot", "apos"})


def _numeric_entity(match: re.Match) -> str:
    name = match.group(1)
    chars = html5.get(name + ";")
    if name in _XML_ENTITIES or chars is None:
        return match.group(0)
    return "".join(f"&#x{ord(ch):X};" for ch in chars)


def to_mathml(expr: object) -> str:
    """Presentation MathML of a sympy expression or matrix (no ``<math>`` wrapper).

    Named entities (``&pi;``, ``&InvisibleTimes;``) become numeric references, so that the
    fragment is well-formed XML as well as HTML.
    """
    return _ENTITY.sub(_numeric_entity, mathml(expr, printer="presentation"))


def to_plain(expr: object) -> str:
    """Plain text: scalars as sympy prints them, columns as ``(a, b)``, matrices by rows."""
    if isinstance(expr, sp.MatrixBase):
        if expr.cols == 1:
            return "(" + ", ".join(sp.sstr(e) for e in expr) + ")"
        rows = ("[" + ", ".join(sp.sstr(e) for e in expr.row(i)) + "]" for i in range(expr.rows))
        return "[" + ", ".join(rows) + "]"
    return sp.sstr(expr)


def mi(text: str) -> str:
    """An identifier, with an optional subscript after ``_`` (``kappa_d`` -> kappa sub d)."""
    base, _, sub = text.partition("_")
    base_ml = f"<mi>{escape(base)}</mi>"
    return f"<msub>{base_ml}<mi>{escape(sub)}</mi></msub>" if sub else base_ml


def call(name: str, *args: str, dot: bool = False) -> str:
    """``name(args)`` in MathML; ``dot`` puts a dot over the name (a time derivative)."""
    head = mi(name)
    if dot:
        head = f'<mover accent="true">{head}<mo>&#x2D9;</mo></mover>'
    if not args:
        return head
    inner = "<mo>,</mo>".join(mi(a) for a in args)
    return f"<mrow>{head}<mo>(</mo>{inner}<mo>)</mo></mrow>"


def _ops(expr: object) -> int:
    if isinstance(expr, sp.MatrixBase):
        return sum(sp.count_ops(e) for e in expr)
    return int(sp.count_ops(expr))


def equation(lhs_mathml: str, lhs_text: str, expr: object) -> Equation:
    """``lhs = expr`` as an :class:`Equation` (folded when it is large)."""
    body = f"<mrow>{lhs_mathml}<mo>=</mo>{to_mathml(expr)}</mrow>"
    return Equation(body, f"{lhs_text} = {to_plain(expr)}", large=_ops(expr) > LARGE_OPS)


def matrix_from_exact(rows: list[list[str]]) -> sp.ImmutableMatrix:
    """A matrix from the certificate's exact entries: ``p/q``, or a constant such as
    ``-sqrt(10)`` (read by the safe expression parser; no sympify)."""
    from romsynth.spec.expressions import exact_constant

    return sp.ImmutableMatrix([[exact_constant(v) for v in row] for row in rows])
