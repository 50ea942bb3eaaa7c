"""Resource limits and interrupted runs: exit 3 with the stage, the previous output intact."""

from __future__ import annotations

import errno
import os
import resource
import signal
import subprocess
import sys
import time

import pytest

from romsynth.cli import main
from romsynth.core.output import OutputFolder

from helpers import PROBLEMS
from helpers.problems import MINIMAL


def _previous(out):
    with OutputFolder(out) as folder:  # a folder romsynth wrote (with its manifest)
        (folder.path / "certificate.json").write_text("previous")
        folder.commit()


def test_time_limit_names_the_stage_and_keeps_the_previous_output(tmp_path, capsys) -> None:
    out = tmp_path / "cd"
    _previous(out)
    code = main(
        [
            "certify",
            str(PROBLEMS / "current_drift.yaml"),
            "--out",
            str(out),
            "--timeout",
            "2",
            "--no-validate",
            "--quiet",
        ]
    )
    assert code == 3
    assert "time limit of 2 s exceeded in stage:" in capsys.readouterr().err
    assert (out / "certificate.json").read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cd"], "no staging folder left"


def test_interrupted_during_the_solve_leaves_no_certificate(tmp_path) -> None:
    out = tmp_path / "cd"
    _previous(out)
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "romsynth.cli",
            "certify",
            str(PROBLEMS / "current_drift.yaml"),
            "--out",
            str(out),
            "--no-validate",
        ],
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    deadline = time.time() + 60
    seen = ""
    while time.time() < deadline:  # wait until the LMI sweep (the solve) is under way
        line = proc.stderr.readline()
        seen += line
        if "LMI sweep" in line or not line:
            break
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    assert proc.returncode == 3, seen
    assert (out / "certificate.json").read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cd"]


def test_certify_refuses_to_replace_a_folder_that_is_not_its_own(tmp_path) -> None:
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me")
    code = main(["certify", str(PROBLEMS / "double_integrator.yaml"), "--out", str(tmp_path),
                 "--quiet", "--no-validate"])
    assert code == 2
    assert precious.read_text() == "keep me"


