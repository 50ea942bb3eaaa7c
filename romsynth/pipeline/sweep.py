"""``romsynth simulate``: closed-loop runs for several alphas, each with its own certify run.

For each alpha (and the optional overrides of mu, epsilon, the start and the horizon)
the problem is certified anew (the certified range is not just alpha <= alpha_max: the
filter, the bounds and c all change with alpha), then simulated from the start. Each run
reports min h(pi(x(t))), the largest tracking error ||psi(x) - kappa(pi(x))||, whether it
stayed safe (min h >= 0) and, when certified, the inflation c, so that the guarantee
reads min h >= -c. The paper's Fig. 2 is such a sweep on the quadrotor.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

from romsynth.certificate.records import Certificate
from romsynth.filters.problem import problem_filter
from romsynth.filters.rom import RomFilter
from romsynth.interface.synthesis import with_interface
from romsynth.pipeline.certify import CertifyOptions, CertifyRun, Progress, certify_run
from romsynth.simulation.closed_loop import Trajectory, build_closed_loop, simulate
from romsynth.simulation.starts import declared_starts, nominal_start
from romsynth.spec.problem import Problem

__all__ = [
    "SweepRun",
    "Overrides",
    "RemarkStep",
    "with_overrides",
    "run_sweep",
    "remark_procedure",
]


@dataclass(frozen=True)
class Overrides:
    """Command-line overrides of the problem's gains, start and the horizon."""

    alpha: float | None = None
    mu: float | None = None
    epsilon: float | None = None
    start: tuple[float, ...] | None = None
    horizon: float = 10.0


@dataclass(frozen=True)
class SweepRun:
    """One alpha: its certificate and its simulation."""

    alpha: float
    certificate: Certificate
    trajectory: Trajectory

    @property
    def certified(self) -> bool:
        return self.certificate.status == "certified"

    @property
    def c(self) -> float | None:
        q = self.certificate.constant("c")
        return q.value if self.certified and q is not None else None

    def summary(self) -> dict[str, object]:
        t = self.trajectory
        return {
            "alpha": self.alpha,
            "min_h": t.min_h,
            "min_h_time": t.min_h_time,
            "max_tracking_error": t.max_tracking_error,
            "certified": self.certified,
            "status": self.certificate.status,
            "c": self.c,
            "safe": bool(t.min_h >= 0),
            "within_guarantee": None if self.c is None else bool(t.min_h >= -self.c),
            "left_workspace": t.left_workspace,
            "end_time": t.end_time,
        }


def _exact(value: float) -> sp.Rational:
    frac = Fraction(str(value))
    return sp.Rational(frac.numerator, frac.denominator)


def with_overrides(problem: Problem, overrides: Overrides) -> Problem:
    """The problem with the overridden alpha, epsilon, mu and start (exact rationals)."""
    safety = problem.safety
    if overrides.alpha is not None:
        safety = dataclasses.replace(safety, alpha=_exact(overrides.alpha))
    if overrides.epsilon is not None:
        safety = dataclasses.replace(safety, epsilon=_exact(overrides.epsilon))
    cert = problem.certificate
    if overrides.mu is not None:
        cert = dataclasses.replace(cert, mu=_exact(overrides.mu))
    start = problem.start
    if overrides.start is not None:
        if len(overrides.start) != len(problem.fom.states):
            raise ValueError(
                f"--start needs {len(problem.fom.states)} values, got {len(overrides.start)}"
            )
        start = dataclasses.replace(
            start, point=tuple(_exact(v) for v in overrides.start), box=None
        )
    return dataclasses.replace(problem, safety=safety, certificate=cert, start=start)


def run_sweep(
    problem: Problem,
    alphas: list[float | None],
    overrides: Overrides,
    progress: Progress | None = None,
    certify_options: CertifyOptions | None = None,
) -> list[SweepRun]:
    """Certify and simulate the problem once per alpha (None: the declared one, exactly as
    written, e.g. sqrt(2), not its float)."""
    progress = progress or (lambda _line: None)
    runs = []
    for given in alphas:
        variant = with_overrides(problem, dataclasses.replace(overrides, alpha=given))
        alpha = float(problem.safety.alpha) if given is None else given
        progress(f"alpha = {alpha:g}: certify")
        run = certify_run(variant, certify_options or CertifyOptions())
        cert = run.certificate
        progress(f"alpha = {alpha:g}: simulate {overrides.horizon:g} s ({cert.status})")
        loop = build_closed_loop(*_products(run))
        x0 = nominal_start(variant)  # the start point, or the centre of the start box
        runs.append(SweepRun(alpha, cert, simulate(loop, x0, overrides.horizon)))
    return runs


def _products(run: CertifyRun) -> tuple[Problem, RomFilter]:
    """The run's problem (its interface synthesized) and ROM filter, built once: the
    filter only when the run stopped before building it."""
    problem = run.context.problem
    rom_filter = run.context.rom_filter
    return problem, problem_filter(problem) if rom_filter is None else rom_filter


@dataclass(frozen=True)
class RemarkStep:
    """One trial of the paper's Remark procedure: gains, and the worst simulated min h."""

    alpha: float
    epsilon: float
    min_h: float
    safe: bool


def remark_procedure(
    problem: Problem,
    black_box=None,
    *,
    alpha0: float = 0.05,
    epsilon0: float = 0.5,
    growth: float = 1.5,
    steps: int = 8,
    horizon: float = 10.0,
    starts: tuple[tuple[float, ...], ...] = (),
) -> list[RemarkStep]:
    """The paper's Remark for black-box interfaces: start alpha and epsilon small and raise
    them while the simulations stay safe (min h >= 0 from every start). Evidence only: the
    result is labelled empirical, never certified."""
    points = list(declared_starts(problem))  # the point, or a box's centre and corners
    points += [np.array(s, float) for s in starts]
    if not points:
        raise ValueError("the Remark procedure needs a start point")
    alpha, epsilon = alpha0, epsilon0
    steps_out: list[RemarkStep] = []
    for _ in range(steps):
        variant = with_overrides(problem, Overrides(alpha=alpha, epsilon=epsilon))
        variant = with_interface(variant)
        loop = build_closed_loop(variant, problem_filter(variant), black_box=black_box)
        worst = min(simulate(loop, x0, horizon).min_h for x0 in points)
        steps_out.append(RemarkStep(alpha, epsilon, worst, worst >= 0))
        if worst < 0:
            break
        alpha, epsilon = alpha * growth, epsilon * growth
    return steps_out
