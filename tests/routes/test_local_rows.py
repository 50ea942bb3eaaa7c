"""The local route's row-wise sector bound (local: {sector: rows}): certify and verify.

The planar loop (helpers.problems.PLANAR_ROWS) has the error dynamics e' = -K e + phi(e) with

    phi_1 = -c e1^3 + a e2^2,   phi_2 = -c e2^3    on |e1|, |e2| <= b,

so every entry of the row-wise bound is known: L = sup |d phi_i / d e_j| =
[[3 c b^2, 2 a b], [0, 3 c b^2]] = [[3/4, 1], [0, 3/4]] (K = 2, c = a = 1, b = 1/2), with
d phi_2 / d e1 identically 0. Row 1 has two non-zero entries, so its Cauchy-Schwarz weight
is m_1 = 2, and the row-wise LMI can only hold for lambda <= 2K - 2 sqrt(m_1) L_11 =
4 - 2 sqrt(9/8): the (1, 1) entry of its Schur complement is
(lambda - 2K) P_11 + tau_1 m_1 L_11^2 + sum_i P_1i^2 / tau_i >= (lambda - 4 + 2 sqrt(9/8)) P_11.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction

import pytest

from romsynth.cli import main
from romsynth.pipeline.certify import certify
from romsynth.spec import load_problem
from romsynth.verify import verify

from helpers.problems import PLANAR_ROWS

ANALYTIC = [[Fraction(3, 4), Fraction(1)], [Fraction(0), Fraction(3, 4)]]
LAMBDA_MAX = 4 - 2 * math.sqrt(9 / 8)  # 1.8787

# A scalar loop whose remainder depends on w = (rdot, r_ff): e' = -K e + e^3 + e r_ff + ...,
# so phi = e^3 + e r_ff on |e| <= b, |w_k| <= wb: L = 3 b^2 + wb, Lw = [0, b] (d phi/d rdot
# = 0 identically). The wall is far away, so kappa is nearly the gentle desired controller
# and wbar stays far inside the box.
WLOOP = """\
name: wloop_rows
parameters: {K: 2}
fom:
  states: [p, v]
  inputs: [u]
  dynamics: [v, u]
rom:
  states: [y]
  inputs: [w]
  state_projection: [p]
  control_projection: [v]
  drift: [0]
  actuation: [[1]]
safety:
  constraints:
    - {name: wall, h: y + 10}
  desired: [-0.02 - 0.01*y]
  filter: {kind: softplus, tau: 0.05}
  alpha: 0.5
  epsilon: 2
interface:
  reference: [r]
  feedforward: [r_ff]
  control: [-K*(v - r) + (v - r)**3 + (v - r)*r_ff + r_ff]
start:
  point: [1, -0.03]
certificate:
  route: local
  workspace: {y: [-2, 3]}
  disturbance_bound: 0.2
  local: {sector: rows}
  error_coordinates:
    - {name: e, expr: v - r, bound: 0.3}
