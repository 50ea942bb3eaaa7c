"""The guarantee's scope (Y invariant by first exit) and strength (depth of each constraint)."""

from __future__ import annotations

import math
from fractions import Fraction

import pytest

from romsynth.certificate import explain
from romsynth.filters.problem import problem_filter
from romsynth.spec.build import load_problem, load_problem_text
from romsynth.theorem.scope import invariance_of, strength_level, strength_of

from helpers import PROBLEMS

DI = PROBLEMS / "double_integrator.yaml"


def _disc_problem(radius: str = "0.5", centre: str = "2"):
    text = DI.read_text().replace("ro: 0.5 ", f"ro: {radius} ").replace("xo: 2 ", f"xo: {centre} ")
    return load_problem_text(text, "disc.yaml")


def test_the_level_rule_on_its_thresholds() -> None:
    half = Fraction(1, 2)
    assert strength_level(Fraction(58, 100), (half,)) == "vacuous"  # c = 0.58 >= depth 0.5
    assert strength_level(half, (half,)) == "vacuous"
    assert strength_level(Fraction(1, 4), (half,)) == "weak"  # exactly half the depth
    assert strength_level(Fraction(1, 4) - Fraction(1, 10**9), (half,)) == "strong"
    assert strength_level(Fraction(1, 10), (half, Fraction(1, 8))) == "weak"  # one shallow one
    # a constraint that holds on all of Y (depth <= 0) counts for vacuous, not for weak
    assert strength_level(Fraction(0), (Fraction(-1),)) == "vacuous"
    assert strength_level(Fraction(1, 100), (Fraction(-1), half)) == "strong"


def test_a_disc_depth_is_its_radius_squared_and_its_clearance_is_exact() -> None:
    p = _disc_problem()
    ws = p.certificate.workspace
    strong = strength_of(p.safety.constraints, ws, Fraction(1, 40))
    (d,) = strong.depths
    assert d.depth_lower == Fraction(1, 4)  # h = -r^2 at the centre (2, 0), exactly
    assert d.witness == (Fraction(2), Fraction(0))
    assert d.depth_upper == pytest.approx(0.25, abs=1e-6) and d.depth_upper >= 0.25
    assert strong.level == "strong"
    assert d.clearance.radius == 0.5
    assert d.clearance.clearance_radius == pytest.approx(math.sqrt(0.25 - 0.025), abs=1e-6)
    assert d.clearance.clearance_radius <= math.sqrt(0.25 - 0.025)  # rounded down
    weak = strength_of(p.safety.constraints, ws, Fraction(15, 100))
    assert weak.level == "weak"
    vacuous = strength_of(p.safety.constraints, ws, Fraction(58, 100))
    assert vacuous.level == "vacuous" and vacuous.depths[0].clearance.clearance_radius is None


def test_a_disc_whose_centre_is_outside_y_is_only_as_deep_as_y_lets_it_be() -> None:
    # centre at y1 = 5.3, 0.3 beyond Y's face y1 = 5: min over Y of h = 0.3^2 - 0.5^2 = -0.16
    p = _disc_problem(centre="5.3")
    (d,) = strength_of(p.safety.constraints, p.certificate.workspace, Fraction(1, 10)).depths
    assert d.depth_lower == Fraction(16, 100)
    assert strength_level(Fraction(1, 10), (d.depth_lower,)) == "weak"  # 0.1 >= 0.08


def test_the_vacuous_and_weak_words_name_the_numbers() -> None:
    p = _disc_problem()
    record = strength_of(p.safety.constraints, p.certificate.workspace, Fraction(58, 100))
    from romsynth.certificate.subrecords import StrengthRecord, typed

    words = explain.strength_clause(typed(StrengthRecord, record.record()))
    assert words.startswith("vacuous: c = 0.58 is at least the depth of every constraint")
    assert "says nothing" in words
    sentence = explain.certified_sentence(typed(StrengthRecord, record.record()), None, False)
    assert sentence.startswith("Certified (vacuous: ")


def test_y_faces_in_the_composition_prove_invariance_and_a_lone_disc_does_not() -> None:
    walls = load_problem(PROBLEMS / "variants" / "double_integrator_walls.yaml")
    proved = invariance_of(problem_filter(walls).h, walls.certificate.workspace, Fraction(0))
    assert proved.proved and len(proved.faces) == 4
    assert all(f.sup_h < 0 for f in proved.faces)
    assert explain.scope_sentence(proved) == explain.SCOPE_INVARIANT
    lone = load_problem(DI)
    kept = invariance_of(problem_filter(lone).h, lone.certificate.workspace, Fraction(0))
    assert not kept.proved
    sentence = explain.scope_sentence(kept)
    assert sentence.startswith(explain.SCOPE_WHILE_IN_Y + " (not proved to stay in Y: on the face")
    assert f"reaches up to {kept.worst.sup_h:.6g}" in sentence  # the clashing number
    assert kept.worst.sup_h >= 0  # the disc's h is positive far from it: it cannot prove it
