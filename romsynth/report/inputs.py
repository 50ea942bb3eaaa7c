"""What the report reads (the data contract); it computes nothing new.

``DIR/certificate.json`` (required)
    Read with :meth:`romsynth.certificate.records.Certificate.read` (the strict reader of
    :mod:`romsynth.certificate.reader`); the raw JSON is kept as well.
the problem file
    ``problem_path``, or the certificate's ``problem_file`` (as given, then relative to the
    report folder's ancestors). Typeset only when its SHA-256 equals ``problem_sha256``.
``DIR/data/nominal.npz`` (optional: written by certify)
    The closed loop from the declared start with the certificate's V: arrays ``t`` (T,),
    ``x`` (T, N), ``h``, ``V``, ``B``, ``tracking_error``, ``lemma1_bound`` (T,) and the
    scalars ``c``, ``beta``, ``mu``, ``lambda_``, ``iota`` (compared with the certificate's
    constants: a mismatch means the data belong to another certificate and are not used).
``DIR/data/simulate.json`` and ``DIR/data/simulate_alpha_<alpha:g>.npz`` (optional:
written by ``romsynth simulate``)
    One summary per alpha (``alpha``, ``min_h``, ``min_h_time``, ``max_tracking_error``,
    ``certified``, ``status``, ``c`` (null when not certified), ``safe``,
    ``within_guarantee``, ``left_workspace``, ``end_time``) and per alpha the arrays ``t``,
    ``x``, ``h``, ``tracking_error``.
``DIR/data/validation.npz`` (optional: written by certify's validation stage)
    The validation runs in the ROM plane: arrays ``t`` (N,), ``y`` (N, n), ``run`` (N,)
    (the run index of each sample), ``left`` (runs,) and ``sampled`` (runs,) (booleans: the
    run left Y; the run is of the sampled, zero-order-hold loop) and the scalar
    ``sample_time`` (nan when none).
``DIR/code/`` (optional: emitted code)
    Every file is listed with its SHA-256 and size; the certificate's ``code`` record (the
    check of the emitted code), when present, is summarised and its ``file_hashes`` are
    compared with the files on disk.

An npz file may also carry ``problem_sha256``; when it does and it differs from the
certificate's, the file is not used.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from romsynth.certificate.records import Certificate

__all__ = [
    "ProblemView",
    "Nominal",
    "AlphaRun",
    "ValidationRuns",
    "CodeInfo",
    "ReportInputs",
    "load_inputs",
    "NOMINAL_ARRAYS",
    "NOMINAL_SCALARS",
    "ALPHA_ARRAYS",
    "VALIDATION_ARRAYS",
]

NOMINAL_ARRAYS = ("t", "x", "h", "V", "B", "tracking_error", "lemma1_bound")
NOMINAL_SCALARS = {"c": "c", "beta": "beta", "mu": "mu", "lambda_": "lambda", "iota": "iota"}
ALPHA_ARRAYS = ("t", "x", "h", "tracking_error")
VALIDATION_ARRAYS = ("t", "y", "run", "left", "sampled", "sample_time")
_REL_TOL = 1e-9


@dataclass(frozen=True)
class ProblemView:
    """The problem file, when it is the certificate's (else ``refusal`` says why not)."""

    problem: object | None  # romsynth.spec.Problem
    model: object | None  # romsynth.model.symbolic.SymbolicModel
    path: str | None
    sha256: str | None
    text: str | None
    refusal: str | None


@dataclass(frozen=True)
class Nominal:
    """``data/nominal.npz``: arrays by name (missing ones are absent) and the scalars."""

    arrays: dict[str, np.ndarray]
    scalars: dict[str, float]

    def get(self, name: str) -> np.ndarray | None:
        return self.arrays.get(name)


@dataclass(frozen=True)
class AlphaRun:
    """One run of ``romsynth simulate``: its summary and, when the file exists, its arrays."""

    alpha: float
    summary: dict[str, object]
    arrays: dict[str, np.ndarray] | None


@dataclass(frozen=True)
class ValidationRuns:
    """``data/validation.npz``: the validation runs in the ROM plane.

    Attributes
    ----------
    t, y, run
        Every sample: its time (N,), pi(x) (N, n) and the index of its run (N,).
    left, sampled
        Per run (runs,): it left the workspace Y; it is a run of the sampled loop.
    sample_time
        The zero-order-hold period, nan when none.
    """

    t: np.ndarray
    y: np.ndarray
    run: np.ndarray
    left: np.ndarray
    sampled: np.ndarray
    sample_time: float

    def curves(self) -> list[tuple[int, np.ndarray]]:
        """(run index, its samples of y in time order) for every run with samples."""
        out = []
        for index in range(len(self.left)):
            mask = self.run == index
            if np.count_nonzero(mask) >= 1:
                order = np.argsort(self.t[mask], kind="stable")
                out.append((index, self.y[mask][order]))
        return out


