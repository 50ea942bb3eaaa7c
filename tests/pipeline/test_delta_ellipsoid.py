"""delta when d depends on a FOM state outside pi(x): bounded over Y_c x {z'Pz <= beta_cap}.

The shipped problem problems/drag_double_integrator.yaml has d = cd v^2 with v = kappa(y) + e
(e = v - r, the error coordinate), so over y in Y_cbar and P e^2 <= beta_cap

    sup |d| = cd max(sup kappa + w, w - inf kappa)^2,    w = sqrt(beta_cap (P^-1)_11),

computed here from the certificate's exact P and beta_cap and a dense sampling of kappa over
Y_cbar (the filter's own expression, evaluated in floats: no bounder involved).
"""

from __future__ import annotations

import json
import math
import re
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp

from romsynth.filters.problem import problem_filter
from romsynth.pipeline.certify import certify
from romsynth.spec import load_problem, load_problem_text
from romsynth.verify import verify

from helpers import PROBLEMS

PROBLEM = PROBLEMS / "drag_double_integrator.yaml"
TEXT = PROBLEM.read_text()
CD = 0.1  # the problem's drift coefficient


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    cert = certify(load_problem(PROBLEM))
    path = tmp_path_factory.mktemp("ddi") / "certificate.json"
    path.write_text(cert.to_json())
    return cert, path


def _exact(cert, name: str) -> Fraction:
    return Fraction(cert.constant(name).exact)


def _analytic_delta(cert) -> tuple[float, float]:
    """(sup |d| over Y_cbar x {P e^2 <= beta_cap}, the half-width w), independently."""
    problem = load_problem(PROBLEM)
    rom_filter = problem_filter(problem)
    kappa = sp.lambdify(problem.rom.states, rom_filter.kappa[0], "numpy")
    h = sp.lambdify(problem.rom.states, rom_filter.h, "numpy")
    cbar = float(_exact(cert, "cbar"))
    ys = np.linspace(-0.5, 2.5, 300001)  # the workspace Y
    ys = ys[h(ys) >= -cbar]  # Y_cbar: both sides of the obstacle, its centre excluded
    k = np.asarray(kappa(ys), dtype=float)
    assert np.all(np.isfinite(k))
    P = Fraction(cert.matrices.P.exact[0][0])
    w = math.sqrt(float(_exact(cert, "beta_cap") / P))  # (P^-1)_11 = 1/P for one coordinate
    return CD * max(k.max() + w, w - k.min()) ** 2, w


def test_drag_problem_is_certified_with_the_analytic_delta(written) -> None:
    cert, _ = written
    assert cert.status == "certified", cert.summary
    delta = cert.constant("delta")
    assert delta.label == "interval"
    assert "ellipsoid z'Pz <= beta_cap, exact rational map" in delta.how
    assert "bounding box" in delta.how  # the box bound is reported beside it
    analytic, w = _analytic_delta(cert)
    assert analytic * (1 - 1e-9) <= delta.value <= 1.01 * analytic  # sound, and within 1 %
    assert delta.lower is not None and delta.lower <= analytic * (1 + 1e-9)
    assert delta.ratio is not None and delta.ratio >= 1
    # the bound over the box |e| <= sqrt(beta_cap (P^-1)_11) has the same supremum here (one
    # error coordinate: the ellipsoid is an interval); both are sound bounds that stop within
    # the bounder's relative tolerance (1 %) of it, at points that depend on the time budget,
    # so neither is always the smaller one
    condition = cert.condition("bound_delta")
    assert condition.holds and condition.label == "interval"
    box = float(Fraction(condition.exact["box_bound"]))
    assert analytic * (1 - 1e-9) <= box <= 1.01 * analytic
    assert delta.value <= box * 1.01
    assert box <= CD * (0.9 + w) ** 2  # |kappa| < 0.9 on the workspace
    # Omega_beta lies in the set over which delta was bounded
    assert _exact(cert, "beta") <= _exact(cert, "beta_cap")
    assert cert.condition("beta_within_cap").holds
    assert Fraction(condition.exact["beta_cap"]) == _exact(cert, "beta_cap")


def test_verify_accepts_the_drag_certificate(written) -> None:
    _, path = written
    report = verify(path, PROBLEM)
    assert report.ok, [c for c in report.checks if not c.holds]
    checks = {c.key: c for c in report.checks}
    assert "beta_cap" in checks["bound_delta"].detail and checks["beta_within_cap"].holds


