"""An expression that YAML split at a comma inside a call (issue 21, item 1d).

``control: [k*atan2(a, b), 0]`` is legal YAML whose list has the entries ``k*atan2(a``,
``b)`` and ``0``; the loader refuses it, naming the file, the field and the line, and says
to quote the expression, for every field that holds a list of expressions: vectors, matrix
rows, intervals, and the flow mappings of constraint entries.
"""

from __future__ import annotations

import pytest

from romsynth import api
from romsynth.core.errors import ProblemError

from helpers import PROBLEMS

DI = (PROBLEMS / "double_integrator.yaml").read_text()

CASES = [
    ("  control: [-K*(vx - r1) + r1_ff, -K*(vy - r2) + r2_ff]",
     "  control: [K*atan2(vx, r1), -K*(vy - r2) + r2_ff]",
     "interface.control[0]", 'control: ["K*atan2(vx, r1)", -K*(vy - r2) + r2_ff]'),
    ("  desired: [kg*(xg - y1), kg*(yg - y2)]",
     "  desired: [kg*(xg - y1), kg*Max(yg - y2, -1)]",
     "safety.desired[1]", 'desired: [kg*(xg - y1), "kg*Max(yg - y2, -1)"]'),
    ("  actuation: [[1, 0], [0, 1]]", "  actuation: [[1, 0], [0, Max(1, y1**2)]]",
     "rom.actuation[1][1]", '[0, "Max(1, y1**2)"]'),
    ("  workspace: {y1: [-1, 5], y2: [-2.5, 2.5]}",
     "  workspace: {y1: [Min(-1, -2), 5], y2: [-2.5, 2.5]}",
     "certificate.workspace.y1[0]", 'y1: ["Min(-1, -2)", 5]'),
    ("      h: (y1 - xo)**2 + (y2 - yo)**2 - ro**2",
     "      h: (y1 - xo)**2 + (y2 - yo)**2 - ro**2\n"
     "    - {name: wall, h: atan2(y1, 2) + 3}",
     "safety.constraints[1].h", '{name: wall, h: "atan2(y1, 2) + 3"}'),
    ("  point: [0, 0.2, 0.5, 0]", "  point: [0, f(g(0.2, 1), 2), 0.5, 0]",
     "start.point[1]", 'point: [0, "f(g(0.2, 1), 2)", 0.5, 0]'),
]  # fmt: skip


@pytest.mark.parametrize(("old", "new", "field", "quoted"), CASES, ids=[c[2] for c in CASES])
def test_a_split_expression_must_be_quoted(old, new, field, quoted, tmp_path) -> None:
    assert DI.count(old) == 1
    text = DI.replace(old, new)
    line = 1 + text[: text.index(new.split("\n")[-1])].count("\n")
    path = tmp_path / "split.yaml"
    path.write_text(text)
    with pytest.raises(ProblemError) as caught:
        api.load_problem(path)
    error = caught.value
    assert (error.file, error.line, error.path) == (str(path), line, field)
    assert "was split by YAML at a comma" in error.message
    assert error.message.endswith(f"the expression must be quoted, e.g. {quoted}")


def test_the_quoted_expression_loads(tmp_path) -> None:
    path = tmp_path / "quoted.yaml"
    path.write_text(DI.replace("  desired: [kg*(xg - y1), kg*(yg - y2)]",
                               '  desired: [kg*(xg - y1), "kg*atan2(yg - y2, 1)"]'))  # fmt: skip
    assert str(api.load_problem(path).safety.desired[1]) == "-atan(y2 - 3/10)/2"
