"""The library API: what each ``romsynth`` command does, as one function.

:func:`certify` is ``romsynth certify``: it checks the output folder before any work,
runs the certifying stages (:func:`romsynth.pipeline.certify.certify_run`), the
validation stage, and writes the folder (certificate, nominal run, checked code, review
report) through :class:`romsynth.core.output.OutputFolder`, from the products the run
built once (the problem with its synthesized interface, the ROM filter). The other
functions are the other commands: :func:`load_problem`, :func:`verify`,
:func:`simulate`, :func:`emit`, :func:`write_report`, :func:`inspect_problem`,
:func:`schema`.

Errors are :class:`romsynth.core.errors.RomsynthError` subclasses whose ``exit_code``
the command line returns (2 bad input, 3 solver or internal failure); nothing here
exits the interpreter. Importing this module is cheap: every stage is imported when
first used.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from romsynth.core.errors import EXIT_BAD_INPUT, EXIT_INTERNAL, RomsynthError
from romsynth.core.limits import exit_if_orphaned, note_output_parent, report_stage
from romsynth.core.stage import CertifyOptions  # the stage contract: every default

if TYPE_CHECKING:
    from romsynth.certificate.digest import CodeCheck as FolderCheck
    from romsynth.certificate.records import Certificate
    from romsynth.core.stage import Context
    from romsynth.emit import CodeCheck
    from romsynth.pipeline.certify import CertifyRun
    from romsynth.pipeline.sweep import SweepRun
    from romsynth.report import ReportFiles
    from romsynth.spec.problem import Problem
    from romsynth.verify import VerifyReport

__all__ = [
    "CertifyOptions",
    "CertifyResult",
    "CodeMismatch",
    "EmitResult",
    "Inspection",
    "SimulateResult",
    "UsageError",
    "certify",
    "default_code_stage",
    "default_out",
    "emit",
    "inspect_problem",
    "load_problem",
    "schema",
    "simulate",
    "validation_lines",
    "verify",
    "write_report",
]

#: the code stage's signature: (folder being written, the run's context, certificate)
#: -> (the certificate with its code record, whether the code computes what was certified)
CodeStage = Callable[[Path, "Context", "Certificate"], "tuple[Certificate, bool]"]


class CodeMismatch(RomsynthError):
    """The emitted code does not compute what was certified (exit 3): nothing was written."""

    exit_code = EXIT_INTERNAL


class UsageError(RomsynthError):
    """Arguments that do not fit the problem, e.g. a start of the wrong length (exit 2)."""

    exit_code = EXIT_BAD_INPUT


@dataclass(frozen=True)
class CertifyResult:
    """What :func:`certify` wrote and computed.

    Attributes
    ----------
    certificate
        The certificate as written to ``folder/certificate.json`` (validated when asked,
        with its code record when the code was emitted).
    folder
        The output folder (committed: it holds ``certificate.json``, ``data/``, ``code/``,
        ``report.html`` and ``report.md`` as asked, and romsynth's manifest).
    code_ok
        True when the code was emitted and computes what was certified; None when the
        code stage did not run (``code=False``). A mismatch raises :class:`CodeMismatch`.
    run
        The certify run: ``run.context`` holds the products (the problem with its
        synthesized interface, the model, the ROM filter, the error dynamics).
    report
        ``folder/report.html`` when the report was written; None when ``report=False``.
    """

    certificate: Certificate
    folder: Path
    code_ok: bool | None
    run: CertifyRun
    report: Path | None = None


@dataclass(frozen=True)
class SimulateResult:
    """What :func:`simulate` computed: one run per alpha, and the folder of ``data/``."""

    runs: tuple[SweepRun, ...]
    folder: Path


@dataclass(frozen=True)
class EmitResult:
    """What :func:`emit` wrote: the check of ``code/`` and its match with the certificate.

    Attributes
    ----------
    check
        The code check (:class:`romsynth.emit.CodeCheck`: status, worst scaled errors).
    folder
        The ``code/`` folder written.
    certificate_digest
        The digest of ``DIR/certificate.json`` the code carries; None when there is no
        certificate of this problem beside it (the code then has no V and no B).
    match
        Whether ``code/`` matches that certificate's code record
        (:func:`romsynth.certificate.digest.check_code_folder`); None without certificate.
    """

    check: CodeCheck
    folder: Path
    certificate_digest: str | None
    match: FolderCheck | None


@dataclass(frozen=True)
class Inspection:
    """What :func:`inspect_problem` derived: the description, and a synthesis refusal."""

    text: str
    refusal: str | None


# ------------------------------------------------------------------------------ loading
def validation_lines(certificate: Certificate) -> list[str]:
    """The lines about validation a reader must see beside the verdict (printed by the CLI):
    skipped, the runs that left the workspace Y, or the runs and no violation."""
    from romsynth.certificate.explain import validation_lines as lines

    return lines(certificate.validation)


def load_problem(path: str | Path) -> Problem:
    """Read, parse and validate a problem file.

    Returns
    -------
    Problem
        The validated problem (:class:`romsynth.spec.problem.Problem`).

    Raises
    ------
    ProblemError
        A file that cannot be read or any invalid content (exit code 2).
    """
    report_stage("loading the problem")
    from romsynth.spec import load_problem as load

    return load(path)


def _loaded(problem: str | Path | Problem) -> Problem:
    return load_problem(problem) if isinstance(problem, (str, Path)) else problem


def default_out(problem: Problem) -> Path:
    """The default output folder of a problem: ``reports/<name>``."""
    return Path("reports") / problem.name


def _label(out: Path, label: str | None) -> str:
    return label or f"the output folder {out}"


def _check_out(out: Path, target: Path, problem_file: str | Path, label: str) -> None:
    """Before any work: refuse (:class:`~romsynth.core.output.FolderRefused`, exit 2) an
    output folder ``out`` that holds the problem file, that romsynth does not own (new,
    empty, or exactly its manifest), or where ``target`` (``out`` or the sub-folder
    written) cannot be written."""
    from romsynth.core.output import check_owned, check_writable, refuse_holding

    refuse_holding(out, problem_file, label)
    check_owned(out, label, "replace" if target == out else "write into")
    check_writable(target, label)


# ------------------------------------------------------------------------------ certify
def certify(
    problem: str | Path | Problem,
    out: str | Path | None = None,
    *,
    validate: bool = True,
    code: bool = True,
    report: bool = True,
    options: CertifyOptions | None = None,
    progress: Callable[[str], None] | None = None,
    black_box: Callable | None = None,
    label: str | None = None,
    code_stage: CodeStage | None = None,
) -> CertifyResult:
    """Certify a problem and write its output folder, as ``romsynth certify`` does.

    Parameters
    ----------
    problem
        A problem file's path, or a problem already loaded (:func:`load_problem`).
    out
        The output folder (default ``reports/<name>``), replaced whole: only a new or
        empty folder, or one romsynth wrote and nobody changed since.
    validate, code, report
        Run the validation stage (simulations from starts in W), emit and check
        ``code/``, write ``report.html`` and ``report.md``.
    options
        Budgets and choices (:class:`CertifyOptions`, where every default lives).
    progress, black_box
        Called with each progress line (default: silent); a trusted callable
        ``k(x, r, r_ff) -> u`` for a black-box interface.
    label, code_stage
        How refusals name ``out`` (default ``the output folder <out>``); the code stage
        (default :func:`default_code_stage`; a test may stub it).

    Returns
    -------
    CertifyResult
        The certificate, the committed folder, whether the code checked, and the run.

    Raises
    ------
    ProblemError, FolderRefused
        Bad input, or a folder romsynth may not replace (exit 2), before any work.
    CodeMismatch
        The emitted code does not compute what was certified (exit 3); nothing written.
    """
    from romsynth.pipeline.certify import certify_run, validate_run

    problem = _loaded(problem)
    out = default_out(problem) if out is None else Path(out)
    label = _label(out, label)
    _check_out(out, out, problem.source.path, label)
    note_output_parent(out.resolve().parent)
    run = certify_run(problem, options or CertifyOptions(), _staged(progress), black_box)
    if validate:
        run = validate_run(run)
    stage = (code_stage or default_code_stage) if code else None
    certificate = _write_folder(run, out, problem.source.path, _Writing(stage, report, label))
    run = dataclasses.replace(run, certificate=certificate)  # the certificate as written
    return CertifyResult(certificate, out, True if code else None, run, _html(out, report))


def _html(out: Path, report: bool) -> Path | None:
    """The report page certify wrote (None when ``report=False``)."""
    return out / "report.html" if report else None


def _staged(progress: Callable[[str], None] | None) -> Callable[[str], None]:
    """The progress callback: timed lines (``[  1.23 s] text``) also name the stage that a
    bounded run reports when it runs out of time or memory."""

    def staged(line: str) -> None:
        if line.startswith("["):
            report_stage(line.split("] ", 1)[-1].removeprefix("stage: "))
        if progress is not None:
            progress(line)

    return staged


@dataclass(frozen=True)
class _Writing:
    """The folder-writing stages of :func:`certify` (None: the code stage does not run)."""

    code_stage: CodeStage | None
    report: bool
    label: str


def _write_folder(run: CertifyRun, out: Path, problem_file: str, stages: _Writing):
    """Write and commit the output folder; the certificate as written."""
    from romsynth.core.output import OutputFolder

    certificate = run.certificate
    stage = run.context.stage  # a timed start line on the progress callback, and the stage
    stage("stage: writing the output folder (certificate.json, data/)")
    with OutputFolder(out, label=stages.label) as folder:
        (folder.path / "certificate.json").write_text(certificate.to_json())
        if certificate.status in ("certified", "empirical"):
            from romsynth.validation.nominal import write_nominal

            stage("stage: simulating the nominal run for the report")
            ctx = run.context
            write_nominal(folder.path, ctx.problem, certificate, rom_filter=ctx.rom_filter)
        from romsynth.validation.trajectories import write_validation

        write_validation(folder.path, run.context.validation, certificate)
        if stages.code_stage is not None:
            stage("stage: emitting and checking the controller code (C99 and Python)")
            certificate, ok = stages.code_stage(folder.path, run.context, certificate)
            (folder.path / "certificate.json").write_text(certificate.to_json())
            if not ok:
                raise CodeMismatch(
                    "the emitted code does not compute what was certified "
                    f"({certificate.code.reason if certificate.code else ''}); nothing was written"
                )
        if stages.report:
            stage("stage: writing the report (report.html, report.md)")
            from romsynth.report import write_report as write

            write(folder.path, problem_file)
        exit_if_orphaned()  # a bounded run whose parent died (kill -9): never swap it in
        folder.commit()
    return certificate


def default_code_stage(folder: Path, context: Context, certificate: Certificate):
    """The code stage of :func:`certify` on the run's products.

    Returns
    -------
    tuple[Certificate, bool]
        :func:`romsynth.emit.stage.code_stage` on ``context.problem`` and
        ``context.rom_filter``; a run that stopped before building the filter (a QP
        filter, an unknown route) has its filter built here, once.
    """
    from romsynth.emit.stage import code_stage as stage

    rom_filter = context.rom_filter
    if rom_filter is None:
        from romsynth.filters.problem import problem_filter

        rom_filter = problem_filter(context.problem)
    return stage(folder, context.problem, rom_filter, certificate)


# ------------------------------------------------------------------------------ verify
def verify(
    folder_or_certificate: str | Path | CertifyResult,
    problem: str | Path | Problem | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> VerifyReport:
    """Re-check a certificate independently (no solver), as ``romsynth verify`` does.

    Parameters
    ----------
    folder_or_certificate
        A certificate folder (``DIR/certificate.json``), the certificate file, or a
        :class:`CertifyResult`.
    problem
        The problem file the certificate claims to certify (a path, or a loaded problem:
        its file is read); default the certificate's ``problem_file``, as written or
        relative to the certificate's folder and its ancestors.
    progress
        Called with each check's line.

    Returns
    -------
    VerifyReport
        Every re-checked condition; ``ok`` when all hold, ``negative`` when the
        certificate claims no guarantee (``ok`` then confirms its verdict).

    Raises
    ------
    ProblemError
        Either file cannot be read, or the certificate is malformed (exit 2).
    """
    if isinstance(folder_or_certificate, CertifyResult):
        folder_or_certificate = folder_or_certificate.folder
    path = Path(folder_or_certificate)
    certificate = path / "certificate.json" if path.is_dir() else path
    if problem is None:
        problem = _certificate_problem(certificate)
    elif not isinstance(problem, (str, Path)):
        problem = problem.source.path
    report_stage("reading the certificate and the problem")
    from romsynth.verify import verify as check

    return check(certificate, problem, progress=progress)


def _certificate_problem(certificate: Path) -> Path:
    """The problem file a certificate names: as written, else beside or above it."""
    from romsynth.certificate.records import Certificate
    from romsynth.core.errors import ProblemError

    declared = Path(Certificate.read(certificate).problem_file)
    places = [declared] + [p / declared for p in certificate.resolve().parents]
    found = next((p for p in places if p.is_file()), None)
    if found is None:
        raise ProblemError(
            f"the certificate's problem file {declared} was not found: pass the problem",
            "problem_file",
            str(certificate),
        )
    return found


# ------------------------------------------------------------------------------ simulate
def simulate(
    problem: str | Path | Problem,
    alphas: Sequence[float] | None = None,
    *,
    mu: float | None = None,
    epsilon: float | None = None,
    start: Sequence[float] | None = None,
    horizon: float = 10.0,
    out: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
    label: str | None = None,
) -> SimulateResult:
    """Certify and simulate the closed loop once per alpha, as ``romsynth simulate`` does.

    Parameters
    ----------
    problem
        A problem file's path or a loaded problem.
    alphas
        The alphas (default the problem's ``safety.alpha``).
    mu, epsilon, start, horizon
        Overrides of the problem's mu, epsilon and start state, and the horizon (s).
    out
        The folder (default ``reports/<name>``) whose ``data/`` receives
        ``simulate.json`` and ``simulate_alpha_<alpha>.npz`` (its other files stay).
    progress
        Called with each progress line.
    label
        How refusals name the folder.

    Returns
    -------
    SimulateResult
        The runs (certificate and trajectory per alpha) and the folder.

    Raises
    ------
    UsageError
        A start of the wrong length, or no start point (exit 2).
    FolderRefused
        A folder romsynth may not write into (exit 2), before any work.
    """
    from romsynth.pipeline.sweep import Overrides, run_sweep

    problem = _loaded(problem)
    alphas = [None] if alphas is None else list(alphas)  # None: the declared alpha, exact
    start = None if start is None else tuple(float(v) for v in start)
    out = default_out(problem) if out is None else Path(out)
    label = _label(out, label)
    _check_out(out, out / "data", problem.source.path, label)  # writes data/ only
    note_output_parent(out.resolve())
    report_stage("simulating")
    try:
        runs = run_sweep(problem, alphas, Overrides(None, mu, epsilon, start, horizon), progress)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    report_stage("writing the data folder")
    _write_data(out, runs, label)
    return SimulateResult(tuple(runs), out)


def _write_data(out: Path, runs: Sequence[SweepRun], label: str) -> None:
    """``out/data/``: each run's arrays and ``simulate.json`` (other files are kept)."""
    import shutil

    import numpy as np

    from romsynth.core.output import OutputFolder

    with OutputFolder(out / "data", root=out, label=label) as folder:
        old = out / "data"  # simulate replaces only its own files (nominal.npz stays)
        for path in old.iterdir() if old.is_dir() else ():
            if path.is_file() and not path.name.startswith("simulate"):
                shutil.copy2(path, folder.path / path.name)
        for run in runs:
            t = run.trajectory
            np.savez_compressed(
                folder.path / f"simulate_alpha_{run.alpha:g}.npz",
                t=t.t, x=t.x, h=t.h, tracking_error=t.tracking_error,
            )  # fmt: skip
        summary = [run.summary() for run in runs]
        (folder.path / "simulate.json").write_text(json.dumps(summary, indent=2) + "\n")
        exit_if_orphaned()
        folder.commit()


# ------------------------------------------------------------------------------ emit
def emit(
    problem: str | Path | Problem, out: str | Path | None = None, *, label: str | None = None
) -> EmitResult:
    """Emit and check the controller code into ``out/code/``, as ``romsynth emit`` does.

    The code carries V and B when ``out/certificate.json`` is this problem's certificate;
    ``certificate.json`` is never changed.

    Returns
    -------
    EmitResult
        The code check, the ``code/`` folder, the certificate digest and the match.

    Raises
    ------
    FolderRefused
        A folder romsynth may not write into (exit 2), before any work.
    CodeMismatch
        The emitted code does not compute what the problem defines (exit 3); ``code/``
        is not written.
    """
    from romsynth.certificate.digest import check_code_folder

    problem = _loaded(problem)
    out = default_out(problem) if out is None else Path(out)
    label = _label(out, label)
    note_output_parent(out.resolve())
    _check_out(out, out / "code", problem.source.path, label)  # writes code/ only
    certificate, digest = _certificate_beside(out, problem)
    report_stage("emitting and checking the controller code")
    check = _write_code(out, problem, certificate, digest, label)
    match = check_code_folder(out / "certificate.json") if certificate is not None else None
    return EmitResult(check, out / "code", digest, match)


def _certificate_beside(out: Path, problem: Problem):
    """``out/certificate.json`` and its digest when it is this problem's; else (None, None)."""
    if not (out / "certificate.json").exists():
        return None, None
    from romsynth.certificate.digest import certificate_digest
    from romsynth.certificate.records import Certificate

    report_stage("reading the certificate")
    text = (out / "certificate.json").read_text()
    certificate = Certificate.from_json(text, str(out / "certificate.json"))
    if certificate.problem_sha256 != problem.source.sha256:
        return None, None  # another problem's: emit without V and B
    return certificate, certificate_digest(json.loads(text))  # of the file as it is


def _write_code(out: Path, problem: Problem, certificate, digest, label: str):
    """Synthesize the interface and build the filter once, emit, check, commit."""
    from romsynth.core.output import OutputFolder
    from romsynth.emit import emit as emit_code
    from romsynth.emit import verify_emitted
    from romsynth.filters.problem import problem_filter
    from romsynth.interface.synthesis import with_interface

    concrete = with_interface(problem)
    rom_filter = problem_filter(concrete)
    with OutputFolder(out / "code", root=out, label=label) as folder:
        emitted = emit_code(
            concrete, rom_filter, folder.path, certificate=certificate, certificate_digest=digest
        )
        check = verify_emitted(emitted, concrete, rom_filter)
        if check.status == "mismatch":
            raise CodeMismatch(f"emitted code mismatch: {check.reason}")
        exit_if_orphaned()
        folder.commit()
    return check


# ------------------------------------------------------------------------------ report
def write_report(folder: str | Path, problem: str | Path | None = None) -> ReportFiles:
    """(Re)write ``folder/report.html`` and ``report.md``, as ``romsynth report`` does.

    Parameters
    ----------
    folder
        A certificate folder romsynth owns (exactly its manifest).
    problem
        The problem file (default the certificate's); typeset only when it is the
        certificate's (same SHA-256).

    Returns
    -------
    ReportFiles
        The files written, the figures not drawn and the warnings.

    Raises
    ------
    FolderRefused
        A folder romsynth does not own or cannot write into (exit 2).
    UsageError
        A folder whose certificate or data cannot be read (exit 2).
    """
    from romsynth.core.output import FolderRefused, check_owned, check_writable

    report_stage("writing the report")
    check_owned(folder, str(folder), "write into")  # before any work
    check_writable(Path(folder) / "figures", str(folder))
    from romsynth.report import write_report as write

    try:
        return write(folder, problem)
    except FolderRefused:  # changed while the report was built
        raise
    except (OSError, ValueError, TypeError) as exc:
        raise UsageError(f"{folder}: {exc}") from None


# ------------------------------------------------------------------------------ inspect
def inspect_problem(
    problem: str | Path | Problem,
    *,
    latex: bool = False,
    write: Callable[[str], Any] | None = None,
) -> Inspection:
    """Describe what romsynth derives from a problem, as ``romsynth inspect`` does.

    Parameters
    ----------
    problem
        A problem file's path or a loaded problem.
    latex
        LaTeX instead of plain text.
    write
        Called with each part of the description as soon as it is derived.

    Returns
    -------
    Inspection
        The description (model, synthesized interface, filter) and, when the requested
        interface synthesis does not apply, why.
    """
    from romsynth.filters.problem import filter_diagnostics, problem_filter
    from romsynth.report.describe import describe_filter, describe_model, describe_synthesis

    parts: list[str] = []

    def put(text: str) -> None:
        parts.append(text)
        if write is not None:
            write(text)

    problem = _loaded(problem)
    synthesized, refusal, problem = _synthesized(problem)
    report_stage("deriving the model")
    from romsynth.model.symbolic import derive_model

    put(describe_model(derive_model(problem), latex=latex))
    if problem.interface.synthesis is not None:
        put("\n" + describe_synthesis(synthesized, refusal, latex))
    report_stage("deriving the filter")
    rom_filter = problem_filter(problem)
    diagnostics = filter_diagnostics(problem, rom_filter)
    put("\n" + describe_filter(rom_filter, diagnostics, latex))
    return Inspection("".join(parts), refusal)


def _synthesized(problem: Problem):
    """(synthesized interface or None, refusal or None, the problem to derive from)."""
    if problem.interface.synthesis is None:
        return None, None, problem
    from romsynth.interface.synthesis import SynthesisRefusal, synthesize_interface

    report_stage("synthesizing the interface")
    try:
        synthesized = synthesize_interface(problem)
    except SynthesisRefusal as exc:
        return None, str(exc), problem
    return synthesized, None, synthesized.problem


# ------------------------------------------------------------------------------ schema
def schema(certificate: bool = False) -> dict[str, Any]:
    """The JSON Schema of the problem file, or of ``certificate.json`` (advisory fields
    marked), as ``romsynth schema [--certificate]`` prints it.

    Returns
    -------
    dict
        The schema (draft 2020-12).
    """
    if certificate:
        from romsynth.certificate.reader import certificate_json_schema

        return certificate_json_schema()
    from romsynth.spec.schema import ProblemFile

    out = ProblemFile.model_json_schema()
    out["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    out["title"] = "romsynth problem file"
    return out
