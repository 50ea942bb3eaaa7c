"""The stages every route shares: interface, model, route, ROM filter.

- :class:`InterfaceStage`: synthesize the interface k when the problem asks for it
  (``interface: {synthesize: lqr}``), once; the later stages see the problem with k;
- :class:`ModelStage`: the symbolic model and the discrepancy d (``model.derive_model``);
- :class:`RouteStage`: the route that accepts the problem (``routes.catalog``);
- :class:`FilterStage`: the smooth ROM filter kappa (Definition 1 needs V of class C^1),
  and sigma may be omitted only when d = 0 is proved.
"""

from __future__ import annotations

from romsynth.certificate import explain
from romsynth.certificate.records import Condition
from romsynth.core.stage import Applied, Context, Refusal

__all__ = ["FilterStage", "InterfaceStage", "ModelStage", "RouteStage", "SHARED_STAGES"]


class InterfaceStage:
    """The interface k: declared, or synthesized once (its record either way)."""

    name = "interface"

    def accepts(self, ctx: Context) -> Refusal | None:
        return None

    def apply(self, ctx: Context) -> Applied:
        problem = ctx.problem
        if problem.interface.synthesis is None:
            return Applied(ctx.with_products(interface={"method": "declared"}))
        from romsynth.interface.synthesis import SynthesisRefusal, synthesize_interface

        try:
            synthesized = synthesize_interface(problem)
        except SynthesisRefusal as exc:
            record = {"method": problem.interface.synthesis.method}
            words = explain.interface_synthesis(str(exc))
            refused = Condition.stated("interface_synthesis", words, False, "symbolic")
            return Applied(ctx.with_products(interface=record), (refused,))
        ctx = ctx.with_products(problem=synthesized.problem, interface=synthesized.record())
        return Applied(ctx)


class ModelStage:
    """The symbolic model: FOM, projections, ROM and the discrepancy d."""

    name = "model"

    def accepts(self, ctx: Context) -> Refusal | None:
        return None

    def apply(self, ctx: Context) -> Applied:
        from romsynth.model.symbolic import derive_model

        ctx = ctx.with_products(model=derive_model(ctx.problem))
        ctx.stage(f"certify {ctx.problem.name}: symbolic model derived")
        return Applied(ctx)


class RouteStage:
    """The route that accepts the problem (its ``certificate.route``)."""

    name = "route"

    def accepts(self, ctx: Context) -> Refusal | None:
        return None

    def apply(self, ctx: Context) -> Applied:
        from romsynth.routes.catalog import ROUTES, choose_route

        declared = ctx.problem.certificate.route
        route = choose_route(ctx.problem)
        names = tuple(r.name for r in ROUTES)
        words = explain.route_available(declared, route is not None, names)
        condition = Condition.stated("route", words, route is not None, "symbolic")
        if route is None:
            return Applied(ctx, (condition,))
        return Applied(ctx.with_products(route=route), (condition,))


class FilterStage:
    """The ROM filter kappa, smooth (C^1); sigma omitted only when d = 0 is proved."""

    name = "filter"

    def accepts(self, ctx: Context) -> Refusal | None:
        s = ctx.problem.safety
        if s.filter.kind == "qp":
            words = explain.smooth_filter(s.filter.kind, False)
            return Refusal(Condition.stated("smooth_filter", words, False, "symbolic"))
        return None

    def apply(self, ctx: Context) -> Applied:
        from romsynth.filters.problem import problem_filter

        s = ctx.problem.safety
        words = explain.smooth_filter(s.filter.kind, True)
        conditions = [Condition.stated("smooth_filter", words, True, "symbolic")]
        if s.sigma is None:
            conditions.append(_sigma_condition(ctx.model.discrepancy.verdict.exact))
            if not conditions[-1].holds:
                return Applied(ctx, tuple(conditions))
        ctx.stage(f"filter: {s.filter.kind}, tau = {s.filter.tau}")
        return Applied(ctx.with_products(rom_filter=problem_filter(ctx.problem)), tuple(conditions))


def _sigma_condition(exact_rom: bool) -> Condition:
    return Condition.stated(
        "sigma_allowed", explain.sigma_allowed(exact_rom), exact_rom, "symbolic"
    )


#: The stages before the route's own, in order.
SHARED_STAGES = (InterfaceStage(), ModelStage(), RouteStage(), FilterStage())
