"""A start where L_g h = 0 and b >= 0 is not bad input: it lies outside W (exit 1, said so).

The double integrator started at rest exactly at the obstacle's centre pi(x0) = (2, 0):
there a = L_g h = 2 (y - o) = 0 and b = -L_f h - alpha h + ||a||^2/eps = 1/4 >= 0, so
no input meets the ISSf condition (the filter kappa is undefined, +inf in the emitted
code), and h(pi(x0)) = -1/4 < 0 = -c, so B(x0) + c <= h(pi(x0)) + c < 0 whatever V(x0) is.
Everything else about the problem is unchanged, so every other condition still holds.

The code emission and the report are stubbed out (they are tested elsewhere); the
problem file is validated, solved and concluded for real.
"""

from __future__ import annotations

import contextlib
import io
import json

import pytest
import sympy as sp

import romsynth.cli as cli
import romsynth.report
from romsynth.core.errors import EXIT_NEGATIVE
from romsynth.filters.problem import problem_filter
from romsynth.spec import load_problem

from helpers.problems import DI_START, double_integrator_text

CENTRE = "point: [2, 0, 0, 0]"  # px = xo, py = yo, at rest


@pytest.fixture(scope="module")
def centre_run(tmp_path_factory):
    text = double_integrator_text()
    assert DI_START in text
    folder = tmp_path_factory.mktemp("centre")
    problem = folder / "centre.yaml"
    problem.write_text(text.replace(DI_START, CENTRE))
    out = folder / "out"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cli, "_emit_into", lambda folder, problem, cert: (cert, True))
        mp.setattr(romsynth.report, "write_report", lambda *a, **k: None)
        stream = io.StringIO()
        with contextlib.redirect_stdout(stream), contextlib.redirect_stderr(stream):
            code = cli.main(
                ["certify", str(problem), "--out", str(out), "--no-validate", "--timeout", "0"]
            )
    data = json.loads((out / "certificate.json").read_text())
    return problem, code, stream.getvalue(), data


def test_the_start_is_where_the_filter_is_undefined(centre_run) -> None:
    problem, *_ = centre_run
    p = load_problem(problem)
    rom_filter = problem_filter(p)
    y0 = dict(zip(p.rom.states, (2, 0), strict=True))
    assert rom_filter.a.subs(y0) == sp.zeros(1, 2)  # L_g h = 0
    assert rom_filter.b.subs(y0) == sp.Rational(1, 4)  # b >= 0
    assert rom_filter.h.subs(y0) == -sp.Rational(1, 4)


def test_a_start_outside_w_is_not_certified_not_bad_input(centre_run) -> None:
    _, code, output, data = centre_run
    assert code == EXIT_NEGATIVE, output  # not 2: the file is valid
    assert "Traceback" not in output and "NOT_CERTIFIED" in output
    assert data["status"] == "not_certified"
    failing = [c["key"] for c in data["conditions"] if not c["holds"]]
    assert failing == ["start_in_W"], failing  # the LMI, the bounds and the ISSf all hold


def test_the_message_says_the_start_lies_outside_w_with_the_numbers(centre_run) -> None:
    _, _, output, data = centre_run
    start = next(c for c in data["conditions"] if c["key"] == "start_in_W")
    assert "outside W" in start["detail"] and "outside W" in output
    assert "-0.25" in start["detail"]  # h(pi(x0)) = -1/4, with c = 0
    assert start["label"] == "interval"  # a proved failure, not a sampled one
