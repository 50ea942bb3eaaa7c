"""The nominal run from the declared start: did it reach its goal inside the workspace Y?

Evidence, like the rest of validation: the run from ``start.point`` (from the centre of
``start.box``) is simulated for ``start.horizon`` seconds (default: the validation
horizon) and stopped where pi(x) leaves Y. Its record (the certificate's
``validation.nominal``) says whether it left Y and when, where it ended, and, when the
problem declares ``start.goal``, its distance to the goal and whether it reached it:
within ``start.goal_tolerance`` at the end of the run, inside Y (the default tolerance is
:data:`GOAL_FRACTION` of the diagonal of Y).
"""

from __future__ import annotations

import numpy as np
import sympy as sp

from romsynth.simulation.closed_loop import ClosedLoop, simulate
from romsynth.simulation.starts import nominal_start
from romsynth.spec.problem import Problem

__all__ = ["GOAL_FRACTION", "nominal_record"]

#: The default goal tolerance, as a fraction of the diagonal of the workspace box Y.
GOAL_FRACTION = 0.02


def goal_tolerance(problem: Problem) -> float:
    """``start.goal_tolerance``, or :data:`GOAL_FRACTION` of the diagonal of Y."""
    if problem.start.goal_tolerance is not None:
        return float(problem.start.goal_tolerance)
    ws = problem.certificate.workspace
    span = np.array([float(b - a) for a, b in zip(ws.lower, ws.upper, strict=True)])
    return GOAL_FRACTION * float(np.linalg.norm(span))


def _projections(problem: Problem, x: np.ndarray) -> np.ndarray:
    pi = sp.lambdify(problem.fom.states, list(problem.rom.state_projection), "numpy", dummify=True)
    columns = [np.broadcast_to(np.asarray(v, float), x.shape[:1]) for v in pi(*x.T)]
    return np.stack(columns, axis=1)


def nominal_record(problem: Problem, loop: ClosedLoop, horizon: float) -> dict | None:
    """The nominal run's record (``NominalRecord``) from the start point or box centre.

    Parameters
    ----------
    problem
        The problem (its interface synthesized when asked).
    loop
        Its compiled closed loop.
    horizon
        Seconds simulated when the problem declares no ``start.horizon``.
    """
    if problem.start.horizon is not None:
        horizon = float(problem.start.horizon)
    x0 = nominal_start(problem)  # the start point, or the centre of the start box
    traj = simulate(loop, x0, horizon)
    y = _projections(problem, traj.x)
    record = {
        "horizon": float(horizon),
        "left_workspace": bool(traj.left_workspace),
        "left_at": float(traj.end_time) if traj.left_workspace else None,
        "end": [float(v) for v in y[-1]],
        "goal": None,
        "goal_tolerance": None,
        "goal_distance": None,
        "reached_goal": None,
        "reached_at": None,
    }
    if problem.start.goal is not None:
        record.update(_goal(problem, traj.t, y, bool(traj.left_workspace)))
    return record


def _goal(problem: Problem, t: np.ndarray, y: np.ndarray, left: bool) -> dict:
    goal = np.array([float(v) for v in problem.start.goal])
    tol = goal_tolerance(problem)
    distance = np.linalg.norm(y - goal, axis=1)
    reached = (not left) and bool(distance[-1] <= tol)
    within = np.flatnonzero(distance <= tol)
    return {
        "goal": [float(v) for v in goal],
        "goal_tolerance": tol,
        "goal_distance": float(distance[-1]),
        "reached_goal": reached,
        "reached_at": float(t[within[0]]) if reached and within.size else None,
    }
