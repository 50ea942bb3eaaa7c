"""The stages every route shares: interface, model, route, ROM filter.

- :class:`InterfaceStage`: synthesize the interface k when the problem asks for it
  (``interface: {synthesize: lqr}``), once; the later stages see the problem with k;
- :class:`ModelStage`: the symbolic model and the discrepancy d (``model.derive_model``);
- :class:`RouteStage`: the route that accepts the problem (``routes.catalog``);
- :class:`FilterStage`: the smooth ROM filter kappa (Definition 1 needs V of class C^1),
  and sigma may be omitted only when d = 0 is proved.
"""

from __future__ import annotations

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
            refused = Condition(
                "interface_synthesis",
                "the requested interface synthesis applies",
                "Definition 1 (interface k)",
                False,
                "symbolic",
                detail=str(exc),
            )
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
        names = ", ".join(r.name for r in ROUTES[:-1]) + f" or {ROUTES[-1].name}"
        condition = Condition(
            "route",
            f"certificate route '{declared}' is available",
            "certification doc, section 3",
            route is not None,
            "symbolic",
            detail=""
            if route is not None
            else f"route '{declared}' is not implemented yet; use route: {names}",
        )
        if route is None:
            return Applied(ctx, (condition,))
        return Applied(ctx.with_products(route=route), (condition,))


class FilterStage:
    """The ROM filter kappa, smooth (C^1); sigma omitted only when d = 0 is proved."""

    name = "filter"

    def accepts(self, ctx: Context) -> Refusal | None:
        s = ctx.problem.safety
        if s.filter.kind == "qp":
            return Refusal(
                Condition(
                    "smooth_filter",
                    "the ROM filter kappa is C^1 (so V is C^1, Definition 1)",
                    "Definition 1; certification doc, section 2",
                    False,
                    "symbolic",
                    detail="the QP filter is only Lipschitz: V built from it is not C^1 and "
                    "r_ff is discontinuous; choose softplus, gaussian, sontag or half_sontag",
                )
            )
        return None

    def apply(self, ctx: Context) -> Applied:
        from romsynth.filters.problem import problem_filter

        s = ctx.problem.safety
        conditions = [
            Condition(
                "smooth_filter",
                "the ROM filter kappa is C^1 (so V is C^1, Definition 1)",
                "Definition 1; certification doc, section 2",
                True,
                "symbolic",
                detail=f"{s.filter.kind} filter",
            )
        ]
        if s.sigma is None:
            conditions.append(_sigma_condition(ctx.model.discrepancy.verdict.exact))
            if not conditions[-1].holds:
                return Applied(ctx, tuple(conditions))
        ctx.stage(f"filter: {s.filter.kind}, tau = {s.filter.tau}")
        return Applied(ctx.with_products(rom_filter=problem_filter(ctx.problem)), tuple(conditions))


def _sigma_condition(exact_rom: bool) -> Condition:
    return Condition(
        "sigma_allowed",
        "sigma may be omitted only when d = 0 is proved",
        "eq. (issf-rom), Theorem 2",
        exact_rom,
        "symbolic",
        detail="d = 0 proved symbolically"
        if exact_rom
        else "sigma is omitted but d is not proved zero: declare safety.sigma",
    )


#: The stages before the route's own, in order.
SHARED_STAGES = (InterfaceStage(), ModelStage(), RouteStage(), FilterStage())