@dataclass(frozen=True)
class CodeInfo:
    """``DIR/code/``: (relative name, sha256, size) of every file, and the code record."""

    files: tuple[tuple[str, str, int], ...]
    record: dict[str, object] | None


@dataclass(frozen=True)
class ReportInputs:
    """Everything the report shows, as read from disk."""

    folder: Path
    certificate: Certificate
    raw: dict[str, object]
    problem: ProblemView
    nominal: Nominal | None
    nominal_note: str
    runs: tuple[AlphaRun, ...]
    runs_note: str
    code: CodeInfo | None
    warnings: tuple[str, ...] = field(default_factory=tuple)
    validation_runs: ValidationRuns | None = None
    validation_note: str = "data/validation.npz is absent"


def load_inputs(folder: str | Path, problem_path: str | Path | None = None) -> ReportInputs:
    """Read the certificate, the problem and the optional data files of a report folder."""
    folder = Path(folder)
    certificate = Certificate.read(folder / "certificate.json")  # strict: ProblemError (exit 2)
    raw = json.loads((folder / "certificate.json").read_text())
    warnings: list[str] = []
    problem = _problem_view(certificate, folder, problem_path)
    nominal, nominal_note = _nominal(folder, certificate, warnings)
    runs, runs_note = _alpha_runs(folder, certificate, warnings)
    code = _code(folder, raw)
    validation_runs, validation_note = _validation_runs(folder, certificate, warnings)
    return ReportInputs(
        folder,
        certificate,
        raw,
        problem,
        nominal,
        nominal_note,
        runs,
        runs_note,
        code,
        tuple(warnings),
        validation_runs,
        validation_note,
    )


# ------------------------------------------------------------------------------ problem
def _candidates(certificate: Certificate, folder: Path, given: str | Path | None) -> list[Path]:
    if given is not None:
        return [Path(given)]
    declared = Path(certificate.problem_file)
    if declared.is_absolute():
        return [declared]
    return [declared] + [parent / declared for parent in folder.resolve().parents]


def _problem_view(certificate: Certificate, folder: Path, given: str | Path | None) -> ProblemView:
    found = next((p for p in _candidates(certificate, folder, given) if p.is_file()), None)
    if found is None:
        reason = f"the problem file {certificate.problem_file} was not found: nothing is typeset"
        return ProblemView(None, None, None, None, None, reason)
    from romsynth.core.errors import ProblemError
    from romsynth.spec.reading import read_problem_file

    try:
        data = read_problem_file(found)  # a regular file, bounded, never blocking
    except ProblemError as exc:
        reason = f"the problem file {found} could not be read: {exc.message}"
        return ProblemView(None, None, str(found), None, None, reason)
    digest = hashlib.sha256(data).hexdigest()
    if digest != certificate.problem_sha256:
        reason = (
            f"the problem file {found} is not the certificate's: its SHA-256 is {digest}, the "
            f"certificate's problem_sha256 is {certificate.problem_sha256}; it is not typeset "
            "and nothing is drawn from it"
        )
        return ProblemView(None, None, str(found), digest, None, reason)
    return _typeset_view(found, data, digest)


def _typeset_view(found: Path, data: bytes, digest: str) -> ProblemView:
    from romsynth.core.errors import RomsynthError
    from romsynth.model.symbolic import derive_model
    from romsynth.spec import load_problem_bytes

    try:
        problem = load_problem_bytes(data, str(found))
        model = derive_model(problem)
    except (RomsynthError, ValueError) as exc:
        reason = f"the problem file {found} could not be read: {exc}"
        return ProblemView(None, None, str(found), digest, None, reason)
    return ProblemView(problem, model, str(found), digest, data.decode("utf-8"), None)


