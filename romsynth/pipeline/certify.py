"""``romsynth certify``: the LMI route, the sound bounds, Theorem 2 and the certificate.

Stages (certification doc, sections 2 to 5): the smooth ROM filter kappa; the exact error
dynamics zdot = A z + E w; the bounded-real decay LMI swept over lambda, each answer
checked exactly; the sound bounds of w, d and the ISSf condition over the relevant region
Y_c; the two fixed points (beta > iota/lambda, and c <= cbar for the region the bounds
were computed on); the gain condition and the inflation c; the start in W. Every
condition records how it was established; the status is the weakest label.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import sympy as sp

from romsynth import __version__
from romsynth.certificate import explain
from romsynth.certificate.records import (
    Certificate,
    Condition,
    Quantity,
    status_of,
    status_sentence,
)
from romsynth.core import exact
from romsynth.model.symbolic import SymbolicModel, derive_model
from romsynth.pipeline.context import CertifyOptions, Context
from romsynth.spec.problem import Problem
from romsynth.theorem import arithmetic as thm

__all__ = ["CertifyOptions", "CertifyRun", "Progress", "certify", "certify_run", "validate_run"]

Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    return None


@dataclass
class _Run:
    """Mutable state of one run (private; the result is the frozen Certificate)."""

    problem: Problem
    model: SymbolicModel
    options: CertifyOptions
    progress: Progress
    conditions: list[Condition] = field(default_factory=list)
    constants: list[Quantity] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    matrices: dict[str, dict[str, object]] = field(default_factory=dict)
    coordinates: tuple[dict[str, str], ...] = ()
    disturbance: dict[str, object] = field(default_factory=dict)
    sweep: list[dict[str, float | None]] = field(default_factory=list)
    guarantee: str = "No guarantee: the certificate's conditions do not all hold."
    interface: dict[str, object] = field(default_factory=dict)
    start_z: tuple | None = None  # enclosure of z0 (empty: not bounded), see _start_value
    sector: Fraction | None = None
    sector_w: Fraction | None = None
    sector_rows: tuple | None = None  # (Lz, Lw) of the row-wise sector bound
    dynamics_local: object = None
    dynamics: object = None  # the error dynamics, once derived
    rom_filter: object = None  # the ROM filter, once built
    black_box: object = None
    delta_z: object = None  # d(y, z) of _delta_on_z, built once (d depends on z)
    started: float = field(default_factory=time.perf_counter)

    def add(self, condition: Condition) -> Condition:
        self.conditions.append(condition)
        mark = "holds" if condition.holds else "FAILS"
        self.progress(f"  [{mark}] {condition.title} ({condition.label}) {condition.detail}")
        return condition

    def stage(self, text: str) -> None:
        self.progress(f"[{time.perf_counter() - self.started:6.2f} s] {text}")


@dataclass(frozen=True)
class CertifyRun:
    """A certify run: the certificate and the context of products it was built from.

    The later stages (validation, code, report, the nominal run) read the products here
    (the problem with its synthesized interface, the model, the ROM filter, the error
    dynamics) instead of rebuilding them.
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
    options = options or CertifyOptions()
    progress = progress or _quiet
    declared = problem
    problem, interface, refusal = _interface(problem)
    run = _Run(problem, derive_model(problem), options, progress)
    run.black_box = black_box
    run.interface = interface
    run.stage(f"certify {problem.name}: symbolic model derived")
    with contextlib.suppress(_Stop):  # a failed prerequisite: later stages cannot run
        if refusal is not None:
            run.add(
                Condition(
                    "interface_synthesis",
                    "the requested interface synthesis applies",
                    "Definition 1 (interface k)",
                    False,
                    "symbolic",
                    detail=refusal,
                )
            )
            raise _Stop
        _pipeline(run)
    context = Context(
        problem=problem,
        options=options,
        progress=progress,
        black_box=black_box,
        declared=declared,
        interface=interface,
        model=run.model,
        rom_filter=run.rom_filter,
        dynamics=run.dynamics_local or run.dynamics,
        conditions=tuple(run.conditions),
        constants=tuple(run.constants),
        started=run.started,
    )
    return CertifyRun(_finish(run), context)


def validate_run(run: CertifyRun) -> CertifyRun:
    """The validation stage: simulate from starts in W (certified runs only).

    A violation turns the status into ``refuted``; any other certificate is returned
    unchanged.
    """
    if run.certificate.status != "certified":
        return run
    return dataclasses.replace(run, certificate=_validated(run.context, run.certificate))


def _validated(ctx: Context, certificate: Certificate) -> Certificate:
    """Simulate from starts in W; a violation turns the status into ``refuted``."""
    from romsynth.validation.runs import Claim, validate

    p = ctx.problem
    P = np.array(certificate.matrices["P"]["rows"], dtype=float)
    claim = Claim(
        ctx.dynamics.expressions,
        P,
        certificate.constant("beta").value,
        certificate.constant("mu").value,
        certificate.constant("c").value,
        certificate.V_polynomial(),
    )
    extra = (np.array([float(v) for v in p.start.point]),) if p.start.point else ()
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
    changes: dict[str, object] = {"validation": record}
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
    return dataclasses.replace(certificate, **changes)


def _interface(problem: Problem) -> tuple[Problem, dict[str, object], str | None]:
    """Synthesize the interface when asked: (problem with k, record, refusal reason)."""
    if problem.interface.synthesis is None:
        return problem, {"method": "declared"}, None
    from romsynth.interface.synthesis import SynthesisRefusal, synthesize_interface

    try:
        synthesized = synthesize_interface(problem)
    except SynthesisRefusal as exc:
        return problem, {"method": problem.interface.synthesis.method}, str(exc)
    return synthesized.problem, synthesized.record(), None


class _Stop(Exception):
    """A condition failed that every later stage depends on."""


def _finish(run: _Run) -> Certificate:
    conditions = tuple(run.conditions)
    status = status_of(conditions)
    p = run.problem
    return Certificate(
        problem=p.name,
        problem_file=p.source.path,
        problem_sha256=p.source.sha256,
        route=p.certificate.route,
        status=status,
        summary=status_sentence(status, conditions),
        guarantee=run.guarantee if status == "certified" else _no_guarantee(run, status),
        scope=explain.SCOPE,
        conditions=conditions,
        constants=tuple(run.constants),
        matrices=run.matrices,
        error_coordinates=run.coordinates,
        disturbance=run.disturbance,
        interface=run.interface,
        sweep=tuple(run.sweep),
        notes=tuple(run.notes),
        versions=_versions(),
        command=run.options.command,
    )


