"""``verify_emitted``: compile the emitted C, run it and the Python against the reference.

The check (sampled evidence, not proof) and its record:

1. compile ``<name>_harness.c`` with ``<name>_safety.c`` by
   ``gcc -std=c99 -O2 -Wall -Wextra -Werror -pedantic ... -lm`` (no compiler: the code
   stays written, the record says ``unverified``);
2. evaluate every emitted function in C (through the harness, hex floats both ways, so
   inputs and outputs are exact), in plain Python and in numpy on the points of
   :mod:`romsynth.emit.points`;
3. compare with the 32-digit reference of :mod:`romsynth.emit.reference` (the exact
   functions, with the problem's constants as the doubles the code holds: see there):
   the error of component i at a point must satisfy ``|err| <= 1e-12 max(|f_i|,
   scale_i)`` with ``scale_i = max |f_i|`` over the uniform samples (a typical magnitude:
   a plain relative error means nothing where f crosses 0, e.g. h near its boundary);
4. require every output finite at every point of the region; the points where the filter
   is undefined (a = 0, b >= 0) are excluded and listed, and there kappa must be +inf (or
   finite), never NaN.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from romsynth.emit.emitter import EmittedCode
from romsynth.emit.functions import FunctionSpec
from romsynth.emit.points import PointSet, sample_points
from romsynth.emit.reference import DPS, Reference, check_coefficient
from romsynth.filters.rom import RomFilter
from romsynth.spec.problem import Problem

__all__ = ["CodeCheck", "verify_emitted", "compile_command", "TOLERANCE", "CFLAGS"]

TOLERANCE = 1e-12
CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic")
_COEFFICIENT_TOLERANCE = 1e-25
_DERIVATION_POINTS = 16
_ROUNDING_POINTS = 256


@dataclass(frozen=True)
class CodeCheck:
    """The record of one check of emitted code (for the certificate; label ``sampled``).

    Attributes
    ----------
    status
        ``verified`` (compiled, every error within tolerance, no NaN/inf), ``mismatch``
        (a check failed: the lead reports exit 3) or ``unverified`` (no C compiler).
    compiled, compiler_command
        Whether the C compiled with :data:`CFLAGS`, and the command line.
    points
        Number of points of the region evaluated (each function at each).
    worst_error
        ``function -> max_i max_points |err_i| / max(|f_i|, scale_i)`` of the C code; the
        check passes when each is <= ``tolerance``.
    python_worst_error, numpy_worst_error
        The same for the plain-Python and the numpy functions.
    worst_point
        ``function -> (point, component)`` of the C code's worst error.
    scale
        ``function -> scale_i`` per component (max |f_i| over the uniform samples).
    tolerance
        1e-12.
    ok
        The check passed (status ``verified``).
    nan_free
        No NaN or inf in any output of C, Python or numpy at any point of the region.
    excluded_points
        ROM points where the filter is undefined (a = 0, b >= 0), not in the region.
    excluded_kappa
        What the C kappa returned there: ``inf`` (documented) or ``finite``; never NaN.
    point_counts
        Points by kind (``random``, ``boundary``, ``switch``, ``saddle``, ``centre``).
    file_hashes
        SHA-256 of every emitted file, re-read from disk at check time.
    reference
        How the reference was computed: ``digits``, ``method``, the cross-checks against
        the filter module (``coefficient_gap``: the coefficient vs ``multiplier_phi``;
        ``derivation_gap``: the re-derived N, s vs ``RomFilter.N``, ``RomFilter.s``) and
        ``constant_rounding``: the largest scaled change of kappa between the problem's
        exact constants and the doubles the code holds, on uniform points.
    seconds
        Wall time of the check.
    reason
        Empty when verified; otherwise what failed, in words.
    label
        ``sampled``: evidence on a dense sample, not a proof.
    """

    status: str
    compiled: bool
    compiler_command: str
    points: int
    worst_error: dict[str, float]
    python_worst_error: dict[str, float]
    numpy_worst_error: dict[str, float]
    worst_point: dict[str, tuple[tuple[float, ...], int]]
    scale: dict[str, tuple[float, ...]]
    tolerance: float
    ok: bool
    nan_free: bool
    excluded_points: tuple[tuple[float, ...], ...]
    excluded_kappa: tuple[str, ...]
    point_counts: dict[str, int]
    file_hashes: dict[str, str]
    reference: dict[str, object]
    seconds: float
    reason: str = ""
    label: str = "sampled"
    saddle_points: tuple[tuple[float, ...], ...] = field(default=())

    def record(self) -> dict[str, object]:
        """A JSON-ready dict (finite floats only)."""
        data = asdict(self)
        data["worst_point"] = {k: [list(p), c] for k, (p, c) in self.worst_point.items()}
        return data


def compile_command(emitted: EmittedCode, binary: Path) -> list[str] | None:
    """The gcc command building the harness, or None when gcc is not on PATH."""
    gcc = shutil.which("gcc")
    if gcc is None:
        return None
    return [
        gcc,
        *CFLAGS,
        "-o",
        str(binary),
        str(emitted.files["harness"]),
        str(emitted.files["source"]),
        "-lm",
    ]


def _hashes(emitted: EmittedCode) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in emitted.files.values()}


def _run_c(binary: Path, spec: FunctionSpec, points: np.ndarray) -> np.ndarray:
    text = "\n".join(" ".join(float.hex(float(v)) for v in row) for row in points) + "\n"
    res = subprocess.run(
        [str(binary), spec.key], input=text, capture_output=True, text=True, check=False
    )
    if res.returncode != 0:
        raise RuntimeError(f"harness {spec.key} failed ({res.returncode}): {res.stderr[:400]}")
    rows = [line.split() for line in res.stdout.splitlines()]
    out = np.array([[float.fromhex(t) for t in row] for row in rows], dtype=float)
    if out.shape != (len(points), spec.n_out):
        raise RuntimeError(f"harness {spec.key}: {out.shape} values, expected {len(points)}")
    return out


def _load_python(emitted: EmittedCode):
    path = emitted.files["python"]
    name = f"_romsynth_emitted_{emitted.name}_{abs(hash(str(path)))}"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    finally:
        sys.modules.pop(name, None)
    return module


def _flatten(spec: FunctionSpec, value) -> list[float]:
    if spec.scalar:
        return [float(value)]
    if spec.status:
        status, u = value
        return [float(v) for v in u] + [1.0 if status == 0 else 0.0]
    if spec.key == "command":
        r, r_ff = value
        return [float(v) for v in (*r, *r_ff)]
    if spec.rows:
        return [float(v) for row in value for v in row]
    return [float(v) for v in value]


def _run_python(module, spec: FunctionSpec, points: np.ndarray) -> np.ndarray:
    fun = getattr(module, spec.key)
    out = np.empty((len(points), spec.n_out))
    for k, p in enumerate(points):
        try:
            out[k] = _flatten(spec, fun(p.tolist()))
        except (ArithmeticError, ValueError):
            out[k] = np.nan
    return out


def _run_numpy(module, spec: FunctionSpec, points: np.ndarray) -> np.ndarray:
    value = getattr(module, f"{spec.key}_vec")(points)
    K = len(points)
    if spec.scalar:
        return np.asarray(value, float).reshape(K, 1)
    if spec.status:
        status, u = value
        return np.column_stack([np.asarray(u).reshape(K, -1), (np.asarray(status) == 0)])
    if spec.key == "command":
        return np.column_stack([np.asarray(v).reshape(K, -1) for v in value])
    return np.asarray(value, float).reshape(K, -1)


@dataclass
class _Errors:
    worst: float
    where: tuple[tuple[float, ...], int]
    finite: bool


def _errors(got: np.ndarray, want: np.ndarray, scale: np.ndarray, points: np.ndarray) -> _Errors:
    finite = bool(np.all(np.isfinite(got)))
    bound = np.maximum(np.abs(want), scale[None, :])
    bound = np.where(bound > 0, bound, np.finfo(float).tiny)
    with np.errstate(invalid="ignore"):
        ratio = np.abs(got - want) / bound
    ratio = np.where(np.isfinite(ratio), ratio, np.inf)
    if ratio.size == 0:
        return _Errors(0.0, ((), -1), finite)
    k, i = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    return _Errors(float(ratio[k, i]), (tuple(float(v) for v in points[k]), int(i)), finite)


def _finite(value: float) -> float:
    return value if math.isfinite(value) else float(np.finfo(float).max)


@dataclass
class _Tally:
    worst: dict[str, float] = field(default_factory=dict)
    py: dict[str, float] = field(default_factory=dict)
    np_: dict[str, float] = field(default_factory=dict)
    where: dict[str, tuple] = field(default_factory=dict)
    scale: dict[str, tuple[float, ...]] = field(default_factory=dict)
    finite: bool = True
    failures: list[str] = field(default_factory=list)


def _check_function(
    spec: FunctionSpec,
    pts: np.ndarray,
    random: np.ndarray,
    want: np.ndarray,
    module,
    binary: Path | None,
    tally: _Tally,
) -> None:
    defined = np.all(np.isfinite(want), axis=1)
    if not np.all(defined):
        tally.failures.append(
            f"{spec.key}: the reference is not finite at {int((~defined).sum())} points"
        )
    pts, want, random = pts[defined], want[defined], random[defined]
    if not len(pts):
        tally.failures.append(f"{spec.key}: no point of the region has a finite reference")
        return
    typical = want[random] if random.any() else want
    scale = np.max(np.abs(typical), axis=0)
    tally.scale[spec.key] = tuple(float(v) for v in scale)
    runs = [("python", _run_python(module, spec, pts)), ("numpy", _run_numpy(module, spec, pts))]
    if binary is not None:
        runs.insert(0, ("c", _run_c(binary, spec, pts)))
    for lang, got in runs:
        e = _errors(got, want, scale, pts)
        target = {"c": tally.worst, "python": tally.py, "numpy": tally.np_}[lang]
        target[spec.key] = _finite(e.worst)
        if lang == "c":
            tally.where[spec.key] = e.where
        if not e.finite:
            tally.finite = False
            tally.failures.append(f"{lang} {spec.key}: NaN or inf in the region")
        if not e.worst <= TOLERANCE:
            tally.failures.append(
                f"{lang} {spec.key}: error {e.worst:.3g} > {TOLERANCE:g} (scaled) at "
                f"{e.where[0]} component {e.where[1]}"
            )


def _excluded_kappa(binary: Path | None, module, emitted: EmittedCode, excluded) -> tuple:
    if not excluded:
        return ()
    spec = emitted.function("kappa")
    pts = np.array(excluded, float)
    got = _run_c(binary, spec, pts) if binary is not None else _run_numpy(module, spec, pts)
    return tuple(
        "nan" if np.any(np.isnan(row)) else ("inf" if np.all(np.isposinf(row)) else "finite")
        for row in got
    )


def _exclude_undefined(pset: PointSet, ref_y: dict, ref_x: dict) -> tuple:
    """Sampled points where the reference filter is undefined join the excluded list."""
    kappa = ref_y.get("kappa")
    if kappa is None or not len(kappa):
        return pset, ref_y, ref_x
    undefined = np.all(np.isnan(kappa), axis=1)
    if not undefined.any():
        return pset, ref_y, ref_x
    keep = ~undefined
    extra = tuple(tuple(float(v) for v in p) for p in pset.y[undefined])
    pset = dataclasses.replace(
        pset,
        y=pset.y[keep],
        x=pset.x[keep],
        kind=pset.kind[keep],
        excluded=pset.excluded + extra,
    )
    cut = {k: v[keep] for k, v in ref_y.items()}, {k: v[keep] for k, v in ref_x.items()}
    return (pset, *cut)


def _default_workers() -> int:
    """Spare CPUs for the reference (one less than available, at most 4; at least 1)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:
        cpus = os.cpu_count() or 1
    return max(1, min(4, cpus - 1))


