"""Validation by simulation: try to refute a certificate (docs/method.md, section 6).

Starts are sampled in W = {B + c >= 0} intersected with Omega_beta (its boundary included)
through the coordinates (y, z): y in Y_c, z on or inside the ellipsoid
z'Pz <= min(beta, mu (h(y) + c)), mapped back to the FOM state by the exact inverse of
x -> (pi(x), T(x, kappa(pi(x)))). Every start is simulated at two integrator tolerances;
their difference sets the tolerance of that run (boundary starts have zero margin, so
the tolerance is never loosened to avoid a refutation). A run with h(pi(x)) < -c,
V > beta or B + c < 0 beyond its tolerance refutes the certificate. A falsifier then
minimises the worst margin over starts on the boundary of W (Nelder-Mead from the worst
sampled starts). Validation can refute; it never proves: it is recorded beside the
conditions, not as one of them.

When the problem declares ``interface.sample_time`` T, the same starts are also run in the
zero-order-hold loop (:func:`romsynth.simulation.closed_loop.simulate_sampled`: r, r_ff
and u = k(x, r, r_ff) evaluated at t_k = k T and held over the period), again at two
tolerances, and checked for the same claims (:class:`Sampled`). A sampled violation does
not refute the continuous-time certificate: it is sampled evidence that its guarantee does
not cover the sampled loop, listed in ``sampled`` and in a note. The falsifier stays
continuous-time. The runs' y = pi(x(t)) are kept (downsampled, :attr:`Validation.traces`)
for ``data/validation.npz`` (:mod:`romsynth.validation.trajectories`), not in the record.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace

import numpy as np
import sympy as sp
from scipy.optimize import minimize

from romsynth.filters.rom import RomFilter
from romsynth.simulation.closed_loop import (
    ClosedLoop,
    Monitor,
    Trajectory,
    build_closed_loop,
    simulate,
    simulate_sampled,
)
from romsynth.simulation.starts import StartMap
from romsynth.spec.problem import Problem
from romsynth.validation.trajectories import RunTrace, trace_of

__all__ = ["Claim", "Sampled", "Violation", "Validation", "validate"]

LOOSE = (1e-7, 1e-9)
TIGHT = (1e-10, 1e-12)


@dataclass(frozen=True)
class Claim:
    """What a certificate claims, as numbers: V = z'Pz with z = T(x, r), beta, mu, c."""

    expressions: tuple[sp.Expr, ...]
    P: np.ndarray
    beta: float
    mu: float
    c: float
    V_poly: tuple[np.ndarray, np.ndarray] | None = None  # SOS route: V(z), with V >= z'Pz

    def on_level(self, direction: np.ndarray, level: float) -> np.ndarray:
        """The point z = s d, s > 0, where V first reaches ``level`` along the ray through
        ``direction`` (V = z'Pz: closed form; polynomial V >= z'Pz: bisection)."""
        d = np.asarray(direction, float)
        top = np.sqrt(level / float(d @ self.P @ d))  # V >= z'Pz >= level there
        if self.V_poly is None:
            return top * d
        from romsynth.simulation.closed_loop import polynomial_values

        low, high = 0.0, top
        for _ in range(60):
            mid = (low + high) / 2
            if polynomial_values(self.V_poly, (mid * d)[None, :])[0] < level:
                low = mid
            else:
                high = mid
        return low * d


@dataclass(frozen=True)
class Violation:
    """A simulated start whose run breaks the claim beyond its numerical tolerance."""

    start: list[float]
    time: float
    kind: str
    value: float
    bound: float
    tolerance: float


@dataclass(frozen=True)
class Validation:
    """The outcome of validation (evidence; it can refute, never prove)."""

    runs: int
    horizon: float
    worst_h_margin: float | None
    worst_V_margin: float | None
    worst_B_margin: float | None
    violations: tuple[Violation, ...]
    left_workspace: int
    falsifier_evaluations: int
    falsifier_worst: float | None
    seconds: float
    skipped: str | None = None
    notes: tuple[str, ...] = field(default_factory=tuple)
    sampled: Sampled | None = None
    traces: tuple[RunTrace, ...] = field(default=(), repr=False, compare=False)

    @property
    def refuted(self) -> bool:
        """Whether a continuous-time run broke the claim (sampled runs never refute)."""
        return bool(self.violations)

    def record(self) -> dict[str, object]:
        """The certificate's ``validation`` JSON (ValidationRecord): the trajectories left
        out, ``sampled`` only when the zero-order-hold loop ran."""
        out = _listed(asdict(replace(self, traces=())))
        del out["traces"]
        if out["sampled"] is None:
            del out["sampled"]
        return out


