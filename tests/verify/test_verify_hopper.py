"""The hopper surrogate: certify, then verify with verify's own evaluator (slow: minutes).

Its filter (log-sum-exp of three discs, softplus smoothing) gives the largest expressions
of the shipped problems; verify confirms A0, A1 and the ISSf separation with its own
Taylor-model arithmetic (romsynth/verify/enclose.py), not certify's bounder.
"""

from __future__ import annotations

import pytest

from romsynth.pipeline.certify import CertifyOptions, certify
from romsynth.spec import load_problem
from romsynth.verify import verify

from helpers import PROBLEMS

HOPPER = PROBLEMS / "hopper_linear.yaml"


@pytest.mark.slow
def test_the_hopper_certificate_verifies(tmp_path) -> None:
    cert = certify(load_problem(HOPPER), CertifyOptions())
    assert cert.status == "certified", cert.summary
    path = tmp_path / "certificate.json"
    path.write_text(cert.to_json())
    report = verify(path, HOPPER)
    assert report.ok, [c for c in report.checks if not c.holds]
    keys = {c.key for c in report.checks if c.holds}
    assert {"bound_A0", "bound_A1", "issf", "start_in_W", "inflation"} <= keys