def _constant_rounding(ref: Reference, points: np.ndarray) -> float:
    """Largest scaled change of kappa from the exact constants to the code's doubles."""
    pairs = [(ref.exact(p), ref.row("y", p)) for p in points]
    pairs = [
        (np.array(u), np.array(v["kappa"])) for u, v in pairs if u is not None and v is not None
    ]
    if not pairs:
        return 0.0
    scale = max(float(np.max(np.abs(v))) for _, v in pairs)
    return max(float(np.max(np.abs(u - v))) for u, v in pairs) / max(scale, 1e-300)


def verify_emitted(
    emitted: EmittedCode,
    problem: Problem,
    rom_filter: RomFilter,
    samples: int = 10000,
    seed: int = 0,
    workers: int | None = None,
) -> CodeCheck:
    """Compile and check emitted code against the exact reference (module docstring).

    Parameters
    ----------
    emitted
        What :func:`romsynth.emit.emit` wrote (for the same problem and filter).
    problem, rom_filter
        The problem and its filter (``romsynth.filters.problem.problem_filter(problem)``).
    samples
        Uniform points in the workspace box (at least 10,000 by default); the special
        points are added to them.
    seed
        Seed of every random choice.
    workers
        Processes for the reference (forked; default: one less than the CPUs, at most 4).

    Returns
    -------
    CodeCheck
        Never raises on a mismatch: ``status`` says ``mismatch`` and ``reason`` why.
    """
    start = time.perf_counter()
    workers = workers if workers is not None else _default_workers()
    failures = _provenance(emitted, problem)
    pset: PointSet = sample_points(problem, rom_filter, samples, seed)
    ref = Reference(problem, rom_filter, emitted.control, emitted.certificate)
    about = _reference_checks(ref, rom_filter, pset, failures)
    compiler, pset, tally, excluded_kappa = _compile_and_compare(
        emitted, ref, pset, workers, failures
    )
    failures += tally.failures
    return _code_check(emitted, compiler, pset, tally, excluded_kappa, failures, about, start)


