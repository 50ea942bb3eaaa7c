"""What the searches of Theorem 2 read: the problem and the products of the earlier stages.

A :class:`Setting` is built once per run by the theorem's stage from the context. It is
frozen; the few derived values that are costly and used many times (the workspace box,
the enclosure of the start's error coordinates, d written in (y, z)) are computed on
first use and kept (``functools.cached_property``: pure functions of the fields).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import sympy as sp

__all__ = ["START_BOX_BUDGET", "Setting", "w_vanishes"]

#: The bounder's budget over a start box: boxes, not seconds, decide where it stops (the
#: time limit is only a safety net), so the certificate's bounds are reproducible.
START_BOX_BUDGET = {"max_boxes": 10000, "time_limit": 10.0}


def w_vanishes(model: Any, dynamics: Any) -> bool:
    """w = rdot - r_ff = J_kappa d vanishes identically when d = 0 is proved."""
    return dynamics.w_kind == "jkd" and model.discrepancy.verdict.exact


@dataclass(frozen=True, eq=False)
class Setting:
    """The problem, its model, ROM filter and error dynamics, the options and progress."""

    problem: Any
    model: Any
    rom_filter: Any
    dynamics: Any
    options: Any
    progress: Callable[[str], None]
    stage: Callable[[str], None]

    @functools.cached_property
    def box(self):
        """The workspace Y as a bounder box."""
        from romsynth.bounds import Box

        ws = self.problem.certificate.workspace
        return Box(
            tuple(ws.symbols),
            tuple(float(v) for v in ws.lower),
            tuple(float(v) for v in ws.upper),
        )

    @property
    def budget(self) -> dict[str, float | int]:
        return self.options.budget

    @property
    def w_vanishes(self) -> bool:
        return w_vanishes(self.model, self.dynamics)

    def region(self, h: sp.Expr, cbar: float) -> tuple[sp.Expr, sp.Expr]:
        """Y_cbar = {h >= -cbar} as the bounder's region."""
        return (h, sp.Float(cbar) if cbar else sp.Integer(0))

    @functools.cached_property
    def start_y(self) -> list[float]:
        """pi(x0) of the declared start point (of the box's centre for a start box)."""
        p = self.problem
        start = p.start.point
        if start is None:
            start = [(lo + hi) / 2 for lo, hi in p.start.box]
        x0 = dict(zip(p.fom.states, start, strict=True))
        return [float(e.subs(x0)) for e in p.rom.state_projection]

    @functools.cached_property
    def start_y_enclosure(self) -> tuple[tuple[Fraction, Fraction], ...]:
        """Rationals lo_i <= pi_i(x0) <= hi_i for the declared start point, from its exact
        value (a point when rational, such as 1/5, which no float is; an interval of 200-bit
        accuracy when irrational), so bounds "at pi(x0)" are bounds at the true point."""
        from romsynth.bounds.compiler import constant_interval

        p = self.problem
        x0 = dict(zip(p.fom.states, p.start.point, strict=True))
        return tuple(constant_interval(sp.nsimplify(e.subs(x0))) for e in p.rom.state_projection)

    def start_box_of(self, expr):
        """The bounder box over which ``expr`` (from :meth:`_at_start`) is bounded: the
        point pi(x0) in y for a start point; for a start box X0, the FOM states ``expr``
        reads (all of them when it reads none), with X0's intervals."""
        from romsynth.bounds import Box

        p = self.problem
        if p.start.point is not None:
            y0 = self.start_y_enclosure
            return Box(tuple(p.rom.states), tuple(lo for lo, _ in y0), tuple(hi for _, hi in y0))
        used = sp.sympify(expr).free_symbols
        pairs = [(x, b) for x, b in zip(p.fom.states, p.start.box, strict=True) if x in used]
        pairs = pairs or list(zip(p.fom.states, p.start.box, strict=True))
        return Box(
            tuple(x for x, _ in pairs),
            tuple(b[0] for _, b in pairs),
            tuple(b[1] for _, b in pairs),
        )

    @functools.cached_property
    def start_z(self) -> tuple[tuple[Fraction, Fraction], ...] | None:
        """[lo_i, hi_i] (Fractions) enclosing each z0_i = T_i(x0, kappa(pi(x0))), or None."""
        return self.enclose_start(self.dynamics.expressions)

    def enclose_start(self, expressions) -> tuple[tuple[Fraction, Fraction], ...] | None:
        """Sound enclosures of the coordinates ``expressions`` at the start (x0, kappa(pi(x0)))."""
        from romsynth.bounds import inf, sup
        from romsynth.core import exact

        # a start box: a box budget rather than a clock, so that the bound is reproducible
        budget = {"time_limit": 2.0} if self.problem.start.point is not None else START_BOX_BUDGET
        out = []
        for zi in self._at_start(expressions):
            box = self.start_box_of(zi)
            hi = sup(zi, box, quantity="z0", **budget).rigorous
            lo = inf(zi, box, quantity="z0", **budget).rigorous
            if hi is None or lo is None:
                return None
            out.append((exact.to_fraction(lo), exact.to_fraction(hi)))
        return tuple(out)

    def start_z0(self) -> sp.ImmutableMatrix:
        """z0 = T(x0, kappa(pi(x0))) as expressions in y (evaluated at pi(x0) by the bounder;
        for a start box, in x over X0: :meth:`start_box_of`)."""
        return sp.ImmutableMatrix(self._at_start(self.dynamics.expressions))

    def _at_start(self, expressions) -> list[sp.Expr]:
        """Each expression at x = x0, r = kappa(y) (still in y: the bounder takes y = pi(x0));
        for a start box, at r = kappa(pi(x)), in x (bounded over the box X0)."""
        p = self.problem
        r_sub = dict(zip(p.interface.reference, self.rom_filter.kappa, strict=True))
        if p.start.point is None:
            y_sub = dict(zip(p.rom.states, p.rom.state_projection, strict=True))
            return [sp.sympify(e).subs(r_sub).subs(y_sub) for e in expressions]
        x0 = dict(zip(p.fom.states, p.start.point, strict=True))
        return [sp.sympify(e).subs(x0).subs(r_sub) for e in expressions]

    @functools.cached_property
    def delta_on_z(self):
        """d written in (y, z) when it reads states outside pi(x) (``region.DeltaOnZ``)."""
        from romsynth.theorem.region import delta_on_z

        return delta_on_z(self)
