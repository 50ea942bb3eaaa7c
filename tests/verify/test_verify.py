"""romsynth verify: accepts what certify writes, rejects every tampering, imports no solver."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from fractions import Fraction

import pytest

from romsynth.certificate.records import Certificate, status_sentence
from romsynth.cli import main
from romsynth.pipeline.certify import certify
from romsynth.spec import load_problem
from romsynth.verify import verify

from helpers import PROBLEMS
from helpers.problems import DOUBLE_INTEGRATOR, double_integrator_start_outside_w

CERTIFIED = ["double_integrator", "manipulator_2link", "current_drift"]


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> dict[str, tuple]:
    out = {}
    for name in CERTIFIED:
        folder = tmp_path_factory.mktemp(name)
        cert = certify(load_problem(PROBLEMS / f"{name}.yaml"))
        assert cert.status == "certified", cert.summary
        path = folder / "certificate.json"
        path.write_text(cert.to_json())
        out[name] = (path, PROBLEMS / f"{name}.yaml")
    return out


@pytest.mark.parametrize("name", CERTIFIED)
def test_verify_accepts_what_certify_writes(written, name) -> None:
    cert_path, problem = written[name]
    report = verify(cert_path, problem)
    assert report.ok, [c for c in report.checks if not c.holds]
    keys = {c.key for c in report.checks}
    assert {
        "problem_hash",
        "lyap1",
        "lyap2",
        "issf",
        "gain_condition",
        "inflation",
        "start_in_W",
        "omega_in_domain",
        "matrix_A",
    } <= keys


def test_cli_verify_exit_codes(written, tmp_path, capsys) -> None:
    cert_path, problem = written["double_integrator"]
    assert main(["verify", str(cert_path), str(problem)]) == 0
    assert "VERIFIED" in capsys.readouterr().out
    assert main(["verify", str(tmp_path / "missing.json"), str(problem)]) == 2
    junk = tmp_path / "junk.json"
    junk.write_text("{not json")
    assert main(["verify", str(junk), str(problem)]) == 2


# ------------------------------------------------------------------------- tampering
def _tamper(written, tmp_path, name: str, edit) -> tuple:
    cert_path, problem = written[name]
    data = json.loads(cert_path.read_text())
    edit(data)
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(data))
    return path, problem


#: conditions whose value is a copy of a constant
_VALUE_OF = {
    "lyap2": "lambda",
    "lyap1": "rho",
    "gain_condition": "lambda",
    "beta_fixed_point": "beta",
    "region_closure": "c",
    "w_in_box": "wbar",
    "beta_within_cap": "beta",
    "sector_bound": "L",
}


def _set_constant(data: dict, name: str, value: Fraction) -> None:
    """Change a constant consistently: its double, its exact twin and every copy of it in a
    condition, so that only the mathematics can reject it (not a twin mismatch)."""
    text = f"{value.numerator}/{value.denominator}"
    for c in data["conditions"]:
        if name in c["exact"]:
            c["exact"][name] = text
        if name in (f"bound_{c['key']}", _VALUE_OF.get(c["key"])) or (
            c["key"] == f"bound_{name}" or (c["key"] == "issf" and name == "issf_separation")
        ):
            c["exact"]["value"], c["value"] = text, float(value)
    for q in data["constants"]:
        if q["name"] == name:
            q["exact"] = text
            q["value"] = float(value)
            if q.get("lower") is not None and name != "issf_separation":
                q["lower"] = min(q["lower"], float(value))  # a forger hides the sample too
                q["ratio"] = None if q["ratio"] is None else q["value"] / q["lower"]
            return
    raise AssertionError(f"no constant {name}")


def _constant(data: dict, name: str) -> Fraction:
    return Fraction(next(q["exact"] for q in data["constants"] if q["name"] == name))


def _rejects(path, problem, *keys: str) -> None:
    report = verify(path, problem)
    assert not report.ok
    failing = [c.key for c in report.checks if not c.holds]
    assert set(keys) & set(failing), f"expected one of {keys} to fail, failing: {failing}"


def test_rejects_a_changed_P_entry(written, tmp_path) -> None:
    def edit(data):
        data["matrices"]["P"]["exact"][0][0] = "1/1000"  # P no longer dominates C'C
        data["matrices"]["P"]["rows"][0][0] = 1 / 1000

    _rejects(*_tamper(written, tmp_path, "double_integrator", edit), "lyap1", "lyap2")


def test_rejects_a_raised_lambda(written, tmp_path) -> None:
    def edit(data):
        _set_constant(data, "lambda", _constant(data, "lambda") * Fraction(11, 10))

    _rejects(*_tamper(written, tmp_path, "double_integrator", edit), "lyap2")


def test_rejects_a_lowered_gamma(written, tmp_path) -> None:
    def edit(data):
        _set_constant(data, "gamma", _constant(data, "gamma") * Fraction(1, 2))

    _rejects(*_tamper(written, tmp_path, "current_drift", edit), "lyap2")


def test_rejects_a_lowered_wbar(written, tmp_path) -> None:
    def edit(data):
        _set_constant(data, "wbar", _constant(data, "wbar") * Fraction(1, 2))

    _rejects(*_tamper(written, tmp_path, "current_drift", edit), "wbar")


def test_rejects_a_lowered_bound(written, tmp_path) -> None:
    def edit(data):
        _set_constant(data, "A2", _constant(data, "A2") * Fraction(1, 10))

    # wbar is rebuilt from A2 (and A2 is re-bounded): either refuses the lowered claim
    _rejects(*_tamper(written, tmp_path, "current_drift", edit), "bound_A2", "wbar")


def test_rejects_a_lowered_c(written, tmp_path) -> None:
    def edit(data):
        _set_constant(data, "c", _constant(data, "c") * Fraction(1, 2))

    _rejects(*_tamper(written, tmp_path, "current_drift", edit), "inflation")


def test_rejects_a_changed_problem_file(written, tmp_path) -> None:
    cert_path, problem = written["double_integrator"]
    changed = tmp_path / "changed.yaml"
    changed.write_text(problem.read_text().replace("  K: 4 ", "  K: 5 "))
    _rejects(cert_path, changed, "problem_hash")


def test_rejects_a_start_moved_outside_W_even_with_a_forged_hash(written, tmp_path) -> None:
    cert_path, problem = written["double_integrator"]
    moved = tmp_path / "moved.yaml"
    assert problem == DOUBLE_INTEGRATOR
    moved.write_text(double_integrator_start_outside_w())
    digest = hashlib.sha256(moved.read_bytes()).hexdigest()

    def edit(data):
        data["problem_sha256"] = digest

    path, _ = _tamper(written, tmp_path, "double_integrator", edit)
    _rejects(path, moved, "start_in_W")


def test_rejects_a_consistent_but_different_pair(written, tmp_path) -> None:
    """A = -5 I with P = I satisfies the LMI for lambda < 10, but is not this problem's A."""

    def edit(data):
        data["matrices"]["A"]["exact"] = [["-5", "0"], ["0", "-5"]]
        data["matrices"]["A"]["rows"] = [[-5.0, 0.0], [0.0, -5.0]]
        data["matrices"]["P"]["exact"] = [["2", "0"], ["0", "2"]]
        data["matrices"]["P"]["rows"] = [[2.0, 0.0], [0.0, 2.0]]
        _set_constant(data, "lambda", Fraction(9))

    _rejects(*_tamper(written, tmp_path, "double_integrator", edit), "matrix_A")


