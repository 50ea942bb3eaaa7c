"""The library API (romsynth.api, issue 19): products built once, the CLI's folder, defaults.

- a certify run with validation, code and report synthesizes the interface once and
  builds the ROM filter once (every later stage takes the run's products);
- ``romsynth.certify`` writes the folder ``romsynth certify`` writes (same files, same
  exact fields, same code);
- the API's keyword defaults are the CLI's (one place each: CertifyOptions and the
  API's signature);
- ``import romsynth`` is cheap and ``romsynth.verify`` / ``romsynth.emit`` are both the
  stage sub-packages and the API functions.
"""

from __future__ import annotations

import functools
import hashlib
import importlib
import inspect
import json
import pkgutil
import re
import subprocess
import sys
import types
from pathlib import Path

import pytest

import romsynth
from romsynth import api, cli
from romsynth.core.stage import CertifyOptions

from helpers import PROBLEMS
from helpers.exact_fields import exact_fields

DI = PROBLEMS / "double_integrator.yaml"
SMALL = CertifyOptions(validation_starts=2, validation_horizon=2.0)
# where the products are defined: (module, function)
DEFINITIONS = (
    ("romsynth.interface.synthesis", "synthesize_interface"),
    ("romsynth.filters.problem", "problem_filter"),
    ("romsynth.filters.rom", "build_filter"),
)


def _import_every_romsynth_module() -> None:
    for info in pkgutil.walk_packages(romsynth.__path__, "romsynth."):
        importlib.import_module(info.name)


def _holders(original) -> list[tuple[object, str]]:
    """Every (romsynth module, attribute) bound to ``original`` (aliases included)."""
    found = []
    for name, module in list(sys.modules.items()):
        if name == "romsynth" or not name.startswith("romsynth."):
            continue
        found += [(module, a) for a, v in list(vars(module).items()) if v is original]
    return found


def _count_everywhere(monkeypatch, module_name: str, name: str) -> tuple[list[int], object]:
    """Wrap ``module_name.name`` where it is defined and in every module that imported it."""
    original = getattr(importlib.import_module(module_name), name)
    calls: list[int] = []

    @functools.wraps(original)
    def counted(*args, **kwargs):
        calls.append(1)
        return original(*args, **kwargs)

    holders = _holders(original)
    assert any(m.__name__ == module_name for m, _ in holders)
    for module, attribute in holders:
        monkeypatch.setattr(module, attribute, counted)
    return calls, original


def _synthesized_problem(tmp_path: Path) -> Path:
    """The double integrator with its interface synthesized by LQR (no shipped problem
    asks for a synthesis)."""
    text = DI.read_text()
    line = re.compile(r"^  control: .*$", re.MULTILINE)
    assert line.search(text)
    path = tmp_path / "di_lqr.yaml"
    path.write_text(line.sub("  synthesize: {method: lqr}", text))
    return path


def test_a_certify_run_builds_the_interface_and_the_filter_once(tmp_path, monkeypatch) -> None:
    problem = _synthesized_problem(tmp_path)
    _import_every_romsynth_module()
    counts = {}
    originals = {}
    for module_name, name in DEFINITIONS:
        counts[name], originals[name] = _count_everywhere(monkeypatch, module_name, name)
    result = api.certify(problem, tmp_path / "out", options=SMALL)
    for name, original in originals.items():
        assert _holders(original) == [], f"a module imported the unwrapped {name} during the run"
    assert {name: len(calls) for name, calls in counts.items()} == {
        "synthesize_interface": 1,
        "problem_filter": 1,
        "build_filter": 1,
    }
    assert result.certificate.status == "certified" and result.code_ok is True
    assert result.certificate.interface.method == "lqr"
    assert result.run.context.problem.interface.control is not None
    assert result.run.context.declared.interface.control is None
    assert result.run.certificate == result.certificate
    assert result.certificate.validation and result.certificate.code
    names = {p.name for p in result.folder.iterdir()}
    assert {"certificate.json", "data", "code", "report.html", "report.md"} <= names
    assert json.loads((result.folder / "certificate.json").read_text())["code"]


