"""The certificate digest: one SHA-256 that names a certificate, carried by its code.

The digest is the SHA-256 (hex) of the canonical JSON of the certificate with its
top-level ``code`` member removed::

    data = json.load(open("DIR/certificate.json"))
    data.pop("code", None)
    canonical = json.dumps(data, sort_keys=True, separators=(",", ":"),
                           ensure_ascii=True, allow_nan=False).encode("ascii")
    digest = hashlib.sha256(canonical).hexdigest()

``code`` is left out because it is written *after* the code is emitted and holds the
code files' hashes (the code carries the digest, so the digest cannot cover the code);
everything else (status, guarantee, every condition, constant and matrix) is covered.
The digest does not depend on the file's layout (indentation, key order), only on its
content.

The emitted C header, C source, Python module and code README carry it as one line of
the exact form ``certificate digest: <64 lowercase hex>`` (:data:`DIGEST_LINE`), and the
certificate's code record holds ``certificate_digest`` and ``files`` (name -> SHA-256 of
every file in ``code/``). :func:`check_code_folder` compares the three. Standard library
only.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "DIGEST_LINE",
    "DIGEST_PATTERN",
    "CodeCheck",
    "certificate_digest",
    "check_code_folder",
    "digest_line",
    "file_sha256",
]

#: The exact form the emitted files carry the digest in (``{}``: 64 lowercase hex digits).
DIGEST_LINE = "certificate digest: {}"
#: Finds that line in a file (group 1: the digest).
DIGEST_PATTERN = re.compile(r"certificate digest: ([0-9a-f]{64})(?![0-9a-f])")
_HEX64 = re.compile(r"[0-9a-f]{64}")
_IGNORED = "__pycache__"


def certificate_digest(data: dict) -> str:
    """SHA-256 (hex) of the canonical JSON of ``data`` without its top-level ``code``.

    ``data`` is the certificate as JSON (``json.load`` of ``certificate.json``, or
    ``json.loads(Certificate.to_json())``); it is not modified.
    """
    if not isinstance(data, dict):
        raise TypeError("a certificate is a JSON object")
    rest = {key: value for key, value in data.items() if key != "code"}
    canonical = json.dumps(
        rest, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False
    ).encode("ascii")
    return hashlib.sha256(canonical).hexdigest()


def digest_line(digest: str) -> str:
    """``certificate digest: <digest>`` (the form every emitted file carries)."""
    if not _HEX64.fullmatch(digest):
        raise ValueError("a certificate digest is 64 lowercase hex digits")
    return DIGEST_LINE.format(digest)


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    sha = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 16), b""):
            sha.update(block)
    return sha.hexdigest()


def code_files(code_dir: str | Path) -> dict[str, str]:
    """Relative POSIX name -> SHA-256 of every file under ``code_dir`` (``__pycache__``
    ignored): what the certificate's ``code.files`` records."""
    root = Path(code_dir)
    out = {}
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root)
        if _IGNORED in rel.parts or not path.is_file():
            continue
        out[rel.as_posix()] = file_sha256(path)
    return out


@dataclass(frozen=True)
class CodeCheck:
    """Does ``DIR/code/`` match the certificate ``DIR/certificate.json`` beside it?

    Attributes
    ----------
    present
        ``DIR/code/`` exists. When it does not, nothing is compared and ``ok`` is True
        (a certificate without code is not a failure by itself).
    ok
        Every file of ``code.files`` is in ``code/`` with its recorded SHA-256, no other
        file is there (``__pycache__`` ignored), the code record's ``certificate_digest``
        and every ``certificate digest:`` line in the code equal the certificate's
        recomputed digest, and the header, the Python module and README.md carry one.
    detail
        One line: ``matches: ...`` or the problems, ``DIFFERS: <file> (sha256 <on disk>
        recorded <recorded>)``, ``MISSING: ...``, ``UNLISTED: ...``, ``DIGEST: ...``,
        separated by ``; ``.
    differs
        The names of the files concerned (changed, missing, unlisted, or carrying
        another or no digest), sorted.
    """

    present: bool
    ok: bool
    detail: str
    differs: tuple[str, ...] = ()


def _short(text: object) -> str:
    return f"{str(text)[:12]}..."


