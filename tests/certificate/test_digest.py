"""The certificate digest: one SHA-256 of the certificate without its ``code`` member,
carried by the emitted code, the code README, the report and ``certify --json``, and
compared with the code folder by :func:`romsynth.certificate.digest.check_code_folder`.

One certify of the double integrator per module (no validation); the tests that change
the folder work on copies.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import shutil
from pathlib import Path

import pytest

from romsynth.certificate.digest import certificate_digest, check_code_folder
from romsynth.cli import main

from helpers import PROBLEMS

CARRIERS = ("_safety.h", "_safety.c", "_safety.py", "README.md")


def _pure_digest(path: Path) -> str:
    """The digest by the recipe of docs/certificate.md, standard library only."""
    with open(path, encoding="utf-8") as f:
        data = json.load(f)
    data.pop("code", None)
    canonical = json.dumps(
        data, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False
    ).encode("ascii")
    return hashlib.sha256(canonical).hexdigest()


@pytest.fixture(scope="module")
def certified(tmp_path_factory):
    out = tmp_path_factory.mktemp("digest") / "di"
    stdout = io.StringIO()
    argv = ["certify", str(PROBLEMS / "double_integrator.yaml"), "--out", str(out)]
    with contextlib.redirect_stdout(stdout):
        # --timeout 0: in this process (the time-limited run forks a child whose stdout
        # redirect_stdout does not see)
        code = main([*argv, "--json", "--quiet", "--no-validate", "--timeout", "0"])
    assert code == 0, stdout.getvalue()
    return out, json.loads(stdout.getvalue().strip().splitlines()[-1])


@pytest.fixture
def copy(certified, tmp_path) -> Path:
    folder = tmp_path / "copy"
    shutil.copytree(certified[0], folder)
    return folder


def test_the_digest_is_carried_everywhere(certified) -> None:
    out, line = certified
    digest = _pure_digest(out / "certificate.json")
    data = json.loads((out / "certificate.json").read_text())
    assert certificate_digest(data) == digest
    assert line["digest"] == digest
    assert data["code"]["certificate_digest"] == digest
    assert "certificate_sha256_before_code" not in data["code"]
    code = out / "code"
    on_disk = {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in code.iterdir() if p.is_file()
    }
    assert data["code"]["files"] == on_disk and len(on_disk) == 5
    carriers = [name for name in on_disk if name.endswith(CARRIERS)]
    assert len(carriers) == 4 and "README.md" in carriers
    for name in carriers:
        text = (code / name).read_text(encoding="ascii")
        assert f"certificate digest: {digest}" in text, name
    for report in ("report.md", "report.html"):
        assert digest in (out / report).read_text(encoding="utf-8"), report


def test_the_code_folder_matches_its_certificate(certified, copy) -> None:
    check = check_code_folder(certified[0] / "certificate.json")
    assert check.present and check.ok and check.differs == (), check.detail
    assert check.detail.startswith("matches")
    (copy / "code" / "__pycache__").mkdir()
    (copy / "code" / "__pycache__" / "x.cpython-311.pyc").write_bytes(b"\0")
    assert check_code_folder(copy / "certificate.json").ok  # byte code is ignored
    shutil.rmtree(copy / "code")
    absent = check_code_folder(copy / "certificate.json")
    assert not absent.present and absent.ok


def test_an_edited_code_file_differs(copy) -> None:
    source = next((copy / "code").glob("*_safety.c"))
    with open(source, "a") as f:
        f.write(" ")
    check = check_code_folder(copy / "certificate.json")
    assert not check.ok and check.differs == (source.name,)
    assert f"DIFFERS: {source.name} (sha256 " in check.detail and " recorded " in check.detail


def test_a_stray_or_missing_file_is_reported(copy) -> None:
    (copy / "code" / "stray.txt").write_text("x")
    (copy / "code" / "README.md").unlink()
    check = check_code_folder(copy / "certificate.json")
    assert not check.ok and set(check.differs) == {"stray.txt", "README.md"}
    assert "UNLISTED: stray.txt" in check.detail and "MISSING: README.md" in check.detail


def test_a_certificate_edited_after_certify_no_longer_matches_its_code(certified, copy) -> None:
    path = copy / "certificate.json"
    data = json.loads(path.read_text())
    digest = _pure_digest(path)
    # layout and the code member are outside the digest
    data["code"]["status"] = "anything"
    path.write_text(json.dumps(dict(reversed(list(data.items())))))
    assert _pure_digest(path) == digest and check_code_folder(path).ok
    data["guarantee"] += " (edited)"
    path.write_text(json.dumps(data, indent=2))
    assert _pure_digest(path) != digest
    check = check_code_folder(path)
    assert not check.ok and "DIGEST" in check.detail
    assert {n for n in data["code"]["files"] if n.endswith(CARRIERS)} <= set(check.differs)


def test_emit_keeps_the_certificate_and_carries_its_digest(copy) -> None:
    before = (copy / "certificate.json").read_bytes()
    stdout = io.StringIO()
    argv = ["emit", str(PROBLEMS / "double_integrator.yaml"), "--out", str(copy)]
    with contextlib.redirect_stdout(stdout):
        assert main(argv) == 0
    assert (copy / "certificate.json").read_bytes() == before
    digest = _pure_digest(copy / "certificate.json")
    assert f"certificate digest {digest}: code/ matches" in stdout.getvalue()
    assert check_code_folder(copy / "certificate.json").ok
