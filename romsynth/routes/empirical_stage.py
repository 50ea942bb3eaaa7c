"""The empirical route's stage (the paper's Remark): Theorem 2 on a fitted decay.

V = ||z||^2 in the declared error coordinates (P = I, rho = 1, eq. (lyap1) checked
exactly); lambda and iota of Vdot <= -lambda V + iota are fitted on simulated runs
(:func:`romsynth.routes.empirical.fit_decay`); delta and the ISSf separation are bounded
soundly over Y_cap. The records are Theorem 2's (:mod:`romsynth.theorem.records`), each
fitted quantity labelled ``empirical``: evidence, not proof.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import sympy as sp

from romsynth.certificate import explain
from romsynth.certificate.records import Condition, Quantity
from romsynth.core import exact
from romsynth.core.stage import Applied, Context, Refusal
from romsynth.routes.protocol import matrix_record
from romsynth.theorem.gains import gains_of
from romsynth.theorem.records import (
    Records,
    bound_condition,
    gain_condition,
    region_closure,
    separation_condition,
)
from romsynth.theorem.region import empirical_bounds, region_cap
from romsynth.theorem.stage import TheoremResult, setting_of
from romsynth.theorem.start import start_condition

__all__ = ["EmpiricalStage"]


def _refusal(key: str, words) -> Refusal:
    return Refusal(Condition.stated(key, words, False, "symbolic"))


class EmpiricalStage:
    """Fit lambda and iota on simulations of the closed loop, then Theorem 2's records."""

    name = "empirical fit"

    def accepts(self, ctx: Context) -> Refusal | None:
        from romsynth.routes.empirical import output_map

        p = ctx.problem
        coords = p.certificate.error_coordinates
        if p.interface.black_box and ctx.black_box is None:
            return _refusal("black_box_given", explain.black_box_missing())
        if not coords or any(c.bound is None for c in coords):
            return _refusal("route", explain.empirical_coordinates_missing())
        if output_map(p, tuple(c.expr for c in coords)) is None:
            return _refusal("route", explain.empirical_output_not_linear())
        return None

    def apply(self, ctx: Context) -> Applied:
        from romsynth.routes.empirical import output_map

        coords = ctx.problem.certificate.error_coordinates
        expressions = tuple(c.expr for c in coords)
        C = output_map(ctx.problem, expressions)
        P = np.eye(len(expressions))
        CtC = np.array(C.T * C, dtype=float)
        lyap1 = (
            bool(np.all(np.linalg.eigvalsh(P - CtC) >= -1e-12))
            and sp.Matrix(sp.eye(len(expressions)) - C.T * C).is_positive_semidefinite
        )
        first = Condition.stated("lyap1", explain.empirical_lyap1(), lyap1, "symbolic")
        if not lyap1:
            return Applied(ctx, (first,))
        records = _fitted_records(ctx, expressions, tuple(c.bound for c in coords), P)
        result = TheoremResult(None, records)
        conditions = (first, *records.conditions)
        return Applied(ctx.with_products(theorem=result), conditions, records.constants)


def _fitted_records(ctx: Context, expressions, coord_bounds, P) -> Records:
    from romsynth.routes.empirical import fit_decay
    from romsynth.simulation.closed_loop import build_closed_loop

    p = ctx.problem
    loop = build_closed_loop(p, ctx.rom_filter, black_box=ctx.black_box)
    alpha = float(p.safety.alpha)
    decays = np.linspace(alpha * 1.001, max(40.0, 10 * alpha), 400)
    ctx.stage("empirical route: fitting Vdot <= -lambda V + iota on simulated runs")
    fit = fit_decay(
        p,
        ctx.rom_filter,
        loop,
        expressions,
        coord_bounds,
        P,
        decays,
        runs=ctx.options.validation_starts,
        horizon=ctx.options.validation_horizon,
    )
    s = setting_of(ctx)
    cap = region_cap(s)
    return _theorem(s, fit, empirical_bounds(s, cap), cap, expressions, coord_bounds)


