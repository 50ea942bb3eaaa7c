"""certificate.route: the schema, the loader and certify agree on the implemented routes.

The paper's "given" route (a simulation function V declared in the problem file) is not
implemented: loading refuses it (exit 2, naming the file and the field) before anything
is computed or written.
"""

from __future__ import annotations

import pytest

from romsynth.cli import main
from romsynth.core.errors import ProblemError
from romsynth.spec import load_problem_text
from romsynth.spec.schema import PLANNED_ROUTES, ROUTES, ProblemFile

from helpers.problems import MINIMAL

GIVEN = MINIMAL.replace("  route: lmi\n", "  route: given\n")


def _route_line(text: str) -> int:
    return text.splitlines().index("  route: given") + 1


def test_the_fixture_declares_the_lmi_route() -> None:
    assert GIVEN != MINIMAL and load_problem_text(MINIMAL, "ok.yaml").certificate.route == "lmi"


def test_loading_refuses_the_given_route() -> None:
    with pytest.raises(ProblemError) as caught:
        load_problem_text(GIVEN, "given.yaml")
    text = str(caught.value)
    assert text.startswith(f"given.yaml:{_route_line(GIVEN)}: certificate.route: ")
    assert "'given'" in text and "not implemented yet" in text
    assert "simulation function V" in text
    assert "lmi, local, sos, empirical" in text


def test_an_options_block_for_the_given_route_is_refused() -> None:
    text = MINIMAL + "  given: {V: px**2, rho: 1, decay: 1}\n"
    with pytest.raises(ProblemError, match=r"certificate\.given: .*'given'.*not implemented"):
        load_problem_text(text, "block.yaml")


@pytest.mark.parametrize("command", ["certify", "inspect"])
def test_cli_exits_2_and_writes_nothing(tmp_path, capsys, command) -> None:
    problem = tmp_path / "given_route.yaml"
    problem.write_text(GIVEN, encoding="utf-8")
    out = tmp_path / "out"
    args = [command, str(problem)]
    if command == "certify":
        args += ["--out", str(out), "--quiet", "--no-validate"]
    assert main(args) == 2
    captured = capsys.readouterr()
    message = captured.err + captured.out
    assert f"given_route.yaml:{_route_line(GIVEN)}: certificate.route:" in message
    assert "'given'" in message and "not implemented yet" in message
    assert "Traceback" not in message
    assert not out.exists(), "no output folder is written"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["given_route.yaml"]


def test_the_json_schema_lists_the_implemented_routes() -> None:
    route = ProblemFile.model_json_schema()["$defs"]["CertificateSection"]["properties"]["route"]
    assert route["enum"] == list(ROUTES)
    assert "given" not in ROUTES and set(PLANNED_ROUTES) == {"given"}
    fields = ProblemFile.model_json_schema()["$defs"]["CertificateSection"]["properties"]
    assert set(ROUTES) <= set(fields) and "given" not in fields


def test_the_schema_routes_are_the_routes_certify_runs() -> None:
    from romsynth.routes.catalog import ROUTES as IMPLEMENTED

    assert tuple(r.name for r in IMPLEMENTED) == ROUTES
