"""The report tests' shared fixture: one certificate and report per shipped problem.

Each shipped problem is certified once per session (reduced budgets keep the suite
fast; a certificate that then fails to certify still gets a report, which is what is
tested). For the double integrator the fixture writes the data files itself: nominal.npz by
romsynth.validation.nominal (as certify does; the report simulates nothing), and a
one-entry simulate.json with its npz from the same run.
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
from romsynth.validation.nominal import nominal_run, save_nominal

from helpers import SHIPPED

OPTIONS = CertifyOptions(bound_boxes=100, candidates=1)  # small budgets: a fast suite
DI = next(p for p in SHIPPED if p.stem == "double_integrator")


def _write_data(folder: Path, problem, certificate: Certificate) -> None:
    run = nominal_run(problem, certificate, 6.0)
    save_nominal(folder, run)  # data/nominal.npz, as certify writes it
    traj, value, data = run.trajectory, run.constants, folder / "data"
    alpha = certificate.constant("alpha").value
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
