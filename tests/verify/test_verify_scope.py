"""verify re-proves the scope: a forged invariance of Y is refused, a real one confirmed."""

from __future__ import annotations

import json

from romsynth.certificate import explain
from romsynth.pipeline.certify import certify
from romsynth.spec import load_problem
from romsynth.verify import verify

from helpers import PROBLEMS

DI = PROBLEMS / "double_integrator.yaml"
WALLS = PROBLEMS / "variants" / "double_integrator_walls.yaml"


def _verified(tmp_path, data, problem):
    path = tmp_path / "certificate.json"
    path.write_text(json.dumps(data))
    return verify(path, problem)


def test_a_forged_invariance_of_y_is_refused(tmp_path) -> None:
    data = json.loads(certify(load_problem(DI)).to_json())
    walls = json.loads(certify(load_problem(WALLS)).to_json())
    claim = next(c for c in walls["conditions"] if c["key"] == "workspace_invariance")
    data["conditions"].append(claim)  # the walls' proof pasted onto the lone disc
    data["scope"] = explain.SCOPE_INVARIANT
    report = _verified(tmp_path, data, DI)
    assert not report.ok
    failing = [c for c in report.checks if not c.holds]
    assert failing[0].key == "workspace_invariance"
    assert "cannot confirm h < -c" in failing[0].detail and "face y1 = -1" in failing[0].detail


def test_an_invariant_scope_without_its_condition_is_refused(tmp_path) -> None:
    data = json.loads(certify(load_problem(DI)).to_json())
    data["scope"] = explain.SCOPE_INVARIANT
    report = _verified(tmp_path, data, DI)
    assert not report.ok and "scope" in [c.key for c in report.checks if not c.holds]


def test_the_walls_invariance_is_confirmed_face_by_face(tmp_path) -> None:
    data = json.loads(certify(load_problem(WALLS)).to_json())
    report = _verified(tmp_path, data, WALLS)
    assert report.ok, [c for c in report.checks if not c.holds]
    faces = [c for c in report.checks if c.key == "workspace_invariance"]
    assert len(faces) == 4 and all("h <= -0.3" in c.detail for c in faces)
