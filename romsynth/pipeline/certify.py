"""``romsynth certify``: the chain of stages, and the certificate assembled from its products.

The stages (:mod:`romsynth.core.stage` is their contract): the shared ones
(:data:`romsynth.pipeline.stages.SHARED_STAGES`: interface, model, route, ROM filter),
then the chosen route's (``Route.stages``: error dynamics, stability, sector bound,
lambda sweep, Theorem 2; or the empirical fit). Every condition records how it was
established; the status is the weakest label. The validation stage
(:func:`validate_run`) runs after, on a certified run only.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from romsynth import __version__
from romsynth.certificate import explain
from romsynth.certificate.records import Certificate, status_of, status_sentence
from romsynth.certificate.subrecords import StrengthRecord, ValidationRecord, typed
from romsynth.core.stage import CertifyOptions, Context, run_chain
from romsynth.pipeline.stages import SHARED_STAGES
from romsynth.routes.protocol import matrix_record
from romsynth.spec.problem import Problem
from romsynth.theorem.setting import w_vanishes
from romsynth.theorem.stage import ScopeStage

__all__ = ["CertifyOptions", "CertifyRun", "Progress", "certify", "certify_run", "validate_run"]

Progress = Callable[[str], None]

#: The guarantee of a certificate whose conditions do not all hold.
NO_GUARANTEE = "No guarantee is given: see the failing or unproved conditions."


@dataclass(frozen=True)
class CertifyRun:
    """A certify run: the certificate and the context of products it was built from.

    The later stages (validation, code, report, the nominal run) read the products here
    (the problem with its synthesized interface, the model, the ROM filter, the error
    dynamics, the chosen simulation function) instead of rebuilding them.
    """

    certificate: Certificate
    context: Context


def certify(
    problem: Problem,
    options: CertifyOptions | None = None,
    progress: Progress | None = None,
    black_box=None,
) -> Certificate:
    """The certificate of :func:`certify_run` (no validation: see :func:`validate_run`)."""
    return certify_run(problem, options, progress, black_box).certificate


def certify_run(
    problem: Problem,
    options: CertifyOptions | None = None,
    progress: Progress | None = None,
    black_box=None,
) -> CertifyRun:
    """Run the certification pipeline on a validated problem: the certificate and products.

    ``black_box`` is the user's trusted callable ``k(x, r, r_ff) -> u`` for a problem whose
    interface is a black box (the empirical route).
    """
    ctx = Context(
        problem,
        options or CertifyOptions(),
        progress or _quiet,
        black_box=black_box,
        declared=problem,
    )
    ctx = run_chain(_announced(SHARED_STAGES), ctx)
    if ctx.route is not None and not ctx.failed:
        ctx = run_chain(_announced(ctx.route.stages()), ctx)
    if not ctx.failed and ctx.constant("c") is not None and ctx.constant("c").exact:
        ctx = run_chain(_announced((ScopeStage(),)), ctx)
    return CertifyRun(_certificate(ctx), ctx)


@dataclass(frozen=True)
class _Announced:
    """A stage that prints its start line (``[  1.23 s] stage: <name>``) before it runs, so
    that no stage of certify is silent (the line also names the stage to a bounded run)."""

    inner: Any

    @property
    def name(self) -> str:
        return self.inner.name

    def accepts(self, ctx: Context):
        ctx.stage(f"stage: {self.inner.name}")
        return self.inner.accepts(ctx)

    def apply(self, ctx: Context):
        return self.inner.apply(ctx)


def _announced(stages) -> tuple[_Announced, ...]:
    return tuple(_Announced(stage) for stage in stages)


def _quiet(_: str) -> None:
    return None


def validate_run(run: CertifyRun) -> CertifyRun:
    """The validation stage: simulate from starts in W (certified runs only).

    A violation turns the status into ``refuted``; any other certificate is returned
    unchanged.
    """
    if run.certificate.status != "certified":
        return run
    run.context.stage("stage: validation")
    certificate, result = _validated(run.context, run.certificate)
    context = run.context.with_products(validation=result)
    return dataclasses.replace(run, certificate=certificate, context=context)


def _validated(ctx: Context, certificate: Certificate):
    """Simulate from starts in W; a violation turns the status into ``refuted``."""
    from romsynth.simulation.starts import declared_starts
    from romsynth.validation.runs import Claim, validate

    p = ctx.problem
    P = np.array(certificate.matrices.P.rows, dtype=float)
    claim = Claim(
        ctx.dynamics.expressions,
        P,
        certificate.constant("beta").value,
        certificate.constant("mu").value,
        certificate.constant("c").value,
        certificate.V_polynomial(),
    )
    extra = declared_starts(p)  # the point, or a start box's centre and corners
    ctx.stage(
        f"validation: {ctx.options.validation_starts} starts in W, "
        f"horizon {ctx.options.validation_horizon} s, then the falsifier"
    )
    result = validate(
        p,
        ctx.rom_filter,
        claim,
        starts=ctx.options.validation_starts,
        horizon=ctx.options.validation_horizon,
        extra_starts=extra,
    )
    record = result.record()
    _report_validation(ctx, result)
    record["nominal"] = _nominal(ctx)
    changes: dict[str, object] = {"validation": record}
    if not result.refuted:
        changes["summary"] = status_sentence(
            certificate.status,
            certificate.conditions,
            certificate.route,
            certificate.strength,
            typed(ValidationRecord, record),
        )
    if result.refuted:
        v = result.violations[0]
        changes.update(
            status="refuted",
            summary=(
                f"Refuted: a simulation from {v.start} violates the certified {v.kind} bound "
                f"({v.value:.6g} < {v.bound:.6g} beyond the numerical tolerance {v.tolerance:.2g}"
                f" at t = {v.time:.4g} s): the certificate is wrong."
            ),
            guarantee="No guarantee: the certificate was refuted by simulation.",
        )
    return dataclasses.replace(certificate, **changes), result


def _report_validation(ctx: Context, result) -> None:
    """The validation's progress line: skipped, refuted, or the worst margins."""
    if result.skipped:
        ctx.progress(f"  validation skipped: {result.skipped}")
    elif result.refuted:
        v = result.violations[0]
        ctx.progress(f"  REFUTED: {v.kind} = {v.value:.6g} beyond {v.bound:.6g} from {v.start}")
    else:
        ctx.progress(
            f"  {result.runs} runs, worst margins h + c {result.worst_h_margin:.4g}, "
            f"beta - V {result.worst_V_margin:.4g}, B + c {result.worst_B_margin:.4g}; "
            f"falsifier {result.falsifier_evaluations} runs, no violation"
        )


