"""The routes romsynth implements, each behind the protocol of :mod:`romsynth.routes.protocol`.

- ``lmi``: the error dynamics are exactly linear, zdot = A z + E w; V = z'Pz from the
  bounded-real decay LMI;
- ``local``: zdot = A z + E w + phi(z, w) on a declared domain D, phi sector-bounded
  soundly; V = z'Pz from the sector (S-procedure) LMI;
- ``sos``: zdot = A z + phi(z) + E w polynomial; V polynomial from an SOS program;
- ``empirical``: lambda and iota fitted on simulations (evidence, not proof).

:func:`choose_route` returns the route that accepts the problem (the one its
``certificate.route`` names), or None.
"""

from __future__ import annotations

import sympy as sp

from romsynth.core.stage import Context, Stage
from romsynth.routes.protocol import PolynomialFunction, QuadraticFunction, Route
from romsynth.routes.stages import (
    ErrorDynamicsStage,
    SectorStage,
    StabilityStage,
    SweepStage,
    sector_tolerance,
)
from romsynth.theorem.stage import TheoremStage

__all__ = ["ROUTES", "EmpiricalRoute", "LmiRoute", "LocalRoute", "SosRoute", "choose_route"]


def _solver(ctx: Context, default=None) -> str:
    option = ctx.problem.certificate.option
    return str(option("solver") if default is None else option("solver", default))


class LmiRoute:
    """Exactly linear error dynamics; the bounded-real decay LMI, checked exactly."""

    name = "lmi"
    doc_name = "LMI"
    remainder = False  # the error dynamics carry no remainder phi
    dynamics_title = "the error dynamics are exactly zdot = A z + E w"

    def accepts(self, problem) -> bool:
        return problem.certificate.route == self.name

    def stages(self) -> tuple[Stage, ...]:
        return (ErrorDynamicsStage(), StabilityStage(), SweepStage(), TheoremStage())

    def derive(self, model):
        from romsynth.model.error_dynamics import error_dynamics

        return error_dynamics(model)

    def program(self, ctx: Context, E):
        from romsynth.routes.lmi import BoundedRealProgram

        d = ctx.dynamics
        return BoundedRealProgram(d.A, E, d.C, _solver(ctx))

    def wrap(self, answer, check, dynamics) -> QuadraticFunction:
        return QuadraticFunction(answer, check)

    def sweep_failure(self, ctx: Context, E, lam: float) -> str:
        return ""


class LocalRoute(LmiRoute):
    """Error dynamics with a remainder phi, sector-bounded on the domain D; sector LMIs."""

    name = "local"
    doc_name = "local"
    remainder = True
    dynamics_title = "the error dynamics are zdot = A z + E w + phi(z), phi(0) = 0"

    def stages(self) -> tuple[Stage, ...]:
        # the sector bound after the cheap stability check: the bounds take time
        return (
            ErrorDynamicsStage(),
            StabilityStage(),
            SectorStage(),
            SweepStage(),
            TheoremStage(),
        )

    def derive(self, model):
        from romsynth.routes.local import local_error_dynamics

        return local_error_dynamics(model)

    def program(self, ctx: Context, E):
        sector = ctx.sector
        if sector.rows is None and sector.L_w is None and not sector.L:
            return super().program(ctx, E)  # phi = 0: the plain decay LMI
        if sector.rows is not None:
            return self.sector_program(ctx, E, {"rows": sector.rows})
        bounds = {"L": float(sector.L), "L_w": None if sector.L_w is None else float(sector.L_w)}
        return self.sector_program(ctx, E, bounds)

    def sector_program(self, ctx: Context, E, bounds: dict):
        """The sector LMI for these bounds: row-wise, joint (phi depends on w) or plain."""
        from romsynth.routes.lmi import SectorProgram
        from romsynth.routes.sector import JointSectorProgram, RowSectorProgram

        d, solver = ctx.dynamics, _solver(ctx)
        if "rows" in bounds:
            return RowSectorProgram(d.A, E, d.C, *bounds["rows"], solver=solver)
        if bounds["L_w"] is not None:
            return JointSectorProgram(d.A, E, d.C, bounds["L"], bounds["L_w"], solver)
        return SectorProgram(d.A, E, d.C, bounds["L"], solver)

    def sweep_failure(self, ctx: Context, E, lam: float) -> str:
        return sector_tolerance(ctx, E, lam)


