"""The nominal run: its record says where it went, and the verdict says when it left Y."""

from __future__ import annotations

import pytest

from romsynth.filters.problem import problem_filter
from romsynth.interface.synthesis import with_interface
from romsynth.simulation.closed_loop import build_closed_loop
from romsynth.spec.build import load_problem, load_problem_text
from romsynth.validation.goal import goal_tolerance, nominal_record

from helpers import PROBLEMS, SHIPPED, validated

#: Shipped problems that do not certify (their nominal run is not a certified design).
NOT_CERTIFIED = {"quadrotor"}


def _nominal(problem):
    problem = with_interface(problem)
    loop = build_closed_loop(problem, problem_filter(problem))
    return nominal_record(problem, loop, 10.0)


CERTIFIED = [p for p in SHIPPED if p.stem not in NOT_CERTIFIED]


@pytest.mark.parametrize("path", CERTIFIED, ids=lambda p: p.stem)
def test_every_shipped_certified_problem_reaches_its_goal_inside_y(path) -> None:
    problem = load_problem(path)
    assert problem.start.goal is not None, "a shipped problem declares the goal it steers to"
    record = _nominal(problem)
    assert not record["left_workspace"], record
    assert record["reached_goal"], record
    assert record["goal_distance"] <= goal_tolerance(problem)


def test_a_nominal_run_that_leaves_y_says_so_in_the_record_and_the_status_sentence() -> None:
    # the goal moved beyond the face y1 = 5 of Y: the nominal run must leave Y on its way
    text = (PROBLEMS / "double_integrator.yaml").read_text()
    text = text.replace("xg: 4 ", "xg: 9 ")
    if "goal:" not in text:
        text = text.replace("start:\n", "start:\n  goal: [xg, yg]\n  horizon: 20\n", 1)
    cert = validated(load_problem_text(text, "leaves.yaml"))
    assert cert.status == "certified"
    nominal = cert.validation.nominal
    assert nominal.left_workspace and nominal.left_at is not None and nominal.end[0] >= 5 - 1e-6
    assert nominal.reached_goal is False
    assert f"The nominal run left the workspace Y at t = {nominal.left_at:.4g} s" in cert.summary
    assert "after leaving Y the guarantee says nothing" in cert.summary
