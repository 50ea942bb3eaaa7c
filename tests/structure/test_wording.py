"""The words of a condition are written in one place: ``romsynth.certificate.explain``.

The stages that establish conditions (``pipeline``, ``routes``, ``theorem``) build each one
with ``Condition.stated(key, explain.<words>(...), holds, label, ...)``: the verdict, the
label and the numbers are theirs, the title, equation and detail come from ``explain``
(pure functions of the numbers). A direct ``Condition(...)`` there would put prose back
beside the mathematics.
"""

from __future__ import annotations

import ast

import pytest

from helpers import ROOT

STAGES = ("pipeline", "routes", "theorem")
MODULES = sorted(p for stage in STAGES for p in (ROOT / "romsynth" / stage).glob("*.py"))


def _direct_conditions(tree: ast.AST) -> list[int]:
    return [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Name)
        and node.func.id == "Condition"
    ]


@pytest.mark.parametrize("path", MODULES, ids=[str(p.relative_to(ROOT)) for p in MODULES])
def test_conditions_take_their_words_from_explain(path) -> None:
    lines = _direct_conditions(ast.parse(path.read_text()))
    assert not lines, (
        f"{path.relative_to(ROOT)}: Condition(...) at lines {lines}: use Condition.stated"
    )


def test_the_check_finds_a_direct_condition() -> None:
    tree = ast.parse('Condition("issf", "title", "eq. (issf-rom)", True, "interval")')
    assert _direct_conditions(tree) == [1]


def test_every_stage_module_is_checked() -> None:
    names = {p.name for p in MODULES}
    assert {"stages.py", "records.py", "start.py", "protocol.py", "empirical_stage.py"} <= names
