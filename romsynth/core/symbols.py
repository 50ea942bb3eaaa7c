"""romsynth's own symbols, in a namespace no user name can reach.

A user name matches ``[A-Za-z][A-Za-z0-9_]*`` (:func:`romsynth.spec.expressions.check_identifier`):
it never starts with an underscore. Every symbol romsynth makes for itself (the rate of a
reference component, the variables of a bound, a multiplier) starts with :data:`INTERNAL`,
so it can never be the same sympy symbol as a state, input, parameter, reference,
feed-forward or error coordinate the user declared, whatever those are called (a user
state named ``r1_dot`` is not the rate of the reference ``r1``). Display names, such as
``r1_dot`` in the certificate's disturbance, are text only and never become symbols.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

__all__ = ["INTERNAL", "internal", "rate", "rates", "rate_name"]

INTERNAL = "_"
"""The first character of every internal symbol name; user names cannot start with it."""


def internal(name: str, **assumptions: bool) -> sp.Symbol:
    """The internal symbol ``_<name>`` (``name`` is romsynth's, never user text alone)."""
    return sp.Symbol(INTERNAL + name, **assumptions)


def rate(reference: sp.Symbol) -> sp.Symbol:
    """The free symbol standing for d/dt of a reference component (``rdot_i``)."""
    return internal(f"rate_{reference.name}", real=True)


def rates(references: Sequence[sp.Symbol]) -> tuple[sp.Symbol, ...]:
    """:func:`rate` of each component of r."""
    return tuple(rate(s) for s in references)


def rate_name(reference: sp.Symbol) -> str:
    """How the rate of a reference component is shown: ``<name>_dot`` (text only)."""
    return f"{reference.name}_dot"
