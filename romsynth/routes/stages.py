"""The stages the LMI, local and SOS routes contribute (``Route.stages``).

- :class:`ErrorDynamicsStage`: the exact error dynamics zdot = A z + E w (+ phi) and
  psi(x) - r = C z (docs/method.md, section 3), by the route's ``derive``;
- :class:`StabilityStage`: the fastest certifiable decay -2 max Re eig(A) exceeds alpha
  (else the gain condition lambda >= alpha + eps mu / (4 rho) cannot hold);
- :class:`SectorStage` (local route): ||phi|| <= L ||z|| (+ L_w ||w||), or row-wise
  |phi_i| <= sum_j L_ij |z_j|, each bound sound (the bounder);
- :class:`SweepStage`: the route's program swept over lambda, every answer checked
  exactly (:func:`romsynth.theorem.search.sweep`): the candidates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

from romsynth.certificate import explain
from romsynth.certificate.records import Condition, Quantity
from romsynth.core import exact
from romsynth.core.stage import Applied, Context, Refusal
from romsynth.theorem.search import sweep
from romsynth.theorem.setting import w_vanishes

__all__ = [
    "Candidates",
    "ErrorDynamicsStage",
    "SectorBound",
    "SectorStage",
    "StabilityStage",
    "SweepStage",
]


class ErrorDynamicsStage:
    """zdot = A z + E w (+ phi(z)) and psi(x) - r = C z, exactly (the route's form)."""

    name = "error dynamics"

    def accepts(self, ctx: Context) -> Refusal | None:
        return None

    def apply(self, ctx: Context) -> Applied:
        from romsynth.model.error_dynamics import RouteRefusal

        route = ctx.route
        try:
            dynamics = route.derive(ctx.model)
        except RouteRefusal as exc:
            words = explain.error_dynamics_refused(route.dynamics_title, route.doc_name, str(exc))
            failed = Condition.stated("linear_error_dynamics", words, False, "symbolic")
            return Applied(ctx, (failed,))
        phi = str([sp.sstr(e) for e in dynamics.phi]) if route.remainder else None
        words = explain.error_dynamics(route.dynamics_title, dynamics.names, dynamics.w_kind, phi)
        holds = Condition.stated("linear_error_dynamics", words, True, "symbolic")
        return Applied(ctx.with_products(dynamics=dynamics), (holds,))


class StabilityStage:
    """The tracking loop decays faster than alpha: lambda in (alpha, -2 max Re eig A)."""

    name = "stability"

    def accepts(self, ctx: Context) -> Refusal | None:
        from romsynth.routes.lmi import max_decay

        A = np.array(ctx.dynamics.A, dtype=float)
        top = max_decay(A)
        alpha = float(ctx.problem.safety.alpha)
        if top > alpha:
            # only a failure is recorded: when it holds, the exact LMI check at the chosen
            # lambda and the gain condition (lambda > alpha) are the proof
            return None
        eig = float(np.max(np.linalg.eigvals(A).real))
        words = explain.decay_above_alpha(top, alpha, eig)
        return Refusal(
            Condition.stated(
                "decay_above_alpha", words, False, "sampled", value=top, margin=top - alpha
            )
        )

    def apply(self, ctx: Context) -> Applied:
        from romsynth.routes.lmi import decay_supremum

        top, value = decay_supremum(ctx.dynamics.A)
        if top is None:
            how = "-2 max Re eig(A), numerical eigenvalues (no closed form found)"
            sup = Quantity("lambda_sup", value, "sampled", how, exact=exact.number_text(value))
        else:
            how = "-2 max Re eig(A), exact eigenvalues of the exact A"
            sup = Quantity("lambda_sup", value, "symbolic", how, exact=exact.number_text(top))
        return Applied(ctx, (), (sup,))


# --------------------------------------------------------------------------- sector
@dataclass(frozen=True)
class SectorBound:
    """The sound sector bound of the remainder phi (local route).

    ``L`` (and ``L_w`` when phi depends on w) bound ||phi|| <= L ||z|| + L_w ||w||;
    ``rows`` = (Lz, Lw) bound |phi_i| <= sum_j Lz_ij |z_j| + sum_k Lw_ik |w_k| (then ``L``
    is the largest entry). Exact rationals, rounded up.
    """

    L: Fraction
    L_w: Fraction | None = None
    rows: tuple | None = None

    def matrices(self) -> dict[str, dict]:
        if self.rows is None:
            return {}
        Lz, Lw = self.rows
        return {
            "L_rows": {
                "rows": [
                    list(map(float, rz)) + list(map(float, rw))
                    for rz, rw in zip(Lz, Lw, strict=True)
                ],
                "exact": [
                    [exact.fraction_text(v) for v in list(rz) + list(rw)]
                    for rz, rw in zip(Lz, Lw, strict=True)
                ],
            }
        }


class SectorStage:
    """The sector bound ||phi(z)|| <= L ||z|| (+ L_w ||w||) on the domain (sound)."""

    name = "sector bound"

    def accepts(self, ctx: Context) -> Refusal | None:
        return None

    def apply(self, ctx: Context) -> Applied:
        dynamics = ctx.dynamics
        rows = ctx.problem.certificate.option("sector", "norm") == "rows"
        if rows and not dynamics.phi.is_zero_matrix:
            return _row_sector(ctx)
        return _norm_sector(ctx)


def _norm_sector(ctx: Context) -> Applied:
    from romsynth.routes.local import sector_bound

    dynamics = ctx.dynamics
    result = sector_bound(dynamics)
    if result is None:
        q = Quantity("L", 0.0, "symbolic", "phi = 0: no remainder", exact="0")
        return _sector_applied(ctx, SectorBound(Fraction(0)), q, None)
    on_w = dynamics.phi_depends_on_w
    domain = "D x {|w_i| <= w_bound}" if on_w else "D"
    how = (
        f"sup over {domain} of ||d phi / dz||_2 (mean value theorem)"
        if dynamics.M is None
        else "sup over D of ||M(z)||_2 with phi = M(z) z (exact factor)"
    )
    q = _sector_quantity("L", result.z, how)
    qw = None
    if result.w is not None:
        qw = _sector_quantity("L_w", result.w, f"sup over {domain} of ||d phi / dw||_2")
    sound = q.label == "interval" and (qw is None or qw.label == "interval")
    bound = None
    if sound:
        L_w = None if qw is None else exact.to_fraction(float(qw.value))
        bound = SectorBound(exact.to_fraction(float(q.value)), L_w)
    return _sector_applied(ctx, bound, q, qw)


def _sector_quantity(name: str, result, how: str) -> Quantity:
    if result.upper is None:
        return Quantity(name, result.lower, "sampled", f"NOT proved: {result.reason}")
    return Quantity(
        name,
        result.upper,
        "interval",
        how,
        exact=exact.fraction_text(exact.to_fraction(float(result.upper))),
        lower=result.lower,
        ratio=result.ratio,
    )


def _sector_applied(ctx: Context, bound, q: Quantity, qw: Quantity | None) -> Applied:
    from romsynth.theorem.records import exact_of, weakest

    ok_z = q.label in ("interval", "symbolic")
    label, constants = q.label, [q]
    w_bound = L_w = how_w = None
    if qw is not None:
        constants.append(qw)
        w_bound, L_w, how_w = ctx.dynamics.w_bound, qw.value, qw.how
        label = weakest([q.label, qw.label])
    words = explain.sector_norm(q.value, q.how, ok_z, w_bound, L_w, how_w)
    condition = Condition.stated("sector_bound", words, bound is not None, label, value=exact_of(q))
    if bound is not None:
        ctx = ctx.with_products(sector=bound)
    return Applied(ctx, (condition,), tuple(constants))


def _row_sector(ctx: Context) -> Applied:
    """|phi_i| <= sum_j L_ij |z_j| (+ Lw_ik |w_k|): every entry bounded soundly."""
    from romsynth.routes.local import row_sector_bounds

    bounds = row_sector_bounds(ctx.dynamics)
    Lz, Lw = bounds.matrices()
    entries = [b for row in bounds.z + bounds.w for b in row if b is not None]
    missing = [getattr(b, "quantity", "?") for b in entries if b.upper is None]
    largest = max((b.upper for b in entries if b.upper is not None), default=0.0)
    constant = Quantity(
        "L_rows_max",
        largest,
        "interval" if not missing else "sampled",
        "the largest entry bound sup |d phi_i / d zeta_j| over the domain",
        exact=exact.fraction_text(exact.to_fraction(float(largest))),
    )
    condition = _row_condition(entries, missing, largest)
    if missing:
        return Applied(ctx, (condition,), (constant,))
    up = exact.to_fraction
    rows = ([[up(float(v)) for v in r] for r in Lz], [[up(float(v)) for v in r] for r in Lw])
    top = max((v for r in rows[0] + rows[1] for v in r), default=0)
    bound = SectorBound(top, None, rows)
    return Applied(ctx.with_products(sector=bound), (condition,), (constant,))


def _row_condition(entries, missing, largest: float) -> Condition:
    ok = not missing
    worst = max(
        entries, key=lambda b: (b.upper or 0) / max(b.lower or 1e-300, 1e-300), default=None
    )
    loosest = None
    if worst is not None and worst.upper and worst.lower:
        loosest = worst.upper / max(worst.lower, 1e-300)
    words = explain.sector_rows(len(entries), largest, loosest, missing)
    label = "interval" if ok else "sampled"
    return Condition.stated(
        "sector_bound", words, ok, label, value=exact.to_fraction(float(largest))
    )


# ---------------------------------------------------------------------------- sweep
@dataclass(frozen=True)
class Candidates:
    """The checked simulation functions of the lambda sweep, and every solve of it."""

    functions: tuple
    points: tuple

    def records(self) -> tuple[dict[str, object], ...]:
        return tuple(p.record() for p in self.points)


class SweepStage:
    """The route's program swept over lambda in (alpha, lambda_max), checked exactly."""

    name = "lambda sweep"

    def accepts(self, ctx: Context) -> Refusal | None:
        return None

    def apply(self, ctx: Context) -> Applied:
        from romsynth.routes.lmi import decay_grid

        p, dynamics, route = ctx.problem, ctx.dynamics, ctx.route
        E = _disturbance_input(ctx)
        program = route.program(ctx, E)
        alpha = float(p.safety.alpha)
        sup = ctx.constant("lambda_sup")  # the stability stage's
        top = sup.value if sup is not None else _top_decay(dynamics)
        grid = decay_grid(alpha, top, int(p.certificate.option("lambda_samples", 40)))
        shown = (
            f"{sup.exact} = {top:.6g}"
            if sup is not None and sup.label == "symbolic"
            else f"{top:.6g}"
        )
        ctx.stage(f"LMI sweep: {len(grid)} decay rates in ({alpha:.4g}, {shown})")
        functions, points = sweep(program, grid, lambda a, c: route.wrap(a, c, dynamics))
        ctx.stage(f"LMI sweep: {len(functions)} of {len(points)} answers passed the exact check")
        candidates = Candidates(functions, points)
        ctx = ctx.with_products(candidates=candidates)
        if functions:
            return Applied(ctx)
        words = explain.no_checked_answer(len(grid), route.sweep_failure(ctx, E, float(grid[0])))
        failed = Condition.stated("lyap2", words, False, "sdp+check")
        return Applied(ctx, (failed,))


def _top_decay(dynamics) -> float:
    from romsynth.routes.lmi import max_decay

    return max_decay(np.array(dynamics.A, dtype=float))


def _disturbance_input(ctx: Context):
    """E, or no disturbance input when w vanishes identically (d = 0 proved)."""
    dynamics = ctx.dynamics
    if w_vanishes(ctx.model, dynamics):
        return sp.zeros(dynamics.size, 0)
    return dynamics.E


def sector_tolerance(ctx: Context, E, lam: float, steps: int = 12) -> str:
    """The clashing numbers of a failed sector LMI: the largest fraction t of the sound
    sector bounds (L, L_w) for which the LMI still passes the exact check at lambda."""
    sector = ctx.sector
    if not sector or not sector.L:
        return ""
    route, L = ctx.route, float(sector.L)
    Lw = None if sector.L_w is None else float(sector.L_w)

    def passes(t: float) -> bool:
        program = route.sector_program(ctx, E, _scaled(sector, t))
        _, check = program.solve_checked(lam)
        return check is not None and check.holds

    rows = sector.rows is not None
    if not passes(1e-6):
        return explain.sector_too_large(lam, None, L, Lw, rows)
    low, high = 1e-6, 1.0
    for _ in range(steps):
        mid = math.sqrt(low * high)
        low, high = (mid, high) if passes(mid) else (low, mid)
    return explain.sector_too_large(lam, low, L, Lw, rows)


def _scaled(sector: SectorBound, t: float) -> dict:
    """The sector bounds scaled by t, as floats (the tolerance search only)."""
    if sector.rows is not None:
        return {"rows": tuple([[t * float(v) for v in r] for r in m] for m in sector.rows)}
    return {"L": t * float(sector.L), "L_w": None if sector.L_w is None else t * float(sector.L_w)}
