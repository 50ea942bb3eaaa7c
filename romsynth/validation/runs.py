"""Validation by simulation: try to refute a certificate (certification doc, section 6).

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
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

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
)
from romsynth.simulation.starts import StartMap
from romsynth.spec.problem import Problem

__all__ = ["Claim", "Violation", "Validation", "validate"]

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

    @property
    def refuted(self) -> bool:
        return bool(self.violations)

    def record(self) -> dict[str, object]:
        return asdict(self)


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


def _run_pair(loop: ClosedLoop, monitor: Monitor, x0: np.ndarray, horizon: float):
    loose = simulate(loop, x0, horizon, monitor=monitor, rtol=LOOSE[0], atol=LOOSE[1])
    tight = simulate(loop, x0, horizon, monitor=monitor, rtol=TIGHT[0], atol=TIGHT[1])
    return loose, tight


def _check_run(x0, loose, tight, claim: Claim) -> tuple[list[Violation], dict[str, float]]:
    out, margins = [], {}
    a, b = _margins(loose, claim), _margins(tight, claim)
    for kind in ("h", "V", "B"):
        value, bound = b[kind]
        tol = max(10 * abs(a[kind][0] - value), 1e-9)
        margins[kind] = value - bound
        if value < bound - tol:
            when = tight.min_h_time if kind == "h" else tight.end_time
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


def _run_all(loop, monitor, claim: Claim, points: list, horizon: float) -> tuple:
    """Simulate from every start: (violations, worst margin per kind, runs that left Y,
    (worst margin, start) per run)."""
    violations: list[Violation] = []
    worst = {"h": np.inf, "V": np.inf, "B": np.inf}
    left = 0
    scored = []
    for x0 in points:
        loose, tight = _run_pair(loop, monitor, x0, horizon)
        found, margins = _check_run(x0, loose, tight, claim)
        violations += found
        left += int(tight.left_workspace)
        for k, v in margins.items():
            worst[k] = min(worst[k], v)
        scored.append((min(margins.values()), x0))
    return violations, worst, left, scored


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
    """Simulate from starts in W and try to break the claim (module docstring)."""
    began = time.perf_counter()
    start_map = StartMap(problem, claim.expressions)
    if not start_map.ok:
        return Validation(
            0,
            horizon,
            None,
            None,
            None,
            (),
            0,
            0,
            None,
            time.perf_counter() - began,
            skipped=start_map.reason,
        )
    loop = build_closed_loop(problem, rom_filter)
    monitor = _monitor(problem, claim)
    rng = np.random.default_rng(seed)
    points = list(extra_starts) + _sample_starts(problem, rom_filter, claim, start_map, starts, rng)
    violations, worst, left, scored = _run_all(loop, monitor, claim, points, horizon)
    evaluations, falsified = 0, None
    if not violations and falsifier_budget > 0 and scored:
        falsified, evaluations, found = _falsify(
            problem, rom_filter, claim, start_map, loop, monitor, scored, horizon, falsifier_budget
        )
        violations += found
    notes = ()
    if left:
        notes = (f"{left} run(s) left the workspace Y and were stopped there (outside the scope)",)
    return Validation(
        runs=len(points),
        horizon=horizon,
        worst_h_margin=float(worst["h"]),
        worst_V_margin=float(worst["V"]),
        worst_B_margin=float(worst["B"]),
        violations=tuple(violations),
        left_workspace=left,
        falsifier_evaluations=evaluations,
        falsifier_worst=falsified,
        seconds=time.perf_counter() - began,
        notes=notes,
    )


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
