"""README.md's "## Python API" example runs as written (issue 21, item 4).

The example is taken from README.md itself, so that the test fails when the README rots:
it loads the double integrator, certifies it with the CLI's defaults (validation, code and
report on), reads the verdict and rewrites the report, in a temporary folder. It also
pins the claim that the API's defaults are the CLI's.
"""

from __future__ import annotations

import inspect
import re
import shutil

import romsynth
from romsynth import api, cli

from helpers import PROBLEMS, ROOT

README = ROOT / "README.md"


def python_api_example() -> str:
    """The first ```python block of README.md's "## Python API" section."""
    text = README.read_text(encoding="utf-8")
    section = re.search(r"^## Python API\n(.*?)(?=^## )", text, re.MULTILINE | re.DOTALL)
    assert section, 'README.md has no "## Python API" section'
    block = re.search(r"```python\n(.*?)```", section.group(1), re.DOTALL)
    assert block, 'README.md\'s "## Python API" section has no ```python block'
    return block.group(1)


def test_the_readme_example_runs(tmp_path, monkeypatch, capsys) -> None:
    code = python_api_example()
    assert "romsynth.certify(" in code and "romsynth.load_problem(" in code
    (tmp_path / "problems").mkdir()
    shutil.copy(PROBLEMS / "double_integrator.yaml", tmp_path / "problems")
    monkeypatch.chdir(tmp_path)  # the example's relative paths: problems/, reports/di
    namespace: dict[str, object] = {}
    exec(compile(code, str(README) + ":Python API", "exec"), namespace)  # noqa: S102
    printed = capsys.readouterr().out.splitlines()
    result = namespace["result"]
    assert printed[0] == "certified" == result.certificate.status
    assert printed[1] == result.certificate.summary and printed[1].startswith("Certified")
    assert printed[2] == "reports/di/report.html"
    assert result.report == result.folder / "report.html" and result.report.is_file()
    # the CLI's defaults: validated, code emitted and checked, report written
    assert result.certificate.validation and result.certificate.code and result.code_ok
    assert (tmp_path / "reports/di/report.md").is_file()


def test_the_api_has_the_cli_defaults() -> None:
    """romsynth.certify validates, emits code and writes the report, as the CLI does (the
    CLI has --no-validate and no flag to skip code or report); the budgets are
    CertifyOptions()'s in both (the CLI's --starts and --horizon default to them, and it
    passes no other option)."""
    keywords = inspect.signature(romsynth.certify).parameters
    assert {k: keywords[k].default for k in ("validate", "code", "report")} == dict.fromkeys(
        ("validate", "code", "report"), True
    )
    args = cli._parser().parse_args(["certify", "x.yaml"])
    assert args.no_validate is False
    defaults = api.CertifyOptions()
    assert (args.starts, args.horizon) == (defaults.validation_starts, defaults.validation_horizon)
    flags = {
        a.dest for a in cli._parser()._subparsers._group_actions[0].choices["certify"]._actions
    }
    assert not flags & {"code", "report", "no_code", "no_report", "bound_time", "candidates"}