def _best_fit(s, fit, delta: Fraction):
    """The (c, lambda, iota, mu) of the fitted pairs with the smallest c (ties: larger mu)."""
    gains = gains_of(s.problem)
    best = None
    for lam, iota in zip(fit.decays, fit.iotas, strict=True):
        lam_q, iota_q = exact.to_fraction(float(lam)), exact.to_fraction(float(iota))
        mu = s.problem.certificate.mu
        mu = gains.mu_max(Fraction(1), lam_q) if mu is None else exact.to_fraction(mu)
        if mu <= 0:
            continue
        c = gains.inflation(mu, iota_q, delta)
        if best is None or c < best[0] or (c == best[0] and mu > best[3]):
            best = (c, lam_q, iota_q, mu)
    return best


def _theorem(s, fit, bounds, cap: float, expressions, coord_bounds) -> Records:
    delta = Fraction(0) if not bounds.delta.value else exact.to_fraction(float(bounds.delta.value))
    c, lam, iota, mu = _best_fit(s, fit, delta)
    limit = min(float(b) ** 2 for b in coord_bounds) * (1 - 1e-9)
    beta = (
        exact.to_fraction(limit)
        if iota == 0
        else exact.to_fraction(min(limit, max(1.05 * float(iota / lam), 1e-9)))
    )
    conditions = [separation_condition(bounds)]
    if bounds.delta.label != "symbolic":
        conditions.append(bound_condition(bounds.delta))
    conditions += [
        _fitted_decay(fit, lam, iota),
        _fitted_beta(beta, lam, iota),
        gain_condition(Fraction(1), lam, gains_of(s.problem), mu, "empirical"),
        region_closure(c, cap, float(c) <= cap, cap, "empirical"),
    ]
    z0 = s.enclose_start(expressions)  # over the start box X0 for a start box
    n = len(expressions)
    identity = [[Fraction(int(i == j)) for j in range(n)] for i in range(n)]
    v0 = None if z0 is None else exact.quadratic_form_upper(identity, z0)
    conditions += start_condition(s, v0, beta, c, mu)
    constants = [bounds.delta] + _fitted_constants(lam, iota, beta, mu, s.problem.safety, c, cap)
    matrices = {"P": matrix_record(np.eye(len(expressions)))}
    guarantee = explain.guarantee_sentence(c)
    return Records(tuple(conditions), tuple(constants), matrices, guarantee)


def _fitted_decay(fit, lam: Fraction, iota: Fraction) -> Condition:
    words = explain.fitted_decay(
        fit.runs, fit.samples, fit.horizon, lam, iota, fit.decay, fit.confidence
    )
    return Condition.stated("lyap2", words, True, "empirical", value=float(lam))


def _fitted_beta(beta: Fraction, lam: Fraction, iota: Fraction) -> Condition:
    words = explain.fitted_beta(beta, iota / lam)
    return Condition.stated(
        "beta_fixed_point", words, beta * lam > iota, "empirical", value=float(beta)
    )


def _fitted_constants(lam, iota, beta, mu, safety, c, cap: float) -> list[Quantity]:
    table = (
        ("rho", Fraction(1), "symbolic", "normalised"),
        ("lambda", lam, "empirical", "fitted on simulations"),
        ("iota", iota, "empirical", "max over samples of (Vdot + lambda V)^+"),
        (
            "beta",
            beta,
            "empirical",
            "the largest inside the coordinate bounds, or 1.05 iota/lambda",
        ),
        ("mu", mu, "symbolic", "mu_max = 4 rho (lambda - alpha) / eps"),
        ("alpha", safety.alpha, "symbolic", "declared"),
        ("epsilon", safety.epsilon, "symbolic", "declared"),
        ("c", c, "empirical", "(sigma delta^2/4 + iota/mu) / alpha"),
        ("cbar", exact.to_fraction(float(cap)), "symbolic", "the region of the ISSf proof"),
    )
    return [
        Quantity(name, float(value), label, how, exact=exact.number_text(value))
        for name, value, label, how in table
    ]
