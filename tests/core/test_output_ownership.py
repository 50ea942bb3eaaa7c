"""Output folders are romsynth's only when its manifest says so (docs/security.md, item 8).

romsynth replaces a folder (certify) or writes into one (emit's code/, simulate's data/,
report's files) only when it is new, empty, or exactly what its romsynth-manifest.json
lists; anything else is refused with exit 2 and a sentence naming the files, before any
work and again just before the swap. The heavy stages are replaced by stubs where the test
is about the folder, not the certificate (one real certify builds the template folder).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import pytest

import romsynth.core.output
from romsynth.certificate.digest import check_code_folder
from romsynth.certificate.records import Certificate
from romsynth.cli import main
from romsynth.core.output import (
    MANIFEST,
    FolderRefused,
    OutputFolder,
    ownership,
    read_manifest,
)

from helpers import PROBLEMS

DI = PROBLEMS / "double_integrator.yaml"
#: in this process (no limited worker: monkeypatched stages and capsys apply)
INPROC = ["--timeout", "0", "--memory", "0"]
FAST = ["--no-validate", "--quiet", *INPROC]


def _tree(root: Path) -> dict[str, str]:
    """Every entry under root (hidden ones too) -> its SHA-256, 'dir' or its link target."""
    out = {}
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root).as_posix()
        if path.is_symlink():
            out[rel] = "link:" + os.readlink(path)
        elif path.is_dir():
            out[rel] = "dir"
        else:
            out[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    """A folder written by a real ``romsynth certify`` (nobody touched it)."""
    out = tmp_path_factory.mktemp("template") / "di"
    assert main(["certify", str(DI), "--out", str(out), *FAST]) == 0
    assert ownership(out).owned
    return out


@pytest.fixture
def folder(template, tmp_path) -> Path:
    """A private copy of the template, in a parent of its own (tmp_path/di)."""
    out = tmp_path / "di"
    shutil.copytree(template, out)
    return out


@pytest.fixture
def stubs(template, monkeypatch) -> dict[str, int]:
    """certify returns the template's certificate and the code stage writes one file:
    a certify run takes a second or two. Counts the calls to certify."""
    return _stub_stages(template, monkeypatch)


def _run_of(certificate, problem, options, progress):
    """A certify run that returns ``certificate`` (its products built by the later stages)."""
    from romsynth.core.stage import CertifyOptions, Context
    from romsynth.pipeline.certify import CertifyRun

    options = options or CertifyOptions()
    return CertifyRun(certificate, Context(problem, options, declared=problem))


def _stub_stages(template, monkeypatch) -> dict[str, int]:
    certificate = Certificate.read(template / "certificate.json")
    calls = {"certify": 0}

    def fake_certify(problem, options=None, progress=None, black_box=None):
        calls["certify"] += 1
        return _run_of(certificate, problem, options, progress)

    def fake_emit(folder, problem, cert):
        (folder / "code").mkdir(exist_ok=True)
        (folder / "code" / "stub.txt").write_text("code stage stubbed\n")
        return cert, True

    monkeypatch.setattr("romsynth.pipeline.certify.certify_run", fake_certify)
    monkeypatch.setattr("romsynth.cli._emit_into", fake_emit)
    return calls


# ------------------------------------------------------------------------ refused, untouched
@pytest.mark.parametrize("kind", ["hand_made", "romsynth_plus_a_note"])
def test_a_certificate_folder_holding_a_foreign_file_is_refused_untouched(
    kind, folder, tmp_path, stubs, capsys
) -> None:
    if kind == "hand_made":  # a certificate.json, but no manifest: not shown to be ours
        shutil.rmtree(folder)
        folder.mkdir()
        (folder / "certificate.json").write_text("{}")
    (folder / "notes.txt").write_text("my notes")
    before = _tree(tmp_path)
    assert main(["certify", str(DI), "--out", str(folder), *FAST]) == 2
    err = capsys.readouterr().err
    assert f"--out {folder}: holds files romsynth did not write (" in err
    assert "notes.txt" in err and "refusing to replace it" in err
    assert _tree(tmp_path) == before, "the folder and its parent are left byte for byte"
    assert stubs["certify"] == 0, "refused before any work"


def test_a_folder_holding_the_problem_file_is_refused_untouched(
    folder, tmp_path, stubs, capsys
) -> None:
    problem = folder / "problem.yaml"
    shutil.copy(DI, problem)
    before = _tree(tmp_path)
    for argv in (
        ["certify", str(problem), "--out", str(folder), *FAST],
        ["emit", str(problem), "--out", str(folder), *INPROC],
        ["simulate", str(problem), "--out", str(folder), "--quiet", *INPROC],
    ):
        assert main(argv) == 2, argv
        assert "holds the problem file" in capsys.readouterr().err, argv
    # in a sub-folder, and in a folder holding nothing else
    nested = tmp_path / "mine"
    (nested / "inputs").mkdir(parents=True)
    shutil.copy(DI, nested / "inputs" / "problem.yaml")
    before = _tree(tmp_path)
    argv = ["certify", str(nested / "inputs" / "problem.yaml"), "--out", str(nested), *FAST]
    assert main(argv) == 2
    assert "holds the problem file" in capsys.readouterr().err
    assert _tree(tmp_path) == before
    assert stubs["certify"] == 0


def test_a_file_edited_after_certify_is_refused_naming_it(folder, tmp_path, stubs, capsys) -> None:
    report = folder / "report.md"
    original = report.read_bytes()
    report.write_bytes(original + b"\nmy review comment\n")
    before = _tree(tmp_path)
    assert main(["certify", str(DI), "--out", str(folder), *FAST]) == 2
    err = capsys.readouterr().err
    assert "files changed since romsynth wrote them (report.md)" in err, err
    # the other commands refuse to write into it too
    for argv in (
        ["emit", str(DI), "--out", str(folder), *INPROC],
        ["simulate", str(DI), "--out", str(folder), "--quiet", "--horizon", "1", *INPROC],
        ["report", str(folder), *INPROC],
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert "report.md" in err and "refusing to write into it" in err, argv
    assert _tree(tmp_path) == before
    # a removed file, too
    report.unlink()
    assert main(["certify", str(DI), "--out", str(folder), *FAST]) == 2
    assert "lacks files romsynth wrote (report.md)" in capsys.readouterr().err
    # undoing the edit makes the folder romsynth's again
    report.write_bytes(original)
    assert ownership(folder).owned
    assert main(["certify", str(DI), "--out", str(folder), *FAST]) == 0
    assert stubs["certify"] == 1


def test_a_foreign_file_in_a_sub_folder_or_a_link_is_named(folder, capsys) -> None:
    (folder / "code" / "my_driver.c").write_text("int main(void) { return 0; }\n")
    (folder / "data" / "link.npz").symlink_to(folder / "data" / "nominal.npz")
    state = ownership(folder)
    assert state.foreign == ("code/my_driver.c", "data/link.npz")
    assert main(["certify", str(DI), "--out", str(folder), *FAST]) == 2
    assert "(code/my_driver.c, data/link.npz)" in capsys.readouterr().err


def test_bytecode_caches_are_not_foreign(folder) -> None:
    cache = folder / "code" / "__pycache__"
    cache.mkdir()
    (cache / "double_integrator_safety.cpython-311.pyc").write_bytes(b"\0")
    assert ownership(folder).owned
    assert check_code_folder(folder / "certificate.json").ok, "the manifest is not in code/"


# ------------------------------------------------------------------------------ replaced
def test_a_folder_romsynth_wrote_and_nobody_touched_is_replaced(folder, tmp_path, stubs) -> None:
    old_code = sorted(p.name for p in (folder / "code").iterdir())
    assert "stub.txt" not in old_code
    assert main(["certify", str(DI), "--out", str(folder), *FAST]) == 0
    assert sorted(p.name for p in (folder / "code").iterdir()) == ["stub.txt"], "whole"
    assert ownership(folder).owned
    listed = read_manifest(folder)
    assert "code/stub.txt" in listed and "certificate.json" in listed
    assert sorted(p.name for p in tmp_path.iterdir()) == ["di"], "no staging folder left"
    data = json.loads((folder / MANIFEST).read_text())
    assert data["format"] == "romsynth-manifest" and data["format_version"] == 1
    assert data["romsynth_version"] == romsynth.__version__


def test_a_new_or_empty_folder_is_written(tmp_path, stubs) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["certify", str(DI), "--out", str(empty), *FAST]) == 0
    assert main(["certify", str(DI), "--out", str(tmp_path / "new" / "di"), *FAST]) == 0
    assert ownership(empty).owned and ownership(tmp_path / "new" / "di").owned


def test_simulate_emit_and_report_keep_the_manifest_true(
    folder, tmp_path, template, monkeypatch
) -> None:
    simulate = ["simulate", str(DI), "--out", str(folder), "--alpha", "1", "--horizon", "1"]
    assert main([*simulate, "--quiet", "--json", *INPROC]) == 0
    assert ownership(folder).owned
    listed = read_manifest(folder)
    assert {"data/simulate.json", "data/simulate_alpha_1.npz", "data/nominal.npz"} <= set(listed)
    assert main(["report", str(folder), *INPROC]) == 0
    assert ownership(folder).owned
    assert main(["emit", str(DI), "--out", str(folder), *INPROC]) == 0
    assert ownership(folder).owned
    assert check_code_folder(folder / "certificate.json").ok
    # emit into a new folder: the folder gets its own manifest, listing code/ only
    fresh = tmp_path / "fresh"
    assert main(["emit", str(DI), "--out", str(fresh), *INPROC]) == 0
    assert ownership(fresh).owned
    assert all(name.startswith("code/") for name in read_manifest(fresh))
    calls = _stub_stages(template, monkeypatch)
    assert main(["certify", str(DI), "--out", str(folder), *FAST]) == 0, "still romsynth's"
    assert ownership(folder).owned and calls["certify"] == 1


# -------------------------------------------------------------------------- not writable
def test_a_parent_that_cannot_be_written_is_refused_before_work(
    tmp_path, stubs, monkeypatch, capsys
) -> None:
    parent = tmp_path / "locked"
    parent.mkdir()
    real = os.access
    monkeypatch.setattr(
        romsynth.core.output.os,
        "access",
        lambda path, mode, **kw: False if Path(path) == parent else real(path, mode, **kw),
    )
    out = parent / "di"
    assert main(["certify", str(DI), "--out", str(out), *FAST]) == 2
    err = capsys.readouterr().err
    assert f"--out {out}: cannot write in {parent}" in err, err
    assert stubs["certify"] == 0, "refused before any work"
    assert list(parent.iterdir()) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores permissions")
def test_a_read_only_parent_is_refused_before_work(tmp_path, stubs, capsys) -> None:
    parent = tmp_path / "locked"
    parent.mkdir()
    parent.chmod(0o500)
    try:
        assert main(["certify", str(DI), "--out", str(parent / "di"), *FAST]) == 2
        assert f"cannot write in {parent}" in capsys.readouterr().err
        assert stubs["certify"] == 0
    finally:
        parent.chmod(0o700)


def test_an_out_below_a_file_is_refused(tmp_path, stubs, capsys) -> None:
    (tmp_path / "afile").write_text("x")
    assert main(["certify", str(DI), "--out", str(tmp_path / "afile" / "di"), *FAST]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert main(["certify", str(DI), "--out", str(tmp_path / "afile"), *FAST]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    assert stubs["certify"] == 0


# -------------------------------------------------------------------- changed during a run
@pytest.mark.parametrize("timeout", ["0", "120"], ids=["in_process", "forked_worker"])
@pytest.mark.parametrize("stage", ["certify", "emit"])
def test_a_file_dropped_in_during_the_run_is_refused_at_commit(
    stage, timeout, folder, tmp_path, template, monkeypatch, capfd
) -> None:
    """A user drops a file into DIR during the solve (found when the staging folder is
    entered) or while the staging folder is being filled (found by commit's re-check)."""
    certificate = Certificate.read(template / "certificate.json")
    committed = {"swapped": False}

    def a_user_writes():
        (folder / "late.txt").write_text("written while certify ran")

    def fake_certify(problem, options=None, progress=None, black_box=None):
        if stage == "certify":
            a_user_writes()
        return _run_of(certificate, problem, options, progress)

    def fake_emit(staging, problem, cert):
        assert staging.name.startswith(".staging-di-"), "inside the staging folder"
        if stage == "emit":
            a_user_writes()
        return cert, True

    real_commit = OutputFolder.commit

    def commit(self):
        real_commit(self)
        if self.final == folder.resolve():
            committed["swapped"] = True  # (seen in this process only)

    monkeypatch.setattr("romsynth.pipeline.certify.certify_run", fake_certify)
    monkeypatch.setattr("romsynth.cli._emit_into", fake_emit)
    monkeypatch.setattr(OutputFolder, "commit", commit)
    before = _tree(tmp_path)
    argv = ["certify", str(DI), "--out", str(folder), "--no-validate", "--quiet"]
    limits = INPROC if timeout == "0" else ["--timeout", timeout]  # else: a forked worker
    assert main([*argv, *limits]) == 2
    err = capfd.readouterr().err
    assert "holds files romsynth did not write (late.txt)" in err, err
    assert (folder / "late.txt").read_text() == "written while certify ran"
    before["di/late.txt"] = hashlib.sha256(b"written while certify ran").hexdigest()
    assert _tree(tmp_path) == before, "the old folder is intact, no staging folder is left"
    assert not committed["swapped"]


def test_a_sub_folder_commit_rechecks_its_owner(folder, tmp_path) -> None:
    before = _tree(tmp_path)
    refused = pytest.raises(FolderRefused, match=r"late\.txt")
    with refused, OutputFolder(folder / "code", root=folder) as out:
        (out.path / "x.c").write_text("int x;\n")
        (folder / "late.txt").write_text("dropped in")
        out.commit()
    (folder / "late.txt").unlink()
    assert _tree(tmp_path) == before, "code/ untouched, the staging folder removed"


@pytest.mark.parametrize(
    "files", [{"../outside.txt": "0" * 64}, {"certificate.json": "not a hash"}, []]
)
def test_a_malformed_manifest_makes_the_folder_foreign(folder, files, capsys) -> None:
    data = json.loads((folder / MANIFEST).read_text())
    data["files"] = files
    (folder / MANIFEST).write_text(json.dumps(data))
    state = ownership(folder)
    assert not state.owned and MANIFEST in state.reason
    assert main(["certify", str(DI), "--out", str(folder), *FAST]) == 2
    assert f"{MANIFEST}" in capsys.readouterr().err
