"""CLI habits over every command (issue 21, item 5) and the report.html line (item 3).

- a reader that closes the pipe after one line ends the command quietly (exit 0, nothing
  on stderr);
- with ``--json`` an error is one JSON object on stdout ``{error, exit, file, line,
  field}`` and the exit code is unchanged;
- every command's ``--help`` shows the defaults, an example and the exit codes;
- certify prints a start line for every stage on stderr, in order, up to the report;
  each condition is printed once; the last line of its human output is report.html's
  path, and ``--json`` carries it as a field.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from romsynth import cli

from helpers import PROBLEMS

DI = PROBLEMS / "double_integrator.yaml"
COMMANDS = ("inspect", "certify", "verify", "simulate", "report", "emit", "schema")
IN_PROCESS = ["--timeout", "0", "--memory", "0"]  # no worker: capsys sees everything
FAST = ["--starts", "2", "--horizon", "2"]
# the stage start lines of an LMI certify run, in order
LMI_STAGES = (
    "loading the problem file", "interface", "model", "route", "filter", "error dynamics",
    "stability", "lambda sweep", "theorem", "scope", "validation",
    "writing the output folder", "simulating the nominal run", "emitting and checking",
    "writing the report",
)  # fmt: skip


def _romsynth(*args: str) -> list[str]:
    return [sys.executable, "-m", "romsynth.cli", *args]


# ------------------------------------------------------------------------- a closed pipe
@pytest.mark.parametrize(
    "args",
    [("inspect", str(DI)), ("inspect", str(DI), *IN_PROCESS), ("schema",)],
    ids=["inspect", "inspect-in-process", "schema"],
)
def test_a_closed_pipe_ends_quietly(args) -> None:
    process = subprocess.Popen(_romsynth(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    first = process.stdout.readline()
    process.stdout.close()  # "| head -1"
    stderr = process.stderr.read()
    assert process.wait(timeout=300) == 0, stderr.decode()
    assert first.strip() and stderr == b""


# ------------------------------------------------------------------------- JSON errors
def _bad_problem(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("name: bad\nfom:\n  states: [x]\n")
    return path


@pytest.mark.parametrize("command", ["inspect", "certify", "simulate", "emit"])
def test_a_bad_problem_with_json_is_one_json_object(command, tmp_path, capsys) -> None:
    path = _bad_problem(tmp_path)
    quiet = ["--quiet"] if command in ("certify", "simulate") else []
    assert cli.main([command, str(path), "--json", *quiet, *IN_PROCESS]) == 2
    captured = capsys.readouterr()
    (line,) = captured.out.splitlines()
    assert json.loads(line) == {
        "error": "required field is missing", "exit": 2, "file": str(path), "line": 2,
        "field": "fom.inputs",
    }  # fmt: skip
    assert "error" not in captured.err


def test_json_errors_in_the_worker_and_from_argparse(tmp_path) -> None:
    path = _bad_problem(tmp_path)
    done = subprocess.run(_romsynth("verify", str(tmp_path / "none.json"), str(path), "--json"),
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    record = json.loads(done.stdout)
    assert done.returncode == 2 == record["exit"] and done.stderr == ""
    assert set(record) == {"error", "exit", "file", "line", "field"}
    assert record["file"] == str(tmp_path / "none.json") and record["line"] is None
    usage = subprocess.run(_romsynth("certify", "--json"), capture_output=True, text=True)
    assert usage.returncode == 2 and json.loads(usage.stdout)["exit"] == 2
    assert "required: problem" in json.loads(usage.stdout)["error"]


def test_a_limit_with_json_is_one_json_object(tmp_path, capsys) -> None:
    argv = ["certify", str(DI), "--out", str(tmp_path / "o"), "--json", "--quiet"]
    assert cli.main([*argv, "--timeout", "0.01"]) == 3
    (line,) = capsys.readouterr().out.splitlines()
    record = json.loads(line)
    assert record["exit"] == 3 and record["error"].startswith("time limit of 0.01 s exceeded")


def test_human_errors_are_unchanged(tmp_path, capsys) -> None:
    path = _bad_problem(tmp_path)
    assert cli.main(["inspect", str(path), *IN_PROCESS]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == f"romsynth: error: {path}:2: fom.inputs: required field is missing\n"


# ------------------------------------------------------------------------- a split list
def test_an_expression_split_by_yaml_must_be_quoted(tmp_path, capsys) -> None:
    text = DI.read_text()
    line = next(i for i, t in enumerate(text.splitlines(), 1) if t.startswith("  control:"))
    path = tmp_path / "split.yaml"
    path.write_text(re.sub(r"(?m)^  control: .*$", "  control: [K*atan2(vx, r1), 0]", text))
    assert cli.main(["inspect", str(path), *IN_PROCESS]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"romsynth: error: {path}:{line}: interface.control[0]: ")
    assert "K*atan2(vx, r1) was split by YAML at a comma" in err
    assert 'must be quoted, e.g. control: ["K*atan2(vx, r1)", 0]' in err
    assert "never closed" not in err


# ------------------------------------------------------------------------- --help
@pytest.mark.parametrize("command", COMMANDS)
def test_help_shows_defaults_an_example_and_the_exit_codes(command, capsys) -> None:
    assert cli.main([command, "--help"]) == 0
    text = capsys.readouterr().out
    assert f"Example:\n  romsynth {command}" in text
    codes = text.split("Exit codes:\n", 1)[1]
    assert "  0  " in codes and "  3  " in codes
    if command != "schema":
        assert "(default: 3600.0)" in text and "(default: 8192)" in text
        assert "  2  bad input" in codes and "--timeout, --memory" in codes
    if command == "certify":
        assert "(default: 24)" in text and "(default: 10.0)" in text
        assert "  1  not certified" in codes


# ------------------------------------------------------------------------- certify
@pytest.fixture(scope="module")
def certify_run(tmp_path_factory):
    """One human certify run of the double integrator: (out, exit code, stdout, stderr)."""
    out = tmp_path_factory.mktemp("habits") / "di"
    done = subprocess.run(_romsynth("certify", str(DI), "--out", str(out), *FAST),
                          capture_output=True, text=True, timeout=900)  # fmt: skip
    return out, done.returncode, done.stdout, done.stderr


def test_every_certify_stage_prints_a_start_line_in_order(certify_run) -> None:
    _, code, _, err = certify_run
    assert code == 0, err
    started = [line.split("stage: ", 1)[1] for line in err.splitlines() if "stage: " in line]
    assert len(started) == len(LMI_STAGES), started
    for text, expected in zip(started, LMI_STAGES, strict=True):
        assert text.startswith(expected), (text, expected)
    assert err.splitlines()[-1].endswith("stage: writing the report (report.html, report.md)")
    timed = [line for line in err.splitlines() if "stage: " in line][1:]
    assert all(re.match(r"\[ *\d+\.\d\d s\] stage: ", line) for line in timed), timed


def test_each_condition_is_printed_once(certify_run) -> None:
    out, _, stdout, stderr = certify_run
    certificate = json.loads((out / "certificate.json").read_text())
    keys = [c["key"] for c in certificate["conditions"]]
    both = stdout + stderr
    for key in keys:
        rows = [line for line in both.splitlines() if re.match(rf"  \[\w+ *\] {key} ", line)]
        assert len(rows) == 1, (key, rows)
    titles = [c["title"] for c in certificate["conditions"]]
    for title in titles:  # the progress line of a condition is its title: not printed
        assert f"] {title} (" not in stderr, title
    assert len(set(stdout.splitlines())) == len(stdout.splitlines())


def test_certify_ends_with_the_report_path(certify_run) -> None:
    out, _, stdout, _ = certify_run
    lines = stdout.splitlines()
    assert lines[-2] == f"written: {out / 'certificate.json'}"
    assert lines[-1] == f"report: {out / 'report.html'}" and (out / "report.html").is_file()


def test_certify_json_has_the_report_path(tmp_path, capsys) -> None:
    out = tmp_path / "di"
    argv = ["certify", str(DI), "--out", str(out), "--json", "--quiet", "--no-validate"]
    assert cli.main(argv + IN_PROCESS) == 0
    (line,) = capsys.readouterr().out.splitlines()
    record = json.loads(line)
    assert record["status"] == "certified"
    assert record["report"] == str(out / "report.html") and (out / "report.html").is_file()
    assert record["certificate"] == str(out / "certificate.json")
