"""Irrational constants (a gain sqrt(10), alpha = sqrt(2)) are handled exactly (issue #21, 1b).

Known numbers: the double integrator's error dynamics with the interface gain K are
edot = -K e (+ w), so A = -K I and the supremum of the decay rates of V = e'Pe is exactly
2 K; with K = sqrt(10) the sweep's upper end is 2 sqrt(10). Every exact check on such a
problem is either exact in rationals (the entries it reads are rational) or proves its
inequality for the whole rational enclosure of the irrational entries; a check that
ignored the enclosure's radius would pass where the true matrix fails, which the unit
tests below construct.
"""

from __future__ import annotations

import json
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp

import romsynth
from romsynth.bounds.compiler import constant_interval
from romsynth.core import enclosed, exact
from romsynth.routes.lmi import decay_supremum
from romsynth.spec.expressions import exact_constant
from romsynth.theorem.gains import Gains
from romsynth.verify import verify

from helpers.exact_fields import ROOT

DI = ROOT / "problems" / "double_integrator.yaml"


# ----------------------------------------------------------------------------- units
def test_constant_interval_is_a_rigorous_enclosure():
    lo, hi = constant_interval(sp.sqrt(10))
    assert lo < hi and lo * lo < 10 < hi * hi and hi - lo < Fraction(1, 10**70)
    lo, hi = constant_interval(sp.pi / 4)
    assert sp.Rational(lo) < sp.pi / 4 < sp.Rational(hi) and hi - lo < Fraction(1, 10**70)
    assert constant_interval(sp.Rational(3, 7)) == (Fraction(3, 7), Fraction(3, 7))


def test_an_ignored_radius_would_lie_and_the_accounted_one_does_not():
    """M = [[sqrt(2) - 1.55]] with a deliberately wide enclosure sqrt(2) in [1, 2]: the
    midpoint 1.5 - 1.55 < 0 passes, but 2 - 1.55 > 0, so M <= 0 is not proved."""
    wide = enclosed.enclosed(sp.Matrix([[sp.sqrt(2) - sp.Rational(155, 100)]]), lambda v: (
        Fraction(1) - Fraction(155, 100), Fraction(2) - Fraction(155, 100)))  # fmt: skip
    assert wide.mid == [[Fraction(-1, 20)]] and wide.spread() == Fraction(1, 2)
    midpoint_only = exact.prove_negative_semidefinite_with_margin(wide.mid)
    assert midpoint_only.holds  # what a check without the radius would say
    assert not exact.prove_negative_semidefinite_with_margin(wide.mid, wide.spread()).holds
    tight = enclosed.enclosed(sp.Matrix([[sp.sqrt(2) - sp.Rational(155, 100)]]), constant_interval)
    proof = exact.prove_negative_semidefinite_with_margin(tight.mid, tight.spread())
    assert proof.holds and 0 < tight.spread() < Fraction(1, 10**70)
    assert Fraction(135, 1000) < proof.margin <= Fraction(1358, 10000)  # 1.55 - sqrt 2 = 0.1358


def test_enclosed_products_cover_the_true_product():
    A = sp.Matrix([[-sp.sqrt(10), 1], [0, -sp.pi / 4]])
    Ae = enclosed.enclosed(A, constant_interval)
    P = [[Fraction(2), Fraction(1, 3)], [Fraction(1, 3), Fraction(1)]]
    top = Ae.T @ enclosed.point(P) + enclosed.point(P) @ Ae
    true = A.T * sp.Matrix(P) + sp.Matrix(P) * A
    for i in range(2):
        for j in range(2):
            gap = abs(sp.N(true[i, j] - sp.Rational(top.mid[i][j]), 100))
            assert gap <= sp.Rational(top.radius[i][j]) and top.radius[i][j] > 0


