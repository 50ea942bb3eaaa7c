"""The problem as the certificate speaks of it, read by verify (no claim re-checked here).

- :func:`with_interface`: a synthesized interface is a claim of the certificate; its
  control law is read back with the safe expression parser (``romsynth.spec``), never
  evaluated, and substituted into the problem (claim ``interface``);
- :func:`derived`: the symbolic model (``romsynth.model``), built once per problem;
- :func:`filter_of`: the ROM safety filter kappa (``romsynth.filters``), built once per
  problem (the bounds and the start use it).

These are shared with certify on purpose: the certificate is about this problem, this
model and this filter (see the package docstring).
"""

from __future__ import annotations

import dataclasses
import functools

import sympy as sp

from romsynth.model.symbolic import SymbolicModel, derive_model
from romsynth.verify.session import Session

__all__ = ["derived", "filter_of", "with_interface"]


@functools.lru_cache(maxsize=16)
def derived(problem) -> SymbolicModel:
    """The symbolic model of a problem (frozen, so a repeated verify re-derives nothing)."""
    return derive_model(problem)


@functools.lru_cache(maxsize=16)
def filter_of(problem):
    """The problem's ROM filter, built once per problem (the bounds and the start use it)."""
    from romsynth.filters.problem import problem_filter

    return problem_filter(problem)


def with_interface(ck: Session, problem):
    """A synthesized interface is a claim of the certificate: read it with the safe parser."""
    if problem.interface.synthesis is None:
        return problem
    from romsynth.core.errors import ExpressionError
    from romsynth.spec.expressions import parse_expression

    texts = ck.records["interface"].get("control")
    if not isinstance(texts, list) or len(texts) != len(problem.fom.inputs):
        ck.require("interface", False, "the certificate does not state the synthesized interface")
    names = {s.name: s for s in problem.fom.states}
    names.update({s.name: s for s in problem.interface.reference})
    names.update({s.name: s for s in problem.interface.feedforward or ()})
    try:
        control = sp.ImmutableMatrix([parse_expression(t, names) for t in texts])
    except ExpressionError as exc:
        ck.require("interface", False, f"the certificate's interface does not parse: {exc}")
    method = ck.records["interface"].get("method")
    ck.record("interface", True, f"synthesized ({method}): " + "; ".join(texts))
    interface = dataclasses.replace(problem.interface, control=control)
    return dataclasses.replace(problem, interface=interface)
