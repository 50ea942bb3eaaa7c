"""``emit``: write the safety code of a problem (C99 header/source/harness, Python, README)."""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from romsynth.certificate.records import Certificate
from romsynth.emit.functions import (
    CertificateData,
    FunctionSpec,
    build_functions,
    certificate_data,
    interface_control,
)
from romsynth.emit.writer import Layout, c_harness, c_header, c_source, python_module, readme
from romsynth.filters.rom import RomFilter
from romsynth.spec.problem import Problem

__all__ = ["EmittedCode", "emit"]


@dataclass(frozen=True, eq=False)
class EmittedCode:
    """What :func:`emit` wrote.

    Attributes
    ----------
    name
        The sanitized problem name (C prefix ``rs_<name>_``, files ``<name>_*``).
    out_dir
        The folder written.
    files
        Role (``header``, ``source``, ``harness``, ``python``, ``readme``) -> path.
    hashes
        File name -> SHA-256 of its bytes (README.md included).
    functions
        The emitted functions, in file order.
    problem_sha256, certificate_digest, certificate_status
        What the code belongs to: the problem file's SHA-256, the certificate's digest
        (:func:`romsynth.certificate.digest.certificate_digest`, carried by the code as a line
        ``certificate digest: <hex>``) and status (None without a certificate).
    notes
        What was left out and why (no interface, no V).
    control
        The interface expression emitted (None for a black box).
    certificate
        The certificate data V and B were emitted from.
    """

    name: str
    out_dir: Path
    files: dict[str, Path]
    hashes: dict[str, str]
    functions: tuple[FunctionSpec, ...]
    problem_sha256: str
    certificate_digest: str | None
    certificate_status: str | None
    notes: tuple[str, ...]
    control: sp.ImmutableMatrix | None = None
    certificate: CertificateData | None = None

    def function(self, key: str) -> FunctionSpec | None:
        return next((f for f in self.functions if f.key == key), None)


def _write(path: Path, text: str) -> str:
    """Write ``text`` atomically; return the SHA-256 of its bytes."""
    data = text.encode("ascii")
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return hashlib.sha256(data).hexdigest()


def _notes(control, cert: CertificateData | None, problem: Problem) -> list[str]:
    notes = []
    if control is None:
        notes.append(
            "The interface is a black box: `interface` and `step` are not emitted; call "
            "`command` for r and r_ff and pass them to your tracking controller."
        )
    elif problem.interface.synthesis is not None:
        notes.append("The interface was synthesized by romsynth (the certificate's, if given).")
    if cert is not None and not cert.has_V:
        notes.append("The certificate has no P or error coordinates: V and B are not emitted.")
    if cert is not None and cert.has_V and cert.mu is None:
        notes.append("The certificate has no mu: B is not emitted.")
    if cert is not None and cert.status != "certified":
        notes.append("The certificate's status is not `certified`: V and B carry no guarantee.")
    return notes


def _write_files(
    lay: Layout, functions: list, out: Path, notes: list[str]
) -> tuple[dict[str, Path], dict[str, str]]:
    """Write the four code files, then the README that lists their hashes.

    Returns ``(files, hashes)``: role -> path, and file name -> sha256.
    """
    out.mkdir(parents=True, exist_ok=True)
    texts = {
        "header": (f"{lay.name}_safety.h", c_header(lay, functions)),
        "source": (f"{lay.name}_safety.c", c_source(lay, functions)),
        "harness": (f"{lay.name}_harness.c", c_harness(lay, functions)),
        "python": (f"{lay.name}_safety.py", python_module(lay, functions)),
    }
    files, hashes = {}, {}
    for role, (fname, text) in texts.items():
        files[role] = out / fname
        hashes[fname] = _write(out / fname, text)
    text = readme(lay, functions, dict(hashes), notes)
    files["readme"] = out / "README.md"
    hashes["README.md"] = _write(out / "README.md", text)
    return files, hashes


def emit(
    problem: Problem,
    rom_filter: RomFilter,
    out_dir: str | Path,
    certificate: Certificate | None = None,
    certificate_digest: str | None = None,
) -> EmittedCode:
    """Write ``<name>_safety.{h,c,py}``, ``<name>_harness.c`` and ``README.md`` to ``out_dir``.

    Parameters
    ----------
    problem
        The validated problem (a synthesized interface is taken from the certificate when
        it states one, otherwise synthesized now).
    rom_filter
        ``romsynth.filters.problem.problem_filter(problem)``.
    out_dir
        Created when missing; existing emitted files are replaced.
    certificate
        When given, V(x) and B(x) are emitted from its P, error coordinates and mu; it must
        belong to this problem file (``problem_sha256``).
    certificate_digest
        The certificate's digest, when the caller computed it from the file's JSON
        (``romsynth emit``); by default computed from ``certificate.to_json()``.

    Returns
    -------
    EmittedCode

    Raises
    ------
    EmitInputError
        The certificate belongs to another problem file or does not parse (exit 2).
    EmitError
        An expression uses an operation without a printer (exit 3).
    """
    cert = (
        None if certificate is None else certificate_data(problem, certificate, certificate_digest)
    )
    control = interface_control(problem, certificate)
    functions = build_functions(problem, rom_filter, control, cert)
    lay = Layout.of(problem, cert)
    out = Path(out_dir)
    notes = _notes(control, cert, problem)
    files, hashes = _write_files(lay, functions, out, notes)
    return EmittedCode(
        name=lay.name,
        out_dir=out,
        files=files,
        hashes=hashes,
        functions=tuple(spec for spec, _ in functions),
        problem_sha256=problem.source.sha256,
        certificate_digest=None if cert is None else cert.digest,
        certificate_status=None if cert is None else cert.status,
        notes=tuple(notes),
        control=control,
        certificate=cert,
    )
