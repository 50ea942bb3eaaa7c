"""Forged certificates that respect every twin and every sentence still fail verify.

A forger who edits a constant consistently (its double, its exact twin, every copy of it
in a condition, and the sentences built on it) must still be stopped by the hypothesis
of Theorem 2 or Definition 1 the edit breaks, named in the failing check.
"""

from __future__ import annotations

import json
from fractions import Fraction

import pytest

from romsynth.certificate import explain
from romsynth.cli import main
from romsynth.core.errors import ProblemError
from romsynth.pipeline.certify import CertifyOptions, certify
from romsynth.spec import load_problem
from romsynth.verify import verify

from helpers import PROBLEMS

DRIFT = PROBLEMS / "current_drift.yaml"  # sigma declared, delta > 0, gamma > 0, c > 0


@pytest.fixture(scope="module")
def drift() -> dict:
    cert = certify(load_problem(DRIFT), CertifyOptions())
    assert cert.status == "certified", cert.summary
    data = json.loads(cert.to_json())
    assert _get(data, "c") > 0 and _get(data, "gamma") > 0 and _get(data, "sigma") > 0
    return data


#: conditions whose value is a copy of a constant
_VALUE_OF = {
    "lyap2": "lambda",
    "lyap1": "rho",
    "gain_condition": "lambda",
    "beta_fixed_point": "beta",
    "region_closure": "c",
}


def _get(data: dict, name: str) -> Fraction:
    return Fraction(next(q["exact"] for q in data["constants"] if q["name"] == name))


def _text(value: Fraction) -> str:
    return f"{value.numerator}/{value.denominator}"


def _forge(data: dict, **values: Fraction) -> dict:
    """Set constants consistently: double, twin, copies in conditions, and the guarantee."""
    out = json.loads(json.dumps(data))
    for name, value in values.items():
        for q in out["constants"]:
            if q["name"] == name:
                q["exact"], q["value"] = _text(value), float(value)
        for c in out["conditions"]:
            if name in c["exact"]:
                c["exact"][name] = _text(value)
            if _VALUE_OF.get(c["key"]) == name:
                c["exact"]["value"], c["value"] = _text(value), float(value)
    if "c" in values and values["c"] >= 0:
        out["guarantee"] = explain.guarantee_sentence(values["c"])
    elif "c" in values:  # a matching sentence for a negative c: "h >= 0.01"
        out["guarantee"] = f"h(pi(x(t))) >= {float(-values['c']):.6g} for all t >= 0"
    return out


def _rejected(tmp_path, data: dict, *keys: str) -> None:
    path = tmp_path / "certificate.json"
    path.write_text(json.dumps(data))
    report = verify(path, DRIFT)
    failing = [c for c in report.checks if not c.holds]
    assert not report.ok
    named = {c.key for c in failing} | {c.field for c in failing}
    assert set(keys) & named, [(c.key, c.field, c.detail) for c in failing]
    assert main(["verify", str(path), str(DRIFT)]) == 1


def test_the_untouched_certificate_verifies(drift, tmp_path) -> None:
    path = tmp_path / "certificate.json"
    path.write_text(json.dumps(drift))
    assert verify(path, DRIFT).ok


def test_negative_mu(drift, tmp_path) -> None:
    # mu < 0 makes the gain condition trivially true and c negative: Theorem 2 needs mu > 0
    mu = -_get(drift, "mu")
    c = (_get(drift, "iota") / mu + _get(drift, "sigma") * _get(drift, "delta") ** 2 / 4) / 1
    _rejected(tmp_path, _forge(drift, mu=mu, c=c), "hypothesis_mu", "constants[mu]")


def test_zero_mu(drift, tmp_path) -> None:
    _rejected(tmp_path, _forge(drift, mu=Fraction(0)), "hypothesis_mu", "constants[mu]")


@pytest.mark.parametrize("rho", [Fraction(0), Fraction(-1)])
def test_non_positive_rho(drift, tmp_path, rho) -> None:
    _rejected(tmp_path, _forge(drift, rho=rho), "hypothesis_rho", "constants[rho]")


@pytest.mark.parametrize("sigma", [Fraction(0), Fraction(-10)])
def test_non_positive_sigma(drift, tmp_path, sigma) -> None:
    _rejected(tmp_path, _forge(drift, sigma=sigma), "hypothesis_sigma", "constants[sigma]")