"""


def _certified(folder, text: str) -> tuple:
    problem = folder / "problem.yaml"
    problem.write_text(text)
    cert = certify(load_problem(problem))
    assert cert.status == "certified", cert.summary
    path = folder / "certificate.json"
    path.write_text(cert.to_json())
    return path, problem, json.loads(cert.to_json())


@pytest.fixture(scope="module")
def planar(tmp_path_factory) -> tuple:
    return _certified(tmp_path_factory.mktemp("planar_rows"), PLANAR_ROWS)


def _lyap2(data: dict) -> dict:
    return next(c for c in data["conditions"] if c["key"] == "lyap2")


def _taus(data: dict) -> list[Fraction]:
    return [Fraction(t) for t in _lyap2(data)["exact"]["taus"].split(",")]


def _tampered(planar, tmp_path, edit) -> tuple:
    _, problem, data = planar
    data = json.loads(json.dumps(data))
    edit(data)
    path = tmp_path / "tampered.json"
    path.write_text(json.dumps(data))
    return path, problem


def _failing(path, problem) -> list:
    report = verify(path, problem)
    assert not report.ok
    assert main(["verify", str(path), str(problem)]) == 1
    return [c for c in report.checks if not c.holds]


def test_row_wise_certificate_records_the_analytic_entry_bounds(planar) -> None:
    _, _, data = planar
    sector = next(c for c in data["conditions"] if c["key"] == "sector_bound")
    assert sector["holds"] and sector["label"] == "interval"
    entries = [[Fraction(v) for v in row] for row in data["matrices"]["L_rows"]["exact"]]
    assert len(entries) == 2 and all(len(row) == 2 for row in entries)  # no w columns
    for row, truth in zip(entries, ANALYTIC, strict=True):
        for claimed, sup in zip(row, truth, strict=True):
            # a sound upper bound of the supremum, within the bounder's tolerance
            assert sup <= claimed <= sup * (1 + Fraction(1, 1000))
    assert entries[1][0] == 0  # d phi_2 / d e1 = 0 identically: recorded 0
    lyap2 = _lyap2(data)
    assert lyap2["holds"] and "row-wise" in lyap2["title"]
    assert len(_taus(data)) == 2 and all(t > 0 for t in _taus(data))
    lam = Fraction(lyap2["exact"]["lambda"])
    assert 0.5 < lam <= LAMBDA_MAX  # alpha < lambda <= 2K - 2 sqrt(m_1) L_11
    assert lam > 0.99 * LAMBDA_MAX  # the sweep gets close to the analytic limit


def test_verify_accepts_the_untampered_row_wise_certificate(planar, capsys) -> None:
    path, problem, _ = planar
    report = verify(path, problem)
    assert report.ok, [c for c in report.checks if not c.holds]
    checks = {c.key: c for c in report.checks}
    assert {"sector_bound", "sector_multipliers", "lyap2", "lyap1", "omega_in_domain"} <= set(
        checks
    )
    assert "3 entries" in checks["sector_bound"].detail
    assert "1 identically 0" in checks["sector_bound"].detail
    assert "row-wise" in checks["lyap2"].detail
    assert main(["verify", str(path), str(problem)]) == 0
    assert "VERIFIED" in capsys.readouterr().out


@pytest.mark.parametrize("entry", [(0, 0), (0, 1), (1, 1)])
def test_an_entry_halved_below_its_supremum_fails_the_sector_check(planar, tmp_path, entry) -> None:
    i, j = entry

    def halve(data):
        record = data["matrices"]["L_rows"]
        value = Fraction(record["exact"][i][j]) / 2
        record["exact"][i][j] = f"{value.numerator}/{value.denominator}"
        record["rows"][i][j] = float(value)

    failing = _failing(*_tampered(planar, tmp_path, halve))
    assert [c.key for c in failing] == ["sector_bound"]
    detail = failing[0].detail
    claimed, true = float(ANALYTIC[i][j]) / 2, float(ANALYTIC[i][j])
    assert f"L[{i},{j}]" in detail
    assert f"claimed {claimed:.6g}" in detail and f"{true:.6g}" in detail


def test_a_positive_claim_for_an_identically_zero_entry_is_rejected(planar, tmp_path) -> None:
    def claim(data):
        data["matrices"]["L_rows"]["exact"][1][0] = "1/10"
        data["matrices"]["L_rows"]["rows"][1][0] = 0.1

    failing = _failing(*_tampered(planar, tmp_path, claim))
    assert [c.key for c in failing] == ["sector_bound"]
    assert "L[1,0]" in failing[0].detail and "identically 0" in failing[0].detail


@pytest.mark.parametrize(("row", "scale"), [(0, 2), (0, Fraction(1, 2)), (1, 2)])
def test_a_scaled_multiplier_breaks_the_row_wise_lmi(planar, tmp_path, row, scale) -> None:
    def rescale(data):
        taus = _taus(data)
        taus[row] *= scale
        _lyap2(data)["exact"]["taus"] = ", ".join(f"{t.numerator}/{t.denominator}" for t in taus)

    failing = _failing(*_tampered(planar, tmp_path, rescale))
    assert [c.key for c in failing] == ["lyap2"]
    assert "not positive" in failing[0].detail


def test_a_negative_multiplier_is_refused(planar, tmp_path) -> None:
    def negate(data):
        taus = _taus(data)
        _lyap2(data)["exact"]["taus"] = f"{-taus[0]}, {taus[1]}"

    failing = _failing(*_tampered(planar, tmp_path, negate))
    assert [c.key for c in failing] == ["sector_multipliers"]


def test_a_tampered_P_or_margin_breaks_the_row_wise_lmi(planar, tmp_path) -> None:
    def halve_p11(data):
        P = data["matrices"]["P"]["exact"]
        P[0][0] = str(Fraction(P[0][0]) / 2)
        data["matrices"]["P"]["rows"][0][0] = float(Fraction(P[0][0]))  # consistently

    failing = _failing(*_tampered(planar, tmp_path, halve_p11))
    assert [c.key for c in failing] == ["lyap2"]

    def forge_lambda(data):
        # lambda = 10 > 2K breaks the LMI; a negative margin must not hide it
        _lyap2(data)["exact"].update({"lambda": "10", "margin": "-1000", "value": "10"})
        _lyap2(data).update({"margin": -1000.0, "value": 10.0})  # the doubles beside them
        for q in data["constants"]:
            if q["name"] == "lambda":
                q["exact"], q["value"] = "10", 10.0

    failing = _failing(*_tampered(planar, tmp_path, forge_lambda))
    assert [c.key for c in failing] == ["lyap2"]
    assert "negative" in failing[0].detail


def test_a_remainder_in_w_gets_row_wise_w_columns_checked(tmp_path) -> None:
    path, problem, data = _certified(tmp_path, WLOOP)
    entries = [[Fraction(v) for v in row] for row in data["matrices"]["L_rows"]["exact"]]
    truth = [Fraction(3 * 9, 100) + Fraction(1, 5), Fraction(0), Fraction(3, 10)]
    assert len(entries) == 1 and len(entries[0]) == 3  # e, then (r_dot, r_ff)
    for claimed, sup in zip(entries[0], truth, strict=True):
        assert sup <= claimed <= sup * (1 + Fraction(1, 1000))
    report = verify(path, problem)
    assert report.ok, [c for c in report.checks if not c.holds]
    keys = {c.key for c in report.checks}
    assert {"sector_bound", "sector_bound_w", "w_in_box", "lyap2"} <= keys

    data["matrices"]["L_rows"]["exact"][0][2] = "3/20"  # half of sup |d phi / d r_ff| = b
    data["matrices"]["L_rows"]["rows"][0][2] = 0.15  # consistently: the re-bound rejects it
    forged = tmp_path / "forged.json"
    forged.write_text(json.dumps(data))
    failing = _failing(forged, problem)
    assert [c.key for c in failing] == ["sector_bound_w"]
    assert "Lw[0,1]" in failing[0].detail and "0.3" in failing[0].detail


def test_a_row_wise_negative_verdict_is_confirmed(tmp_path) -> None:
    # alpha = 5 > 2K = 4 = -2 max Re eig(A): no decay rate above alpha exists
    problem = tmp_path / "problem.yaml"
    problem.write_text(PLANAR_ROWS.replace("alpha: 0.5", "alpha: 5"))
    cert = certify(load_problem(problem))
    assert cert.status == "not_certified"
    assert not cert.condition("decay_above_alpha").holds
    path = tmp_path / "certificate.json"
    path.write_text(cert.to_json())
    report = verify(path, problem)
    assert report.negative and report.ok, [c for c in report.checks if not c.holds]
    checks = {c.key: c for c in report.checks}
    assert (
        checks["decay_above_alpha"].holds
        and "confirmed exactly" in checks["decay_above_alpha"].detail
    )
    assert main(["verify", str(path), str(problem)]) == 1  # exit 0 only for a guarantee
