"""The theorem's stage: the cbar fixed point over the candidates, and its records.

From the route's candidates (checked simulation functions) the stage computes the sound
bounds over Y_cbar, chooses beta, mu and c (:func:`romsynth.theorem.search.conclude`),
and records every hypothesis of Theorem 2 with how it was established
(:func:`romsynth.theorem.records.theorem_records`). Its product is the
:class:`TheoremResult`.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

from romsynth.certificate import explain
from romsynth.certificate.records import Condition
from romsynth.core.stage import Applied, Context, Refusal
from romsynth.theorem.records import Records, theorem_records
from romsynth.theorem.scope import Invariance, Strength, invariance_of, strength_of
from romsynth.theorem.search import Final, conclude
from romsynth.theorem.setting import Setting

__all__ = ["ScopeResult", "ScopeStage", "TheoremResult", "TheoremStage", "setting_of"]


@dataclass(frozen=True)
class TheoremResult:
    """The chosen simulation function, its region and bounds, and the records."""

    final: Final | None
    records: Records

    @property
    def function(self):
        """The chosen simulation function (None on the empirical route's fit)."""
        return None if self.final is None else self.final.outcome.function


def setting_of(ctx: Context) -> Setting:
    """What the searches read, from the context's products."""
    return Setting(
        ctx.problem, ctx.model, ctx.rom_filter, ctx.dynamics, ctx.options, ctx.progress, ctx.stage
    )


class TheoremStage:
    """Theorem 2 over the route's candidates: bounds, fixed points, records."""

    name = "theorem"

    def accepts(self, ctx: Context) -> Refusal | None:
        return None

    def apply(self, ctx: Context) -> Applied:
        s = setting_of(ctx)
        final = conclude(s, ctx.candidates.functions)
        records = theorem_records(s, final)
        result = TheoremResult(final, records)
        return Applied(ctx.with_products(theorem=result), records.conditions, records.constants)


@dataclass(frozen=True)
class ScopeResult:
    """Whether Y is proved invariant (the faces' bounds) and the certificate's strength."""

    invariance: Invariance
    strength: Strength


class ScopeStage:
    """What the concluded guarantee covers: invariance of Y and the strength
    (:mod:`romsynth.theorem.scope`). Runs on any run that concluded an inflation c."""

    name = "scope"

    def accepts(self, ctx: Context) -> Refusal | None:
        return None

    def apply(self, ctx: Context) -> Applied:
        c = Fraction(ctx.constant("c").exact)
        p = ctx.problem
        ctx.stage("scope: the faces of Y and the depth of each constraint")
        invariance = invariance_of(ctx.rom_filter.h, p.certificate.workspace, c)
        strength = strength_of(p.safety.constraints, p.certificate.workspace, c)
        conditions = ()
        if invariance.proved:
            worst = invariance.worst
            words = explain.workspace_invariance(invariance)
            conditions = (
                Condition.stated(
                    "workspace_invariance",
                    words,
                    True,
                    "interval",
                    value=Fraction(worst.sup_h),
                    margin=-c - Fraction(worst.sup_h),
                ),
            )
        result = ScopeResult(invariance, strength)
        return Applied(ctx.with_products(scope=result), conditions)