# ------------------------------------------------------------------ every command bounded
def _cli(*argv, **kwargs) -> subprocess.CompletedProcess:
    """``python -m romsynth.cli ARGV`` in a subprocess (no .pyc written: RLIMIT_FSIZE)."""
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    return subprocess.run(
        [sys.executable, "-m", "romsynth.cli", *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
        **kwargs,
    )


@pytest.fixture
def minimal(tmp_path):
    path = tmp_path / "minimal.yaml"
    path.write_text(MINIMAL)
    return path


@pytest.mark.parametrize(
    ("flag", "value"),
    [
        ("--timeout", "nan"),
        ("--timeout", "-1"),
        ("--timeout", "inf"),
        ("--timeout", "soon"),
        ("--memory", "-5"),
        ("--memory", "1.5"),
        ("--memory", str(1 << 41)),
    ],
)
@pytest.mark.parametrize("command", ["inspect", "certify", "emit", "simulate", "verify"])
def test_bad_limits_are_usage_errors(tmp_path, capsys, minimal, command, flag, value) -> None:
    argv = [command, str(minimal), flag, value]
    if command == "verify":
        argv = [command, str(tmp_path / "certificate.json"), str(minimal), flag, value]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"argument {flag}: expected a" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["minimal.yaml"], "nothing written"


def test_zero_means_no_limit_and_output_reaches_the_caller(minimal, capsys) -> None:
    # in a worker (--memory 8192) and in this process (both 0): the same output, exit 0
    assert main(["inspect", str(minimal), "--timeout", "0"]) == 0
    in_worker = capsys.readouterr()
    assert main(["inspect", str(minimal), "--timeout", "0", "--memory", "0"]) == 0
    in_process = capsys.readouterr()
    assert "Problem minimal" in in_worker.out
    assert in_worker.out == in_process.out and in_worker.err == in_process.err


def _sleep(*_args, **_kwargs):
    time.sleep(60)


def test_inspect_honours_the_time_limit_while_loading(minimal, capsys, monkeypatch) -> None:
    import romsynth.spec

    monkeypatch.setattr(romsynth.spec, "load_problem", _sleep)  # a pathologically slow file
    started = time.monotonic()
    assert main(["inspect", str(minimal), "--timeout", "1"]) == 3
    assert time.monotonic() - started < 15
    err = capsys.readouterr().err
    assert "time limit of 1 s exceeded in stage: loading the problem" in err


def test_verify_honours_the_time_limit_while_reading(tmp_path, minimal, capsys, monkeypatch):
    import romsynth.verify.checker

    monkeypatch.setattr(romsynth.verify.checker, "_read_certificate", _sleep)
    cert = tmp_path / "certificate.json"
    cert.write_text("{}")
    started = time.monotonic()
    assert main(["verify", str(cert), str(minimal), "--timeout", "1"]) == 3
    assert time.monotonic() - started < 15
    err = capsys.readouterr().err
    assert "time limit of 1 s exceeded in stage: reading the certificate and the problem" in err


def test_bad_input_in_the_worker_is_exit_2_and_writes_nothing(tmp_path, capsys) -> None:
    problem = tmp_path / "bad.yaml"
    problem.write_text(MINIMAL.replace("  alpha: 1", "  alpha: nan"))
    out = tmp_path / "out"
    assert main(["certify", str(problem), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml:" in err and "safety.alpha" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]


# ------------------------------------------------------------------ the worker's lifetime
def _descendants(pid: int) -> set[int]:
    found: set[int] = set()
    todo = [pid]
    while todo:
        current = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{current}/task")
        except OSError:
            continue
        for task in tasks:
            try:
                with open(f"/proc/{current}/task/{task}/children") as handle:
                    children = {int(c) for c in handle.read().split()}
            except OSError:
                continue
            todo.extend(children - found)
            found |= children
    return found


def _running(pid: int) -> bool:
    """Alive and not a zombie (an orphan's zombie waits for pid 1 to reap it)."""
    try:
        with open(f"/proc/{pid}/stat") as handle:
            state = handle.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc and PR_SET_PDEATHSIG")
def test_kill_9_of_the_parent_ends_the_worker(tmp_path) -> None:
    out = tmp_path / "cd"
    proc = subprocess.Popen(
        [sys.executable, "-m", "romsynth.cli", "certify", str(PROBLEMS / "current_drift.yaml"),
         "--out", str(out), "--no-validate"],  # fmt: skip
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    try:
        deadline = time.time() + 60
        seen = ""
        while time.time() < deadline:  # the worker is under way (the bounds take ~10 s)
            line = proc.stderr.readline()
            seen += line
            if "bounds over Y_c" in line or not line:
                break
        workers = _descendants(proc.pid)
        assert workers, f"no worker process found: {seen}"
        proc.kill()  # kill -9: the parent cannot clean up
        proc.wait(timeout=10)
        time.sleep(1)
        alive = [pid for pid in workers if _running(pid)]
        assert not alive, f"worker(s) {alive} outlived the parent"
    finally:
        if proc.poll() is None:
            proc.kill()
    time.sleep(0.5)
    assert not out.exists(), "the orphaned worker must not write the output folder"


def test_parent_alive_hook_outside_and_inside_a_worker() -> None:
    from romsynth.core import limits

    assert limits.parent_alive() and not limits.in_worker()
    code = limits.run_limited(
        lambda _report: 0 if limits.parent_alive() and limits.in_worker() else 5,
        timeout=30,
        memory_mb=0,
    )
    assert code == 0


# ----------------------------------------------------------------- resource failures
def _no_traceback(text: str) -> None:
    assert "Traceback" not in text and "internal error" not in text, text
    assert len([line for line in text.splitlines() if line.startswith("romsynth:")]) == 1, text


def test_a_tiny_memory_limit_is_exit_3_with_one_sentence(minimal) -> None:
    result = _cli("inspect", minimal, "--memory", "50")
    assert result.returncode == 3, result.stderr
    assert "the run ran out of memory in stage:" in result.stderr
    assert "(--memory 50 MB" in result.stderr
    _no_traceback(result.stderr)


def test_memory_error_in_a_stage_names_the_stage(minimal, capsys, monkeypatch) -> None:
    import romsynth.model.symbolic

    def boom(*_args, **_kwargs):
        raise MemoryError

    monkeypatch.setattr(romsynth.model.symbolic, "derive_model", boom)
    assert main(["inspect", str(minimal), "--memory", "4096"]) == 3
    err = capsys.readouterr().err
    assert "the run ran out of memory in stage: deriving the model (--memory 4096 MB)" in err
    _no_traceback(err)


def _certify_raising(exc: BaseException):
    def certify(problem, options, progress, black_box=None):  # noqa: ARG001
        progress("[  0.00 s] LMI sweep: 40 decay rates in (1, 16)")
        raise exc

    return certify


@pytest.mark.parametrize(
    ("exc", "sentence"),
    [
        (OverflowError("(34, 'Numerical result out of range')"), "a number overflowed"),
        (FloatingPointError("overflow encountered in multiply"), "a floating-point error"),
        (OSError(errno.ENOSPC, "No space left on device"), "the disk is full"),
        (MemoryError(), "the run ran out of memory"),
    ],
    ids=["overflow", "floating-point", "enospc", "memory"],
)
def test_failures_in_certify_are_exit_3_naming_the_stage(
    tmp_path, capsys, monkeypatch, exc, sentence
) -> None:
    import romsynth.pipeline.certify

    monkeypatch.setattr(romsynth.pipeline.certify, "certify_run", _certify_raising(exc))
    out = tmp_path / "out"
    code = main(["certify", str(PROBLEMS / "double_integrator.yaml"), "--out", str(out),
                 "--no-validate", "--quiet"])  # fmt: skip
    assert code == 3
    err = capsys.readouterr().err
    assert f"{sentence} in stage: LMI sweep: 40 decay rates in (1, 16)" in err, err
    _no_traceback(err)
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_full_disk_while_writing_the_code_is_exit_3(tmp_path, capsys, monkeypatch) -> None:
    import romsynth.emit

    def full(*_args, **_kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", "x_safety.c")

    monkeypatch.setattr(romsynth.emit, "emit", full)
    out = tmp_path / "out"
    assert main(["emit", str(PROBLEMS / "double_integrator.yaml"), "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "the disk is full in stage: emitting and checking the controller code" in err
    _no_traceback(err)
    assert not (out / "code").exists()


def test_a_file_size_limit_is_exit_3_with_one_sentence(tmp_path) -> None:
    out = tmp_path / "out"

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (10000, 10000))

    result = _cli("emit", PROBLEMS / "double_integrator.yaml", "--out", out, preexec_fn=limit)
    assert result.returncode == 3, result.stderr
    assert "a file exceeded the file size limit in stage:" in result.stderr
    _no_traceback(result.stderr)
    assert not (out / "code").exists()
    assert not [p for p in tmp_path.rglob(".staging-*")], "no staging folder left"


def test_a_worker_killed_by_a_signal_is_exit_3_naming_the_signal(capsys) -> None:
    from romsynth.core import limits

    def die(report):
        import faulthandler

        faulthandler.disable()  # pytest's: no dump of the worker's stack on stderr
        report("computing something")
        os.kill(os.getpid(), signal.SIGSEGV)

    assert limits.run_limited(die, timeout=30, memory_mb=0) == 3
    err = capsys.readouterr().err
    assert "the worker was killed by signal SIGSEGV in stage: computing something" in err
    assert limits.run_limited(die, timeout=30, memory_mb=64) == 3
    err = capsys.readouterr().err
    assert "ran out of memory in stage: computing something (--memory 64 MB" in err