def _nominal(ctx: Context) -> dict | None:
    """The nominal run's record (``validation.nominal``; black-box interfaces included)."""
    from romsynth.simulation.closed_loop import build_closed_loop
    from romsynth.validation.goal import nominal_record

    where = "start point" if ctx.problem.start.point is not None else "centre of the start box"
    ctx.stage(f"validation: the nominal run from the {where}")
    loop = build_closed_loop(ctx.problem, ctx.rom_filter, ctx.black_box)
    return nominal_record(ctx.problem, loop, ctx.options.validation_horizon)


# --------------------------------------------------------------------- the certificate
def _certificate(ctx: Context) -> Certificate:
    """The certificate from the context's products and records."""
    conditions = tuple(ctx.conditions)
    status = status_of(conditions)
    p = ctx.problem
    records = None if ctx.theorem is None else ctx.theorem.records
    strength = None if ctx.scope is None else ctx.scope.strength.record()
    invariance = None if ctx.scope is None else ctx.scope.invariance
    return Certificate(
        problem=p.name,
        problem_file=p.source.path,
        problem_sha256=p.source.sha256,
        route=p.certificate.route,
        status=status,
        summary=status_sentence(status, conditions, p.certificate.route, _typed_strength(strength)),
        guarantee=_guarantee(records, status),
        scope=explain.scope_sentence(invariance),
        strength=strength,
        conditions=conditions,
        constants=tuple(ctx.constants),
        matrices=_matrices(ctx),
        error_coordinates=_coordinates(ctx.dynamics),
        disturbance=_disturbance(ctx),
        interface=ctx.interface or {},
        sweep=() if ctx.candidates is None else ctx.candidates.records(),
        notes=() if records is None else tuple(records.notes),
        versions=_versions(),
        command=ctx.options.command,
    )


def _typed_strength(strength):
    return None if strength is None else typed(StrengthRecord, strength)


def _guarantee(records, status: str) -> str:
    sentence = None if records is None else records.guarantee
    if status == "certified" and sentence is not None:
        return sentence
    if status == "empirical":
        held = sentence or "No guarantee: the certificate's conditions do not all hold."
        return held + " (empirical: evidence, not proof)"
    return NO_GUARANTEE


def _matrices(ctx: Context) -> dict[str, dict[str, object]]:
    out: dict[str, dict[str, object]] = {}
    if ctx.dynamics is not None:
        out.update({name: matrix_record(getattr(ctx.dynamics, name)) for name in ("A", "E", "C")})
    if ctx.sector is not None:
        out.update(ctx.sector.matrices())
    if ctx.theorem is not None:
        out.update(ctx.theorem.records.matrices)
    return out


def _coordinates(dynamics) -> tuple[dict[str, str | None], ...]:
    if dynamics is None:
        return ()
    return tuple(
        {"name": n, "expr": sp.sstr(e), "bound": None if b is None else sp.sstr(b)}
        for n, e, b in zip(dynamics.names, dynamics.expressions, dynamics.bounds, strict=True)
    )


def _disturbance(ctx: Context) -> dict[str, object]:
    """w's kind and components, and whether it vanishes (verify reads it on any verdict)."""
    d = ctx.dynamics
    if d is None:
        return {}
    return {"kind": d.w_kind, "components": list(d.w_names), "vanishes": w_vanishes(ctx.model, d)}


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {"romsynth": __version__, "python": sys.version.split()[0]}
    for name in ("sympy", "numpy", "scipy", "cvxpy", "clarabel", "casadi", "python-flint"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = "not installed"
    return out
