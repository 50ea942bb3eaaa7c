"""Data files written beside a certificate for the review report (``DIR/data/``).

``nominal.npz``: the closed loop simulated from the declared start with the certificate's
V, with the fields ``t``, ``x``, ``h`` (h(pi(x(t)))), ``V``, ``B`` (h - V/mu),
``tracking_error`` (||psi(x) - kappa(pi(x))||), ``lemma1_bound`` (Lemma 1:
sqrt(V(x0)/rho e^(-lambda t) + iota/(lambda rho))) and the scalars ``c``, ``beta``,
``mu``, ``lambda_``, ``iota``; from the centre of a start box. Written only for
certificates with the constants it needs; the report says "no simulation data" otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from romsynth.certificate.records import Certificate
from romsynth.spec.problem import Problem

if TYPE_CHECKING:
    from romsynth.filters.rom import RomFilter
    from romsynth.simulation.closed_loop import Trajectory

__all__ = ["NominalRun", "nominal_run", "save_nominal", "write_nominal"]


def write_nominal(
    folder: Path,
    problem: Problem,
    certificate: Certificate,
    horizon: float = 10.0,
    *,
    rom_filter: RomFilter | None = None,
) -> Path | None:
    """Simulate from the start and write ``folder/data/nominal.npz`` (module docstring).

    Parameters
    ----------
    folder
        The certificate folder (``data/`` is created in it).
    problem
        The problem the certificate was built on, with its interface synthesized when the
        file asks for that (a certify run's ``run.context.problem``).
    certificate
        The certificate whose V, beta, mu, c, lambda, iota and rho are simulated.
    horizon, rom_filter
        Seconds simulated (the problem's ``start.horizon`` when it declares one); the
        problem's ROM filter (``run.context.rom_filter``), built
        from ``problem`` only when not given.

    Returns
    -------
    Path or None
        ``folder/data/nominal.npz``, or None when the certificate lacks what the run needs
        (a start point, its constants, P, error coordinates) or the interface is a black box.

    Raises
    ------
    ValueError
        The problem's interface is still to be synthesized (pass the certify run's problem).
    """
    run = nominal_run(problem, certificate, horizon, rom_filter=rom_filter)
    return None if run is None else save_nominal(folder, run)


@dataclass(frozen=True)
class NominalRun:
    """The nominal run: its trajectory, Lemma 1's bound along it, the constants used."""

    trajectory: Trajectory
    lemma1_bound: np.ndarray
    constants: dict[str, float]


def nominal_run(
    problem: Problem,
    certificate: Certificate,
    horizon: float = 10.0,
    *,
    rom_filter: RomFilter | None = None,
) -> NominalRun | None:
    """The closed loop from the start with the certificate's V (what :func:`write_nominal`
    saves), or None when the certificate lacks what the run needs."""
    v = _constants(problem, certificate)
    if v is None:
        return None
    traj = _simulate(problem, certificate, v, horizon, rom_filter)
    bound = np.sqrt(
        traj.V[0] / v["rho"] * np.exp(-v["lambda"] * traj.t) + v["iota"] / (v["lambda"] * v["rho"])
    )
    return NominalRun(traj, bound, v)


def save_nominal(folder: Path, run: NominalRun) -> Path:
    """Write ``folder/data/nominal.npz`` (module docstring) from a nominal run."""
    traj, v = run.trajectory, run.constants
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
        lemma1_bound=run.lemma1_bound,
        c=v["c"],
        beta=v["beta"],
        mu=v["mu"],
        lambda_=v["lambda"],
        iota=v["iota"],
    )
    return path


def _constants(problem: Problem, certificate: Certificate) -> dict[str, float] | None:
    """The certificate's beta, mu, c, lambda, iota and rho, or None when the nominal run
    cannot be drawn (a missing constant, no P, no error coordinates, a
    black-box interface)."""
    needed = ("beta", "mu", "c", "lambda", "iota", "rho")
    values = {n: certificate.constant(n) for n in needed}
    if any(v is None for v in values.values()):
        return None
    if certificate.matrices.P is None or problem.interface.black_box:
        return None
    if problem.interface.control is None:
        raise ValueError(
            "write_nominal needs the problem with its synthesized interface (the certify "
            "run's run.context.problem), not the problem as declared"
        )
    if not problem.certificate.error_coordinates:
        return None
    return {n: q.value for n, q in values.items()}


def _simulate(problem: Problem, certificate: Certificate, v: dict, horizon: float, rom_filter):
    """The closed loop from the start (for ``start.horizon`` when the problem declares it),
    monitored with the certificate's V and B."""
    if problem.start.horizon is not None:
        horizon = float(problem.start.horizon)
    from romsynth.simulation.closed_loop import build_closed_loop, certificate_monitor, simulate

    expressions = tuple(c.expr for c in problem.certificate.error_coordinates)
    P = np.array(certificate.matrices.P.rows, dtype=float)
    monitor = certificate_monitor(
        problem, expressions, P, v["beta"], v["mu"], v["c"], certificate.V_polynomial()
    )
    if rom_filter is None:
        from romsynth.filters.problem import problem_filter

        rom_filter = problem_filter(problem)
    loop = build_closed_loop(problem, rom_filter)
    from romsynth.simulation.starts import nominal_start

    x0 = nominal_start(problem)  # the start point, or the centre of the start box
    return simulate(loop, x0, horizon, monitor=monitor)