SHA256 = re.compile(r"\b[0-9a-f]{64}\b")


def _code_files(folder: Path) -> dict[str, str]:
    """code/'s files, each without the lines that carry a SHA-256: the certificate digest
    (it covers the command line and the timings, which differ between the two runs) and
    the README's hashes of the files that carry it."""
    out = {}
    for path in sorted((folder / "code").rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            lines = [ln for ln in path.read_text().splitlines() if not SHA256.search(ln)]
            out[path.relative_to(folder).as_posix()] = hashlib.sha256(
                "\n".join(lines).encode()
            ).hexdigest()
    return out


def _tree(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))


def test_the_api_writes_the_folder_the_cli_writes(tmp_path, capsys) -> None:
    by_cli, by_api = tmp_path / "cli", tmp_path / "api"
    argv = ["certify", str(DI), "--out", str(by_cli), "--quiet", "--timeout", "0",
            "--memory", "0", "--starts", "2", "--horizon", "2"]  # fmt: skip
    assert cli.main(argv) == 0, capsys.readouterr().err
    result = romsynth.certify(DI, out=by_api, options=SMALL)
    assert result.folder == by_api and result.certificate.status == "certified"
    assert _tree(by_api) == _tree(by_cli)
    cli_json = json.loads((by_cli / "certificate.json").read_text())
    api_json = json.loads((by_api / "certificate.json").read_text())
    assert exact_fields(api_json) == exact_fields(cli_json)
    assert _code_files(by_api) == _code_files(by_cli)
    assert api_json["code"]["status"] == cli_json["code"]["status"]
    # the folder verifies, found from the result (the problem named by the certificate)
    report = romsynth.verify(result)
    assert report.ok and not report.negative


def test_the_api_defaults_are_the_cli_defaults() -> None:
    args = cli._parser().parse_args(["certify", "x.yaml"])
    keywords = inspect.signature(api.certify).parameters
    defaults = CertifyOptions()
    assert args.out is None and keywords["out"].default is None
    assert args.no_validate is (not keywords["validate"].default)
    assert keywords["code"].default is True and keywords["report"].default is True  # no flags
    assert keywords["options"].default is None  # None: CertifyOptions()
    assert args.starts == defaults.validation_starts
    assert args.horizon == defaults.validation_horizon
    assert args.interface is None and keywords["black_box"].default is None
    sim = cli._parser().parse_args(["simulate", "x.yaml"])
    assert sim.horizon == inspect.signature(api.simulate).parameters["horizon"].default
    assert sim.out is None and sim.alpha is None


def test_importing_romsynth_loads_no_numerics() -> None:
    code = (
        "import sys, romsynth, romsynth.cli\n"
        "heavy = [m for m in ('sympy', 'numpy', 'scipy', 'cvxpy', 'casadi', 'pydantic')"
        " if m in sys.modules]\n"
        "print(heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_every_public_name_resolves_and_stage_packages_stay_callable() -> None:
    for name in romsynth.__all__:
        assert getattr(romsynth, name) is not None, name
    checker = importlib.import_module("romsynth.verify.checker")  # the usual import
    assert romsynth.verify.checker is checker
    assert callable(romsynth.verify) and isinstance(romsynth.verify, types.ModuleType)
    assert callable(romsynth.emit) and hasattr(romsynth.emit, "verify_emitted")
    assert romsynth.certify is api.certify and romsynth.CertifyOptions is CertifyOptions
    with pytest.raises(AttributeError):
        romsynth.no_such_name  # noqa: B018


def test_a_loaded_problem_and_a_refused_folder(tmp_path) -> None:
    problem = api.load_problem(DI)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes")
    from romsynth.core.output import FolderRefused

    with pytest.raises(FolderRefused, match="holds files romsynth did not write"):
        api.certify(problem, out)  # refused before any work
    assert (out / "notes.txt").read_text() == "my notes"
    assert api.default_out(problem) == Path("reports") / "double_integrator"