def _carries_digest(name: str) -> bool:
    """The files that must carry the digest line: header, source, Python module, README."""
    base = name.rsplit("/", 1)[-1]
    return base == "README.md" or base.endswith(("_safety.h", "_safety.c", "_safety.py"))


def _compare_files(listed: dict, on_disk: dict[str, str]) -> tuple[list[str], set[str]]:
    """The files missing, changed or not listed: (messages, names)."""
    problems: list[str] = []
    differs: set[str] = set()
    for name in sorted(listed):
        recorded = listed[name]
        actual = on_disk.get(name)
        if actual is None:
            problems.append(f"MISSING: {name} (recorded {_short(recorded)})")
            differs.add(name)
        elif actual != recorded:
            problems.append(
                f"DIFFERS: {name} (sha256 {_short(actual)} recorded {_short(recorded)})"
            )
            differs.add(name)
    for name in sorted(set(on_disk) - set(listed)):
        problems.append(f"UNLISTED: {name} (sha256 {_short(on_disk[name])}, not in code.files)")
        differs.add(name)
    return problems, differs


def _check_digest_lines(
    root: Path, on_disk: dict[str, str], digest: str
) -> tuple[list[str], set[str]]:
    """The files that carry no digest line, or another certificate's: (messages, names)."""
    problems: list[str] = []
    differs: set[str] = set()
    carried: dict[str, set[str]] = {}
    for name in sorted(on_disk):
        try:
            text = (root / name).read_text(encoding="ascii", errors="replace")
        except OSError:
            continue
        found = set(DIGEST_PATTERN.findall(text))
        if found:
            carried[name] = found
        elif _carries_digest(name):
            problems.append(f"DIGEST: {name} carries no '{DIGEST_LINE.format('<hex>')}' line")
            differs.add(name)
    wrong = sorted(name for name, found in carried.items() if found != {digest})
    if wrong:
        others = sorted(set().union(*(carried[n] for n in wrong)) - {digest})
        problems.append(
            f"DIGEST: {', '.join(wrong)} carry certificate digest "
            f"{', '.join(_short(d) for d in others)}, the certificate's is {_short(digest)} "
            "(the certificate or the code was changed after certify)"
        )
        differs.update(wrong)
    return problems, differs


def check_code_folder(certificate_path: str | Path) -> CodeCheck:
    """Compare ``certificate_path.parent / "code"`` with the certificate's code record and
    digest (see :class:`CodeCheck`). Never raises for a bad folder: an unreadable
    certificate or file is reported in ``detail`` with ``ok`` False."""
    certificate_path = Path(certificate_path)
    root = certificate_path.parent / "code"
    if not root.is_dir():
        return CodeCheck(False, True, f"no code/ folder beside {certificate_path.name}")
    try:
        data = json.loads(certificate_path.read_text(encoding="utf-8"))
        digest = certificate_digest(data)
    except (OSError, UnicodeDecodeError, ValueError, TypeError) as exc:
        return CodeCheck(True, False, f"the certificate cannot be read: {exc}")
    record = data.get("code")
    record = record if isinstance(record, dict) else {}
    listed = record.get("files")
    if not isinstance(listed, dict) or not listed:
        return CodeCheck(
            True,
            False,
            "the certificate's code record lists no files (code.files): the code/ folder "
            "cannot be checked against it",
            tuple(sorted(code_files(root))),
        )
    try:
        on_disk = code_files(root)
    except OSError as exc:
        return CodeCheck(True, False, f"code/ cannot be read: {exc}")
    problems, differs = _compare_files(listed, on_disk)
    recorded_digest = record.get("certificate_digest")
    if recorded_digest != digest:
        problems.append(
            f"DIGEST: the certificate's digest is {_short(digest)}, its code record says "
            f"{_short(recorded_digest)} (the certificate was changed after its code was emitted)"
        )
    more, wrong = _check_digest_lines(root, on_disk, digest)
    problems += more
    differs |= wrong
    if problems:
        return CodeCheck(True, False, "; ".join(problems), tuple(sorted(differs)))
    return CodeCheck(
        True,
        True,
        f"matches: {len(listed)} files with their recorded sha256, each carrying certificate "
        f"digest {_short(digest)}",
    )
