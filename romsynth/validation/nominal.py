"""Data files written beside a certificate for the review report (``DIR/data/``).

``nominal.npz``: the closed loop simulated from the declared start with the certificate's
V, with the fields ``t``, ``x``, ``h`` (h(pi(x(t)))), ``V``, ``B`` (h - V/mu),
``tracking_error`` (||psi(x) - kappa(pi(x))||), ``lemma1_bound`` (Lemma 1:
sqrt(V(x0)/rho e^(-lambda t) + iota/(lambda rho))) and the scalars ``c``, ``beta``,
``mu``, ``lambda_``, ``iota``. Written only for certificates with a start point and the
constants it needs; the report says "no simulation data" otherwise.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from romsynth.certificate.records import Certificate
from romsynth.spec.problem import Problem

__all__ = ["write_nominal"]


def write_nominal(
    folder: Path, problem: Problem, certificate: Certificate, horizon: float = 10.0
) -> Path | None:
    """Simulate from the start and write ``folder/data/nominal.npz`` (module docstring)."""
    from romsynth.filters.problem import problem_filter
    from romsynth.pipeline.sweep import cert_problem
    from romsynth.simulation.closed_loop import build_closed_loop, certificate_monitor, simulate

    needed = ("beta", "mu", "c", "lambda", "iota", "rho")
    values = {n: certificate.constant(n) for n in needed}
    if problem.start.point is None or any(v is None for v in values.values()):
        return None
    if "P" not in certificate.matrices or problem.interface.black_box:
        return None
    problem = cert_problem(problem)
    coordinates = problem.certificate.error_coordinates
    if not coordinates:
        return None
    expressions = tuple(c.expr for c in coordinates)
    P = np.array(certificate.matrices["P"]["rows"], dtype=float)
    v = {n: q.value for n, q in values.items()}
    monitor = certificate_monitor(
        problem, expressions, P, v["beta"], v["mu"], v["c"], certificate.V_polynomial()
    )
    loop = build_closed_loop(problem, problem_filter(problem))
    x0 = np.array([float(s) for s in problem.start.point])
    traj = simulate(loop, x0, horizon, monitor=monitor)
    bound = np.sqrt(
        traj.V[0] / v["rho"] * np.exp(-v["lambda"] * traj.t) + v["iota"] / (v["lambda"] * v["rho"])
    )
    path = Path(folder) / "data" / "nominal.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path,
        t=traj.t,
        x=traj.x,
        h=traj.h,
        V=traj.V,
        B=traj.B,
        tracking_error=traj.tracking_error,
        lemma1_bound=bound,
        c=v["c"],
        beta=v["beta"],
        mu=v["mu"],
        lambda_=v["lambda"],
        iota=v["iota"],
    )
    return path