class SosRoute(LocalRoute):
    """Polynomial error dynamics; V polynomial from an SOS program, exact Gram checks."""

    name = "sos"
    dynamics_title = "the error dynamics are polynomial: zdot = A z + phi(z) + E w, phi(0) = 0"

    def stages(self) -> tuple[Stage, ...]:
        return (ErrorDynamicsStage(), StabilityStage(), SweepStage(), TheoremStage())

    def derive(self, model):
        dynamics = super().derive(model)
        _require_polynomial(dynamics)
        return dynamics

    def program(self, ctx: Context, E):
        from romsynth.routes.sos import SosSimulationProgram

        d = ctx.dynamics
        z = sp.Matrix(d.symbols)
        f = [sp.expand(e) for e in d.A * z + d.phi]
        degree = int(ctx.problem.certificate.option("degree", 2))
        bounds = [None if b is None else sp.Rational(b) for b in d.bounds]
        ctx.stage(f"SOS program: V of degree {degree} in {len(z)} coordinates")
        return SosSimulationProgram(f, E, d.C, d.symbols, degree, bounds, _solver(ctx, "auto"))

    def wrap(self, answer, check, dynamics) -> PolynomialFunction:
        return PolynomialFunction(answer, check, tuple(dynamics.symbols))

    def sweep_failure(self, ctx: Context, E, lam: float) -> str:
        return ""


def _require_polynomial(dynamics) -> None:
    """The SOS route needs phi polynomial in z with rational coefficients, free of w."""
    from romsynth.model.error_dynamics import RouteRefusal

    if dynamics.phi_depends_on_w:
        raise RouteRefusal("the SOS route needs a remainder phi(z) that does not depend on w")
    z = dynamics.symbols
    bad = [sp.sstr(e) for e in dynamics.phi if not e.is_polynomial(*z)]
    if bad:
        raise RouteRefusal(
            "the SOS route needs a polynomial closed loop: phi is not polynomial in z ("
            + "; ".join(b if len(b) <= 120 else b[:120] + "..." for b in bad[:2])
            + "); use route: local"
        )
    field = list(dynamics.A * sp.Matrix(z) + dynamics.phi) + list(dynamics.E) + list(dynamics.C)
    irrational = sorted({sp.sstr(c) for e in field for c in sp.Poly(e, *z).coeffs()
                         if not c.is_Rational}, key=len)  # fmt: skip
    if irrational:
        raise RouteRefusal(
            "the SOS route's exact Gram checks need rational coefficients, but the closed "
            f"loop has the irrational coefficient(s) {', '.join(irrational[:3])}: write the "
            "constant as a decimal (a rational), or use route: lmi or local, whose exact "
            "checks enclose irrational entries"
        )


class EmpiricalRoute:
    """lambda and iota fitted on simulated runs (the paper's Remark): labelled empirical."""

    name = "empirical"

    def accepts(self, problem) -> bool:
        return problem.certificate.route == self.name

    def stages(self) -> tuple[Stage, ...]:
        from romsynth.routes.empirical_stage import EmpiricalStage

        return (EmpiricalStage(),)


#: Every implemented route, in the order they are offered the problem.
ROUTES: tuple[Route, ...] = (LmiRoute(), LocalRoute(), SosRoute(), EmpiricalRoute())


def choose_route(problem) -> Route | None:
    """The route that accepts the problem, or None."""
    return next((r for r in ROUTES if r.accepts(problem)), None)