def _code_check(
    emitted: EmittedCode,
    compiler: tuple,
    pset: PointSet,
    tally: _Tally,
    excluded_kappa: tuple,
    failures: list[str],
    about: dict,
    start: float,
) -> CodeCheck:
    """The verdict and the record of :func:`verify_emitted` (``start``: its start time)."""
    cmd, compiled, command_text = compiler
    if "nan" in excluded_kappa:
        failures.append("kappa is NaN at a point where the filter is undefined (expected +inf)")
    status, reason = _verdict(cmd is not None, failures)
    kinds, counts = np.unique(pset.kind, return_counts=True)
    return CodeCheck(
        status=status,
        compiled=compiled,
        compiler_command=command_text,
        points=int(len(pset.y)),
        worst_error=tally.worst,
        python_worst_error=tally.py,
        numpy_worst_error=tally.np_,
        worst_point=tally.where,
        scale=tally.scale,
        tolerance=TOLERANCE,
        ok=status == "verified",
        nan_free=tally.finite and "nan" not in excluded_kappa,
        excluded_points=pset.excluded,
        excluded_kappa=excluded_kappa,
        point_counts={str(k): int(c) for k, c in zip(kinds, counts, strict=True)},
        file_hashes=_hashes(emitted),
        reference=about,
        seconds=time.perf_counter() - start,
        reason=reason,
        saddle_points=pset.saddles,
    )


