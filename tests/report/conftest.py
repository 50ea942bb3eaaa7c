"""The report tests' shared fixture: one certificate and report per shipped problem.

Each shipped problem is certified once per session (reduced budgets keep the suite
fast; a certificate that then fails to certify still gets a report, which is what is
tested). For the double integrator the fixture writes the data files itself: nominal.npz by
simulating the closed loop from the start (romsynth.simulation.closed_loop, in the test only:
the report simulates nothing), and a one-entry simulate.json with its npz from the same run.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from romsynth.certificate.records import Certificate
from romsynth.pipeline.certify import CertifyOptions, certify
from romsynth.report import write_report
from romsynth.spec import load_problem

from helpers import SHIPPED

OPTIONS = CertifyOptions(bound_boxes=100, candidates=1)  # small budgets: a fast suite
DI = next(p for p in SHIPPED if p.stem == "double_integrator")


def _simulate_nominal(problem, certificate: Certificate):
    """The closed loop from the declared start with the certificate's V (test only)."""
    from romsynth.filters.problem import problem_filter
    from romsynth.simulation.closed_loop import build_closed_loop, certificate_monitor, simulate

    value = {q.name: q.value for q in certificate.constants}
    P = np.array(certificate.matrices.P.rows, dtype=float)
    exprs = tuple(c.expr for c in problem.certificate.error_coordinates)
    monitor = certificate_monitor(problem, exprs, P, value["beta"], value["mu"], value["c"])
    loop = build_closed_loop(problem, problem_filter(problem))
    x0 = np.array([float(v) for v in problem.start.point])
    traj = simulate(loop, x0, 6.0, monitor=monitor, samples=401)
    lam, rho, iota = value["lambda"], value["rho"], value["iota"]
    bound = np.sqrt(traj.V[0] / rho * np.exp(-lam * traj.t) + iota / (lam * rho))
    return traj, bound, value


def _write_data(folder: Path, problem, certificate: Certificate) -> None:
    traj, bound, value = _simulate_nominal(problem, certificate)
    data = folder / "data"
    data.mkdir()
    np.savez_compressed(
        data / "nominal.npz",
        t=traj.t,
        x=traj.x,
        h=traj.h,
        V=traj.V,
        B=traj.B,
        tracking_error=traj.tracking_error,
        lemma1_bound=bound,
        c=value["c"],
        beta=value["beta"],
        mu=value["mu"],
        lambda_=value["lambda"],
        iota=value["iota"],
    )
    alpha = value["alpha"]
    summary = {
        "alpha": alpha,
        "min_h": traj.min_h,
        "min_h_time": traj.min_h_time,
        "max_tracking_error": traj.max_tracking_error,
        "certified": True,
        "status": "certified",
        "c": value["c"],
        "safe": traj.min_h >= 0,
        "within_guarantee": True,
        "left_workspace": traj.left_workspace,
        "end_time": traj.end_time,
    }
    (data / "simulate.json").write_text(json.dumps([summary], indent=2))
    np.savez_compressed(
        data / f"simulate_alpha_{alpha:g}.npz",
        t=traj.t,
        x=traj.x,
        h=traj.h,
        tracking_error=traj.tracking_error,
    )


@pytest.fixture(scope="session")
def reports(tmp_path_factory):
    """name -> (folder, certificate, ReportFiles, problem path) for every shipped problem."""
    out = {}
    for path in SHIPPED:
        problem = load_problem(path)
        certificate = certify(problem, OPTIONS)
        folder = tmp_path_factory.mktemp(path.stem)
        (folder / "certificate.json").write_text(certificate.to_json())
        if path == DI and certificate.status == "certified":
            _write_data(folder, problem, certificate)
        files = write_report(folder, problem_path=path)
        out[path.stem] = (folder, Certificate.read(folder / "certificate.json"), files, path)
    return out