def test_a_not_certified_quadrotor_is_confirmed_not_certified(tmp_path) -> None:
    # the plain quadrotor: the slow cascade decays at most at -2 max Re eig(A) = 1 = alpha
    cert = certify(load_problem(PROBLEMS / "quadrotor.yaml"))
    assert cert.status == "not_certified"
    # the verdict is a limit of the route's form of V, not a theorem about the problem
    assert cert.summary.startswith("Not certified by route local, because: ")
    assert "beyond this route's reach" in cert.summary and "decay for offset" in cert.summary
    assert "cannot hold" not in cert.summary and "no lambda" not in cert.summary
    path = tmp_path / "certificate.json"
    path.write_text(cert.to_json())
    report = verify(path, PROBLEMS / "quadrotor.yaml")
    assert report.negative and report.ok, [c for c in report.checks if not c.holds]
    keys = {c.key for c in report.checks}
    assert {"chart_invariant", "matrix_A", "decay_above_alpha"} <= keys


def test_a_forged_negative_verdict_is_not_confirmed(tmp_path) -> None:
    # the double integrator decays up to 2K = 8 > alpha: a claimed decay failure is false
    cert = certify(load_problem(PROBLEMS / "double_integrator.yaml"))
    data = json.loads(cert.to_json())
    data["status"] = "not_certified"
    for c in data["conditions"]:
        if c["key"] == "lyap2":
            c["key"], c["holds"] = "decay_above_alpha", False
    # a forger who also rebuilds the summary sentence of the forged conditions
    forged = Certificate.from_json(json.dumps(data))
    data["summary"] = status_sentence("not_certified", forged.conditions, forged.route)
    path = tmp_path / "certificate.json"
    path.write_text(json.dumps(data))
    report = verify(path, PROBLEMS / "double_integrator.yaml")
    assert report.negative and not report.ok
    assert "decay_above_alpha" in [c.key for c in report.checks if not c.holds]


def test_verify_imports_nothing_from_synthesis_and_no_solver() -> None:
    code = (
        "import sys, romsynth.verify, romsynth.cli\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('cvxpy', 'clarabel', 'scs', 'osqp')"
        " or m.startswith(('romsynth.interface', 'romsynth.routes', 'romsynth.pipeline',"
        " 'romsynth.theorem', 'romsynth.core.exact'))]\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