def _compile_and_compare(
    emitted: EmittedCode, ref: Reference, pset: PointSet, workers: int, failures: list[str]
) -> tuple[tuple, PointSet, _Tally, tuple]:
    """Compile the C harness (failures appended), then compare every function with the
    reference at the points where the filter is defined.

    Returns ``((command, compiled, command text), points kept, tally, kappa at the
    excluded points)``.
    """
    module = _load_python(emitted)
    with tempfile.TemporaryDirectory(prefix="romsynth_emit_") as tmp:
        binary = Path(tmp) / "harness"
        compiler = _compile(emitted, binary, failures)
        run_binary = binary if compiler[1] else None
        ref_y, ref_x = ref.tables(pset.y, pset.x, workers)
        pset, ref_y, ref_x = _exclude_undefined(pset, ref_y, ref_x)
        tally = _check_functions(emitted, pset, {"y": ref_y, "x": ref_x}, module, run_binary)
        excluded_kappa = _excluded_kappa(run_binary, module, emitted, pset.excluded)
    return compiler, pset, tally, excluded_kappa


def _check_functions(
    emitted: EmittedCode, pset: PointSet, tables: dict, module, run_binary: Path | None
) -> _Tally:
    """Every emitted function against the reference tables, in Python, NumPy and C."""
    tally = _Tally()
    for spec in emitted.functions:
        pts = pset.y if spec.argument == "y" else pset.x
        want = tables[spec.argument].get(spec.key)
        if want is None:
            want = np.full((len(pts), spec.n_out), np.nan)
        _check_function(spec, pts, pset.random_mask, want, module, run_binary, tally)
    return tally


