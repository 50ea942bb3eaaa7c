"""Shared fixtures: paths to the shipped problems and a minimal valid problem text."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = ROOT / "problems"
SHIPPED = sorted(PROBLEMS.glob("*.yaml"))

MINIMAL = """\
name: minimal
parameters:
  K: 4
fom:
  states: [px, py, vx, vy]
  inputs: [ax, ay]
  dynamics: [vx, vy, ax, ay]
rom:
  states: [y1, y2]
  inputs: [v1, v2]
  state_projection: [px, py]
  control_projection: [vx, vy]
  drift: [0, 0]
  actuation: [[1, 0], [0, 1]]
safety:
  constraints:
    - name: disc
      h: (y1 - 2)**2 + y2**2 - 0.25
  desired: [0.5*(4 - y1), -0.5*y2]
  filter: {kind: half_sontag, tau: 0.1}
  alpha: 1
  epsilon: 2
  sigma: 1
interface:
  reference: [r1, r2]
  feedforward: [r1_ff, r2_ff]
  control: [-K*(vx - r1) + r1_ff, -K*(vy - r2) + r2_ff]
start:
  point: [0, 0.2, 0.5, 0]
certificate:
  route: lmi
  workspace: {y1: [-1, 5], y2: [-2.5, 2.5]}
  mu: auto
"""


@pytest.fixture
def minimal_text() -> str:
    return MINIMAL


def validated(problem, options=None):
    """The certificate of a certify run followed by the validation stage (as the CLI runs)."""
    from romsynth.pipeline.certify import certify_run, validate_run

    return validate_run(certify_run(problem, options)).certificate
