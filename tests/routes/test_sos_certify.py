"""The SOS route through certify and verify (issue 11): a problem that needs it, exactly."""

from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp

from romsynth.model.error_dynamics import error_dynamics
from romsynth.model.symbolic import derive_model
from romsynth.pipeline.certify import CertifyOptions, certify
from romsynth.routes.lmi import BoundedRealProgram
from romsynth.routes.sos import SosSimulationProgram
from romsynth.spec import load_problem, load_problem_text
from romsynth.verify import verify

from helpers import PROBLEMS, validated

CUBIC = PROBLEMS / "cubic_damping.yaml"
FAST = CertifyOptions(validation_starts=6, validation_horizon=4.0)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    cert = validated(load_problem(CUBIC), FAST)
    path = tmp_path_factory.mktemp("sos") / "certificate.json"
    path.write_text(cert.to_json())
    return cert, path


def test_cubic_damping_is_certified_at_the_analytic_decay_rate(written) -> None:
    cert, _ = written
    assert cert.status == "certified", cert.summary
    # V = ||e||^2: Vdot = -2K ||e||^2 - 2 k3 sum e_i^4 <= -2K V, K = 1: lambda -> 2
    assert cert.constant("lambda").value == pytest.approx(2.0, abs=1e-3)
    assert cert.constant("c").value == 0
    assert cert.condition("lyap2").label == "sdp+check"
    gram = cert.matrices.sos  # the exact Gram certificates, as typed records
    assert gram.lyap1.method in ("margin", "rounding") and gram.lyap2.exact
    assert Fraction(gram.lyap2.margin) >= 0
    assert "exact Gram checks" in cert.condition("lyap2").detail
    assert not cert.validation.violations


def test_verify_accepts_the_sos_certificate(written) -> None:
    _, path = written
    report = verify(path, CUBIC)
    assert report.ok, [c for c in report.checks if not c.holds]
    assert {"lyap1", "lyap2", "V_polynomial"} <= {c.key for c in report.checks}


@pytest.mark.parametrize("where", ["V", "lyap2", "multiplier"])
def test_verify_rejects_a_tampered_sos_certificate(written, tmp_path, where) -> None:
    _, path = written
    data = json.loads(path.read_text())
    if where == "V":
        data["matrices"]["V"]["exact"][0] = "1/2"  # V no longer dominates rho ||Cz||^2
        data["matrices"]["V"]["rows"][0] = 0.5  # consistently: only the mathematics can reject
    elif where == "lyap2":
        data["matrices"]["sos"]["lyap2"]["exact"][0][0] = "0"
    else:
        record = data["matrices"]["sos"]["multipliers"]["0"]
        record["exact"][0][0] = "-1"  # not PSD any more
    forged = tmp_path / "certificate.json"
    forged.write_text(json.dumps(data))
    report = verify(forged, CUBIC)
    assert not report.ok
    failing = {c.key for c in report.checks if not c.holds}
    assert {"lyap1", "lyap2", "gram_lyap2", "gram_s_0"} & failing, failing


def test_the_local_route_cannot_certify_it_and_names_the_analytic_sector_limit() -> None:
    text = (
        CUBIC.read_text().replace("route: sos", "route: local").replace("  sos: {degree: 2}\n", "")
    )
    cert = certify(load_problem_text(text, "cubic_local.yaml"), CertifyOptions())
    assert cert.status == "not_certified"
    assert cert.constant("L").value == pytest.approx(8.0)  # k3 b^2 on |e_i| <= 1
    detail = cert.condition("lyap2").detail
    # the sector LMI at lambda = alpha passes only for L <= (2K - lambda)/2 = 0.25
    limit = float(detail.split("passes only up to L <= ")[1].split(",")[0])
    assert limit == pytest.approx(0.25, rel=0.01)


def test_a_non_polynomial_loop_is_refused_by_the_sos_route() -> None:
    text = CUBIC.read_text().replace("k3*(vx - r1)**3", "k3*sin(vx - r1)")
    cert = certify(load_problem_text(text, "cubic_sin.yaml"), CertifyOptions())
    failing = cert.condition("linear_error_dynamics")
    assert not failing.holds and "not polynomial" in failing.detail


@pytest.mark.parametrize("stem", ["current_drift", "manipulator_2link"])
def test_degree_two_sos_gives_the_lmi_gamma_on_the_lmi_problems(stem) -> None:
    dyn = error_dynamics(derive_model(load_problem(PROBLEMS / f"{stem}.yaml")))
    if dyn.E.shape[1] == 0:
        pytest.skip("no disturbance channel")
    z = [sp.Symbol(n, real=True) for n in dyn.names]
    f = list(dyn.A * sp.Matrix(z))
    lmi = BoundedRealProgram(dyn.A, dyn.E, dyn.C)
    sos = SosSimulationProgram(f, dyn.E, dyn.C, z, 2, None, "clarabel")
    top = -2 * max(np.linalg.eigvals(np.array(dyn.A, dtype=float)).real)
    for lam in (0.3 * top, 0.7 * top):
        a, _ = lmi.solve_checked(lam)
        b, check = sos.solve_checked(lam)
        assert check is not None and check.holds
        assert b.gamma == pytest.approx(a.gamma, rel=1e-3)
