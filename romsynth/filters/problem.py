"""The problem's ROM safety filter and its diagnostics (docs/method.md, section 2).

:func:`problem_filter` builds the declared filter kappa from a problem;
:func:`filter_diagnostics` runs the sampled ISSf check (eq. issf-rom) on the safe set
Y_0 = {y in Y : h(y) >= 0} and looks for the points of the workspace where the condition
cannot hold ({L_g h = 0, b >= 0}: obstacle centres, low saddles of a composition).
"""

from __future__ import annotations

from dataclasses import dataclass

from romsynth.filters.rom import (
    IssfCheck,
    Region,
    RomFilter,
    build_filter,
    combine_constraints,
    issf_check,
)
from romsynth.spec.problem import Problem

__all__ = ["problem_filter", "FilterDiagnostics", "filter_diagnostics", "workspace_region"]


def problem_filter(problem: Problem) -> RomFilter:
    """The declared filter: h (combined when several constraints), kappa_d, gains, kind."""
    s = problem.safety
    hs = [c.h for c in s.constraints]
    h = hs[0] if len(hs) == 1 else combine_constraints(hs, s.combination.sharpness)
    return build_filter(
        problem.rom.states,
        problem.rom.drift,
        problem.rom.actuation,
        h,
        s.desired,
        alpha=s.alpha,
        epsilon=s.epsilon,
        sigma=s.sigma,
        kind=s.filter.kind,
        tau=s.filter.tau,
    )


def workspace_region(problem: Problem, c: float | None) -> Region:
    """The region {y in Y : h(y) >= -c} (the whole box Y when c is None)."""
    ws = problem.certificate.workspace
    bounds = tuple((float(lo), float(hi)) for lo, hi in zip(ws.lower, ws.upper, strict=True))
    return Region(bounds, c=c)


@dataclass(frozen=True)
class FilterDiagnostics:
    """Sampled ISSf check on the safe set and the infeasible points of the workspace."""

    on_safe_set: IssfCheck
    on_workspace: IssfCheck


def filter_diagnostics(problem: Problem, rom_filter: RomFilter) -> FilterDiagnostics:
    """Sampled evidence only (label ``sampled``); certify proves the condition on Y_c."""
    safe = issf_check(rom_filter, workspace_region(problem, 0.0), samples=2048)
    whole = issf_check(rom_filter, workspace_region(problem, None), samples=2048)
    return FilterDiagnostics(safe, whole)