@pytest.mark.parametrize(
    ("A", "top"),
    [
        (-sp.sqrt(10) * sp.eye(2), 2 * sp.sqrt(10)),
        (sp.Matrix([[0, 1], [-2, -3]]), sp.Integer(2)),  # eigenvalues -1, -2
        (sp.Matrix([[-1, 5], [-5, -1]]), sp.Integer(2)),  # -1 +- 5i
        (sp.Matrix([[-sp.sqrt(2), 1], [0, -sp.pi / 4]]), sp.pi / 2),
    ],
)
def test_decay_supremum_is_exact(A, top):
    value, number = decay_supremum(A)
    assert value is not None and sp.simplify(value - top) == 0
    assert number == pytest.approx(float(top), rel=1e-15)


def test_decay_supremum_without_a_closed_form_says_so():
    value, number = decay_supremum(sp.Matrix([[0, 1, 0], [0, 0, 1], [-1, -3, -4]]))
    assert value is None and number == pytest.approx(0.8521009642952128, rel=1e-12)


def test_irrational_gains_take_their_conservative_ends():
    a, e, s = constant_interval(sp.sqrt(2)), constant_interval(sp.pi), constant_interval(sp.E)
    gains = Gains(a, e, s)
    rho, lam, mu, iota, delta = Fraction(1), Fraction(8), Fraction(1), Fraction(1, 10), Fraction(1)
    true_mu_max = 4 * rho * (lam - sp.sqrt(2)) / sp.pi
    assert sp.Rational(gains.mu_max(rho, lam)) < true_mu_max  # a smaller mu is allowed
    true_margin = lam - sp.sqrt(2) - sp.pi * mu / 4
    assert sp.Rational(gains.gain_margin(rho, lam, mu)) < true_margin
    true_c = (sp.E * delta**2 / 4 + iota / mu) / sp.sqrt(2)
    assert sp.Rational(gains.inflation(mu, iota, delta)) > true_c  # c' >= c stays valid
    assert not gains.exact and Gains((a[1], a[1]), (e[1], e[1]), None).exact


# -------------------------------------------------------------------------- pipeline
def _variant(tmp_path, name: str, old: str, new: str):
    text = DI.read_text()
    assert old in text
    path = tmp_path / f"{name}.yaml"
    path.write_text(text.replace(old, new))
    return path


