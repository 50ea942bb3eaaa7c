"""The reviewer's report: the Assumptions section, validation wording (sampled beside
continuous time, the nominal run, tiny margins, skipped validation), the Strength table,
axis units and figures left out because they carry no information.

Certificates are the session fixture's (tests/report/conftest.py), edited with
dataclasses.replace: nothing is certified here.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from romsynth.certificate.records import Condition
from romsynth.report import write_report
from romsynth.report.assumptions import VERIFIED_ROUTES, WORKSPACE_KEY, assumption_rows
from romsynth.report.doc import Table
from romsynth.report.figures import SWEEP_ZERO, barrier_figure, sweep_figure
from romsynth.report.geometry import plane_labels
from romsynth.report.inputs import load_inputs
from romsynth.report.strength import strength_section
from romsynth.report.units import axis_label, rate_label, time_label
from romsynth.report.validation import (
    nominal_sentence,
    result_sentence,
    sampled_heading,
    tiny_margins,
    validation_section,
)
from romsynth.spec import load_problem

from helpers import SHIPPED

ASSUMPTIONS = (
    "continuous-time control",
    "exact state measurement",
    "the FOM as declared",
    "no input limits",
    "pi(x) stays in Y",
    "independent check",
    "route and V",
)


def _inputs(reports, name: str = "double_integrator", **changes):
    """The report inputs of a fixture folder, the certificate edited by ``changes``."""
    folder, _, _, path = reports[name]
    inputs = load_inputs(folder, path)
    if not changes:
        return inputs
    cert = dataclasses.replace(inputs.certificate, **changes)
    return dataclasses.replace(inputs, certificate=cert)


def _rows(inputs) -> dict[str, tuple[str, str]]:
    return {name: (status, sentence) for name, status, sentence in assumption_rows(inputs)}


def _validation(**extra) -> dict:
    record = {
        "runs": 25, "horizon": 10.0, "worst_h_margin": 0.1, "worst_V_margin": 0.2,
        "worst_B_margin": 0.1, "violations": [], "left_workspace": 0,
        "falsifier_evaluations": 0, "falsifier_worst": None, "seconds": 1.0,
        "skipped": None, "notes": [],
    }  # fmt: skip
    record.update(extra)
    return record


SAMPLED = {
    "sample_time": 0.02, "runs": 12, "worst_h_margin": 0.05, "worst_V_margin": 0.1,
    "worst_B_margin": 0.04, "violations": [], "left_workspace": 1, "seconds": 2.0,
}  # fmt: skip


def _written(reports, tmp_path: Path, **changes):
    """write_report of the double integrator's certificate edited by ``changes``."""
    folder, certificate, _, path = reports["double_integrator"]
    copy = tmp_path / "report"
    copy.mkdir()
    (copy / "certificate.json").write_text(dataclasses.replace(certificate, **changes).to_json())
    return write_report(copy, problem_path=path)


# ------------------------------------------------------------------------------ assumptions
@pytest.mark.parametrize("name", [p.stem for p in SHIPPED])
def test_every_report_has_the_assumptions_section(reports, name):
    _, certificate, files, _ = reports[name]
    markdown = files.markdown.read_text(encoding="utf-8")
    html = files.html.read_text(encoding="utf-8")
    assert "## Assumptions" in markdown and 'id="assumptions"' in html
    assert '<a href="#assumptions">' in html
    section = markdown[markdown.index("## Assumptions") : markdown.index("## The problem")]
    for name_ in ASSUMPTIONS:
        assert f"| {name_} |" in section, name_
    assert f"Route {certificate.route}" in section
    assert "(units as declared)" not in markdown and "(units as declared)" not in html


def test_workspace_is_assumed_without_the_invariance_condition(reports):
    inputs = _inputs(reports)
    assert inputs.certificate.condition(WORKSPACE_KEY) is None
    status, sentence = _rows(inputs)["pi(x) stays in Y"]
    assert status == "assumed"
    assert sentence.startswith("Assumed: the guarantee holds only while pi(x) stays in Y.")
    assert inputs.certificate.scope in sentence  # the scope says why it was not proved


@pytest.mark.parametrize(("holds", "expected"), [(True, "proved"), (False, "assumed")])
def test_workspace_invariance_decides_proved_or_assumed(reports, holds, expected):
    base = _inputs(reports).certificate
    invariance = Condition(
        WORKSPACE_KEY, "h below -c on the boundary of Y", "first exit", holds, "interval",
        value=0.5, margin=0.5 if holds else -0.5, detail="on the face y1 = 5",
    )  # fmt: skip
    inputs = _inputs(reports, conditions=base.conditions + (invariance,))
    status, sentence = _rows(inputs)["pi(x) stays in Y"]
    assert status == expected
    assert WORKSPACE_KEY in sentence
    assert sentence.startswith("pi(x(t)) stays in the workspace Y: proved") is holds
    assert sentence.startswith("Assumed: the guarantee holds only while") is not holds