def test_negative_c_with_a_matching_guarantee(drift, tmp_path) -> None:
    _rejected(tmp_path, _forge(drift, c=Fraction(-1, 100)), "hypothesis_c", "constants[c]")


def test_smaller_c_with_a_matching_guarantee(drift, tmp_path) -> None:
    # c is rebuilt from the exact values, never taken from the file
    c = _get(drift, "c") / 2
    _rejected(tmp_path, _forge(drift, c=c), "inflation", "constants[c]")


def test_iota_below_gamma_wbar_squared(drift, tmp_path) -> None:
    iota = _get(drift, "gamma") * _get(drift, "wbar") ** 2 * Fraction(99, 100)
    _rejected(tmp_path, _forge(drift, iota=iota), "iota", "constants[iota]")


def test_lambda_below_alpha(drift, tmp_path) -> None:
    _rejected(tmp_path, _forge(drift, **{"lambda": Fraction(1, 2)}), "lyap2", "gain_condition")


def test_negative_gamma(drift, tmp_path) -> None:
    _rejected(tmp_path, _forge(drift, gamma=Fraction(-1)), "hypothesis_gamma", "constants[gamma]")


def test_beta_at_the_fixed_point(drift, tmp_path) -> None:
    # beta = iota/lambda exactly: Definition 1 needs beta > iota/lambda strictly
    beta = _get(drift, "iota") / _get(drift, "lambda")
    _rejected(tmp_path, _forge(drift, beta=beta), "beta_fixed_point", "wbar", "constants[wbar]")


def test_declared_alpha_differs(drift, tmp_path) -> None:
    _rejected(tmp_path, _forge(drift, alpha=Fraction(1, 2)), "declared_gains", "constants[alpha]")


def test_an_unknown_constant(drift, tmp_path, capsys) -> None:
    """A constant no module owns (romsynth.certificate.constants) is refused on reading:
    exit 2, naming the file, the field and the names a certificate may state."""
    data = json.loads(json.dumps(drift))
    data["constants"].append(dict(data["constants"][0], name="kappa_max"))
    path = tmp_path / "certificate.json"
    path.write_text(json.dumps(data))
    index = len(data["constants"]) - 1
    expected = rf"constants\[{index}\]\.name: expected 'lambda_sup', 'L'.*kappa_max"
    with pytest.raises(ProblemError, match=expected):
        verify(path, DRIFT)
    assert main(["verify", str(path), str(DRIFT)]) == 2
    assert "certificate.json" in capsys.readouterr().err


def test_a_condition_relabelled_as_symbolic(drift, tmp_path) -> None:
    data = json.loads(json.dumps(drift))
    for c in data["conditions"]:
        if c["key"] == "bound_delta":
            c["label"] = "symbolic"  # an interval bound claimed as an exact proof
    _rejected(tmp_path, data, "labels", "conditions[bound_delta].label")


def test_a_missing_condition(drift, tmp_path) -> None:
    data = json.loads(json.dumps(drift))
    data["conditions"] = [c for c in data["conditions"] if c["key"] != "start_in_W"]
    _rejected(tmp_path, data, "conditions_complete", "conditions")


def test_a_reworded_guarantee(drift, tmp_path) -> None:
    data = json.loads(json.dumps(drift))
    data["guarantee"] = "h(pi(x(t))) >= 0 for all t >= 0 (no inflation: c = 0)"
    _rejected(tmp_path, data, "guarantee")


def test_a_reworded_scope(drift, tmp_path) -> None:
    data = json.loads(json.dumps(drift))
    data["scope"] = "for every start state"
    _rejected(tmp_path, data, "scope")


def test_a_quoted_number_changed_in_prose(drift, tmp_path) -> None:
    data = json.loads(json.dumps(drift))
    for c in data["conditions"]:
        if c["key"] == "start_in_W":
            c["detail"] = c["detail"].replace("B(x0) + c >= ", "B(x0) + c >= 9")
    _rejected(tmp_path, data, "prose_numbers", "conditions[start_in_W].detail")


def test_the_guarantee_rounds_c_up() -> None:
    # 0.1234564 shown as 0.123456 would claim more than was proved
    assert explain.guarantee_sentence(Fraction(1234564, 10**7)) == (
        "h(pi(x(t))) >= -0.123457 for all t >= 0"
    )
    assert explain.round_up(Fraction(1, 3), 3) == Fraction(334, 1000)
    assert explain.round_down(Fraction(1, 3), 3) == Fraction(333, 1000)