@pytest.fixture(scope="module")
def sqrt_gain(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sqrt_gain")
    path = _variant(folder, "di_sqrt10", "  K: 4 ", "  K: sqrt(10) ")
    result = romsynth.certify(path, folder / "out", validate=False, code=False, report=False)
    data = json.loads((folder / "out" / "certificate.json").read_text())
    return path, folder / "out" / "certificate.json", data, result


def test_a_gain_sqrt10_certifies(sqrt_gain):
    _, _, data, _ = sqrt_gain
    assert data["status"] == "certified"
    assert data["matrices"]["A"]["exact"] == [["-sqrt(10)", "0"], ["0", "-sqrt(10)"]]


def test_the_sweep_upper_end_is_exactly_2_sqrt10(sqrt_gain):
    _, _, data, _ = sqrt_gain
    sup = next(q for q in data["constants"] if q["name"] == "lambda_sup")
    assert sup["label"] == "symbolic" and sup["exact"] == "2*sqrt(10)"
    assert sp.simplify(exact_constant(sup["exact"]) - 2 * sp.sqrt(10)) == 0
    lambdas = [Fraction(p["lambda"]) for p in data["sweep"]]
    assert max(lambdas) < 2 * sp.sqrt(10)
    assert max(lambdas) > sp.Rational(99998, 100000) * 2 * sp.sqrt(10)  # the grid reaches it


def test_every_exact_check_is_rational_or_accounts_for_its_enclosure(sqrt_gain):
    _, _, data, _ = sqrt_gain
    conditions = {c["key"]: c for c in data["conditions"]}
    lyap2 = conditions["lyap2"]
    spread = Fraction(lyap2["exact"]["enclosure_spread"])
    assert 0 < spread < Fraction(1, 10**60) and "rational enclosure" in lyap2["detail"]
    assert "enclosure_spread" not in conditions["lyap1"]["exact"]  # C is rational: plain
    lam = Fraction(next(q for q in data["constants"] if q["name"] == "lambda")["exact"])
    assert lam < 2 * sp.sqrt(10)  # the checked decay rate is below the supremum, exactly


def test_verify_accepts_the_sqrt10_certificate_and_refuses_a_changed_entry(sqrt_gain, tmp_path):
    problem, cert, data, _ = sqrt_gain
    assert verify(cert, problem).ok
    forged = json.loads(json.dumps(data))
    forged["matrices"]["A"]["exact"][0][0] = "-sqrt(11)"
    forged["matrices"]["A"]["rows"][0][0] = float(-sp.sqrt(11))
    path = tmp_path / "forged.json"
    path.write_text(json.dumps(forged))
    assert not verify(path, problem).ok
    forged = json.loads(json.dumps(data))
    sup = next(q for q in forged["constants"] if q["name"] == "lambda_sup")
    sup["exact"], sup["value"] = "2*sqrt(11)", float(2 * sp.sqrt(11))
    path.write_text(json.dumps(forged))
    assert not verify(path, problem).ok


def test_an_irrational_alpha_certifies_with_a_conservative_mu_and_verify_accepts(tmp_path):
    path = _variant(tmp_path, "di_alpha", "  alpha: 1\n", "  alpha: sqrt(2)\n")
    romsynth.certify(path, tmp_path / "out", validate=False, code=False, report=False)
    data = json.loads((tmp_path / "out" / "certificate.json").read_text())
    assert data["status"] == "certified"
    values = {q["name"]: q["exact"] for q in data["constants"]}
    assert values["alpha"] == "sqrt(2)"
    lam, mu, eps = (Fraction(values[k]) for k in ("lambda", "mu", "epsilon"))
    margin = sp.Rational(lam) - sp.sqrt(2) - sp.Rational(eps * mu) / 4  # rho = 1
    assert margin > 0 and margin < sp.Rational(1, 10**60)  # mu_max at alpha's upper end
    assert verify(tmp_path / "out" / "certificate.json", path).ok


# ------------------------------------------------------------- every field, as a class
VARIANTS = [
    ("obstacle_radius", "  ro: 0.5 ", "  ro: sqrt(2)/3 "),
    ("desired_gain", "  kg: 0.5 ", "  kg: pi/4 "),
    ("filter_tau", "tau: 0.001}", "tau: sqrt(2)/1000}"),
    ("epsilon_sigma", "  epsilon: 20\n", "  epsilon: 20*sqrt(2)\n  sigma: pi\n"),
    ("start_point", "point: [0, 0.2, 0.5, 0]", "point: [0, sqrt(2)/7, 0.5, 0]"),
    ("workspace", "y1: [-1, 5]", "y1: [-1, sqrt(26)]"),
    ("coordinate_bound", "vx - r1, bound: 2}", "vx - r1, bound: sqrt(5)}"),
]


@pytest.mark.parametrize(("name", "old", "new"), VARIANTS, ids=[v[0] for v in VARIANTS])
def test_an_irrational_constant_in_any_field_certifies_and_verifies(name, old, new, tmp_path):
    path = _variant(tmp_path, name, old, new)
    romsynth.certify(path, tmp_path / "out", validate=False, code=False, report=False)
    data = json.loads((tmp_path / "out" / "certificate.json").read_text())
    assert data["status"] == "certified", data["summary"]
    assert verify(tmp_path / "out" / "certificate.json", path).ok


def test_the_workspace_is_rounded_outward_and_the_domain_inward(tmp_path):
    from romsynth.spec import load_problem

    p = load_problem(_variant(tmp_path, "ws", "y1: [-1, 5]", "y1: [-1, sqrt(26)]"))
    upper = p.certificate.workspace.upper[0]
    assert upper.is_Rational and upper > sp.sqrt(26) and upper - sp.sqrt(26) < 1e-70
    p = load_problem(_variant(tmp_path, "d", "vx - r1, bound: 2}", "vx - r1, bound: sqrt(5)}"))
    bound = p.certificate.error_coordinates[0].bound
    assert bound.is_Rational and bound < sp.sqrt(5) and sp.sqrt(5) - bound < 1e-70


def test_an_irrational_mu_is_refused_naming_the_field(tmp_path):
    from romsynth.core.errors import ProblemError
    from romsynth.spec import load_problem

    path = _variant(tmp_path, "mu", "  mu: auto", "  mu: sqrt(2)")
    with pytest.raises(ProblemError, match=r"certificate\.mu: expected a rational number"):
        load_problem(path)


def test_the_sos_route_refuses_irrational_coefficients_in_plain_words(tmp_path):
    text = (ROOT / "problems" / "cubic_damping.yaml").read_text()
    path = tmp_path / "cubic.yaml"
    path.write_text(text.replace("  K: 1 ", "  K: sqrt(2) "))
    result = romsynth.certify(path, tmp_path / "out", validate=False, code=False, report=False)
    assert result.certificate.status == "not_certified"
    failed = [c for c in result.certificate.conditions if not c.holds]
    assert failed[0].key == "linear_error_dynamics" and "-sqrt(2)" in failed[0].detail
    assert "route: lmi or local" in failed[0].detail
    assert verify(tmp_path / "out" / "certificate.json", path).ok


def test_irrational_e_and_c_are_enclosed_in_both_lmis():
    from romsynth.routes.lmi import BoundedRealProgram

    A, E, C = sp.Matrix([[-sp.sqrt(10)]]), sp.Matrix([[sp.sqrt(2)]]), sp.Matrix([[1 / sp.sqrt(3)]])
    answer, check = BoundedRealProgram(A, E, C).solve_checked(1.0)
    assert check is not None and check.holds
    assert 0 < check.lyap2.spread < Fraction(1, 10**60)
    assert 0 < check.lyap1.spread < Fraction(1, 10**60)


def test_p_equal_to_an_irrational_c_squared_is_not_proved_positive():
    """P - C'C = 3 - sqrt(3)^2 = 0 exactly: no margin exists, whatever the midpoint says."""
    from romsynth.routes.lmi import LmiAnswer, check_solution

    answer = LmiAnswer(1.0, 0.0, np.array([[3.0]]), "test", "optimal", 0.0)
    check = check_solution(answer, sp.Matrix([[-5]]), sp.zeros(1, 0), sp.Matrix([[sp.sqrt(3)]]))
    assert check.lyap2.holds and not check.lyap1.holds


def test_simulate_without_alphas_keeps_the_declared_irrational_alpha(tmp_path):
    path = _variant(tmp_path, "di_alpha", "  alpha: 1\n", "  alpha: sqrt(2)\n")
    result = romsynth.simulate(path, horizon=1.0, out=tmp_path / "out")
    (run,) = result.runs
    assert run.alpha == pytest.approx(float(sp.sqrt(2)), rel=1e-15)
    assert run.certificate.constant("alpha").exact == "sqrt(2)"  # not its float's rational


def test_verify_refuses_a_changed_enclosure_record(sqrt_gain, tmp_path):
    problem, _, data, _ = sqrt_gain
    forged = json.loads(json.dumps(data))
    lyap2 = next(c for c in forged["conditions"] if c["key"] == "lyap2")
    del lyap2["exact"]["enclosure_spread"]  # as if the check had read no irrational entry
    path = tmp_path / "forged.json"
    path.write_text(json.dumps(forged))
    report = verify(path, problem)
    assert not report.ok
    assert any(c.key == "lyap2_enclosure" and not c.holds for c in report.checks)