def _listed(value: object) -> object:
    """``value`` with every tuple made a list (the JSON form the records validate)."""
    if isinstance(value, dict):
        return {k: _listed(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_listed(v) for v in value]
    return value


@dataclass(frozen=True)
class Sampled:
    """Validation of the zero-order-hold loop at ``sample_time`` (SampledRecord): sampled
    evidence about the sampled loop, never a refutation of the continuous-time claim."""

    sample_time: float
    runs: int
    worst_h_margin: float | None
    worst_V_margin: float | None
    worst_B_margin: float | None
    violations: tuple[Violation, ...]
    left_workspace: int
    seconds: float


@dataclass
class _Runs:
    """What the runs from a list of starts found."""

    violations: list[Violation] = field(default_factory=list)
    worst: dict[str, float] = field(default_factory=lambda: {"h": np.inf, "V": np.inf, "B": np.inf})
    left: int = 0
    scored: list[tuple[float, np.ndarray]] = field(default_factory=list)  # (worst margin, start)
    traces: list[RunTrace] = field(default_factory=list)


def _monitor(problem: Problem, claim: Claim) -> Monitor:
    from romsynth.simulation.closed_loop import certificate_monitor

    return certificate_monitor(
        problem, claim.expressions, claim.P, claim.beta, claim.mu, claim.c, claim.V_poly
    )


def _margins(traj: Trajectory, claim: Claim) -> dict[str, tuple[float, float]]:
    """(value, bound) per claim, as margins value - bound >= 0 when the claim holds."""
    return {
        "h": (traj.min_h, -claim.c),
        "V": (-traj.max_V, -claim.beta),
        "B": (traj.min_B, -claim.c),
    }


Pair = Callable[[np.ndarray], tuple[Trajectory, Trajectory]]


def _continuous(loop: ClosedLoop, monitor: Monitor, horizon: float) -> Pair:
    """x0 -> the continuous-time runs at the loose and the tight tolerance."""

    def pair(x0: np.ndarray) -> tuple[Trajectory, Trajectory]:
        loose = simulate(loop, x0, horizon, monitor=monitor, rtol=LOOSE[0], atol=LOOSE[1])
        tight = simulate(loop, x0, horizon, monitor=monitor, rtol=TIGHT[0], atol=TIGHT[1])
        return loose, tight

    return pair


def _held(loop: ClosedLoop, monitor: Monitor, horizon: float, period: float) -> Pair:
    """x0 -> the zero-order-hold runs at the loose and the tight tolerance."""

    def pair(x0: np.ndarray) -> tuple[Trajectory, Trajectory]:
        runs = [
            simulate_sampled(loop, x0, horizon, period, monitor=monitor, rtol=rtol, atol=atol)
            for rtol, atol in (LOOSE, TIGHT)
        ]
        return runs[0], runs[1]

    return pair


# The time of a V or B extreme, when the run records it (the sampled runs do).
_WHEN = {"V": "max_V_time", "B": "min_B_time"}


def _check_run(x0, loose, tight, claim: Claim) -> tuple[list[Violation], dict[str, float]]:
    out, margins = [], {}
    a, b = _margins(loose, claim), _margins(tight, claim)
    for kind in ("h", "V", "B"):
        value, bound = b[kind]
        tol = max(10 * abs(a[kind][0] - value), 1e-9)
        margins[kind] = value - bound
        if value < bound - tol:
            when = tight.min_h_time if kind == "h" else tight.extra.get(_WHEN[kind], tight.end_time)
            out.append(
                Violation(
                    list(map(float, x0)), float(when), kind, float(value), float(bound), float(tol)
                )
            )
    return out, margins


def _sample_starts(problem, rom_filter, claim, start_map, count, rng) -> list[np.ndarray]:
    ws = problem.certificate.workspace
    lo = np.array([float(v) for v in ws.lower])
    hi = np.array([float(v) for v in ws.upper])
    chol = np.linalg.cholesky(np.linalg.inv(claim.P))  # z = chol u has z'Pz = u'u
    starts = []
    attempts = 0
    while len(starts) < count and attempts < 200 * count:
        attempts += 1
        y = lo + (hi - lo) * rng.random(len(lo))
        h = float(rom_filter.aux_function(y)[0])
        level = min(claim.beta, claim.mu * (h + claim.c))
        if level <= 0:
            continue
        u = rng.normal(size=claim.P.shape[0])
        u /= np.linalg.norm(u)
        radius = 1.0 if len(starts) % 2 == 0 else rng.random() ** (1 / len(u))
        z = claim.on_level(chol @ u, level * radius**2) * (1 - 1e-9)
        r = np.asarray(rom_filter.function(y)).ravel()
        starts.append(start_map(y, z, r))
    return starts


def _run_all(pair: Pair, claim: Claim, points: list, sampled: bool = False) -> _Runs:
    """Simulate from every start (``pair`` gives its loose and tight runs) and check the
    claim; the tight run's trace is kept."""
    out = _Runs()
    for x0 in points:
        loose, tight = pair(x0)
        found, margins = _check_run(x0, loose, tight, claim)
        out.violations += found
        out.left += int(tight.left_workspace)
        for k, v in margins.items():
            out.worst[k] = min(out.worst[k], v)
        out.scored.append((min(margins.values()), x0))
        out.traces.append(trace_of(tight, sampled))
    return out


def _skipped(horizon: float, reason: str | None, began: float) -> Validation:
    """The validation that could not sample starts in W (``reason``)."""
    seconds = time.perf_counter() - began
    return Validation(0, horizon, None, None, None, (), 0, 0, None, seconds, skipped=reason)


def validate(
    problem: Problem,
    rom_filter: RomFilter,
    claim: Claim,
    *,
    starts: int = 24,
    horizon: float = 10.0,
    falsifier_budget: int = 40,
    seed: int = 0,
    extra_starts: tuple[np.ndarray, ...] = (),
) -> Validation:
    """Simulate from starts in W and try to break the claim (module docstring).

    Parameters
    ----------
    problem, rom_filter, claim
        The problem (its interface declared or synthesized), its ROM filter and the
        certificate's claim.
    starts, horizon, falsifier_budget, seed
        Starts sampled in W, seconds simulated per run, the falsifier's runs, the seed.
    extra_starts
        Starts run first (the declared start point).

    Returns
    -------
    Validation
        The continuous-time evidence, ``sampled`` when ``interface.sample_time`` is
        declared, and the runs' traces (for ``data/validation.npz``).
    """
    began = time.perf_counter()
    start_map = StartMap(problem, claim.expressions)
    if not start_map.ok:
        return _skipped(horizon, start_map.reason, began)
    loop = build_closed_loop(problem, rom_filter)
    monitor = _monitor(problem, claim)
    rng = np.random.default_rng(seed)
    points = list(extra_starts) + _sample_starts(problem, rom_filter, claim, start_map, starts, rng)
    runs = _run_all(_continuous(loop, monitor, horizon), claim, points)
    evaluations, falsified = 0, None
    if not runs.violations and falsifier_budget > 0 and runs.scored:
        context = (problem, rom_filter, claim, start_map, loop, monitor)
        falsified, evaluations, found = _falsify(*context, runs.scored, horizon, falsifier_budget)
        runs.violations += found
    sampled, held = _sampled(problem, loop, monitor, claim, points, horizon)
    result = _outcome(runs, horizon, (evaluations, falsified), sampled, held, began)
    return result


def _outcome(runs: _Runs, horizon, falsifier, sampled, held, began: float) -> Validation:
    """The Validation of the continuous runs, the falsifier's (evaluations, worst), the
    sampled record and the sampled runs' traces."""
    return Validation(
        runs=len(runs.scored),
        horizon=horizon,
        worst_h_margin=float(runs.worst["h"]),
        worst_V_margin=float(runs.worst["V"]),
        worst_B_margin=float(runs.worst["B"]),
        violations=tuple(runs.violations),
        left_workspace=runs.left,
        falsifier_evaluations=falsifier[0],
        falsifier_worst=falsifier[1],
        seconds=time.perf_counter() - began,
        notes=_notes(runs.left, sampled),
        sampled=sampled,
        traces=tuple(runs.traces + held),
    )


def _sampled(problem, loop, monitor, claim, points, horizon) -> tuple[Sampled | None, list]:
    """The zero-order-hold runs from ``points`` when ``interface.sample_time`` is declared:
    (their Sampled record, their traces); (None, []) otherwise."""
    if problem.interface.sample_time is None or not points:
        return None, []
    began = time.perf_counter()
    period = float(problem.interface.sample_time)
    runs = _run_all(_held(loop, monitor, horizon, period), claim, points, sampled=True)
    record = Sampled(
        sample_time=period,
        runs=len(points),
        worst_h_margin=float(runs.worst["h"]),
        worst_V_margin=float(runs.worst["V"]),
        worst_B_margin=float(runs.worst["B"]),
        violations=tuple(runs.violations),
        left_workspace=runs.left,
        seconds=time.perf_counter() - began,
    )
    return record, runs.traces


def _notes(left: int, sampled: Sampled | None) -> tuple[str, ...]:
    """The notes beside the margins: runs that left Y, and the sampled loop's evidence."""
    notes = []
    if left:
        notes.append(
            f"{left} run(s) left the workspace Y and were stopped there (outside the scope)"
        )
    if sampled is not None and sampled.violations:
        kinds = sorted({v.kind for v in sampled.violations})
        notes.append(
            f"under zero-order hold at T = {sampled.sample_time:g} s, {len(sampled.violations)} "
            f"violation(s) of {', '.join(kinds)} in the sampled loop: the continuous-time "
            "guarantee does not cover the sampled loop (sampled evidence, not a refutation)"
        )
    if sampled is not None and sampled.left_workspace:
        notes.append(
            f"{sampled.left_workspace} sampled run(s) left the workspace Y and were stopped there"
        )
    return tuple(notes)


def _falsify(problem, rom_filter, claim, start_map, loop, monitor, scored, horizon, budget):
    """Minimise the worst normalised margin over starts on the boundary of W."""
    ws = problem.certificate.workspace
    lo = np.array([float(v) for v in ws.lower])
    hi = np.array([float(v) for v in ws.upper])
    chol = np.linalg.cholesky(np.linalg.inv(claim.P))
    n = len(lo)
    scale = {"h": max(claim.c, 1e-3), "V": max(claim.beta, 1e-9), "B": max(claim.c, 1e-3)}
    count = [0]
    found: list[Violation] = []

    def start_of(theta: np.ndarray) -> np.ndarray | None:
        y = np.clip(theta[:n], lo, hi)
        u = theta[n:]
        norm = np.linalg.norm(u)
        if norm == 0:
            return None
        h = float(rom_filter.aux_function(y)[0])
        level = min(claim.beta, claim.mu * (h + claim.c))
        if level <= 0:
            return None
        r = np.asarray(rom_filter.function(y)).ravel()
        return start_map(y, claim.on_level(chol @ (u / norm), level) * (1 - 1e-9), r)

    def objective(theta: np.ndarray) -> float:
        if count[0] >= budget or found:
            return 0.0
        x0 = start_of(theta)
        if x0 is None:
            return 1e3
        count[0] += 1
        tight = simulate(loop, x0, horizon, monitor=monitor, rtol=TIGHT[0], atol=TIGHT[1])
        margins = _margins(tight, claim)
        worst = min((v - b) / scale[k] for k, (v, b) in margins.items())
        if worst < 0:
            loose = simulate(loop, x0, horizon, monitor=monitor, rtol=LOOSE[0], atol=LOOSE[1])
            found.extend(_check_run(x0, loose, tight, claim)[0])
        return worst

    best = None
    for _, x0 in sorted(scored, key=lambda item: item[0])[:2]:
        theta0 = _theta_of(problem, rom_filter, claim, x0, chol)
        if theta0 is None:
            continue
        res = minimize(
            objective,
            theta0,
            method="Nelder-Mead",
            options={"maxfev": budget // 2, "xatol": 1e-6, "fatol": 1e-9},
        )
        best = res.fun if best is None else min(best, res.fun)
        if found or count[0] >= budget:
            break
    return (None if best is None else float(best)), count[0], found


def _theta_of(problem, rom_filter, claim, x0, chol) -> np.ndarray | None:
    p = problem
    subs = dict(zip(p.fom.states, x0, strict=True))
    y = np.array([float(e.subs(subs)) for e in p.rom.state_projection])
    r = np.asarray(rom_filter.function(y)).ravel()
    rs = dict(subs)
    rs.update(dict(zip(p.interface.reference, r, strict=True)))
    z = np.array([float(e.subs(rs)) for e in claim.expressions])
    u = np.linalg.solve(chol, z)
    if not np.all(np.isfinite(u)) or np.linalg.norm(u) == 0:
        u = np.ones_like(z)
    return np.concatenate([y, u])