def test_the_sample_time_names_the_sampled_validation(reports):
    inputs = _inputs(reports, validation=_validation(sampled=SAMPLED))
    interface = dataclasses.replace(inputs.problem.problem.interface, sample_time=0.02)
    problem = dataclasses.replace(inputs.problem.problem, interface=interface)
    view = dataclasses.replace(inputs.problem, problem=problem)
    inputs = dataclasses.replace(inputs, problem=view)
    status, sentence = _rows(inputs)["continuous-time control"]
    assert "assumes continuous time" in sentence and "T = 0.02 s" in sentence
    assert "no violation beyond the tolerance in 12 runs" in sentence
    plain = _rows(_inputs(reports))["continuous-time control"][1]
    assert "without delay" in plain


def test_route_and_verify_rows(reports):
    rows = _rows(_inputs(reports))
    assert "z'Pz" in rows["route and V"][1]
    assert "shares" in rows["independent check"][1] and "parser" in rows["independent check"][1]
    empirical = _rows(_inputs(reports, route="empirical"))
    assert "evidence" in empirical["route and V"][1]
    assert "does not re-check" in empirical["independent check"][1]


def test_verified_routes_are_those_verify_handles():
    from romsynth.verify.checker import PROOFS

    assert set(VERIFIED_ROUTES) == set(PROOFS)


# ------------------------------------------------------------------------------ units
def test_axis_labels_carry_declared_units_only(reports):
    problem = dataclasses.replace(
        load_problem(next(p for p in SHIPPED if p.stem == "double_integrator")), units=()
    )
    assert time_label(problem) == "t" and rate_label("alpha", problem) == "alpha"
    assert time_label(None) == "t" and rate_label("lambda", None) == "lambda"
    declared = dataclasses.replace(problem, units=(("t", "s"), ("px", "m"), ("y2", "km")))
    assert time_label(declared) == "t (s)"
    assert rate_label("alpha", declared) == "alpha (1/s)"
    assert rate_label("lambda", declared) == "lambda (1/s)"
    assert axis_label("y1", declared) == "y1" and axis_label("y2", declared) == "y2 (km)"
    assert plane_labels(declared) == ("y1 = px (m)", "y2 = py (km)")
    assert plane_labels(problem) == ("y1 = px", "y2 = py")


# ------------------------------------------------------------------------------ figures
def test_an_all_zero_gamma_sweep_is_left_out_with_its_sentence(reports):
    inputs = _inputs(reports)
    assert inputs.certificate.sweep and all(s.gamma == 0 for s in inputs.certificate.sweep)
    figure = sweep_figure(inputs)
    assert figure.png is None and figure.omitted and figure.missing == SWEEP_ZERO
    _, _, files, _ = reports["double_integrator"]
    assert f"Left out: {SWEEP_ZERO}." in files.markdown.read_text(encoding="utf-8")
    varied = tuple(
        s.model_copy(update={"gamma": 0.1 * (i + 1)})
        for i, s in enumerate(inputs.certificate.sweep)
    )
    drawn = sweep_figure(_inputs(reports, sweep=varied))
    assert drawn.png is not None and not drawn.omitted


def test_a_constant_series_is_left_out(reports):
    inputs = _inputs(reports)
    n = inputs.nominal
    flat = {k: (np.full_like(v, 1.0) if k in ("h", "B") else v) for k, v in n.arrays.items()}
    inputs = dataclasses.replace(inputs, nominal=dataclasses.replace(n, arrays=flat))
    figure = barrier_figure(inputs)
    assert figure.png is None and figure.omitted and "constant" in figure.missing


def _validation_npz(folder: Path, runs: int = 3) -> None:
    t = np.tile(np.linspace(0.0, 1.0, 20), runs)
    run = np.repeat(np.arange(runs), 20)
    y = np.column_stack([t + run, 0.1 * run + 0 * t])
    np.savez(
        folder / "data" / "validation.npz",
        t=t, y=y, run=run, left=np.array([False, True, False]),
        sampled=np.array([False, False, True]), sample_time=np.float64(0.02),
    )  # fmt: skip


def test_validation_runs_are_drawn_when_present(reports, tmp_path):
    folder, _, files, path = reports["double_integrator"]
    html = files.html.read_text(encoding="utf-8")
    assert "The validation runs are not drawn: data/validation.npz is absent" in html
    copy = tmp_path / "report"
    (copy / "data").mkdir(parents=True)
    (copy / "certificate.json").write_bytes((folder / "certificate.json").read_bytes())
    _validation_npz(copy)
    again = write_report(copy, problem_path=path)
    assert again.warnings == ()
    assert "Thin lines: the validation runs of data/validation.npz" in again.html.read_text()
    inputs = load_inputs(copy, path)
    assert [i for i, _ in inputs.validation_runs.curves()] == [0, 1, 2]
    np.savez(copy / "data" / "validation.npz", t=np.zeros(3))  # not the layout
    broken = write_report(copy, problem_path=path)
    assert any("validation.npz is not used" in w for w in broken.warnings)


