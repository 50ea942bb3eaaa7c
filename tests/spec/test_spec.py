"""Problem-file semantics: YAML 1.2-like scalars, exact numbers, schema export, CLI basics."""

from __future__ import annotations

import json

import pytest
import sympy as sp

from romsynth.cli import main
from romsynth.core.errors import ProblemError
from romsynth.spec import load_problem_text
from romsynth.spec.schema import ProblemFile

from helpers import PROBLEMS
from helpers.problems import MINIMAL, double_integrator_text


def test_yaml_11_words_stay_names_and_numbers_stay_exact() -> None:
    text = (
        MINIMAL.replace("states: [px, py, vx, vy]", "states: [on, no, y, off]")
        .replace("dynamics: [vx, vy, ax, ay]", "dynamics: [y, off, ax, ay]")
        .replace("state_projection: [px, py]", "state_projection: [on, no]")
        .replace("control_projection: [vx, vy]", "control_projection: [y, off]")
        .replace(
            "control: [-K*(vx - r1) + r1_ff, -K*(vy - r2) + r2_ff]",
            "control: [-K*(y - r1) + r1_ff, -K*(off - r2) + r2_ff]",
        )
        .replace("  alpha: 1", "  alpha: 1e-6")
    )
    problem = load_problem_text(text, "yaml11.yaml")
    assert [s.name for s in problem.fom.states] == ["on", "no", "y", "off"]
    assert problem.safety.alpha == sp.Rational(1, 10**6)


def test_quoted_and_plain_scalars_mean_the_same() -> None:
    a = load_problem_text(MINIMAL, "a.yaml")
    b = load_problem_text(MINIMAL.replace("  alpha: 1", '  alpha: "1"'), "b.yaml")
    assert a.safety.alpha == b.safety.alpha == 1


def test_hash_is_of_the_bytes() -> None:
    a = load_problem_text(MINIMAL, "a.yaml")
    b = load_problem_text(MINIMAL + "# a comment\n", "a.yaml")
    assert a.source.sha256 != b.source.sha256 and len(a.source.sha256) == 64


def test_definitions_chain_and_matrices() -> None:
    text = MINIMAL.replace(
        "fom:\n",
        "definitions:\n  Kmat: [[K, 0], [0, K]]\n  e: vector(vx - r1, vy - r2)\n"
        "  u_cmd: -Kmat @ e + vector(r1_ff, r2_ff)\nfom:\n",
    ).replace("control: [-K*(vx - r1) + r1_ff, -K*(vy - r2) + r2_ff]", "control: u_cmd")
    problem = load_problem_text(text, "defs.yaml")
    reference = load_problem_text(MINIMAL, "ref.yaml")
    assert sp.simplify(problem.interface.control - reference.interface.control) == sp.zeros(2, 1)


def test_several_constraints_need_a_combination() -> None:
    text = MINIMAL.replace(
        "      h: (y1 - 2)**2 + y2**2 - 0.25",
        "      h: (y1 - 2)**2 + y2**2 - 0.25\n    - name: other\n      h: y1 + 3",
    )
    with pytest.raises(ProblemError, match="safety.combine"):
        load_problem_text(text, "two.yaml")
    ok = load_problem_text(
        text.replace("  desired:", "  combine: {method: log_sum_exp, sharpness: 10}\n  desired:"),
        "two.yaml",
    )
    assert ok.safety.combination.sharpness == 10


def test_route_options_must_match_the_route() -> None:
    with pytest.raises(ProblemError, match="certificate.sos"):
        load_problem_text(MINIMAL + "  sos: {degree: 4}\n", "x.yaml")


def test_qp_has_no_tau_and_smooth_filters_need_one() -> None:
    with pytest.raises(ProblemError, match="safety.filter.tau"):
        load_problem_text(MINIMAL.replace("{kind: half_sontag, tau: 0.1}", "{kind: softplus}"), "x")
    with pytest.raises(ProblemError, match="remove tau"):
        load_problem_text(MINIMAL.replace("kind: half_sontag", "kind: qp"), "x")


def test_schema_command_exports_json_schema(capsys) -> None:
    assert main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["additionalProperties"] is False
    assert set(schema["required"]) >= {"name", "fom", "rom", "safety", "interface", "start"}
    assert schema == {
        **ProblemFile.model_json_schema(),
        **{k: schema[k] for k in ("$schema", "title")},
    }


def test_inspect_latex(capsys) -> None:
    assert main(["inspect", str(PROBLEMS / "double_integrator.yaml"), "--latex"]) == 0
    out = capsys.readouterr().out
    assert "\\[" in out and "\\left[" in out


def test_usage_error_exit_code() -> None:
    assert main(["inspect"]) == 2
    assert main(["no-such-command"]) == 2


def test_the_documented_example_is_valid() -> None:
    doc = (PROBLEMS.parent / "docs" / "problem-format.md").read_text()
    block = doc.split("## A complete annotated example", 1)[1].split("```yaml", 1)[1]
    text = block.split("```", 1)[0]
    problem = load_problem_text(text, "docs/problem-format.md")
    assert problem.name == "double_integrator"
    assert dict(problem.parameters)["kg"] == sp.Rational(1, 2)


def test_the_library_loader_itself_refuses_nul_bytes_and_non_doubles() -> None:
    # the checks live in the spec package, so verify and library callers get them too
    from romsynth.core.errors import ProblemError
    from romsynth.spec import load_problem_text

    text = double_integrator_text()
    with pytest.raises(ProblemError, match="U\\+0000"):
        load_problem_text(
            text.replace("name: double_integrator", "name: double\0integrator"), "n.yaml"
        )
    with pytest.raises(ProblemError, match="floating-point range") as info:
        load_problem_text(text.replace("[kg*(xg - y1)", "[exp(800)*kg*(xg - y1)"), "big.yaml")
    assert "safety.desired" in str(info.value)
    with pytest.raises(ProblemError, match="real number"):
        load_problem_text(text.replace("  ro: 0.5 ", "  ro: sqrt(-1) "), "complex.yaml")