def _verdict(compiler_found: bool, failures: list[str]) -> tuple[str, str]:
    """(status, reason): mismatch on any failure, unverified without a C compiler."""
    if failures:
        return "mismatch", "; ".join(failures)
    if not compiler_found:
        return "unverified", "no C compiler (gcc) found: the C code was not checked"
    return "verified", ""


def _provenance(emitted: EmittedCode, problem: Problem) -> list[str]:
    """The code belongs to this problem file and no file changed since it was written."""
    failures = []
    if emitted.problem_sha256 != problem.source.sha256:
        failures.append("the emitted code belongs to another problem file")
    hashes = _hashes(emitted)
    if any(hashes.get(k) != v for k, v in emitted.hashes.items()):
        failures.append("an emitted file changed since it was written")
    return failures


def _reference_checks(
    ref: Reference, rom_filter: RomFilter, pset: PointSet, failures: list[str]
) -> dict[str, object]:
    """Cross-check the reference against the filter module's own definitions."""
    gap = check_coefficient(rom_filter.kind, rom_filter.tau)
    if not gap <= _COEFFICIENT_TOLERANCE:
        failures.append(f"the reference's coefficient disagrees with phi(N/s) by {gap:.3g}")
    random_y = pset.y[pset.random_mask]
    derivation = ref.derivation_gap(random_y[:_DERIVATION_POINTS])
    if not derivation <= _COEFFICIENT_TOLERANCE:
        failures.append(f"the reference's N, s disagree with the filter's by {derivation:.3g}")
    return {
        "digits": DPS,
        "method": "h, a, b, N, s re-derived in sympy from the declarations, the exact "
        "coefficient phi(N/s) (division-free for N < 0), constants as the code's doubles, "
        "mpmath",
        "coefficient_gap": gap,
        "derivation_gap": derivation,
        "constant_rounding": _constant_rounding(ref, random_y[:_ROUNDING_POINTS]),
    }


def _compile(
    emitted: EmittedCode, binary: Path, failures: list[str]
) -> tuple[list[str] | None, bool, str]:
    """Build the harness with :data:`CFLAGS`: (command or None, compiled, command text)."""
    cmd = compile_command(emitted, binary)
    if cmd is None:
        return None, False, "gcc not found"
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        failures.append(f"the C code does not compile: {res.stderr.strip()[:600]}")
    return cmd, res.returncode == 0, " ".join(cmd)
