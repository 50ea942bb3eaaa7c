"""verify re-checks a start box over the whole box, and refuses a false box claim.

One certificate of problems/variants/double_integrator_box.yaml (certify without
validation or code) is shared by the module; each test edits a copy. verify confirms the
certificate's h0_lower and V0_upper as bounds over X0 with its own branch and bound
(romsynth.verify.enclose), so a number beyond the truth is refuted at a sampled point,
whatever the twins and the condition's value say.
"""

from __future__ import annotations

import hashlib
import json
from fractions import Fraction as F

import pytest

from romsynth.certificate import explain
from romsynth.cli import main
from romsynth.pipeline.certify import CertifyOptions, certify
from romsynth.spec import load_problem
from romsynth.verify import verify

from helpers import PROBLEMS

BOX = PROBLEMS / "variants" / "double_integrator_box.yaml"
POINT = PROBLEMS / "double_integrator.yaml"
POINT_TITLE = "the start x0 lies in W = {B + c >= 0} and Omega_beta"


@pytest.fixture(scope="module")
def data() -> dict:
    cert = certify(load_problem(BOX), CertifyOptions())
    assert cert.status == "certified", cert.summary
    return json.loads(cert.to_json())


def _start(data: dict) -> dict:
    return next(c for c in data["conditions"] if c["key"] == "start_in_W")


def _constant(data: dict, name: str) -> F:
    return F(next(q["exact"] for q in data["constants"] if q["name"] == name))


def _forged(data: dict, **shown: F) -> dict:
    """The box claim with other h0_lower / V0_upper, and its value, margin and words made
    consistent with them (a careful forger)."""
    out = json.loads(json.dumps(data))
    c = _start(out)
    for name, value in shown.items():
        c["exact"][name] = f"{value.numerator}/{value.denominator}"
    h0, v0 = F(c["exact"]["h0_lower"]), F(c["exact"]["V0_upper"])
    beta, mu, inflation = (_constant(out, n) for n in ("beta", "mu", "c"))
    value = h0 - v0 / mu + inflation
    margin = min(value, beta - v0)
    c["detail"] = explain.start_box_in_w(True, [], h0, v0, beta, mu, inflation, value).detail
    c["exact"]["value"] = f"{value.numerator}/{value.denominator}"
    c["exact"]["margin"] = f"{margin.numerator}/{margin.denominator}"
    c["value"], c["margin"] = float(value), float(margin)
    return out


def _report(tmp_path, data: dict, problem=BOX):
    path = tmp_path / "certificate.json"
    path.write_text(json.dumps(data))
    return verify(path, problem)


def _failing(report) -> list:
    return [c for c in report.checks if not c.holds]


def test_verify_accepts_the_certified_box(tmp_path, data, capsys) -> None:
    report = _report(tmp_path, data)
    assert report.ok, _failing(report)
    checks = {c.key: c for c in report.checks}
    for key in ("start_box_claim", "start_h0_lower", "start_V0_upper", "start_in_W"):
        assert checks[key].holds
    assert "confirmed" in checks["start_h0_lower"].detail
    assert main(["verify", str(tmp_path / "certificate.json"), str(BOX)]) == 0
    assert "start_V0_upper" in capsys.readouterr().out


def test_an_h_bound_above_the_true_infimum_is_refused(tmp_path, data) -> None:
    # inf over X0 of h(pi(x)) is exactly 3.37 (at px = py = 0.1): 3.375 is false
    report = _report(tmp_path, _forged(data, h0_lower=F(3375, 1000)))
    failing = _failing(report)
    assert not report.ok and failing[0].key == "start_h0_lower"
    assert "is false" in failing[0].detail
    assert failing[0].field == "conditions[start_in_W].exact.h0_lower"


def test_a_v_bound_below_the_sampled_supremum_is_refused(tmp_path, data) -> None:
    # dense sampling reaches V = 0.2517 in X0: 0.2 is false
    report = _report(tmp_path, _forged(data, V0_upper=F(1, 5)))
    failing = _failing(report)
    assert not report.ok and failing[0].key == "start_V0_upper"
    assert "is false" in failing[0].detail


def test_an_inconsistent_value_is_refused(tmp_path, data) -> None:
    forged = json.loads(json.dumps(data))
    _start(forged)["exact"]["value"] = "4"
    _start(forged)["value"] = 4.0
    report = _report(tmp_path, forged)
    assert not report.ok
    assert any(c.key.startswith("start_in_W") for c in _failing(report))


def test_a_point_claim_for_a_box_problem_is_refused(tmp_path, data) -> None:
    forged = json.loads(json.dumps(data))
    _start(forged)["title"] = POINT_TITLE
    failing = _failing(_report(tmp_path, forged))
    assert failing and failing[0].key == "start_box_claim"
    assert "declares a start box" in failing[0].detail
    # the point's numbers (h(pi(x0)) >= 3.79 at the centre) are false for the box
    failing = _failing(_report(tmp_path, _forged(data, h0_lower=F(379, 100))))
    assert failing and failing[0].key == "start_h0_lower" and "is false" in failing[0].detail


def test_a_box_claim_for_a_point_problem_is_refused(tmp_path, data) -> None:
    forged = json.loads(json.dumps(data))
    forged["problem_sha256"] = hashlib.sha256(POINT.read_bytes()).hexdigest()
    forged["problem"], forged["problem_file"] = "double_integrator", str(POINT)
    report = _report(tmp_path, forged, POINT)
    assert not report.ok
    starts = [c for c in _failing(report) if c.key.startswith("start")]
    assert starts and "claims a start box" in starts[0].detail