def _no_guarantee(run: _Run, status: str) -> str:
    if status == "empirical":
        return run.guarantee + " (empirical: evidence, not proof)"
    return "No guarantee is given: see the failing or unproved conditions."


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {"romsynth": __version__, "python": sys.version.split()[0]}
    for name in ("sympy", "numpy", "scipy", "cvxpy", "clarabel", "casadi", "python-flint"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = "not installed"
    return out


# ------------------------------------------------------------------------------ pipeline
def _pipeline(run: _Run) -> None:
    _check_route(run)
    rom_filter = _build_filter(run)
    if run.problem.certificate.route == "empirical":
        _empirical(run, rom_filter)
        return
    dynamics = _error_dynamics(run)
    # recorded now: verify needs it on a negative verdict that stops before the bounds
    run.disturbance["vanishes"] = _w_vanishes(run, dynamics)
    lam_top = _stability(run, dynamics)
    if run.problem.certificate.route == "local":
        _sector(run, dynamics)  # after the cheap stability check: the bounds take time
    answers = _sweep(run, dynamics, lam_top)
    _conclude(run, rom_filter, dynamics, answers)


def _check_route(run: _Run) -> None:
    route = run.problem.certificate.route
    applies = route in ("lmi", "local", "sos", "empirical")
    run.add(
        Condition(
            "route",
            f"certificate route '{route}' is available",
            "certification doc, section 3",
            applies,
            "symbolic",
            detail=""
            if applies
            else f"route '{route}' is not implemented yet; use route: lmi, local, sos or empirical",
        )
    )
    if not applies:
        raise _Stop


def _build_filter(run: _Run):
    from romsynth.filters.problem import problem_filter

    p = run.problem
    s = p.safety
    smooth = s.filter.kind != "qp"
    run.add(
        Condition(
            "smooth_filter",
            "the ROM filter kappa is C^1 (so V is C^1, Definition 1)",
            "Definition 1; certification doc, section 2",
            smooth,
            "symbolic",
            detail=(
                f"{s.filter.kind} filter"
                if smooth
                else "the QP filter is only Lipschitz: V built from it is not C^1 and r_ff "
                "is discontinuous; choose softplus, gaussian, sontag or half_sontag"
            ),
        )
    )
    if not smooth:
        raise _Stop
    exact_rom = run.model.discrepancy.verdict.exact
    if s.sigma is None:
        run.add(
            Condition(
                "sigma_allowed",
                "sigma may be omitted only when d = 0 is proved",
                "eq. (issf-rom), Theorem 2",
                exact_rom,
                "symbolic",
                detail="d = 0 proved symbolically"
                if exact_rom
                else ("sigma is omitted but d is not proved zero: declare safety.sigma"),
            )
        )
        if not exact_rom:
            raise _Stop
    run.stage(f"filter: {s.filter.kind}, tau = {s.filter.tau}")
    run.rom_filter = problem_filter(p)
    return run.rom_filter


def _error_dynamics(run: _Run):
    from romsynth.model.error_dynamics import RouteRefusal, error_dynamics
    from romsynth.routes.local import local_error_dynamics

    route = run.problem.certificate.route
    local = route in ("local", "sos")
    derive = local_error_dynamics if local else error_dynamics
    title = {
        "local": "the error dynamics are zdot = A z + E w + phi(z), phi(0) = 0",
        "sos": "the error dynamics are polynomial: zdot = A z + phi(z) + E w, phi(0) = 0",
    }.get(route, "the error dynamics are exactly zdot = A z + E w")
    try:
        dynamics = derive(run.model)
        if route == "sos":
            _require_polynomial(dynamics)
    except RouteRefusal as exc:
        run.add(
            Condition(
                "linear_error_dynamics",
                title,
                "certification doc, section 3 (" + ("local" if local else "LMI") + " route)",
                False,
                "symbolic",
                detail=str(exc),
            )
        )
        raise _Stop from None
    detail = f"z = ({', '.join(dynamics.names)}), w = {dynamics.w_kind}"
    if local:
        text = str([sp.sstr(e) for e in dynamics.phi])
        detail += f", phi = {text if len(text) <= 400 else text[:400] + ' ... (truncated)'}"
    run.add(
        Condition(
            "linear_error_dynamics",
            title + " and psi(x) - r = C z",
            "certification doc, section 3",
            True,
            "symbolic",
            detail=detail,
        )
    )
    if local:
        run.dynamics_local = dynamics
    run.dynamics = dynamics
    run.coordinates = tuple(
        {"name": n, "expr": sp.sstr(e), "bound": None if b is None else sp.sstr(b)}
        for n, e, b in zip(dynamics.names, dynamics.expressions, dynamics.bounds, strict=True)
    )
    run.disturbance = {"kind": dynamics.w_kind, "components": list(dynamics.w_names)}
    for name in ("A", "E", "C"):
        run.matrices[name] = _matrix_record(getattr(dynamics, name))
    return dynamics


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


def _sector(run: _Run, dynamics) -> None:
    """The sector bound ||phi|| <= L ||z|| (+ L_w ||w||) on the domain, by the sound bounder."""
    from romsynth.routes.local import sector_bound

    run.dynamics_local = dynamics
    if (
        run.problem.certificate.option("sector", "norm") == "rows"
        and not dynamics.phi.is_zero_matrix
    ):
        _row_sector(run, dynamics)
        return
    result = sector_bound(dynamics)
    if result is None:
        run.sector = Fraction(0)
        q = Quantity("L", 0.0, "symbolic", "phi = 0: no remainder", exact="0")
        _sector_condition(run, q, None)
        return
    on_w = dynamics.phi_depends_on_w
    domain = "D x {|w_i| <= w_bound}" if on_w else "D"
    how = (
        f"sup over {domain} of ||d phi / dz||_2 (mean value theorem)"
        if dynamics.M is None
        else "sup over D of ||M(z)||_2 with phi = M(z) z (exact factor)"
    )
    q = _sector_quantity("L", result.z, how)
    run.sector = None if q.label != "interval" else exact.to_fraction(float(q.value))
    qw = None
    if result.w is not None:
        qw = _sector_quantity("L_w", result.w, f"sup over {domain} of ||d phi / dw||_2")
        run.sector_w = None if qw.label != "interval" else exact.to_fraction(float(qw.value))
    _sector_condition(run, q, qw)


def _row_sector(run: _Run, dynamics) -> None:
    """|phi_i| <= sum_j L_ij |z_j| (+ Lw_ik |w_k|): every entry bounded soundly."""
    from romsynth.routes.local import row_sector_bounds

    bounds = row_sector_bounds(dynamics)
    Lz, Lw = bounds.matrices()
    entries = [b for row in bounds.z + bounds.w for b in row if b is not None]
    missing = [b.quantity if hasattr(b, "quantity") else "?" for b in entries if b.upper is None]
    ok = not missing
    if ok:
        up = lambda v: exact.to_fraction(float(v))  # noqa: E731
        run.sector_rows = ([[up(v) for v in r] for r in Lz], [[up(v) for v in r] for r in Lw])
        run.sector = max((v for r in run.sector_rows[0] + run.sector_rows[1] for v in r), default=0)
        run.matrices["L_rows"] = {
            "rows": [
                list(map(float, rz)) + list(map(float, rw))
                for rz, rw in zip(*run.sector_rows, strict=True)
            ],
            "exact": [
                [exact.fraction_text(v) for v in list(rz) + list(rw)]
                for rz, rw in zip(*run.sector_rows, strict=True)
            ],
        }
    worst = max(
        entries, key=lambda b: (b.upper or 0) / max(b.lower or 1e-300, 1e-300), default=None
    )
    largest = max((b.upper for b in entries if b.upper is not None), default=0.0)
    run.constants.append(
        Quantity(
            "L_rows_max",
            largest,
            "interval" if ok else "sampled",
            "the largest entry bound sup |d phi_i / d zeta_j| over the domain",
            exact=exact.fraction_text(exact.to_fraction(float(largest))),
        )
    )
    run.add(
        Condition(
            "sector_bound",
            "|phi_i| <= sum_j L_ij |z_j| + sum_k Lw_ik |w_k| on the domain (every entry a "
            "sound bound of |d phi_i / d(z, w)_j|)",
            "certification doc, section 3 (S-procedure, one multiplier per row)",
            ok,
            "interval" if ok else "sampled",
            value=exact.to_fraction(float(largest)),
            detail=(
                f"{len(entries)} entries bounded, largest {largest:.6g}"
                + (
                    f"; loosest upper/sampled ratio {worst.upper / max(worst.lower, 1e-300):.3g}"
                    if worst is not None and worst.upper and worst.lower
                    else ""
                )
                if ok
                else f"entries not bounded: {', '.join(map(str, missing[:5]))}"
            ),
        )
    )
    if not ok:
        raise _Stop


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


def _sector_condition(run: _Run, q: Quantity, qw: Quantity | None) -> None:
    run.constants.append(q)
    ok = run.sector is not None
    statement = "||phi(z)|| <= L ||z|| on the domain D = {|z_i| <= bound_i}"
    detail = f"L = {q.value:.6g} ({q.how})" if ok else f"L {q.how}"
    label = q.label
    if qw is not None:
        run.constants.append(qw)
        ok = ok and run.sector_w is not None
        statement = (
            "||phi(z, w)|| <= L ||z|| + L_w ||w|| on D x {|w_i| <= w_bound} "
            f"(w_bound = {float(run.dynamics_local.w_bound):.6g})"
        )
        detail += f"; L_w = {qw.value:.6g} ({qw.how})"
        label = _weakest([q.label, qw.label])
    run.add(
        Condition(
            "sector_bound",
            statement,
            "certification doc, section 3 (S-procedure)",
            ok,
            label,
            value=_exact_of(q),
            detail=detail,
        )
    )
    if not ok:
        raise _Stop


def _matrix_record(m: object) -> dict[str, object]:
    rows = exact.to_rational_matrix(m) if np.asarray(m).size else []
    return {
        "rows": [[float(v) for v in row] for row in rows],
        "exact": [[exact.fraction_text(v) for v in row] for row in rows],
    }


def _stability(run: _Run, dynamics) -> float:
    from romsynth.routes.lmi import max_decay

    A = np.array(dynamics.A, dtype=float)
    top = max_decay(A)
    alpha = float(run.problem.safety.alpha)
    ok = top > alpha
    eig = float(np.max(np.linalg.eigvals(A).real))
    detail = f"-2 max Re eig(A) = {top:.6g}, alpha = {alpha:.6g}"
    if eig >= 0:
        detail = (
            f"the tracking loop is not stable: max Re eig(A) = {eig:.6g} >= 0, so no "
            "simulation function of this form exists; fix the interface gains"
        )
    elif not ok:
        detail = (
            f"the fastest certifiable decay -2 max Re eig(A) = {top:.6g} does not exceed "
            f"alpha = {alpha:.6g}: the gain condition lambda >= alpha + eps mu/(4 rho) cannot "
            "hold; lower alpha or speed up the tracking loop"
        )
    if not ok:
        # only a failure is recorded: when it holds, the exact LMI check at the chosen lambda
        # and the gain condition (lambda > alpha) are the proof
        run.add(
            Condition(
                "decay_above_alpha",
                "the tracking loop decays faster than alpha (lambda in (alpha, -2 max Re eig A))",
                "eq. (gain-conditions)",
                False,
                "sampled",
                value=top,
                margin=top - alpha,
                detail=detail + " (floating-point eigenvalues of the exact A)",
            )
        )
        raise _Stop
    return top


def _sweep(run: _Run, dynamics, top: float):
    from romsynth.routes.lmi import BoundedRealProgram, SectorProgram, decay_grid

    p = run.problem
    E = dynamics.E if not _w_vanishes(run, dynamics) else sp.zeros(dynamics.size, 0)
    solver = str(p.certificate.option("solver"))
    if p.certificate.route == "local" and run.sector_rows is not None:
        from romsynth.routes.sector import RowSectorProgram

        program = RowSectorProgram(dynamics.A, E, dynamics.C, *run.sector_rows, solver=solver)
    elif p.certificate.route == "local" and run.sector_w is not None:
        from romsynth.routes.sector import JointSectorProgram

        program = JointSectorProgram(
            dynamics.A, E, dynamics.C, float(run.sector), float(run.sector_w), solver
        )
    elif p.certificate.route == "local" and run.sector:
        program = SectorProgram(dynamics.A, E, dynamics.C, float(run.sector), solver)
    else:
        program = BoundedRealProgram(dynamics.A, E, dynamics.C, solver)
    if p.certificate.route == "sos":
        program = _sos_program(run, dynamics, E)
    alpha = float(p.safety.alpha)
    grid = decay_grid(alpha, top, int(p.certificate.option("lambda_samples", 40)))
    run.stage(f"LMI sweep: {len(grid)} decay rates in ({alpha:.4g}, {top:.6g})")
    answers = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for lam in grid:
            answer, check = program.solve_checked(float(lam))
            ok = check is not None and check.holds
            run.sweep.append(
                {
                    "lambda": float(lam),
                    "gamma": answer.gamma,
                    "solver": answer.solver,
                    "status": answer.status,
                    "fallback": getattr(answer, "fallback", ""),
                    "checked": ok,
                    "c": None,
                }
            )
            if ok:
                answers.append((answer, check))
        answers += _refine_edge(program, grid, answers, run)
    run.stage(f"LMI sweep: {len(answers)} of {len(run.sweep)} answers passed the exact check")
    if not answers:
        detail = f"no solver answer at any of {len(grid)} decay rates passed the exact check"
        if p.certificate.route == "local" and run.sector:
            detail += _sector_tolerance(run, dynamics, E, solver, float(grid[0]))
        run.add(
            Condition(
                "lyap2",
                "the decay LMI holds (Vdot <= -lambda V + gamma ||w||^2)",
                "eq. (lyap2)",
                False,
                "sdp+check",
                detail=detail,
            )
        )
        raise _Stop
    return answers


def _sos_program(run: _Run, dynamics, E):
    """The SOS simulation-function program for zdot = A z + phi(z) + E w on the domain."""
    from romsynth.routes.sos import SosSimulationProgram

    z = sp.Matrix(dynamics.symbols)
    f = [sp.expand(e) for e in dynamics.A * z + dynamics.phi]
    degree = int(run.problem.certificate.option("degree", 2))
    bounds = [None if b is None else sp.Rational(b) for b in dynamics.bounds]
    solver = str(run.problem.certificate.option("solver", "auto"))
    run.stage(f"SOS program: V of degree {degree} in {len(z)} coordinates")
    return SosSimulationProgram(f, E, dynamics.C, dynamics.symbols, degree, bounds, solver)


def _sector_tolerance(run: _Run, dynamics, E, solver: str, lam: float, steps: int = 12) -> str:
    """The clashing numbers of a failed sector LMI: the largest fraction t of the sound
    sector bounds (L, L_w) for which the LMI still passes the exact check at lambda."""
    from romsynth.routes.lmi import SectorProgram
    from romsynth.routes.sector import JointSectorProgram

    L, Lw = float(run.sector), None if run.sector_w is None else float(run.sector_w)

    def passes(t: float) -> bool:
        if run.sector_rows is not None:
            from romsynth.routes.sector import RowSectorProgram

            Lz_, Lw_ = ([[t * float(v) for v in r] for r in m] for m in run.sector_rows)
            program = RowSectorProgram(dynamics.A, E, dynamics.C, Lz_, Lw_, solver)
        elif Lw is None:
            program = SectorProgram(dynamics.A, E, dynamics.C, t * L, solver)
        else:
            program = JointSectorProgram(dynamics.A, E, dynamics.C, t * L, t * Lw, solver)
        _, check = program.solve_checked(lam)
        return check is not None and check.holds

    if not passes(1e-6):
        return f"; even a vanishing sector bound fails at lambda = {lam:.4g}"
    low, high = 1e-6, 1.0
    for _ in range(steps):
        mid = math.sqrt(low * high)
        low, high = (mid, high) if passes(mid) else (low, mid)
    if run.sector_rows is not None:
        return (
            f"; at lambda = {lam:.4g} the row-wise sector LMI passes only with every bound "
            f"L_ij scaled by {low:.3g} (the largest, {L:.4g}, would have to be "
            f"{low * L:.4g}): shrink the domain D (and the disturbance box), or speed up "
            "the tracking loop"
        )
    limit = f"L <= {low * L:.4g}" + ("" if Lw is None else f", L_w <= {low * Lw:.4g}")
    return (
        f"; at lambda = {lam:.4g} the sector LMI passes only up to {limit}, while the sound "
        f"bound is L = {L:.4g}"
        + ("" if Lw is None else f", L_w = {Lw:.4g}")
        + f" ({1 / low:.3g} times too large): shrink the domain D (and the disturbance box), "
        "or speed up the tracking loop"
    )


def _refine_edge(program, grid, answers, run: _Run, steps: int = 8) -> list:
    """Bisect between the largest checked lambda and the next grid point (the edge of
    feasibility, where the largest decay rate lies); the sweep itself stays the basis."""
    if not answers:
        return []
    best = max(float(a.decay) for a, _ in answers)
    above = [float(g) for g in grid if float(g) > best]
    if not above:
        return []
    low, high, found = best, min(above), []
    for _ in range(steps):
        mid = (low + high) / 2
        answer, check = program.solve_checked(mid)
        ok = check is not None and check.holds
        run.sweep.append(
            {
                "lambda": mid,
                "gamma": answer.gamma,
                "solver": answer.solver,
                "status": answer.status,
                "fallback": getattr(answer, "fallback", ""),
                "checked": ok,
                "c": None,
            }
        )
        if ok:
            found.append((answer, check))
            low = mid
        else:
            high = mid
    return found


def _w_vanishes(run: _Run, dynamics) -> bool:
    """w = rdot - r_ff = J_kappa d vanishes identically when d = 0 is proved."""
    return dynamics.w_kind == "jkd" and run.model.discrepancy.verdict.exact


# -------------------------------------------------------------------------- conclusion
@dataclass(frozen=True)
class _Bounds:
    """Sound bounds over Y_cbar (floats rounded up, None when not bounded) and labels."""

    cbar: float
    delta: Quantity
    a0: Quantity | None
    a1: Quantity | None
    a2: Quantity | None
    separation: Quantity
    # d depends on the error coordinates z: delta is bounded per LMI answer (its P) over
    # Y_c x {z'Pz <= beta_cap}, and ``delta`` above is only a placeholder
    on_z: object = None

    def all(self) -> list[Quantity]:
        return [q for q in (self.delta, self.a0, self.a1, self.a2, self.separation) if q]


@dataclass(frozen=True)
class _Outcome:
    """c and everything behind it for one lambda and one region."""

    answer: object
    check: object
    beta: thm.BetaChoice
    mu: Fraction | None
    iota: Fraction | None
    wbar: Fraction | None
    c: Fraction | None
    v0: Fraction | None
    reason: str
    delta: Quantity | None = None  # d depends on z: the delta bounded for this answer's P
    beta_cap: Fraction | None = None  # ... over {z'Pz <= beta_cap}, and beta <= beta_cap


def _conclude(run: _Run, rom_filter, dynamics, answers) -> None:
    """The fixed point between c and Y_c (certification doc, section 2).

    A candidate cbar is accepted only when the bounds computed over Y_cbar give
    c <= cbar. Candidates start at the largest cbar clear of the infeasible set
    {a = 0, b >= 0}; after an accepted candidate the next one is 1.05 c (tighter bounds,
    likely still closing; stop once c improves by less than 10%), after a rejected one
    cbar / 2 (away from the obstacle centres the bounds can drop sharply) until the miss
    shrinks by less than 5%. The smallest accepted candidate is kept.
    """
    cap = _region_cap(run, rom_filter)
    first = accepted = previous_miss = None
    cbar = cap
    for _ in range(run.options.candidates):
        run.stage(f"bounds over Y_c with cbar = {cbar:.4g}")
        bounds = _bounds(run, rom_filter, dynamics, cbar)
        outcome = _best_outcome(run, rom_filter, dynamics, answers, bounds)
        separated = bounds.separation.value is not None and bounds.separation.value > 0
        closes = separated and outcome.c is not None and float(outcome.c) <= cbar
        run.progress(
            f"  cbar = {cbar:.4g}: c = {_fmt(outcome.c)}, ISSf separation "
            f"{_fmt(bounds.separation.value)} -> {'closes' if closes else 'open'}"
            + (f" ({outcome.reason})" if outcome.reason else "")
        )
        if _closer(outcome, cbar, first):
            first = (cbar, bounds, outcome)  # the closest miss, reported when none closes
        if closes:
            improved = accepted is None or float(outcome.c) < 0.9 * float(accepted[2].c)
            accepted = (cbar, bounds, outcome)
            if outcome.c == 0 or not improved:
                break
            cbar = float(outcome.c) * 1.05
        elif accepted is not None:
            break
        else:
            metric = _miss(outcome, cbar)
            if previous_miss is not None and metric is not None and metric > 0.95 * previous_miss:
                break  # shrinking the region no longer helps: the miss is structural
            previous_miss = metric
            cbar = cbar / 2
    final = accepted or first
    _record(run, rom_filter, dynamics, final, accepted is not None, cap)


def _miss(outcome: _Outcome, cbar: float) -> float | None:
    """How far an open candidate is from closing: c - cbar, else the small-gain factor."""
    if outcome.c is not None:
        return float(outcome.c) - cbar
    return outcome.beta.small_gain


def _closer(outcome: _Outcome, cbar: float, best) -> bool:
    """Whether this attempt is a closer miss than ``best`` (c - cbar, else small gain)."""
    if best is None:
        return True
    best_cbar, _, best_outcome = best
    if outcome.c is not None:
        return best_outcome.c is None or float(outcome.c) - cbar < float(best_outcome.c) - best_cbar
    if best_outcome.c is not None:
        return False
    mine, theirs = outcome.beta.small_gain, best_outcome.beta.small_gain
    return mine is not None and (theirs is None or mine < theirs)


def _fmt(value: Fraction | float | None) -> str:
    return "none" if value is None else f"{float(value):.6g}"


def _region_cap(run: _Run, rom_filter) -> float:
    """The largest cbar for which Y_cbar stays clear of {a = 0, b >= 0} (sampled screen)."""
    from romsynth.filters.rom import Region, issf_check

    box = _workspace_bounds(run)
    h_min = _h_min_on_box(run, rom_filter, box)
    wide = max(abs(h_min), 1.0)
    check = issf_check(rom_filter, Region(tuple(box.values()), c=wide), samples=4096)
    if not check.infeasible_points:
        return wide
    lowest = min(pt.h for pt in check.infeasible_points)
    return max(-lowest, 0.0) * 0.9


def _workspace_bounds(run: _Run) -> dict:
    ws = run.problem.certificate.workspace
    return {
        s: (float(lo), float(hi)) for s, lo, hi in zip(ws.symbols, ws.lower, ws.upper, strict=True)
    }


def _h_min_on_box(run: _Run, rom_filter, box: dict) -> float:
    rng = np.random.default_rng(0)
    lo = np.array([b[0] for b in box.values()])
    hi = np.array([b[1] for b in box.values()])
    pts = lo + (hi - lo) * rng.random((4096, len(lo)))
    f = sp.lambdify(run.problem.rom.states, rom_filter.h, "numpy")
    values = np.asarray(f(*pts.T), dtype=float)
    return float(np.min(values))


def _box(run: _Run):
    from romsynth.bounds import Box

    ws = run.problem.certificate.workspace
    return Box(
        tuple(ws.symbols),
        tuple(float(v) for v in ws.lower),
        tuple(float(v) for v in ws.upper),
    )


def _bound_quantity(name: str, how: str, result) -> Quantity:
    """A Quantity from a bounder result: sound upper bound, or sampled value only."""
    if result.upper is not None:
        text = exact.fraction_text(exact.to_fraction(float(result.upper)))
        return Quantity(
            name, result.upper, "interval", how, exact=text, lower=result.lower, ratio=result.ratio
        )
    return Quantity(
        name,
        result.lower,
        "sampled",
        how + f" (NO sound bound: {result.reason})",
        lower=result.lower,
    )


def _forms(main, rest):
    """Main form and its identical alternatives (filters.RomFilter documents the identities)."""
    return {"alternatives": list(rest)} if rest else {}


def _bounds(run: _Run, rom_filter, dynamics, cbar: float) -> _Bounds:
    """Sound bounds over Y_cbar; every equivalent form of kappa is offered to the bounder.

    The filter's forms (``kappa_forms``, ``jacobian_forms``, ``s_forms``, ``b_forms``) are
    algebraically identical where defined, each finite on a different part of the region
    (the division-free form near a = 0, the alternative where the filter is active), so
    the bounder intersects their finite enclosures box by box.
    """
    from romsynth.bounds import inf, sup_norm, sup_spectral_norm

    box = _box(run)
    region = (rom_filter.h, sp.Float(cbar) if cbar else sp.Integer(0))
    budget = {
        "time_limit": run.options.bound_time,
        "max_boxes": run.options.bound_boxes,
        "rel_tol": run.options.bound_rel_tol,
    }
    p = run.problem
    kappas = list(rom_filter.kappa_forms)
    jacobians = [sp.ImmutableMatrix(J) for J in rom_filter.jacobian_forms]
    on_z = _delta_on_z(run, rom_filter, dynamics)
    if on_z is None:
        delta = _delta(run, box, region, budget)
    elif on_z.ok and not on_z.z:  # only through y: one bound over Y_c, as for d(y)
        delta, on_z = _delta_over_ellipsoid(on_z, box, region, budget, None, None), None
    else:
        delta = on_z.placeholder()
    need_rdot = dynamics.w_kind in ("rdot", "rdot_and_rff")
    need_jk = need_rdot or not _w_vanishes(run, dynamics)
    a0 = a1 = a2 = None
    if need_rdot:
        drifts = [
            sp.ImmutableMatrix(J * (p.rom.drift + p.rom.actuation * k))
            for J, k in zip(jacobians, kappas, strict=True)
        ]
        a0 = _bound_quantity(
            "A0",
            "sup over Y_c of ||J_kappa (f + g kappa)||",
            sup_norm(
                drifts[0], box, quantity="A0", region=region, **_forms(*_split(drifts)), **budget
            ),
        )
        gains = [sp.ImmutableMatrix(J * p.rom.actuation) for J in jacobians]
        a1 = _bound_quantity(
            "A1",
            "sup over Y_c of ||J_kappa g||_2",
            sup_spectral_norm(
                gains[0], box, quantity="A1", region=region, **_forms(*_split(gains)), **budget
            ),
        )
    if need_jk and ((delta.value or 0) > 0 or (on_z is not None and on_z.ok)):
        a2 = _bound_quantity(
            "A2",
            "sup over Y_c of ||J_kappa||_2",
            sup_spectral_norm(
                jacobians[0],
                box,
                quantity="A2",
                region=region,
                **_forms(*_split(jacobians)),
                **budget,
            ),
        )
    separations = [
        sp.Max(s_, -b_) for s_, b_ in zip(rom_filter.s_forms, rom_filter.b_forms, strict=True)
    ]
    # only positivity matters: a loose gap target stops as soon as it is proved
    sep_budget = {**budget, "rel_tol": 0.5}
    sep = inf(
        separations[0],
        box,
        quantity="issf_separation",
        region=region,
        **_forms(*_split(separations)),
        **sep_budget,
    )
    if sep.rigorous is not None:
        separation = Quantity(
            "issf_separation",
            sep.rigorous,
            "interval",
            exact=exact.fraction_text(exact.to_fraction(float(sep.rigorous))),
            how="inf over Y_c of max(||L_g h||^2, -b): positive means Y_c misses {a = 0, b >= 0}",
            lower=sep.sampled,
            ratio=None if not sep.rigorous or sep.sampled is None else sep.sampled / sep.rigorous,
        )
    else:
        separation = Quantity(
            "issf_separation",
            sep.sampled,
            "sampled",
            f"inf over Y_c of max(||L_g h||^2, -b) (NO sound bound: {sep.reason})",
            lower=sep.sampled,
        )
    return _Bounds(cbar, delta, a0, a1, a2, separation, on_z)


def _split(forms):
    return forms[0], forms[1:]


def _d_on_y(run: _Run) -> tuple[sp.ImmutableMatrix, list[str]]:
    """d(x) with the states pi reads replaced by y, and the names of the states it still reads."""
    d = run.model.discrepancy
    p = run.problem
    on_y = {}
    for s, proj in zip(p.rom.states, p.rom.state_projection, strict=True):
        if proj.is_Symbol:
            on_y[proj] = s
    expr = d.closed_loop if d.closed_loop is not None else d.open_loop
    expr = sp.ImmutableMatrix(expr.subs(on_y))
    outside = sorted(str(s) for s in expr.free_symbols - set(p.rom.states))
    return expr, outside


def _delta(run: _Run, box, region, budget) -> Quantity:
    from romsynth.bounds import sup_norm

    d = run.model.discrepancy
    if d.verdict.exact:
        return Quantity("delta", 0.0, "symbolic", "d = 0 proved symbolically", exact="0")
    expr, outside = _d_on_y(run)
    if outside:
        return Quantity(
            "delta",
            None,
            "sampled",
            f"d depends on {', '.join(outside)}, outside pi(x): not bounded on this route "
            "(the LMI, local and SOS routes bound it over Y_c x {z'Pz <= beta_cap})",
        )
    result = sup_norm(expr, box, quantity="delta", region=region, **budget)
    return _bound_quantity("delta", "sup over Y_c of ||d||", result)


# ------------------------------------------------ delta when d depends on the error z
_DELTA_METHOD = "interval over Y_c x ellipsoid z'Pz <= beta_cap, exact rational map"
_CAP_FACTOR = 2  # the safety factor over the smallest beta the fixed point accepts
_CAP_STEPS = 6  # trial caps (each doubling at least) before giving up
_CAP_GROWTH = 16  # ... and growing at most this much per step
_SOUND_ANSWERS = 3  # LMI answers bounded soundly, the best of a sampled screen of all


@dataclass(frozen=True)
class _DeltaOnZ:
    """d as a function of (y, z): x = Phi(y, z, r), r = kappa(y), r_ff = J_kappa (f + g psi).

    Phi is the exact inverse of x -> (pi(x), T(x, r)) (``charts.inverse_map``); r is the
    ROM command kappa(pi(x)) and r_ff its feed-forward J_kappa(y) (f(y) + g(y) psi(x)), as
    the interface receives them (``synthesis.error_dynamics``). ``forms`` holds one vector
    per identical form of kappa (``kappa_forms`` with the aligned ``jacobian_forms``), for
    the bounder's ``alternatives``. ``reason`` says why d could not be written so.
    """

    outside: tuple[str, ...]
    y: tuple[sp.Symbol, ...] = ()
    z: tuple[sp.Symbol, ...] = ()
    forms: tuple[sp.ImmutableMatrix, ...] = ()
    h: sp.Expr | None = None
    reason: str = ""

    @property
    def ok(self) -> bool:
        return not self.reason

    def placeholder(self) -> Quantity:
        what = f"d depends on {', '.join(self.outside)}, outside pi(x)"
        if not self.ok:
            return Quantity("delta", None, "sampled", f"{what}: NOT bounded: {self.reason}")
        return Quantity(
            "delta",
            None,
            "sampled",
            f"{what}: bounded for each LMI answer over Y_c x {{z'Pz <= beta_cap}}",
        )

    def sampler(self, box, cbar: float) -> Callable[[object, Fraction], float]:
        """A sampled lower estimate of sup ||d|| over Y_cbar x {z'Pz <= cap} (screening only)."""
        rng = np.random.default_rng(0)
        lo, hi = np.array(box.lower), np.array(box.upper)
        n, k = len(self.y), len(self.z)
        ys = lo + (hi - lo) * rng.random((max(64, 400 * n), n))
        corners = np.array(np.meshgrid(*[[a, b] for a, b in zip(lo, hi, strict=True)]))
        ys = np.vstack([ys, corners.reshape(n, -1).T])
        h = sp.lambdify(self.y, self.h, "numpy")
        with np.errstate(all="ignore"):
            hv = np.broadcast_to(np.asarray(h(*ys.T), dtype=float), (len(ys),))
        ys = ys[hv >= -cbar]
        u = rng.standard_normal((64 * k, k))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        u = np.vstack([u, u[: 16 * k] * rng.random((16 * k, 1)), np.zeros((1, k))])
        f = sp.lambdify(self.y + self.z, list(self.forms[0]), "numpy")

        def estimate(P, cap: Fraction) -> float:
            if not len(ys):
                return 0.0
            Pf = np.array([[float(v) for v in row] for row in P])
            M = math.sqrt(float(cap)) * np.linalg.inv(np.linalg.cholesky(Pf).T)
            zs = u @ M.T
            Y = np.repeat(ys, len(zs), axis=0)
            Z = np.tile(zs, (len(ys), 1))
            with np.errstate(all="ignore"):
                parts = [
                    np.broadcast_to(np.asarray(v, dtype=float), (len(Y),)) for v in f(*Y.T, *Z.T)
                ]
            norms = np.sqrt(sum(v * v for v in parts))
            return float(np.nanmax(norms)) if np.any(np.isfinite(norms)) else math.inf

        return estimate


def _delta_on_z(run: _Run, rom_filter, dynamics) -> _DeltaOnZ | None:
    """d(y, z), built once per run; None when d = 0 is proved or d depends on y alone."""
    if run.model.discrepancy.verdict.exact:
        return None
    if run.delta_z is not None:
        return run.delta_z
    _, outside = _d_on_y(run)
    if not outside:
        return None
    run.delta_z = _build_delta_on_z(run, rom_filter, dynamics, tuple(outside))
    if run.delta_z.ok:
        run.progress(
            f"  delta: d depends on {', '.join(outside)}; with x = Phi(y, z, r), r = kappa(y), "
            f"r_ff = J_kappa (f + g psi) it is bounded over Y_c x {{z'Pz <= beta_cap}} for "
            "each LMI answer"
        )
    else:
        run.progress(f"  delta: NOT bounded: {run.delta_z.reason}")
    return run.delta_z


def _build_delta_on_z(run: _Run, rom_filter, dynamics, outside: tuple[str, ...]) -> _DeltaOnZ:
    from romsynth.model.charts import ChartError, inverse_map

    p = run.problem
    d = run.model.discrepancy
    expr = d.closed_loop if d.closed_loop is not None else d.open_loop
    if expr is None:
        return _DeltaOnZ(outside, reason="d depends on the input of a black-box interface")
    y = tuple(p.rom.states)
    fresh_y = tuple(sp.Symbol(f"_y{i}", real=True) for i in range(len(y)))
    z = tuple(sp.Symbol(f"_z{i}_{n}", real=True) for i, n in enumerate(dynamics.names))
    try:
        inverse = inverse_map(p, dynamics.expressions, fresh_y, z)
    except ChartError as exc:
        return _DeltaOnZ(
            outside,
            reason=f"the FOM state cannot be written as x = Phi(y, z, r) ({exc}), so d cannot "
            "be bounded over Omega_beta",
        )
    back = dict(zip(fresh_y, y, strict=True))
    phi = {x: sp.sympify(e).xreplace(back) for x, e in inverse.items()}
    r = tuple(p.interface.reference)
    r_ff = tuple(p.interface.feedforward or ())
    psi = sp.ImmutableMatrix(p.rom.control_projection).xreplace(phi)
    d_yz = sp.ImmutableMatrix(expr).xreplace(phi)
    forms = []
    for kappa, J in zip(rom_filter.kappa_forms, rom_filter.jacobian_forms, strict=True):
        on_r = dict(zip(r, kappa, strict=True))
        form = d_yz
        if r_ff:
            ff = sp.ImmutableMatrix(J) * (p.rom.drift + p.rom.actuation * psi.xreplace(on_r))
            form = form.xreplace(dict(zip(r_ff, ff, strict=True)))
        forms.append(sp.ImmutableMatrix(form.xreplace(on_r)))
    left = forms[0].free_symbols - set(y) - set(z)
    if left:
        return _DeltaOnZ(
            outside,
            reason="with x = Phi(y, z, r), r = kappa(y) and r_ff substituted, d still depends "
            f"on {', '.join(sorted(map(str, left)))}",
        )
    if not forms[0].free_symbols & set(z):  # d reads other states, but only through y
        return _DeltaOnZ(outside, y, (), tuple(forms), rom_filter.h)
    return _DeltaOnZ(outside, y, z, tuple(forms), rom_filter.h)


def _delta_over_ellipsoid(on_z: _DeltaOnZ, box, region, budget, P, cap: Fraction) -> Quantity:
    """The sound delta >= sup ||d(y, z)|| over Y_c x {z'Pz <= cap} (exact rational map)."""
    from romsynth.bounds import sup_norm

    cap_text = f"beta_cap = {float(cap):.6g}"
    forms = {"alternatives": list(on_z.forms[1:])} if len(on_z.forms) > 1 else {}
    how = f"sup over Y_c x {{z'Pz <= beta_cap}} of ||d||: {_DELTA_METHOD} ({cap_text})"
    if not on_z.z:  # d reads non-projected states only through pi(x): y alone
        result = sup_norm(on_z.forms[0], box, quantity="delta", region=region, **forms, **budget)
        return _bound_quantity("delta", "sup over Y_c of ||d(Phi(y, z, kappa(y)))||", result)
    try:
        result = sup_norm(
            on_z.forms[0],
            box,
            quantity="delta",
            region=region,
            ellipsoid=(on_z.z, P, cap),
            **forms,
            **budget,
        )
    except ValueError as exc:  # P not exactly positive definite, no covering map
        return Quantity(
            "delta", None, "sampled", how + f" (NO sound bound: the ellipsoid map failed: {exc})"
        )
    return _bound_quantity("delta", how, result)


def _delta_over_box(on_z: _DeltaOnZ, box, region, budget, P, cap: Fraction):
    """The same sup over the bounding box |z_i| <= sqrt(cap (P^-1)_ii): (bound, half-widths)."""
    from romsynth.bounds import Box, Ellipsoid, sup_norm

    half = Ellipsoid(on_z.z, P, cap).half_widths()
    big = Box(
        tuple(box.symbols) + on_z.z,
        tuple(box.lower) + tuple(-h * (1 + 1e-12) for h in half),
        tuple(box.upper) + tuple(h * (1 + 1e-12) for h in half),
    )
    forms = {"alternatives": list(on_z.forms[1:])} if len(on_z.forms) > 1 else {}
    result = sup_norm(on_z.forms[0], big, quantity="delta_box", region=region, **forms, **budget)
    return result, half


def _disturbance_model(dynamics, bounds: _Bounds, rho: Fraction) -> thm.DisturbanceModel | None:
    def up(q: Quantity | None) -> Fraction:
        return Fraction(0) if q is None or q.value is None else exact.to_fraction(float(q.value))

    if any(q.value is None for q in bounds.all()):
        return None
    delta = up(bounds.delta)
    a0, a1, a2 = up(bounds.a0), up(bounds.a1), up(bounds.a2)
    if dynamics.w_kind == "jkd":
        return thm.DisturbanceModel(a2 * delta, Fraction(0))
    scale = Fraction(1) if dynamics.w_kind == "rdot" else thm.SQRT2_UPPER
    inv_sqrt_rho = Fraction(1)  # rho = 1
    return thm.DisturbanceModel(scale * (a0 + a2 * delta), scale * a1 * inv_sqrt_rho)


def _best_outcome(run: _Run, rom_filter, dynamics, answers, bounds: _Bounds) -> _Outcome:
    if bounds.on_z is not None and bounds.on_z.ok:
        answers = _screen(run, rom_filter, dynamics, answers, bounds)
    outcomes = [_outcome(run, rom_filter, dynamics, a, ch, bounds) for a, ch in answers]
    good = [o for o in outcomes if o.c is not None]
    if not good:
        # report the closest miss: the smallest small-gain factor
        return min(
            outcomes, key=lambda o: o.beta.small_gain if o.beta.small_gain is not None else math.inf
        )
    # minimise c; ties: the larger mu (the least conservative B), then the larger lambda
    return min(good, key=lambda o: (o.c, -(o.mu or 0), -float(o.check.decay)))


def _screen(run: _Run, rom_filter, dynamics, answers, bounds: _Bounds) -> list:
    """The few LMI answers worth a sound delta (each has its own P, hence its own delta).

    Every answer is first evaluated with a *sampled* delta over its own Y_c x
    {z'Pz <= beta_cap} (a lower estimate: the ranking is optimistic, never the proof); the
    best ``_SOUND_ANSWERS`` by that c are then bounded soundly by :func:`_outcome`.
    """
    estimate = bounds.on_z.sampler(_box(run), bounds.cbar)

    def sampled(check, cap: Fraction) -> Quantity:
        value = estimate(check.P, cap)
        return Quantity("delta", value if math.isfinite(value) else None, "sampled", "screen")

    previews = [
        (_capped_outcome(run, rom_filter, dynamics, a, ch, bounds, sampled), (a, ch))
        for a, ch in answers
    ]

    def rank(item):
        o = item[0]
        small = o.beta.small_gain if o.beta.small_gain is not None else math.inf
        if o.c is None:
            return (1, small, 0.0, 0.0)
        return (0, float(o.c), -float(o.mu or 0), -float(o.check.decay))

    previews.sort(key=rank)
    return [pair for _, pair in previews[:_SOUND_ANSWERS]]


def _outcome(run: _Run, rom_filter, dynamics, answer, check, bounds: _Bounds) -> _Outcome:
    if bounds.on_z is not None:
        return _capped_outcome(run, rom_filter, dynamics, answer, check, bounds)
    v0 = _start_value(run, rom_filter, dynamics, check)
    return _outcome_at(run, dynamics, answer, check, bounds, v0, _beta_max(dynamics, check))


def _capped_outcome(
    run: _Run, rom_filter, dynamics, answer, check, bounds: _Bounds, delta_at=None
) -> _Outcome:
    """The outcome when d depends on z: delta over Y_c x {z'Pz <= beta_cap}, beta <= beta_cap.

    delta is bounded over the ellipsoid of this answer's P at a trial level beta_cap, and
    the fixed point (Definition 1) may then choose beta only up to beta_cap, so Omega_beta
    lies in the set over which delta holds. Trial caps: the largest level inside the
    declared coordinate bounds (``_beta_max``) first; then, from below, ``_CAP_FACTOR``
    times the smallest beta the fixed point accepts (and that holds the start), each
    rejected cap raised to twice what the fixed point then needs (at least 2, at most
    ``_CAP_GROWTH`` times the cap), ``_CAP_STEPS`` times at most, and no further once the
    fixed point's need grows faster than the cap (delta grows with the cap: a larger one
    cannot close). The first cap whose c closes (c <= cbar) is kept, else the
    smallest c, else the closest miss with every tried cap in the reason.

    ``delta_at(check, cap) -> Quantity`` replaces the sound bound (the sampled screen).
    """
    on_z = bounds.on_z
    v0 = _start_value(run, rom_filter, dynamics, check)
    if not on_z.ok:
        reason = f"delta is not bounded: {on_z.reason}"
        return _failed(answer, check, v0, reason)
    if delta_at is None:
        box = _box(run)
        region = (on_z.h, sp.Float(bounds.cbar) if bounds.cbar else sp.Integer(0))
        budget = {
            "time_limit": run.options.bound_time,
            "max_boxes": run.options.bound_boxes,
            "rel_tol": run.options.bound_rel_tol,
        }

        def delta_at(chk, cap: Fraction) -> Quantity:
            return _delta_over_ellipsoid(on_z, box, region, budget, chk.P, cap)

    beta_max = _beta_max(dynamics, check)
    tried: list[tuple[_Outcome, Fraction | None]] = []  # (outcome, beta the fixed point needs)

    def attempt(cap: Fraction) -> _Outcome:
        q = delta_at(check, cap)
        if q.value is None:
            reason = (
                f"delta could not be bounded over Y_c x {{z'Pz <= beta_cap = {float(cap):.6g}}}"
                f": {q.how}"
            )
            o, need = _failed(answer, check, v0, reason), None
        else:
            with_q = dataclasses.replace(bounds, delta=q)
            o = _outcome_at(run, dynamics, answer, check, with_q, v0, cap)
            need = _needed_beta(run, dynamics, check, with_q, v0)
        o = dataclasses.replace(o, delta=q, beta_cap=cap)
        tried.append((o, need))
        return o

    def closes(o: _Outcome) -> bool:
        return o.c is not None and float(o.c) <= bounds.cbar

    if beta_max is not None:
        o = attempt(beta_max)
        if closes(o) or o.delta.value is None:
            return o
    cap, seed = _first_cap(run, dynamics, check, bounds, v0, delta_at)
    ending, previous = "", None
    for step in range(_CAP_STEPS + 1):
        if cap is None:
            break
        if beta_max is not None and cap >= beta_max:
            ending = (
                f"; the next trial beta_cap = {float(cap):.6g} is not below beta_max = "
                f"{float(beta_max):.6g}, the largest level inside the declared coordinate bounds"
            )
            break
        if step == _CAP_STEPS:
            ending = f"; gave up after {_CAP_STEPS} trial caps from below"
            break
        o = attempt(cap)
        if closes(o) or o.delta.value is None:
            return o
        need = tried[-1][1]
        if o.beta.feasible or need is None:
            break  # a larger cap only raises delta (and c); or no level helps at all
        ratio = need / cap
        if previous is not None and ratio >= previous:
            ending = (
                f"; the fixed point's need grows faster than beta_cap (need / beta_cap rose "
                f"from {float(previous):.4g} to {float(ratio):.4g}): no larger cap closes"
            )
            break
        previous = ratio
        cap = _cap_up(min(max(2 * cap, _CAP_FACTOR * need), _CAP_GROWTH * cap))
    if not tried:
        return _failed(answer, check, v0, f"no trial beta_cap: {seed}")
    done = [o for o, _ in tried if o.c is not None]
    if done:
        return min(done, key=lambda o: o.c)
    notes = []
    for o, need in tried:
        note = f"beta_cap = {float(o.beta_cap):.6g}: delta = {_fmt(o.delta.value)}"
        if o.delta.value is None:
            note += f" ({o.reason})"
        elif need is None:
            note += f", {o.beta.reason or 'the fixed point has no solution'}"
        elif need > o.beta_cap:
            note += f", the fixed point needs beta >= {float(need):.6g} > beta_cap"
        else:
            note += f", {o.reason or o.beta.reason}"
        notes.append(note)
    reason = (
        "delta not bounded over any Omega_beta the fixed point can use: delta is bounded over "
        "{z'Pz <= beta_cap} and beta must not exceed beta_cap, but "
        + "; ".join(notes)
        + (f" ({seed})" if seed else "")
        + ending
    )
    last = tried[-1][0]
    return dataclasses.replace(
        last, reason=reason, beta=dataclasses.replace(last.beta, reason=reason)
    )


def _failed(answer, check, v0, reason: str) -> _Outcome:
    """An outcome without beta (the reason says why, with the numbers)."""
    choice = thm.BetaChoice(False, None, reason, None)
    return _Outcome(answer, check, choice, None, None, None, None, v0, reason)


def _needed_beta(run: _Run, dynamics, check, bounds: _Bounds, v0) -> Fraction | None:
    """The smallest beta the fixed point accepts with these bounds (and holding the start)."""
    model = _disturbance_model(dynamics, bounds, check.rho)
    if model is None:
        return None
    gamma = Fraction(0) if _w_vanishes(run, dynamics) else check.gamma
    choice = thm.choose_beta(model, gamma, check.decay, minimum=v0 or Fraction(0))
    return choice.beta if choice.feasible else None


def _first_cap(
    run: _Run, dynamics, check, bounds: _Bounds, v0, delta_at
) -> tuple[Fraction | None, str]:
    """``_CAP_FACTOR`` x the smallest beta the fixed point accepts with delta at z = 0, and
    the numbers behind it (text).

    delta over {z'Pz <= cap} is at least delta at z = 0, so no smaller level can close;
    the value only seeds the trial caps (each is bounded soundly before it is used).
    """
    tiny = delta_at(check, Fraction(1, 10**12))
    if tiny.value is None:
        return None, f"delta at z = 0 could not be bounded ({tiny.how})"
    need = _needed_beta(run, dynamics, check, dataclasses.replace(bounds, delta=tiny), v0)
    if need is None:
        return None, (
            f"even with delta at z = 0 alone ({tiny.value:.6g}) the fixed point "
            "beta > iota/lambda has no solution"
        )
    text = (
        f"with delta at z = 0 alone ({tiny.value:.6g}) the fixed point and the start need "
        f"beta >= {float(need):.6g}"
    )
    return _cap_up(_CAP_FACTOR * max(need, Fraction(1, 10**6))), text


def _cap_up(value: Fraction) -> Fraction:
    """A short decimal >= value (6 significant digits): caps are recorded for verify."""
    if value <= 0:
        return Fraction(1, 10**6)
    scale = Fraction(10) ** (5 - math.floor(math.log10(float(value))))
    return Fraction(math.ceil(value * scale)) / scale


def _outcome_at(
    run: _Run, dynamics, answer, check, bounds: _Bounds, v0, beta_max: Fraction | None
) -> _Outcome:
    p = run.problem
    s = p.safety
    alpha, eps = exact.to_fraction(s.alpha), exact.to_fraction(s.epsilon)
    sigma = None if s.sigma is None else exact.to_fraction(s.sigma)
    lam, gamma, rho = check.decay, check.gamma, check.rho
    model = _disturbance_model(dynamics, bounds, rho)
    if model is None:
        missing = ", ".join(q.name for q in bounds.all() if q.value is None)
        reason = f"a bound could not be computed soundly ({missing})"
        return _Outcome(
            answer,
            check,
            thm.BetaChoice(False, None, reason, None),
            None,
            None,
            None,
            None,
            None,
            reason,
        )
    if _w_vanishes(run, dynamics):
        gamma = Fraction(0)
    beta = thm.choose_beta(
        model,
        gamma,
        lam,
        minimum=v0 or Fraction(0),
        maximum=beta_max,
        prefer_large=model.u1 == 0,
    )
    mu = p.certificate.mu
    mu = thm.mu_max(rho, lam, alpha, eps) if mu is None else exact.to_fraction(mu)
    if not beta.feasible:
        return _Outcome(answer, check, beta, mu, None, None, None, v0, beta.reason)
    wbar = model.wbar(beta.s)
    iota = gamma * wbar * wbar
    w_box = _w_box(dynamics)
    if w_box is not None and wbar > w_box:
        return _Outcome(
            answer,
            check,
            beta,
            mu,
            iota,
            wbar,
            None,
            v0,
            f"the disturbance bound wbar = {float(wbar):.6g} exceeds the box w_bound = "
            f"{float(w_box):.6g} over which the sector bound L_w was taken (raise "
            "certificate.disturbance_bound, which raises L and L_w, or slow the filter)",
        )
    delta = (
        Fraction(0) if bounds.delta.value is None else exact.to_fraction(float(bounds.delta.value))
    )
    if mu <= 0:
        return _Outcome(answer, check, beta, mu, iota, wbar, None, v0, "mu_max <= 0")
    c = thm.inflation(alpha, mu, iota, sigma, delta)
    return _Outcome(answer, check, beta, mu, iota, wbar, c, v0, "")


def _w_box(dynamics) -> Fraction | None:
    """The declared box |w_i| <= w_bound of a remainder that depends on w (local route)."""
    bound = getattr(dynamics, "w_bound", None)
    if bound is None:
        return None
    if isinstance(bound, sp.Rational):  # the declared bound itself
        return Fraction(int(bound.p), int(bound.q))
    return exact.to_fraction(math.nextafter(float(bound), -math.inf))  # a rational below it


def _beta_max(dynamics, check) -> Fraction | None:
    """The largest beta with {z'Pz <= beta} inside the declared bounds: min b_i^2 / (P^-1)_ii."""
    if all(b is None for b in dynamics.bounds):
        return None
    P = np.array([[float(v) for v in row] for row in check.P])
    Pinv = np.linalg.inv(P)
    limits = [float(b) ** 2 / Pinv[i, i] for i, b in enumerate(dynamics.bounds) if b is not None]
    return Fraction(min(limits) * (1 - 1e-9)).limit_denominator(10**12)


def _start_value(run: _Run, rom_filter, dynamics, check) -> Fraction | None:
    """A rigorous upper bound of V(x0) = z0' P z0, z0 = T(x0, kappa(pi(x0))).

    The quadratic case encloses z0 once per run (sound interval bounds of each component
    at the point pi(x0)) and evaluates z0' P z0 by exact rational interval arithmetic for
    each LMI answer: the bounder compiles only the n components, not one V per answer.
    """
    point = run.problem.start.point
    if point is None:
        return None
    if getattr(check, "V", None) is None:
        z0 = _start_z_enclosure(run, rom_filter, dynamics)
        return None if z0 is None else exact.quadratic_form_upper(check.P, z0)
    from romsynth.bounds import Box, sup

    V = _start_V_expr(run, rom_filter, dynamics, check)
    y0 = _start_y(run)
    box = Box(tuple(run.problem.rom.states), tuple(y0), tuple(y0))
    result = sup(V, box, quantity="V(x0)", time_limit=2.0)
    if result.rigorous is None:
        return None
    return exact.to_fraction(result.rigorous)


def _start_z_enclosure(run: _Run, rom_filter, dynamics):
    """[lo_i, hi_i] (Fractions) enclosing each z0_i, computed once per run (None: unbounded)."""
    if run.start_z is not None:
        return run.start_z or None
    from romsynth.bounds import Box, inf, sup

    p = run.problem
    x0 = dict(zip(p.fom.states, p.start.point, strict=True))
    r_sub = dict(zip(p.interface.reference, rom_filter.kappa, strict=True))
    y0 = _start_y(run)
    box = Box(tuple(p.rom.states), tuple(y0), tuple(y0))
    out = []
    for e in dynamics.expressions:
        zi = sp.sympify(e).subs(x0).subs(r_sub)
        hi = sup(zi, box, quantity="z0", time_limit=2.0).rigorous
        lo = inf(zi, box, quantity="z0", time_limit=2.0).rigorous
        if hi is None or lo is None:
            run.start_z = ()
            return None
        out.append((exact.to_fraction(lo), exact.to_fraction(hi)))
    run.start_z = tuple(out)
    return run.start_z


def _start_y(run: _Run) -> list[float]:
    p = run.problem
    x0 = dict(zip(p.fom.states, p.start.point, strict=True))
    return [float(e.subs(x0)) for e in p.rom.state_projection]


def _start_V_expr(run: _Run, rom_filter, dynamics, check) -> sp.Expr:
    p = run.problem
    x0 = dict(zip(p.fom.states, p.start.point, strict=True))
    r_sub = dict(zip(p.interface.reference, rom_filter.kappa, strict=True))
    z0 = sp.ImmutableMatrix([e.subs(x0).subs(r_sub) for e in dynamics.expressions])
    V = getattr(check, "V", None)
    if V is not None:  # the SOS route's polynomial V(z)
        return V.subs(dict(zip(dynamics.symbols, z0, strict=True)), simultaneous=True)
    P = sp.ImmutableMatrix(
        [[sp.Rational(v.numerator, v.denominator) for v in row] for row in check.P]
    )
    return (z0.T * P * z0)[0, 0]


# ----------------------------------------------------------------------------- recording
def _record(run: _Run, rom_filter, dynamics, final, closed: bool, cap: float) -> None:
    cbar, bounds, outcome = final
    boxed = None
    if bounds.on_z is not None and outcome.delta is not None:
        q, boxed = _delta_record(run, dynamics, bounds, outcome)
        bounds = dataclasses.replace(bounds, delta=q)
    for q in bounds.all():
        run.constants.append(q)
    if outcome.beta_cap is not None:
        run.constants.append(
            Quantity(
                "beta_cap",
                float(outcome.beta_cap),
                "symbolic",
                "the level of {z'Pz <= beta_cap} over which delta was bounded (d depends on "
                "z); beta <= beta_cap is required",
                exact=exact.fraction_text(outcome.beta_cap),
            )
        )
    run.constants.append(
        Quantity(
            "cbar",
            cbar,
            "symbolic",
            "the region Y_cbar = {y in Y : h(y) >= -cbar} over which every bound was taken",
            exact=exact.fraction_text(exact.to_fraction(float(cbar))),
        )
    )
    run.disturbance["vanishes"] = _w_vanishes(run, dynamics)
    run.add(_separation_condition(bounds))
    for q in bounds.all():
        if q.name == "delta" and outcome.beta_cap is not None:
            run.add(_delta_condition(q, outcome, boxed))
        elif q.name != "issf_separation":
            run.add(_bound_condition(q))
    if outcome.beta_cap is not None and outcome.beta.feasible:
        run.add(_cap_condition(outcome))
    if outcome.check is None:
        run.add(
            Condition(
                "beta_fixed_point",
                "beta > iota / lambda has a solution",
                "Definition 1",
                False,
                "interval",
                detail=outcome.reason,
            )
        )
        return
    if getattr(outcome.check, "V", None) is not None:
        _record_sos(run, dynamics, outcome)
    else:
        _record_lmi(run, outcome)
    _record_theorem(run, rom_filter, dynamics, bounds, outcome, cbar, closed, cap)


def _delta_record(
    run: _Run, dynamics, bounds: _Bounds, outcome: _Outcome
) -> tuple[Quantity, float | None]:
    """The chosen answer's delta, with the bounding-box bound beside it (how-text, progress).

    The box |z_i| <= sqrt(beta_cap (P^-1)_ii) around the ellipsoid holds its corners, which
    are not in it: the bound over it is what the ellipsoid map saves. It is reported only
    (never used), with the inflation c it would have given at the same lambda and beta.
    """
    q = outcome.delta
    if q.value is None or q.label != "interval":
        return q, None
    box = _box(run)
    region = (bounds.on_z.h, sp.Float(bounds.cbar) if bounds.cbar else sp.Integer(0))
    budget = {
        "time_limit": run.options.bound_time,
        "max_boxes": run.options.bound_boxes,
        "rel_tol": run.options.bound_rel_tol,
    }
    boxed, half = _delta_over_box(
        bounds.on_z, box, region, budget, outcome.check.P, outcome.beta_cap
    )
    widths = ", ".join(f"{h:.6g}" for h in half)
    if boxed.upper is None:
        text = f"over the bounding box |z_i| <= ({widths}): no sound bound ({boxed.reason})"
    else:
        gain = boxed.upper / q.value if q.value else math.inf
        same = len(half) == 1 and gain <= 1 + 10 * run.options.bound_rel_tol
        text = (
            f"over the bounding box |z_i| <= sqrt(beta_cap (P^-1)_ii) = ({widths}) the "
            f"bound would be {boxed.upper:.6g} ({gain:.4g} x)"
            + (
                " (one error coordinate: the ellipsoid is an interval, its own bounding box)"
                if same
                else _box_inflation(run, dynamics, bounds, outcome, boxed.upper)
            )
        )
    run.progress(
        f"  delta over Y_c x {{z'Pz <= beta_cap = {float(outcome.beta_cap):.6g}}}: sound "
        f"{q.value:.6g}, sampled {_fmt(q.lower)}; {text}"
    )
    return dataclasses.replace(q, how=f"{q.how}; {text}"), boxed.upper


def _delta_condition(q: Quantity, outcome: _Outcome, boxed: float | None) -> Condition:
    """bound_delta when d depends on z: the set, the method, both values and the box bound."""
    ok = q.value is not None and q.label == "interval"
    cap = outcome.beta_cap
    exact_record = {"beta_cap": exact.fraction_text(cap)}
    if ok:
        exact_record["delta"] = q.exact or ""
    if boxed is not None:
        exact_record["box_bound"] = exact.fraction_text(exact.to_fraction(float(boxed)))
    detail = (
        f"sound bound {q.value:.6g}, sampled {_fmt(q.lower)}, ratio "
        f"{'none' if q.ratio is None else f'{q.ratio:.4g}'}, over Y_c x {{z'Pz <= beta_cap = "
        f"{float(cap):.6g}}} ({_DELTA_METHOD})"
        + ("" if boxed is None else f"; the bounding box of the ellipsoid would give {boxed:.6g}")
        if ok
        else f"not bounded over Y_c x {{z'Pz <= beta_cap = {float(cap):.6g}}}: {q.how}"
    )
    return Condition(
        "bound_delta",
        "delta >= sup ||d|| over Y_c x {z'Pz <= beta_cap} (d depends on z)",
        "certification doc, section 4 (delta = sup over Omega_beta of ||d||)",
        ok,
        q.label,
        value=_exact_of(q),
        detail=detail,
        exact=exact_record,
    )


def _box_inflation(run: _Run, dynamics, bounds: _Bounds, outcome: _Outcome, value: float) -> str:
    """The c that the box bound of delta would give at the same answer, beta and mu."""
    if outcome.mu is None or not outcome.beta.feasible or not outcome.mu > 0:
        return ""
    s = run.problem.safety
    delta = exact.to_fraction(float(value))
    q = Quantity("delta", float(value), "interval", "box")
    model = _disturbance_model(dynamics, dataclasses.replace(bounds, delta=q), outcome.check.rho)
    if model is None:
        return ""
    gamma = Fraction(0) if _w_vanishes(run, dynamics) else outcome.check.gamma
    wbar = model.wbar(outcome.beta.s)
    iota = gamma * wbar * wbar
    sigma = None if s.sigma is None else exact.to_fraction(s.sigma)
    c = thm.inflation(exact.to_fraction(s.alpha), outcome.mu, iota, sigma, delta)
    fixed = outcome.beta.beta * outcome.check.decay > iota
    return (
        f", giving c = {float(c):.6g} instead of {_fmt(outcome.c)}"
        + ("" if fixed else " and no fixed point beta > iota/lambda")
        + (f" (> cbar = {bounds.cbar:.4g}: not closed)" if float(c) > bounds.cbar else "")
    )


def _cap_condition(outcome: _Outcome) -> Condition:
    beta, cap = outcome.beta.beta, outcome.beta_cap
    return Condition(
        "beta_within_cap",
        "beta <= beta_cap: Omega_beta lies in Y_c x {z'Pz <= beta_cap}, where delta was bounded",
        "certification doc, section 4 (delta = sup over Omega_beta of ||d||)",
        beta <= cap,
        "symbolic",
        value=beta,
        margin=cap - beta,
        detail=f"beta = {float(beta):.6g} <= beta_cap = {float(cap):.6g} (exact rationals)",
        exact={"beta": exact.fraction_text(beta), "beta_cap": exact.fraction_text(cap)},
    )


def _separation_condition(bounds: _Bounds) -> Condition:
    q = bounds.separation
    ok = q.value is not None and q.value > 0
    return Condition(
        "issf",
        "the ISSf condition a . kappa > b holds strictly on Y_c",
        "eq. (issf-rom)",
        ok,
        q.label,
        value=_exact_of(q),
        margin=_exact_of(q),
        detail=(
            f"inf over Y_c (cbar = {bounds.cbar:.4g}) of max(||L_g h||^2, -b) = "
            f"{_fmt(q.value)} > 0, and phi(u) > max(0, u) for the smooth filter kind"
            if ok
            else f"Y_c meets {{a = 0, b >= 0}} (inf max(||L_g h||^2, -b) = {_fmt(q.value)}): "
            "the condition cannot hold there (an obstacle centre or a low saddle)"
        ),
    )


def _exact_of(q: Quantity) -> Fraction | float | None:
    """A quantity's value as its exact twin when it has one (the record keeps both)."""
    return Fraction(q.exact) if q.exact is not None and q.value is not None else q.value


def _bound_condition(q: Quantity) -> Condition:
    ok = q.value is not None
    return Condition(
        f"bound_{q.name}",
        f"{q.name}: {q.how}",
        "certification doc, section 4",
        ok,
        q.label,
        value=_exact_of(q),
        detail=(
            f"sound bound {q.value:.6g}, sampled {q.lower:.6g}, ratio {q.ratio:.4g}"
            if ok and q.label == "interval" and q.lower is not None and q.ratio is not None
            else ((q.how if q.label == "symbolic" else f"{q.value:.6g}") if ok else "not bounded")
        ),
    )


def _gram_record(proof) -> dict[str, object]:
    return {
        "basis": [list(m) for m in proof.basis],
        "exact": [[exact.fraction_text(Fraction(v)) for v in row] for row in proof.gram or []],
        "method": proof.method,
        "margin": exact.fraction_text(_gram_margin(proof)),
    }


def _gram_margin(proof) -> Fraction:
    """The proved m with G >= m I for the recorded Gram matrix G itself (the margin shown),
    as close to lambda_min(G) as the exact check allows; 0 for a singular G."""
    if not proof.gram:
        return Fraction(0)
    G = [[Fraction(v) for v in row] for row in proof.gram]
    found = exact.prove_positive_semidefinite_with_margin(G)
    return found.margin if found.holds else Fraction(0)


def _record_sos(run: _Run, dynamics, outcome: _Outcome) -> None:
    """lyap1 and lyap2 of the SOS route, each with its exact Gram certificate."""
    from romsynth.sos.polynomials import RationalPolynomial

    check, answer = outcome.check, outcome.answer
    run.matrices["P"] = {
        "rows": [[float(v) for v in row] for row in check.P],
        "exact": [[exact.fraction_text(v) for v in row] for row in check.P],
    }
    V = RationalPolynomial.from_sympy(check.V, dynamics.symbols)
    terms = sorted(V.terms)
    run.matrices["V"] = {
        "monomials": [list(m) for m, _ in terms],
        "exact": [exact.fraction_text(c) for _, c in terms],
        "rows": [float(c) for _, c in terms],
    }
    run.matrices["sos"] = {
        "lyap1": _gram_record(check.lyap1),
        "lyap2": _gram_record(check.lyap2),
        "multipliers": {
            str(k): _gram_record(m) for k, m in zip(check.bounded, check.multipliers, strict=True)
        },
    }
    degree = max(sum(m) for m, _ in terms)
    how = f"answered by {answer.solver} ({answer.status}); " + "; ".join(answer.attempts)
    methods = ", ".join(
        f"{name}: {g.method}" for name, g in [("lyap1", check.lyap1), ("lyap2", check.lyap2)]
    )
    run.add(
        Condition(
            "lyap2",
            f"-dV/dz (f(z) + E w) - lambda V + gamma ||w||^2 - sum_i s_i (b_i^2 - z_i^2) is SOS "
            f"in (z, w), every s_i SOS (V of degree {degree})",
            "eq. (lyap2): Vdot <= -lambda V + gamma ||w||^2 on D",
            check.lyap2.holds and all(m.holds for m in check.multipliers),
            "sdp+check",
            value=check.decay,
            margin=_gram_margin(check.lyap2),
            detail=f"{how}; exact Gram checks ({methods}), lambda_min >= "
            f"{float(_gram_margin(check.lyap2)):.3g}",
            exact={
                "lambda": exact.fraction_text(check.decay),
                "gamma": exact.fraction_text(check.gamma),
            },
        )
    )
    run.add(
        Condition(
            "lyap1",
            "V - z'P z is SOS and P - rho C'C >= 0 (V >= rho ||psi - kappa||^2)",
            "eq. (lyap1)",
            check.lyap1.holds and check.lyap1_matrix.holds,
            "sdp+check",
            value=check.rho,
            margin=check.lyap1_matrix.margin,
            detail=f"exact Gram check of V - z'Pz ({check.lyap1.method}); "
            f"P - rho C'C >= {float(check.lyap1_matrix.margin):.3g} I",
            exact={
                "rho": exact.fraction_text(check.rho),
                "margin": exact.fraction_text(check.lyap1_matrix.margin),
            },
        )
    )


def _record_lmi(run: _Run, outcome: _Outcome) -> None:
    check, answer = outcome.check, outcome.answer
    run.matrices["P"] = {
        "rows": [[float(v) for v in row] for row in check.P],
        "exact": [[exact.fraction_text(v) for v in row] for row in check.P],
    }
    solver = getattr(answer, "source", None) or f"{answer.solver} ({answer.status})"
    tau = getattr(check, "tau", None)
    extra = {}
    title = "the decay LMI [[A'P + PA + lambda P, PE], [E'P, -gamma I]] <= 0 holds"
    if tau is not None:
        extra = {"tau": exact.fraction_text(tau), "L": exact.fraction_text(check.sector)}
        title = (
            "the sector decay LMI [[A'P + PA + lambda P + tau L^2 I, PE, P], "
            "[E'P, -gamma I, 0], [P, 0, -tau I]] <= 0 holds"
        )
    if getattr(check, "taus", None):
        extra = {"taus": ", ".join(exact.fraction_text(t) for t in check.taus)}
        title = (
            "the row-wise sector decay LMI [[A'P + PA + lambda P + Dz, PE, P], "
            "[E'P, Dw - gamma I, 0], [P, 0, -diag(tau)]] <= 0 holds"
        )
    if getattr(check, "sector_w", None) is not None:
        extra["L_w"] = exact.fraction_text(check.sector_w)
        title = (
            "the joint sector decay LMI [[A'P + PA + lambda P + 2 tau L^2 I, PE, P], "
            "[E'P, (2 tau L_w^2 - gamma) I, 0], [P, 0, -tau I]] <= 0 holds"
        )
    run.add(
        Condition(
            "lyap2",
            title,
            "eq. (lyap2): Vdot <= -lambda V + gamma ||w||^2",
            check.lyap2.holds,
            "sdp+check",
            value=check.decay,
            margin=Fraction(check.lyap2.margin),
            detail=f"answered by {solver}; exact check: <= -{float(check.lyap2.margin):.3g} I",
            exact={
                "lambda": exact.fraction_text(check.decay),
                "gamma": exact.fraction_text(check.gamma),
                "margin": exact.fraction_text(check.lyap2.margin),
                **extra,
            },
        )
    )
    run.add(
        Condition(
            "lyap1",
            "P - rho C'C >= 0 (V >= rho ||psi - kappa||^2)",
            "eq. (lyap1)",
            check.lyap1.holds,
            "sdp+check",
            value=check.rho,
            margin=check.lyap1.margin,
            detail=f"exact check: >= {float(check.lyap1.margin):.3g} I",
            exact={
                "rho": exact.fraction_text(check.rho),
                "margin": exact.fraction_text(check.lyap1.margin),
            },
        )
    )


def _record_theorem(run, rom_filter, dynamics, bounds, outcome, cbar, closed, cap) -> None:
    p = run.problem
    s = p.safety
    check = outcome.check
    alpha, eps = exact.to_fraction(s.alpha), exact.to_fraction(s.epsilon)
    label = _weakest([q.label for q in bounds.all()] + ["sdp+check"])
    beta = outcome.beta
    run.add(
        Condition(
            "beta_fixed_point",
            "beta > iota / lambda (Definition 1), iota = gamma wbar(beta)^2",
            "Definition 1",
            beta.feasible,
            label,
            value=beta.beta,
            margin=None if not beta.feasible else beta.beta - outcome.iota / check.decay,
            detail=beta.reason
            or (
                f"beta = {float(beta.beta):.6g} > iota/lambda = "
                f"{float(outcome.iota / check.decay):.6g} (small-gain factor "
                f"{beta.small_gain:.3g} < 1)"
            ),
        )
    )
    if not beta.feasible or outcome.mu is None or outcome.c is None:
        _constants(run, check, outcome, bounds)
        return
    mu = outcome.mu
    gain = thm.gain_condition_margin(check.rho, check.decay, alpha, eps, mu)
    run.add(
        Condition(
            "gain_condition",
            "lambda >= alpha + eps mu / (4 rho)",
            "eq. (gain-conditions)",
            gain >= 0,
            "symbolic",
            value=check.decay,
            margin=gain,
            detail=(
                f"lambda = {float(check.decay):.6g}, alpha = {float(alpha):.6g}, eps = "
                f"{float(eps):.6g}, mu = {float(mu):.6g}, rho = 1"
            ),
        )
    )
    c = outcome.c
    run.add(
        Condition(
            "region_closure",
            "the inflation c is no larger than the cbar of the region Y_cbar the bounds used",
            "certification doc, section 2",
            closed,
            label,
            value=c,
            margin=exact.to_fraction(float(cbar)) - c,
            detail=(
                f"c = {float(c):.6g} <= cbar = {cbar:.6g}"
                if closed
                else f"no candidate region closes: the closest miss is cbar = {cbar:.6g}, where "
                f"the bounds give c = {float(c):.6g} > cbar (largest cbar clear of the "
                f"obstacle centres: {cap:.4g}); a smaller c needs a faster tracking loop "
                "(larger lambda, smaller gamma), a slower-varying filter (smaller "
                "||J_kappa||), a smaller epsilon or a smaller discrepancy delta"
            ),
        )
    )
    _start_condition(run, rom_filter, outcome, c, mu)
    _domain_condition(run, dynamics, outcome)
    _constants(run, check, outcome, bounds)
    _guarantee(run, rom_filter, c, mu, cbar)


def _weakest(labels: list[str]) -> str:
    for label in ("sampled", "empirical", "interval", "sdp+check", "symbolic"):
        if label in labels:
            return label
    return "symbolic"


def _start_condition(run: _Run, rom_filter, outcome: _Outcome, c: Fraction, mu: Fraction) -> None:
    from romsynth.bounds import Box, inf

    p = run.problem
    if p.start.point is None:
        run.add(
            Condition(
                "start_in_W",
                "the start box lies in W",
                "Theorem 2",
                False,
                "sampled",
                detail="start boxes are not supported by this version",
            )
        )
        return
    y0 = _start_y(run)
    ws = p.certificate.workspace
    inside_y = all(
        float(lo) <= v <= float(hi) for v, lo, hi in zip(y0, ws.lower, ws.upper, strict=True)
    )
    box = Box(tuple(p.rom.states), tuple(y0), tuple(y0))
    h0 = inf(rom_filter.h, box, quantity="h(y0)", time_limit=2.0)
    v0 = outcome.v0
    if v0 is None and _start_below_inflation(run, rom_filter, box, y0, c):
        return
    if h0.rigorous is None or v0 is None:
        run.add(
            Condition(
                "start_in_W",
                "the start lies in W",
                "Theorem 2",
                False,
                "sampled",
                detail="h(y0) or V(x0) could not be enclosed",
            )
        )
        return
    h_low = exact.to_fraction(h0.rigorous)
    beta = outcome.beta.beta
    b_plus_c = h_low - v0 / mu + c
    ok = inside_y and v0 <= beta and b_plus_c >= 0
    detail = (
        f"h(pi(x0)) >= {float(h_low):.6g}, V(x0) <= {float(v0):.6g} (beta = {float(beta):.6g}), "
        f"B(x0) + c >= {float(b_plus_c):.6g}"
    )
    if not inside_y:
        detail = f"pi(x0) = {y0} lies outside the workspace Y; " + detail
    elif not ok:
        detail = (
            "the start lies outside W: "
            + detail
            + ("; move the start, or start on the reduced-order surface (psi(x0) = kappa(pi(x0)))")
        )
    run.add(
        Condition(
            "start_in_W",
            "the start x0 lies in W = {B + c >= 0} and Omega_beta",
            "Theorem 2",
            ok,
            "interval",
            value=b_plus_c,
            margin=min(b_plus_c, beta - v0),
            detail=detail,
            exact={"h0_lower": exact.fraction_text(h_low), "V0_upper": exact.fraction_text(v0)},
        )
    )


def _start_below_inflation(run: _Run, rom_filter, box, y0, c: Fraction) -> bool:
    """When V(x0) has no enclosure (kappa undefined at pi(x0)), the start may still be
    provably outside W: B + c = h - V/mu + c <= h + c < 0 needs only h(pi(x0)) + c < 0."""
    from romsynth.bounds import sup

    h_up = sup(rom_filter.h, box, quantity="h(y0)", time_limit=2.0).rigorous
    if h_up is None or exact.to_fraction(h_up) + c >= 0:
        return False
    at = dict(zip(run.problem.rom.states, (sp.nsimplify(v) for v in y0), strict=True))
    a0 = [sp.simplify(e.subs(at)) for e in rom_filter.a]
    b0 = sp.simplify(rom_filter.b.subs(at))
    where = ""
    if all(e == 0 for e in a0) and b0.is_number and b0 >= 0:
        where = (
            f"; there L_g h = 0 and b = {sp.sstr(b0)} >= 0: no input meets the ISSf condition "
            "and the filter is undefined"
        )
    run.add(
        Condition(
            "start_in_W",
            "the start x0 lies in W = {B + c >= 0} and Omega_beta",
            "Theorem 2",
            False,
            "interval",
            value=float(h_up) + float(c),
            margin=float(h_up) + float(c),
            detail=f"the start lies outside W: h(pi(x0)) <= {float(h_up):.6g} and c = "
            f"{float(c):.6g}, so B(x0) + c <= h(pi(x0)) + c = {float(h_up) + float(c):.6g} < 0 "
            f"whatever V(x0) is (pi(x0) = {y0}){where}; move the start out of the obstacle",
        )
    )
    return True


def _domain_condition(run: _Run, dynamics, outcome: _Outcome) -> None:
    declared = [
        (n, b) for n, b in zip(dynamics.names, dynamics.bounds, strict=True) if b is not None
    ]
    if not declared:
        run.add(
            Condition(
                "omega_in_domain",
                "Omega_beta lies in the domain D",
                "Definition 1",
                True,
                "symbolic",
                detail="no coordinate bounds declared: D is the whole error space "
                "(the error dynamics are exactly linear everywhere)",
            )
        )
        return
    # exact: beta (P^-1)_ii <= bound_i^2, with P^-1 from exact rational elimination
    P = sp.Matrix(
        [[sp.Rational(v.numerator, v.denominator) for v in row] for row in outcome.check.P]
    )
    Pinv_diag = [sp.Rational(P.inv()[i, i]) for i in range(P.shape[0])] if P.shape[0] <= 8 else None
    beta = sp.Rational(outcome.beta.beta.numerator, outcome.beta.beta.denominator)
    worst = None
    ok = True
    for i, (name, bound) in enumerate(zip(dynamics.names, dynamics.bounds, strict=True)):
        if bound is None:
            continue
        if Pinv_diag is None:
            ok = False
            break
        reach = beta * Pinv_diag[i]
        ratio = exact.to_fraction(sp.Rational(reach / sp.Rational(bound) ** 2))
        ok = ok and ratio <= 1
        if worst is None or ratio > worst[1]:
            worst = (name, ratio)
    run.add(
        Condition(
            "omega_in_domain",
            "{z'Pz <= beta} lies inside the declared coordinate bounds",
            "Definition 1 (Omega_beta in D)",
            ok,
            "symbolic",
            value=None if worst is None else worst[1],
            detail=""
            if worst is None
            else (
                f"largest beta (P^-1)_ii / bound_i^2 = {float(explain.round_up(worst[1])):.6g} "
                f"(coordinate {worst[0]}; at most 1 means inside)"
            ),
        )
    )
    w_box = _w_box(dynamics)
    if w_box is not None and outcome.wbar is not None:
        run.add(
            Condition(
                "w_in_box",
                "||w|| <= wbar stays inside the box |w_i| <= w_bound of the sector bound",
                "mean value theorem on D x W (certification doc, section 3)",
                outcome.wbar <= w_box,
                "interval",
                value=outcome.wbar,
                margin=w_box - outcome.wbar,
                detail=f"wbar = {float(outcome.wbar):.6g}, w_bound = {float(w_box):.6g}",
            )
        )


def _constants(run: _Run, check, outcome: _Outcome, bounds: _Bounds) -> None:
    p = run.problem
    s = p.safety

    def q(name: str, value: Fraction | None, label: str, how: str) -> None:
        if value is None:
            return
        run.constants.append(
            Quantity(name, float(value), label, how, exact=exact.fraction_text(value))
        )

    q("rho", check.rho, "symbolic", "normalised to 1 (only mu/rho matters)")
    q("lambda", check.decay, "sdp+check", "decay rate of V, checked exactly")
    q("gamma", check.gamma, "sdp+check", "gain of w in the decay LMI, checked exactly")
    q("alpha", exact.to_fraction(s.alpha), "symbolic", "declared")
    q("epsilon", exact.to_fraction(s.epsilon), "symbolic", "declared")
    if s.sigma is not None:
        q("sigma", exact.to_fraction(s.sigma), "symbolic", "declared")
    label = _weakest([b.label for b in bounds.all()])
    q("wbar", outcome.wbar, label, "sound bound of sup ||w|| over Omega_beta and Y_c")
    q("iota", outcome.iota, label, "gamma * wbar^2")
    q("beta", outcome.beta.beta, label, _beta_rule(outcome))
    q(
        "mu",
        outcome.mu,
        "symbolic",
        "mu_max = 4 rho (lambda - alpha) / eps" if p.certificate.mu is None else "declared",
    )
    q("c", outcome.c, label, "(sigma delta^2/4 + iota/mu) / alpha")
    if outcome.mu:
        q(
            "alpha_max",
            thm.alpha_max(check.rho, check.decay, outcome.mu, exact.to_fraction(s.epsilon)),
            "symbolic",
            "largest alpha for this V and mu: lambda - eps mu / (4 rho)",
        )


def _beta_rule(outcome: _Outcome) -> str:
    if outcome.beta_cap is not None:
        return (
            f"the chosen level of Omega_beta, at most beta_cap = {float(outcome.beta_cap):.6g} "
            "(d depends on z, and delta was bounded over {z'Pz <= beta_cap}); beta_cap is "
            "the largest level inside the declared coordinate bounds when that closes, else "
            f"{_CAP_FACTOR} x the smallest level the fixed point and the start accept (raised "
            "until one closes); the fixed point then takes the smallest admissible beta, or "
            "beta_cap itself when wbar does not grow with beta"
        )
    if outcome.wbar is not None and outcome.iota is not None and outcome.iota == 0:
        return (
            "the chosen level of Omega_beta: iota = 0, so the largest beta that keeps "
            "Omega_beta inside the declared coordinate bounds (or that contains the start)"
        )
    return (
        "the chosen level of Omega_beta: the smallest admissible, 1.05 x the fixed point "
        "sqrt(beta) = sqrt(gamma) u0 / (sqrt(lambda) - sqrt(gamma) u1), raised to contain "
        "the start; when wbar does not grow with beta, the largest inside the coordinate "
        "bounds (a larger Omega_beta at no cost in c)"
    )


def _guarantee(run: _Run, rom_filter, c: Fraction, mu: Fraction, cbar: float) -> None:
    run.guarantee = explain.guarantee_sentence(c)
    run.notes.extend(explain.certificate_notes(run.problem, run.model.undercut, c))


def _empirical(run: _Run, rom_filter) -> None:
    """The paper's Remark: lambda and iota fitted on simulations; labelled empirical."""
    from romsynth.routes.empirical import fit_decay, output_map
    from romsynth.simulation.closed_loop import build_closed_loop

    p = run.problem
    coords = p.certificate.error_coordinates
    ok = bool(coords) and all(c.bound is not None for c in coords)
    if p.interface.black_box and run.black_box is None:
        run.add(
            Condition(
                "black_box_given",
                "the black-box interface is given on the command line",
                "Definition 1",
                False,
                "symbolic",
                detail="pass --interface module:function",
            )
        )
        raise _Stop
    if not ok:
        run.add(
            Condition(
                "route",
                "the empirical route needs bounded error coordinates",
                "certification doc, section 3",
                False,
                "symbolic",
                detail="declare certificate.error_coordinates with bounds",
            )
        )
        raise _Stop
    expressions = tuple(c.expr for c in coords)
    bounds = tuple(c.bound for c in coords)
    C = output_map(p, expressions)
    if C is None:
        run.add(
            Condition(
                "route",
                "psi(x) - r = C z",
                "eq. (lyap1)",
                False,
                "symbolic",
                detail="psi - r is not a linear function of the error coordinates",
            )
        )
        raise _Stop
    P = np.eye(len(expressions))
    CtC = np.array(C.T * C, dtype=float)
    lyap1 = (
        bool(np.all(np.linalg.eigvalsh(P - CtC) >= -1e-12))
        and sp.Matrix(sp.eye(len(expressions)) - C.T * C).is_positive_semidefinite
    )
    run.add(
        Condition(
            "lyap1",
            "P - rho C'C >= 0 with P = I, rho = 1",
            "eq. (lyap1)",
            lyap1,
            "symbolic",
            detail="C selects tracking-error coordinates",
        )
    )
    if not lyap1:
        raise _Stop
    loop = build_closed_loop(p, rom_filter, black_box=run.black_box)
    alpha = float(p.safety.alpha)
    decays = np.linspace(alpha * 1.001, max(40.0, 10 * alpha), 400)
    run.stage("empirical route: fitting Vdot <= -lambda V + iota on simulated runs")
    fit = fit_decay(
        p,
        rom_filter,
        loop,
        expressions,
        bounds,
        P,
        decays,
        runs=run.options.validation_starts,
        horizon=run.options.validation_horizon,
    )
    cap = _region_cap(run, rom_filter)
    bounds_q = _bounds_for_empirical(run, rom_filter, cap)
    _empirical_theorem(run, rom_filter, fit, bounds_q, cap, expressions, bounds, P)


def _bounds_for_empirical(run: _Run, rom_filter, cap: float) -> _Bounds:
    from romsynth.bounds import inf

    box = _box(run)
    region = (rom_filter.h, sp.Float(cap))
    budget = {
        "time_limit": run.options.bound_time,
        "max_boxes": run.options.bound_boxes,
        "rel_tol": run.options.bound_rel_tol,
    }
    delta = _delta(run, box, region, budget)
    sep = inf(
        sp.Max(rom_filter.s, -rom_filter.b),
        box,
        quantity="issf_separation",
        region=region,
        **{**budget, "rel_tol": 0.5},
    )
    label = "interval" if sep.rigorous is not None else "sampled"
    value = sep.rigorous if sep.rigorous is not None else sep.sampled
    separation = Quantity(
        "issf_separation", value, label, "inf over Y_c of max(||L_g h||^2, -b)", lower=sep.sampled
    )
    return _Bounds(cap, delta, None, None, None, separation)


def _empirical_theorem(run, rom_filter, fit, bounds, cap, expressions, coord_bounds, P) -> None:
    p = run.problem
    s = p.safety
    alpha, eps = exact.to_fraction(s.alpha), exact.to_fraction(s.epsilon)
    sigma = None if s.sigma is None else exact.to_fraction(s.sigma)
    delta = Fraction(0) if not bounds.delta.value else exact.to_fraction(float(bounds.delta.value))
    run.constants.append(bounds.delta)
    run.add(_separation_condition(bounds))
    if bounds.delta.label != "symbolic":
        run.add(_bound_condition(bounds.delta))
    best = None
    for lam, iota in zip(fit.decays, fit.iotas, strict=True):
        lam_q, iota_q = exact.to_fraction(float(lam)), exact.to_fraction(float(iota))
        mu = p.certificate.mu
        mu = thm.mu_max(Fraction(1), lam_q, alpha, eps) if mu is None else exact.to_fraction(mu)
        if mu <= 0:
            continue
        c = thm.inflation(alpha, mu, iota_q, sigma, delta)
        if best is None or c < best[0] or (c == best[0] and mu > best[3]):
            best = (c, lam_q, iota_q, mu)
    c, lam, iota, mu = best
    run.add(
        Condition(
            "lyap2",
            "Vdot <= -lambda V + iota along the simulated runs (V = ||z||^2)",
            "eq. (lyap2)",
            True,
            "empirical",
            value=float(lam),
            detail=(
                f"{fit.runs} runs, {fit.samples} samples, {fit.horizon:g} s each: lambda = "
                f"{float(lam):.6g} with iota = {float(iota):.3g}; the decay estimate (iota ~ 0) is "
                f"{fit.decay:.6g}, 90% bootstrap interval [{fit.confidence[0]:.6g}, "
                f"{fit.confidence[1]:.6g}]"
            ),
        )
    )
    limit = min(float(b) ** 2 for b in coord_bounds) * (1 - 1e-9)
    beta = (
        exact.to_fraction(limit)
        if iota == 0
        else exact.to_fraction(min(limit, max(1.05 * float(iota / lam), 1e-9)))
    )
    run.add(
        Condition(
            "beta_fixed_point",
            "beta > iota / lambda",
            "Definition 1",
            beta * lam > iota,
            "empirical",
            value=float(beta),
            detail=f"beta = {float(beta):.6g}, iota/lambda = {float(iota / lam):.6g}",
        )
    )
    gain = thm.gain_condition_margin(Fraction(1), lam, alpha, eps, mu)
    run.add(
        Condition(
            "gain_condition",
            "lambda >= alpha + eps mu / (4 rho)",
            "eq. (gain-conditions)",
            gain >= 0,
            "empirical",
            value=float(lam),
            margin=float(gain),
            detail=f"mu = {float(mu):.6g}",
        )
    )
    run.add(
        Condition(
            "region_closure",
            "c <= cbar",
            "certification doc, section 2",
            float(c) <= cap,
            "empirical",
            value=float(c),
            detail=f"c = {float(c):.6g}, cbar = {cap:.6g}",
        )
    )
    for name, value, label, how in (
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
        ("alpha", alpha, "symbolic", "declared"),
        ("epsilon", eps, "symbolic", "declared"),
        ("c", c, "empirical", "(sigma delta^2/4 + iota/mu) / alpha"),
        ("cbar", exact.to_fraction(float(cap)), "symbolic", "the region of the ISSf proof"),
    ):
        run.constants.append(
            Quantity(name, float(value), label, how, exact=exact.fraction_text(value))
        )
    run.matrices["P"] = _matrix_record(P)
    _empirical_start(run, rom_filter, expressions, P, beta, c, mu)
    run.guarantee = explain.guarantee_sentence(c)


def _empirical_start(run: _Run, rom_filter, expressions, P, beta, c, mu) -> None:
    from types import SimpleNamespace

    exactP = [[Fraction(int(v)) for v in row] for row in np.asarray(P, dtype=int)]
    shim_dyn = SimpleNamespace(expressions=expressions)
    shim_check = SimpleNamespace(P=exactP)
    v0 = _start_value(run, rom_filter, shim_dyn, shim_check)
    outcome = SimpleNamespace(v0=v0, beta=SimpleNamespace(beta=beta))
    _start_condition(run, rom_filter, outcome, c, mu)