# ------------------------------------------------------------------------------ validation
def test_sampled_column_beside_continuous_time(reports, tmp_path):
    files = _written(reports, tmp_path, validation=_validation(sampled=SAMPLED))
    heading = sampled_heading(0.02)
    assert heading == "sampled evidence (zero-order hold at T = 0.02 s)"
    html = files.html.read_text(encoding="utf-8")
    assert f"<th>{heading}</th>" in html
    assert "<th>continuous time (the certificate&#x27;s model)</th>" in html
    assert "| simulated starts in W (boundary included) | `25` | `12` |" in (
        files.markdown.read_text(encoding="utf-8")
    )
    (tmp_path / "plain").mkdir()
    plain = _written(reports, tmp_path / "plain", validation=_validation())
    assert "zero-order hold" not in plain.markdown.read_text(encoding="utf-8")


def test_validation_says_no_violation_only_after_runs(reports):
    assert "no violation" in result_sentence(25, 0, None, "Continuous time")
    assert "no violation" not in result_sentence(0, 0, None, "Continuous time")
    skipped = result_sentence(0, 0, "the start set is empty", "Continuous time")
    assert "skipped (the start set is empty)" in skipped and "no violation" not in skipped
    inputs = _inputs(reports, validation=_validation(runs=0, skipped="no start in W"))
    text = " ".join(
        str(part) for b in validation_section(inputs) for part in getattr(b, "parts", ())
    )
    assert "skipped (no start in W)" in text and "no violation" not in text


def test_nominal_run_sentences():
    base = dict(horizon=10.0, end=[4.0, 0.5], goal=[4.0, 0.5], goal_tolerance=0.1)
    reached = SimpleNamespace(
        **base, left_workspace=False, left_at=None, goal_distance=0.01,
        reached_goal=True, reached_at=3.5,
    )  # fmt: skip
    assert "reached the goal [4.0, 0.5] at t = 3.5 s, inside Y" in nominal_sentence(reached)
    left = SimpleNamespace(
        **{**vars(reached), "left_workspace": True, "left_at": 2.25, "reached_goal": False}
    )
    assert "left the workspace Y at t = 2.25 s" in nominal_sentence(left)
    short = SimpleNamespace(**{**vars(reached), "reached_goal": False, "goal_distance": 0.7})
    assert "at distance 0.7 from it" in nominal_sentence(short)


def test_tiny_margins_say_how_they_were_established(reports):
    inputs = _inputs(reports)
    rows = {where: how for where, _, how in tiny_margins(inputs.certificate)}
    assert rows["lyap1"].startswith("proved exactly")  # sdp+check, margin ~1e-7
    sampled = Condition("lyap2", "decay", "eq", True, "empirical", value=1.0, margin=1e-9)
    cert = dataclasses.replace(
        inputs.certificate,
        conditions=(sampled,),
        validation=_validation(worst_B_margin=2e-9),
    )
    rows = {where: how for where, _, how in tiny_margins(cert)}
    assert rows["lyap2"].startswith("numerical evidence only")
    assert rows["validation: worst margin of B + c >= 0"].startswith("numerical evidence only")


# ------------------------------------------------------------------------------ strength
def test_strength_table_only_when_present(reports):
    inputs = _inputs(reports, strength=None)
    assert strength_section(inputs) == []
    strength = SimpleNamespace(
        level="weak", c=0.1,
        constraints=(
            SimpleNamespace(
                name="disc", depth_lower=0.25, depth_upper=0.2500001,
                clearance=SimpleNamespace(radius=0.5, clearance_radius=0.38),
            ),
            SimpleNamespace(name="wall", depth_lower=1.0, depth_upper=None, clearance=None),
        ),
    )  # fmt: skip
    cert = dataclasses.replace(inputs.certificate)
    object.__setattr__(cert, "strength", strength)  # any object with these fields
    blocks = strength_section(dataclasses.replace(inputs, certificate=cert))
    table = next(b for b in blocks if isinstance(b, Table))
    assert table.rows == (
        ("disc", "[0.25, 0.2500001]", "0.1", "0.38 (of radius 0.5)"),
        ("wall", "[1.0, -]", "0.1", "-"),
    )
    assert "weak" in str(blocks[1].parts)


def test_the_certificates_strength_is_tabled(reports):
    _, certificate, files, _ = reports["double_integrator"]
    assert certificate.strength is not None, "a certified certificate states its strength"
    markdown = files.markdown.read_text(encoding="utf-8")
    assert "## Strength" in markdown
    for k in certificate.strength.constraints:
        assert f"| {k.name} |" in markdown


def test_declared_units_reach_the_figures(reports):
    """The shipped double integrator declares units: the plane's axes carry them."""
    inputs = _inputs(reports)
    problem = inputs.problem.problem
    assert problem.unit("px") is not None, "the shipped double integrator declares units"
    assert plane_labels(problem)[0] == f"y1 = px ({problem.unit('y1') or problem.unit('px')})"
    _, _, files, _ = reports["double_integrator"]
    assert "Axis units are the problem's declared ones" in files.markdown.read_text()