# ------------------------------------------------------------------------------ data
def _load_npz(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as handle:
        return {name: np.asarray(handle[name]) for name in handle.files}


def _foreign(arrays: dict[str, np.ndarray], certificate: Certificate) -> str | None:
    sha = arrays.get("problem_sha256")
    if sha is not None and str(sha) != certificate.problem_sha256:
        return f"its problem_sha256 {sha} is not the certificate's"
    return None


def _scalar_mismatch(scalars: dict[str, float], certificate: Certificate) -> str | None:
    for key, name in NOMINAL_SCALARS.items():
        q = certificate.constant(name)
        if key not in scalars or q is None or q.value is None:
            continue
        if not np.isclose(scalars[key], q.value, rtol=_REL_TOL, atol=1e-15):
            return f"it was written with {name} = {scalars[key]!r}, the certificate has {q.value!r}"
    return None


def _shape_problem(arrays: dict[str, np.ndarray], names: tuple[str, ...]) -> str | None:
    t = arrays.get("t")
    if t is None or t.ndim != 1 or len(t) < 2:
        return "it has no time vector t"
    for name in names:
        a = arrays.get(name)
        if a is None or name == "t":
            continue
        if a.shape[:1] != t.shape or (name != "x" and a.ndim != 1) or (name == "x" and a.ndim != 2):
            return f"its array {name} has shape {a.shape}, not matching t {t.shape}"
    return None


def _nominal(
    folder: Path, certificate: Certificate, warnings: list[str]
) -> tuple[Nominal | None, str]:
    path = folder / "data" / "nominal.npz"
    if not path.is_file():
        return None, "no simulation data (data/nominal.npz is absent)"
    arrays = _load_npz(path)
    scalars = {k: float(arrays[k]) for k in NOMINAL_SCALARS if k in arrays and arrays[k].ndim == 0}
    problem = (
        _foreign(arrays, certificate)
        or _shape_problem(arrays, NOMINAL_ARRAYS)
        or _scalar_mismatch(scalars, certificate)
    )
    if problem is not None:
        note = f"data/nominal.npz is not used: {problem}"
        warnings.append(note)
        return None, f"no simulation data ({note})"
    kept = {k: v for k, v in arrays.items() if k in NOMINAL_ARRAYS}
    return Nominal(kept, scalars), ""


def _alpha_runs(
    folder: Path, certificate: Certificate, warnings: list[str]
) -> tuple[tuple[AlphaRun, ...], str]:
    path = folder / "data" / "simulate.json"
    if not path.is_file():
        return (), "no simulation data (data/simulate.json is absent)"
    try:
        summaries = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        warnings.append(f"data/simulate.json is not used: not JSON ({exc})")
        return (), "no simulation data (data/simulate.json is not valid JSON)"
    if not isinstance(summaries, list) or not all(
        isinstance(s, dict) and isinstance(s.get("alpha"), int | float) for s in summaries
    ):
        warnings.append("data/simulate.json is not used: expected a list of summaries with alpha")
        return (), "no simulation data (data/simulate.json has an unexpected layout)"
    runs = tuple(_alpha_run(folder, s, certificate, warnings) for s in summaries)
    return tuple(sorted(runs, key=lambda r: -r.alpha)), ""


def _alpha_run(
    folder: Path, summary: dict, certificate: Certificate, warnings: list[str]
) -> AlphaRun:
    alpha = float(summary["alpha"])
    path = folder / "data" / f"simulate_alpha_{alpha:g}.npz"
    if not path.is_file():
        return AlphaRun(alpha, summary, None)
    arrays = _load_npz(path)
    problem = _foreign(arrays, certificate) or _shape_problem(arrays, ALPHA_ARRAYS)
    if problem is not None:
        warnings.append(f"data/{path.name} is not used: {problem}")
        return AlphaRun(alpha, summary, None)
    return AlphaRun(alpha, summary, {k: v for k, v in arrays.items() if k in ALPHA_ARRAYS})


def _validation_layout(arrays: dict[str, np.ndarray]) -> str | None:
    """Why the arrays of data/validation.npz are not the documented layout, or None."""
    absent = [name for name in VALIDATION_ARRAYS if name not in arrays]
    if absent:
        return f"it lacks {', '.join(absent)}"
    t, y, run = arrays["t"], arrays["y"], arrays["run"]
    left, sampled = arrays["left"], arrays["sampled"]
    if t.ndim != 1 or y.ndim != 2 or run.shape != t.shape or y.shape[0] != t.shape[0]:
        return f"t {t.shape}, y {y.shape} and run {run.shape} do not match"
    if left.ndim != 1 or sampled.shape != left.shape or arrays["sample_time"].ndim != 0:
        return f"left {left.shape} and sampled {sampled.shape} are not one flag per run"
    if run.size and (run.min() < 0 or run.max() >= len(left)):
        return "its run indices are not those of left and sampled"
    return None


def _validation_runs(
    folder: Path, certificate: Certificate, warnings: list[str]
) -> tuple[ValidationRuns | None, str]:
    path = folder / "data" / "validation.npz"
    if not path.is_file():
        return None, "data/validation.npz is absent"
    arrays = _load_npz(path)
    problem = _foreign(arrays, certificate) or _validation_layout(arrays)
    if problem is not None:
        note = f"data/validation.npz is not used: {problem}"
        warnings.append(note)
        return None, note
    runs = ValidationRuns(
        np.asarray(arrays["t"], float),
        np.asarray(arrays["y"], float),
        np.asarray(arrays["run"], int),
        np.asarray(arrays["left"], bool),
        np.asarray(arrays["sampled"], bool),
        float(arrays["sample_time"]),
    )
    return runs, ""


# ------------------------------------------------------------------------------ code
def _code(folder: Path, raw: dict[str, object]) -> CodeInfo | None:
    record = raw.get("code")
    record = record if isinstance(record, dict) else None
    root = folder / "code"
    if not root.is_dir() and record is None:
        return None
    files = []
    if root.is_dir():
        for path in sorted(p for p in root.rglob("*") if p.is_file()):
            data = path.read_bytes()
            name = path.relative_to(root).as_posix()
            files.append((name, hashlib.sha256(data).hexdigest(), len(data)))
    return CodeInfo(tuple(files), record)
