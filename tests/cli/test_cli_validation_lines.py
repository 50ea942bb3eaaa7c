"""What the CLI prints about validation beside the verdict (``api.validation_lines``).

A reviewer reading stdout must see a skipped validation, the simulated runs that left the
workspace Y (after which the guarantee says nothing), and "no violation" only when runs
were made.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from romsynth import api
from romsynth.certificate.records import Certificate, Condition
from romsynth.cli import _print_certificate


def _certificate(validation: dict | None) -> Certificate:
    holds = Condition("route", "certificate route 'lmi' is available", "doc", True, "symbolic")
    cert = Certificate(
        problem="p", problem_file="p.yaml", problem_sha256="0" * 64, route="lmi",
        status="certified", summary="Certified.", guarantee="h >= 0", scope="while in Y",
        conditions=(holds,),
    )  # fmt: skip
    return dataclasses.replace(cert, validation=validation) if validation else cert


def _validation(runs: int, left: int, skipped: str | None = None, violations=()) -> dict:
    return {
        "runs": runs, "horizon": 10.0, "worst_h_margin": 0.1, "worst_V_margin": 0.2,
        "worst_B_margin": 0.1, "violations": list(violations), "left_workspace": left,
        "falsifier_evaluations": 0, "falsifier_worst": None, "seconds": 1.0,
        "skipped": skipped, "notes": [],
    }  # fmt: skip


@pytest.mark.parametrize(
    ("validation", "expected", "absent"),
    [
        (_validation(25, 22), ["warning: 22 of 25 simulated runs left the workspace Y",
                               "validation: 25 simulated runs, no violation"], []),
        (_validation(25, 0), ["validation: 25 simulated runs, no violation"], ["warning:"]),
        (_validation(0, 0, skipped="no start in W could be sampled"),
         ["validation skipped: no start in W could be sampled"], ["no violation"]),
        (_validation(0, 0), [], ["no violation", "warning:"]),
        (None, [], ["validation", "warning:"]),
    ],
    ids=["left-Y", "inside-Y", "skipped", "no-runs", "not-validated"],
)  # fmt: skip
def test_stdout_says_what_validation_saw(validation, expected, absent, capsys) -> None:
    cert = _certificate(validation)
    _print_certificate(cert, Path("out"))
    printed = capsys.readouterr().out
    for text in expected:
        assert text in printed, printed
    for text in absent:
        assert text not in printed, printed
    assert api.validation_lines(cert) == [
        line for line in printed.splitlines() if line.startswith(("warning: ", "validation"))
    ]
