"""The empirical route (the paper's Remark): lambda and iota estimated from simulations.

For a black-box interface (or any interface) with a declared or quadratic V = z'Pz in the
error coordinates, simulate the closed loop from starts spread over the domain and fit
Vdot <= -lambda V + iota along the trajectories: for each trial lambda,
iota(lambda) = max over all samples of (Vdot + lambda V)^+, with Vdot from the
trajectories' dense output. The decay estimate is the largest lambda whose iota is
negligible; its spread over bootstrap resamples of the runs is the stated confidence.
Everything built on it is evidence, not proof: labelled ``empirical``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import sympy as sp

from romsynth.filters.rom import RomFilter
from romsynth.simulation.closed_loop import ClosedLoop, certificate_monitor, simulate
from romsynth.spec.problem import Problem

__all__ = ["EmpiricalFit", "fit_decay", "output_map"]


@dataclass(frozen=True)
class EmpiricalFit:
    """The fitted bound Vdot <= -lambda V + iota and how it was obtained."""

    decays: np.ndarray
    iotas: np.ndarray
    decay: float  # the largest lambda with negligible iota
    confidence: tuple[float, float]  # 5th and 95th percentiles over bootstrap resamples
    runs: int
    samples: int
    horizon: float

    def iota_at(self, decay: float) -> float:
        return float(np.interp(decay, self.decays, self.iotas))


def _starts(problem: Problem, rom_filter: RomFilter, expressions, bounds, count, rng):
    from romsynth.simulation.starts import StartMap

    start_map = StartMap(problem, tuple(expressions))
    if not start_map.ok:
        raise ValueError(start_map.reason)
    ws = problem.certificate.workspace
    lo = np.array([float(v) for v in ws.lower])
    hi = np.array([float(v) for v in ws.upper])
    b = np.array([float(v) for v in bounds])
    out = []
    while len(out) < count:
        y = lo + (hi - lo) * rng.random(len(lo))
        if float(rom_filter.aux_function(y)[0]) < 0:
            continue
        z = b * (2 * rng.random(len(b)) - 1) * 0.9
        r = np.asarray(rom_filter.function(y)).ravel()
        out.append(start_map(y, z, r))
    return out


def fit_decay(
    problem: Problem,
    rom_filter: RomFilter,
    loop: ClosedLoop,
    expressions: tuple[sp.Expr, ...],
    bounds: tuple[sp.Expr, ...],
    P: np.ndarray,
    decays: np.ndarray,
    *,
    runs: int = 24,
    horizon: float = 5.0,
    seed: int = 0,
    resamples: int = 200,
) -> EmpiricalFit:
    """Fit Vdot <= -lambda V + iota on simulated runs (module docstring)."""
    rng = np.random.default_rng(seed)
    monitor = certificate_monitor(problem, expressions, P, 1.0, 1.0, 0.0)
    per_run = []
    for x0 in _starts(problem, rom_filter, expressions, bounds, runs, rng):
        traj = simulate(loop, x0, horizon, monitor=monitor, samples=1001)
        V = traj.V
        Vdot = np.gradient(V, traj.t)
        per_run.append((V[2:-2], Vdot[2:-2]))
    V_all = np.concatenate([v for v, _ in per_run])
    D_all = np.concatenate([d for _, d in per_run])
    noise = 1e-9 * float(np.max(V_all))  # finite-difference noise of Vdot, not a disturbance
    iotas = np.array([float(np.max(D_all + lam * V_all)) for lam in decays])
    iotas = np.where(iotas <= noise, 0.0, iotas)
    decay = _edge(decays, iotas, float(np.max(V_all)))
    boot = []
    for _ in range(resamples):
        pick = rng.integers(0, len(per_run), len(per_run))
        Vb = np.concatenate([per_run[i][0] for i in pick])
        Db = np.concatenate([per_run[i][1] for i in pick])
        ib = np.array([max(0.0, float(np.max(Db + lam * Vb))) for lam in decays])
        boot.append(_edge(decays, ib, float(np.max(Vb))))
    step = float(np.max(np.diff(decays))) if len(decays) > 1 else 0.0
    low, high = (float(v) for v in np.percentile(boot, [5, 95]))
    low, high = low - step, high + step  # the grid resolution is part of the confidence
    return EmpiricalFit(decays, iotas, decay, (low, high), len(per_run), V_all.size, horizon)


def _edge(decays: np.ndarray, iotas: np.ndarray, scale: float) -> float:
    """The largest lambda whose iota is negligible (<= 1e-3 of the largest V seen)."""
    small = decays[iotas <= 1e-3 * max(scale, 1e-12)]
    return float(small.max()) if small.size else float(decays.min())


def output_map(problem: Problem, expressions: tuple[sp.Expr, ...]) -> sp.ImmutableMatrix | None:
    """C with psi(x) - r = C z, through the inverse of x -> (pi(x), T(x, r)); None if not."""
    from romsynth.model.charts import ChartError, inverse_map

    y = [sp.Symbol(f"_y{i}", real=True) for i in range(len(problem.rom.states))]
    z = [sp.Symbol(f"_z{i}", real=True) for i in range(len(expressions))]
    try:
        solution = inverse_map(problem, expressions, y, z)
    except ChartError:
        return None
    r = sp.Matrix(problem.interface.reference)
    out = sp.Matrix(problem.rom.control_projection - r).subs(solution)
    C = out.jacobian(z)
    if sp.simplify(out - C * sp.Matrix(z)) != sp.zeros(len(r), 1) or C.free_symbols:
        return None
    return sp.ImmutableMatrix(C)