def _tampered(path, tmp_path, name: str, factor: Fraction):
    data = json.loads(path.read_text())
    for q in data["constants"]:
        if q["name"] == name:
            value = Fraction(q["exact"]) * factor
            q["exact"], q["value"] = f"{value.numerator}/{value.denominator}", float(value)
            q["lower"] = None if q.get("lower") is None else min(q["lower"], float(value))
            q["ratio"] = None if q["lower"] is None else q["value"] / q["lower"]
    for c in data["conditions"]:  # and every copy, so that only the mathematics can reject
        if name in c["exact"]:
            c["exact"][name] = f"{value.numerator}/{value.denominator}"
        if c["key"] == f"bound_{name}":
            c["exact"]["value"], c["value"] = c["exact"][name], float(value)
    out = tmp_path / "tampered.json"
    out.write_text(json.dumps(data))
    return verify(out, PROBLEM)


def test_verify_rejects_a_halved_delta(written, tmp_path) -> None:
    _, path = written
    report = _tampered(path, tmp_path, "delta", Fraction(1, 2))
    assert not report.ok
    failing = {c.key: c for c in report.checks if not c.holds}
    # c, wbar and iota are rebuilt from delta: a halved delta is refused there, before the
    # re-bound (tests/verify/test_verify_independent.py reaches the re-bound with a consistent
    # certificate written by a broken bounder)
    assert {"bound_delta", "inflation", "wbar"} & set(failing), list(failing)


def test_verify_rejects_a_beta_cap_below_beta(written, tmp_path) -> None:
    _, path = written
    report = _tampered(path, tmp_path, "beta_cap", Fraction(1, 2))
    failing = [c.key for c in report.checks if not c.holds]
    assert not report.ok and "beta_within_cap" in failing, failing


def _replace(text: str, old: str, new: str) -> str:
    assert old in text, f"{old!r} not in the problem"
    return text.replace(old, new)


def _without_bounds(text: str) -> str:
    """The default coordinate z = v - r, with no bound: no beta_max."""
    out = re.sub(r"  error_coordinates:\n    - \{name: e, expr: v - r, bound: 0\.5\}.*\n", "", text)
    assert out != text
    return out


def test_no_cap_closes_is_a_plain_not_certified() -> None:
    """No coordinate bounds (no beta_max) and a strong drift: every trial cap fails."""
    text = _replace(_without_bounds(TEXT), "  cd: 0.1 ", "  cd: 10 ")
    cert = certify(load_problem_text(text, "strong_drag.yaml"))
    assert cert.status == "not_certified"
    fixed = cert.condition("beta_fixed_point")
    assert fixed is not None and not fixed.holds
    assert "delta not bounded over any Omega_beta" in fixed.detail
    assert "beta_cap = " in fixed.detail and "the fixed point needs beta >= " in fixed.detail
    assert "beta_within_cap" not in {c.key for c in cert.conditions}


def test_a_state_outside_pi_and_z_is_a_plain_not_certified() -> None:
    """d = cd q^2 with q in neither pi nor z: no x = Phi(y, z, r), so no delta over Omega_beta."""
    text = _replace(
        TEXT,
        "  states: [p, v]\n  inputs: [a]\n  dynamics: [v + cd*v**2, a]",
        "  states: [p, v, q]\n  inputs: [a]\n  dynamics: [v + cd*q**2, a, -q]",
    )
    text = _replace(text, "  point: [0, 0.3] ", "  point: [0, 0.3, 0.1] ")
    cert = certify(load_problem_text(text, "hidden_state.yaml"))
    assert cert.status == "not_certified"
    bound = cert.condition("bound_delta")
    assert bound is not None and not bound.holds
    assert "d depends on q" in bound.title and "x = Phi(y, z, r)" in bound.title


def test_without_bounds_the_cap_comes_from_below() -> None:
    """No beta_max: beta_cap = 2 x the smallest level the fixed point and the start accept."""
    cert = certify(load_problem_text(_without_bounds(TEXT), "unbounded.yaml"))
    assert cert.status == "certified", cert.summary
    assert _exact(cert, "beta") <= _exact(cert, "beta_cap")
    assert "the smallest level" in cert.constant("beta").how
