"""Run every benchmark and write ``benchmarks/results/*.json`` and ``docs/benchmarks.md``.

    python benchmarks/run.py            # medians of 5 runs (the hopper: fewer, stated)
    python benchmarks/run.py --quick    # one run each, small sizes (CI smoke test); writes
                                        # benchmarks/results/quick/ only (not committed)
    python benchmarks/run.py --only sos,tightness   # some parts only
    python benchmarks/run.py --quick --problems double_integrator,cubic_damping  # the CI's

Measured here (never asserted in unit tests), all in the same run:

- end-to-end ``certify`` per shipped problem, split by stage (parse, symbolic, filter,
  synthesis, bounds, validation, code, report; plus startup and other), each stage the SUM
  of its time in the run (a stage may repeat, e.g. the bounds for several cbar), both
  in-process (``certify()``, validation off) and from a cold CLI start (``romsynth certify
  FILE --out TMP`` in a fresh interpreter: validation, code and report included);
- LMI route scaling: random stable closed loops of error dimension 2 ... 32, the time of a
  lambda sweep (number of solves) against a scipy Lyapunov-equation floor;
- SOS layer against SumOfSquares.py and Drake (``benchmarks/sos_compare.py``);
- tightness: certified -c(alpha) against the simulated min h, and the upper/lower ratio of
  every bound (``benchmarks/tightness.py``);
- emitted filter latency against cvxpy + OSQP (``benchmarks/filter_latency.py``) and the
  simulation rate (``benchmarks/simulate_timing.py``), each in a subprocess.

Stage attribution: the pipeline's stage functions are wrapped (``HOOKS``); the time inside
the outermost wrapped call goes to its stage (so the filter built again inside validation
counts as validation), the rest of the run to "other" (glue: argument handling, writing
certificate.json, printing). In the CLI run the hooks are installed by an import hook as each
module is first imported, so lazy imports (cvxpy in synthesis, matplotlib in the report) are
paid by the stage that triggers them, as in a plain ``romsynth`` run; "startup" is the
interpreter's start and the import of ``romsynth.pipeline.certify`` (sympy, numpy and the pipeline).
A missing hook target (a refactored stage function) is reported, not fatal.

This module imports only the standard library at the top: the CLI driver loads it in the
fresh interpreter before anything else.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib.abc
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "benchmarks"
RESULTS = BENCH / "results"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
if str(BENCH) not in sys.path:
    sys.path.insert(0, str(BENCH))

STAGES = (
    "startup",
    "parse",
    "symbolic",
    "filter",
    "synthesis",
    "bounds",
    "validation",
    "code",
    "report",
    "other",
)
# (module, attribute, stage). The outermost active hook owns the time.
HOOKS = (
    ("romsynth.cli", "_load_problem", "parse"),
    ("romsynth.pipeline.certify", "_interface", "symbolic"),
    ("romsynth.pipeline.certify", "derive_model", "symbolic"),
    ("romsynth.pipeline.certify", "_error_dynamics", "symbolic"),
    ("romsynth.filters.problem", "problem_filter", "filter"),
    ("romsynth.pipeline.certify", "_stability", "synthesis"),
    ("romsynth.pipeline.certify", "_sweep", "synthesis"),
    ("romsynth.pipeline.certify", "_empirical", "synthesis"),
    ("romsynth.pipeline.certify", "_sector", "bounds"),
    ("romsynth.pipeline.certify", "_conclude", "bounds"),
    ("romsynth.pipeline.certify", "_validated", "validation"),
    ("romsynth.cli", "_emit_into", "code"),
    ("romsynth.validation.nominal", "write_nominal", "report"),
    ("romsynth.report", "write_report", "report"),
)
# hopper_linear certifies in minutes: fewer repeats in the full run, skipped in --quick
SLOW = {"hopper_linear": 1}
LMI_ROUTE = ("lmi",)


# ----------------------------------------------------------------------------- machine
def machine() -> dict[str, str]:
    import importlib.metadata as md

    cpu = platform.processor() or ""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    versions = {}
    for name in (
        "romsynth",
        "sympy",
        "numpy",
        "scipy",
        "cvxpy",
        "clarabel",
        "scs",
        "osqp",
        "casadi",
        "python-flint",
        "SumOfSquares",
        "picos",
        "cvxopt",
        "drake",
    ):
        try:
            versions[name] = md.version(name)
        except md.PackageNotFoundError:
            versions[name] = "not installed"
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cpus": str(os.cpu_count()),
        "python": sys.version.split()[0],
        **versions,
    }


def load() -> str:
    return ", ".join(f"{v:.2f}" for v in os.getloadavg())


# ------------------------------------------------------------------- stage attribution
class Recorder:
    """Enter/exit events of the hooked stage functions (in memory or appended to a file)."""

    def __init__(self, path: str | None = None):
        self.path = path
        self.events: list[tuple[float, str, str]] = []

    def emit(self, kind: str, stage: str, when: float | None = None) -> None:
        t = time.perf_counter() if when is None else when
        if self.path is None:
            self.events.append((t, kind, stage))
            return
        with open(self.path, "a") as fh:  # reopened per event: safe across the CLI's fork
            fh.write(f"{t!r} {kind} {stage}\n")

    def read(self) -> list[tuple[float, str, str]]:
        if self.path is None:
            return list(self.events)
        out = []
        with contextlib.suppress(FileNotFoundError):
            for line in Path(self.path).read_text().splitlines():
                t, kind, stage = line.split()
                out.append((float(t), kind, stage))
        return out


def _wrap(fn, stage: str, recorder: Recorder):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        recorder.emit("enter", stage)
        try:
            return fn(*args, **kwargs)
        finally:
            recorder.emit("exit", stage)

    wrapper.__bench_stage__ = stage
    return wrapper


def patch_module(module, recorder: Recorder) -> list[str]:
    """Wrap the hooked functions of ``module``; returns the hooks it lacks."""
    missing = []
    for name, attr, stage in HOOKS:
        if name != module.__name__:
            continue
        fn = getattr(module, attr, None)
        if fn is None or not callable(fn):
            missing.append(f"{name}.{attr}")
        elif not hasattr(fn, "__bench_stage__"):
            setattr(module, attr, _wrap(fn, stage, recorder))
    return missing


@contextlib.contextmanager
def hooked(recorder: Recorder):
    """Wrap the hooks in the already imported modules (in-process runs); undo afterwards."""
    import importlib

    saved, missing = [], []
    for name in dict.fromkeys(n for n, _, _ in HOOKS):
        try:
            module = importlib.import_module(name)
        except ImportError:
            missing.append(name)
            continue
        saved += [
            (module, a, getattr(module, a)) for n, a, _ in HOOKS if n == name and hasattr(module, a)
        ]
        missing += patch_module(module, recorder)
    try:
        yield missing
    finally:
        for module, attr, fn in saved:
            setattr(module, attr, fn)


class _PatchFinder(importlib.abc.MetaPathFinder):
    """Patches each hooked module right after its first import (the CLI driver); the import
    of ``romsynth.pipeline.certify`` itself is recorded as startup."""

    def __init__(self, recorder: Recorder):
        self.recorder = recorder
        self.modules = {n for n, _, _ in HOOKS}
        self.missing: list[str] = []

    def find_spec(self, name, path, target=None):
        if name not in self.modules:
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(name, path, target)
            if spec is not None:
                break
        else:
            return None
        loader, recorder, finder_self = spec.loader, self.recorder, self
        original = loader.exec_module

        def exec_module(module):
            timed = name == "romsynth.pipeline.certify"
            if timed:
                recorder.emit("enter", "startup")
            try:
                original(module)
            finally:
                if timed:
                    recorder.emit("exit", "startup")
            finder_self.missing += patch_module(module, recorder)

        loader.exec_module = exec_module
        return spec


def attribute(
    events: list[tuple[float, str, str]], start: float, end: float, before: str = "other"
) -> dict[str, float]:
    """Sum of the time owned by each stage: the outermost open hook, else "other" (or
    ``before`` until the first event)."""
    sums = dict.fromkeys(STAGES, 0.0)
    stack: list[str] = []
    previous, first = start, True
    for t, kind, stage in sorted(events, key=lambda e: e[0]):
        owner = stack[0] if stack else (before if first else "other")
        sums[owner] = sums.get(owner, 0.0) + max(0.0, t - previous)
        previous, first = t, False
        if kind == "enter":
            stack.append(stage)
        elif stage in stack:
            del stack[len(stack) - 1 - stack[::-1].index(stage)]
    owner = stack[0] if stack else (before if first else "other")
    sums[owner] = sums.get(owner, 0.0) + max(0.0, end - previous)
    return sums


# -------------------------------------------------------------------- certify, timed
def _problems(quick: bool) -> list[Path]:
    paths = sorted((ROOT / "problems").glob("*.yaml"))
    return [p for p in paths if not (quick and p.stem in SLOW)]


def _route(path: Path) -> str | None:
    from romsynth.spec import load_problem

    try:
        return load_problem(path).certificate.route
    except Exception:  # noqa: BLE001 - a problem that does not load has no route
        return None


def certify_inprocess(path: Path, repeats: int, quick: bool) -> dict[str, object]:
    """certify() in this process (validation off), stage sums per run, medians."""
    from romsynth.pipeline.certify import CertifyOptions, certify
    from romsynth.spec import load_problem

    runs, status, certificate = [], None, None
    missing: list[str] = []
    for _ in range(repeats):
        recorder = Recorder()
        with hooked(recorder) as absent:
            missing = absent
            start = time.perf_counter()
            recorder.emit("enter", "parse")
            problem = load_problem(path)
            recorder.emit("exit", "parse")
            # quick mode is a smoke test: small bound budgets, so the numbers are not the
            # product's (the full run uses the defaults)
            options = CertifyOptions(bound_boxes=200, candidates=2) if quick else CertifyOptions()
            certificate = certify(problem, options)
            end = time.perf_counter()
        status = certificate.status
        runs.append({"total": end - start, **attribute(recorder.read(), start, end)})
    return {
        "problem": path.stem,
        "route": certificate.route if certificate else None,
        "status": status,
        "runs": len(runs),
        "budgets": "quick (bound_boxes=200, candidates=2)" if quick else "defaults",
        "total_median_s": statistics.median(r["total"] for r in runs),
        "stages_median_s": {s: statistics.median(r[s] for r in runs) for s in STAGES},
        "totals_s": [r["total"] for r in runs],
        "missing_hooks": missing,
        "_certificate": certificate,
    }


DRIVER = r"""
import sys, time
T0 = time.perf_counter()
import importlib.util
spec = importlib.util.spec_from_file_location("romsynth_bench_run", {run!r})
bench = importlib.util.module_from_spec(spec)
spec.loader.exec_module(bench)
recorder = bench.Recorder({events!r})
recorder.emit("mark", "driver", T0)
finder = bench._PatchFinder(recorder)
sys.meta_path.insert(0, finder)
sys.argv = ["romsynth", *{argv!r}]
from romsynth.cli import main
recorder.emit("mark", "main")
code = main(sys.argv[1:])
if finder.missing:
    print("bench: missing hooks: " + ", ".join(finder.missing), file=sys.stderr)
sys.exit(code)
"""


def certify_cli_once(path: Path, work: Path) -> dict[str, object]:
    """One cold ``romsynth certify FILE --out TMP`` in a fresh interpreter."""
    out = work / f"{path.stem}_out"
    shutil.rmtree(out, ignore_errors=True)
    events = work / f"{path.stem}.events"
    events.unlink(missing_ok=True)
    argv = ["certify", str(path), "--out", str(out), "--json", "--quiet"]
    code = DRIVER.format(run=str(Path(__file__).resolve()), events=str(events), argv=argv)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    start = time.perf_counter()
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env
    )
    end = time.perf_counter()
    ev = Recorder(str(events)).read()
    # from the interpreter's start to main() is startup (the driver marks main)
    marks = {stage: t for t, kind, stage in ev if kind == "mark"}
    ev = [e for e in ev if e[1] != "mark"]
    if "main" in marks:
        ev += [(start, "enter", "startup"), (marks["main"], "exit", "startup")]
    sums = attribute(ev, start, end, before="startup")
    status = None
    with contextlib.suppress(json.JSONDecodeError, IndexError):
        status = json.loads(res.stdout.strip().splitlines()[-1]).get("status")
    missing = [ln for ln in res.stderr.splitlines() if ln.startswith("bench: missing hooks")]
    return {
        "total": end - start,
        "exit_code": res.returncode,
        "status": status,
        "stderr_tail": res.stderr.strip().splitlines()[-3:] if res.returncode > 1 else [],
        "missing": missing,
        **sums,
    }


def certify_cli(path: Path, repeats: int, work: Path) -> dict[str, object]:
    runs = [certify_cli_once(path, work) for _ in range(repeats)]
    stages = {s: statistics.median(r[s] for r in runs) for s in STAGES}
    totals = [r["total"] for r in runs]
    return {
        "problem": path.stem,
        "route": _route(path),
        "status": runs[-1]["status"],
        "exit_code": runs[-1]["exit_code"],
        "runs": len(runs),
        "total_median_s": statistics.median(totals),
        "without_report_median_s": statistics.median(r["total"] - r["report"] for r in runs),
        "stages_median_s": stages,
        "totals_s": totals,
        "errors": runs[-1]["stderr_tail"],
        "missing_hooks": runs[-1]["missing"],
    }


# ------------------------------------------------------------------------ LMI scaling
def lmi_scaling(dims: list[int], samples: int) -> list[dict[str, object]]:
    import numpy as np
    from scipy.linalg import solve_continuous_lyapunov

    from romsynth.routes.lmi import BoundedRealProgram, decay_grid, max_decay

    rng = np.random.default_rng(0)
    rows = []
    for p in dims:
        M = rng.normal(size=(p, p))
        A = M - (np.max(np.linalg.eigvals(M).real) + 1.0) * np.eye(p)  # stable
        E = rng.normal(size=(p, 1))
        C = np.zeros((1, p))
        C[0, 0] = 1.0
        start = time.perf_counter()
        program = BoundedRealProgram(A, E, C)
        build = time.perf_counter() - start
        grid = decay_grid(0.1, max_decay(A), samples)
        start = time.perf_counter()
        passed = 0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for lam in grid:
                _, check = program.solve_checked(float(lam))
                passed += int(check is not None and check.holds)
        sweep = time.perf_counter() - start
        start = time.perf_counter()
        for _ in range(len(grid)):
            solve_continuous_lyapunov(A.T, -np.eye(p))
        floor = time.perf_counter() - start
        rows.append(
            {
                "dim": p,
                "solves": len(grid),
                "checked": passed,
                "build_s": build,
                "sweep_s": sweep,
                "lyapunov_floor_s": floor,
                "ratio_to_floor": sweep / max(floor, 1e-9),
            }
        )
    return rows


# ------------------------------------------------------------------ sub-benchmarks
def _subprocess_json(script: str, args: list[str], out: Path, timeout: float) -> dict:
    """Run a benchmark script that writes JSON to ``out``; its failure is reported."""
    start = time.perf_counter()
    try:
        res = subprocess.run(
            [sys.executable, str(BENCH / script), *args, "--out", str(out)],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        return {"error": f"{script} did not finish in {timeout:g} s"}
    seconds = time.perf_counter() - start
    if res.returncode != 0 or not out.exists():
        tail = (res.stderr or res.stdout).strip().splitlines()[-3:]
        return {"error": f"{script} exit {res.returncode}: " + " | ".join(tail)}
    data = json.loads(out.read_text())
    data["wall_s"] = seconds
    return data


def _guarded(name: str, fn, *args):
    """A sub-benchmark that fails is reported in the results, never a crash of the run."""
    try:
        return fn(*args)
    except Exception as exc:  # noqa: BLE001 - the benchmark run must finish
        import traceback

        traceback.print_exc()
        return {"error": f"{name}: {type(exc).__name__}: {exc}"}


# -------------------------------------------------------------------------- markdown
def _f(v, digits: int = 2) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)


def _ms(v) -> str:
    return "-" if v is None else f"{v * 1e3:.1f}"


def _slowest(stages: dict[str, float]) -> str:
    if not stages:
        return "-"
    name = max(stages, key=stages.get)
    return f"{name} ({stages[name]:.2f} s)"


def _stage_table(rows: list[dict], title: str, note: str) -> list[str]:
    shown = [s for s in STAGES if any(r["stages_median_s"].get(s, 0) > 0.0005 for r in rows)]
    lines = [
        f"## {title}",
        "",
        note,
        "",
        "| problem | status | runs | total (s) | " + " | ".join(shown) + " | slowest stage |",
        "|---|---|---|---|" + "---|" * len(shown) + "---|",
    ]
    for r in rows:
        st = r["stages_median_s"]
        lines.append(
            f"| {r['problem']} | {r['status']} | {r['runs']} | {r['total_median_s']:.2f} | "
            + " | ".join(f"{st.get(s, 0):.2f}" for s in shown)
            + f" | {_slowest(st)} |"
        )
    return lines


def targets(result: dict) -> list[dict[str, object]]:
    """Where each target of the benchmarks issue stands (measured, never asserted)."""
    out = []
    cli = result.get("certify_cli") or []
    routes = {r["problem"]: r.get("route") for r in cli}
    shipped = len(list((ROOT / "problems").glob("*.yaml")))
    warm = {r["problem"]: r["total_median_s"] for r in result.get("certify_inprocess") or []}
    if cli:
        worst = max(cli, key=lambda r: r["total_median_s"])
        over = [r["problem"] for r in cli if r["total_median_s"] >= 5]
        out.append(
            {
                "target": "every shipped problem end to end from a cold CLI start < 5 s",
                "met": not over and len(cli) == shipped,
                "where": f"{len(cli) - len(over)} of {len(cli)} under 5 s; slowest "
                f"{worst['problem']} {worst['total_median_s']:.1f} s, its slowest stage "
                f"{_slowest(worst['stages_median_s'])}"
                + ("" if len(cli) == shipped else f"; {shipped - len(cli)} not run (--quick)"),
            }
        )
        lmi = [r for r in cli if routes.get(r["problem"]) in LMI_ROUTE]
        if lmi:
            worst = max(lmi, key=lambda r: r["without_report_median_s"])
            over = [r["problem"] for r in lmi if r["without_report_median_s"] >= 2]
            out.append(
                {
                    "target": "LMI-route problems without the report < 2 s (cold CLI)",
                    "met": not over,
                    "where": f"{len(lmi) - len(over)} of {len(lmi)} under 2 s; slowest "
                    f"{worst['problem']} {worst['without_report_median_s']:.1f} s, its "
                    "slowest stage "
                    + _slowest({k: v for k, v in worst["stages_median_s"].items() if k != "report"})
                    + "; in-process certify() alone (warm, validation off): "
                    + ", ".join(
                        f"{r['problem']} {warm[r['problem']]:.1f} s"
                        for r in lmi
                        if r["problem"] in warm
                    ),
                }
            )
    sim = result.get("simulation") or {}
    quad = next((r for r in sim.get("rows", []) if r["problem"] == "quadrotor"), None)
    if quad:
        per10 = quad["simulate_median_s"] * 10.0 / max(quad["simulated_s"], 1e-9)
        out.append(
            {
                "target": "a 10 s quadrotor simulation < 50 ms",
                "met": per10 < 0.05,
                "where": f"{per10 * 1e3:.0f} ms per 10 s simulated "
                f"({quad['sim_seconds_per_wall_second']:.0f} s simulated per wall second)",
            }
        )
    sos = result.get("sos") or {}
    if sos.get("summary"):
        s = sos["summary"]
        out.append(
            {
                "target": "SOS layer no slower than SumOfSquares.py on any benchmark problem",
                "met": s.get("vs_sumofsquares_all_faster"),
                "where": s.get("vs_sumofsquares", "-"),
            }
        )
        out.append(
            {
                "target": "SOS layer within 2x of Drake on the small problems",
                "met": s.get("vs_drake_small_within_2x"),
                "where": s.get("vs_drake", "-"),
            }
        )
    lat = result.get("filter_latency") or {}
    goals = lat.get("goals") or {}
    if goals:
        c = goals.get("c_qp_ns")
        out.append(
            {
                "target": "emitted C filter < 10 ns per call",
                "met": goals.get("c_qp_under_10ns"),
                "where": "-"
                if c is None
                else f"{c:.1f} ns (QP form); smooth forms "
                + ", ".join(
                    f"{k} {v:.1f}" for k, v in (goals.get("c_smooth_ns") or {}).items() if v
                )
                + " ns",
            }
        )
    return out


def write_markdown(result: dict, path: Path) -> None:
    m = result["machine"]
    quick = result["quick"]
    lines = [
        "# Benchmarks",
        "",
        "Generated by `python benchmarks/run.py" + (" --quick" if quick else "") + "` on "
        f"{result['date']} ({result['wall_s'] / 60:.1f} min). "
        + (
            "Quick mode: one run each, small sizes, the hopper skipped: a smoke test, not "
            "the product's numbers."
            if quick
            else "Medians of 5 runs unless the table says fewer."
        ),
        "",
        f"Machine: {m['cpu']}, {m['cpus']} cores, {m['platform']}, Python {m['python']}; "
        f"load average (1, 5, 15 min) at the start {result['load_start']}, at the end "
        f"{result['load_end']} (other jobs share the 2 cores: expect some noise).",
        "",
        "Versions: "
        + ", ".join(
            f"{k} {v}" for k, v in m.items() if k not in ("cpu", "cpus", "platform", "python")
        ),
        "",
        "## Targets",
        "",
        "| target | met | where it stands |",
        "|---|---|---|",
    ]
    for t in result.get("targets", []):
        met = {True: "yes", False: "**no**", None: "-"}[t["met"]]
        lines.append(f"| {t['target']} | {met} | {t['where']} |")
    lines.append("")
    if result.get("certify_cli"):
        lines += _stage_table(
            result["certify_cli"],
            "End-to-end certify from a cold CLI start",
            "`romsynth certify FILE --out TMP` in a fresh interpreter (validation, code and "
            "report included), seconds, the median of each stage's SUM over the run. "
            "startup: the interpreter and the import of sympy, numpy and the pipeline; "
            "other: glue outside the stages (writing certificate.json, the fork of the "
            "time limit, printing). 'without report' is the total less the report stage.",
        )
        lines += [
            "",
            "| problem | total (s) | without report (s) | exit code |",
            "|---|---|---|---|",
        ]
        for r in result["certify_cli"]:
            lines.append(
                f"| {r['problem']} | {r['total_median_s']:.2f} | "
                f"{r['without_report_median_s']:.2f} | {r['exit_code']} |"
            )
        lines.append("")
    if result.get("certify_inprocess"):
        lines += _stage_table(
            result["certify_inprocess"],
            "End-to-end certify in-process (validation off)",
            "`certify(load_problem(FILE))` in the benchmark's process (imports and sympy's "
            "caches warm after the first run), seconds, medians of the stage sums"
            + (" (quick: small bound budgets)." if quick else "."),
        )
        lines.append("")
    lines += [
        "## LMI route scaling (random stable loops)",
        "",
        "| dim | solves | passed exact check | sweep (s) | Lyapunov floor (s) | ratio |",
        "|---|---|---|---|---|---|",
    ]
    for row in result.get("lmi") or []:
        lines.append(
            f"| {row['dim']} | {row['solves']} | {row['checked']} | "
            f"{row['sweep_s']:.3f} | {row['lyapunov_floor_s']:.4f} | "
            f"{row['ratio_to_floor']:.0f} |"
        )
    lines.append("")
    lines += _sos_markdown(result.get("sos") or {})
    lines += _bound_methods_markdown(result.get("bound_methods"))
    lines += _tightness_markdown(result.get("tightness") or {})
    lines += _latency_markdown(result.get("filter_latency") or {})
    lines += _simulation_markdown(result.get("simulation") or {})
    lines += ["## Notes and follow-ups", ""]
    lines += [f"- {n}" for n in result.get("notes", [])]
    lines.append("")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines))


def _sos_markdown(sos: dict) -> list[str]:
    lines = ["## SOS layer against SumOfSquares.py and Drake", ""]
    if not sos:
        return lines + ["Not run in this invocation (--only).", ""]
    if sos.get("error"):
        return lines + [f"Not run: {sos['error']}", ""]
    try:
        from sos_compare import markdown
    except ImportError as exc:
        return lines + [f"Not run: {exc}", ""]
    return lines + markdown(sos) + [""]


def _bound_methods_markdown(rows) -> list[str]:
    lines = [
        "## Sound bound methods side by side",
        "",
        "`benchmarks/bound_methods.py`: each method's sound upper bound (its ratio to the "
        "sampled value, its seconds) on the same function and domain. On the ellipsoid rows "
        "the bounding-box column bounds a larger set: its ratio is what bounding the box "
        "around Omega instead of Omega costs.",
        "",
    ]
    if not isinstance(rows, list):
        return lines + [f"Not run: {(rows or {}).get('error', 'no result')}", ""]
    from bound_methods import markdown

    return lines + markdown(rows) + [""]


def _tightness_markdown(tight: dict) -> list[str]:
    lines = ["## Tightness", ""]
    if not tight:
        return lines + ["Not run in this invocation (--only).", ""]
    if tight.get("error"):
        return lines + [f"Not run: {tight['error']}", ""]
    try:
        from tightness import markdown
    except ImportError as exc:
        return lines + [f"Not run: {exc}", ""]
    return lines + markdown(tight) + [""]


def _latency_markdown(lat: dict) -> list[str]:
    lines = ["## Emitted filter latency (double integrator)", ""]
    if lat.get("error"):
        return lines + [f"Not run: {lat['error']}", ""]
    lines += [
        "Timed: " + lat.get("timed", "one kappa(y) per call") + ".",
        "",
        "| method | kind | ns per call | note |",
        "|---|---|---|---|",
    ]
    for r in lat.get("rows", []):
        ns = r.get("ns_per_call")
        lines.append(
            f"| {r['method']} | {r['kind']} | {'skipped' if ns is None else f'{ns:.1f}'} | "
            f"{r.get('note', '')} |"
        )
    g = lat.get("goals") or {}
    if g.get("speedup_vs_cvxpy_osqp"):
        lines += [
            "",
            f"Emitted C against cvxpy + OSQP per step: {g['speedup_vs_cvxpy_osqp']:.0f}x.",
        ]
    return lines + [""]


def _simulation_markdown(sim: dict) -> list[str]:
    lines = ["## Closed-loop simulation (10 s from the declared start)", ""]
    if sim.get("error"):
        return lines + [f"Not run: {sim['error']}", ""]
    lines += [
        "| problem | simulated (s) | build (ms) | simulate (ms) | ms per 10 s simulated | "
        "s simulated per wall s | runs |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in sim.get("rows", []):
        per10 = r["simulate_median_s"] * 10.0 / max(r["simulated_s"], 1e-9)
        lines.append(
            f"| {r['problem']} | {r['simulated_s']:.2f} | {_ms(r['build_median_s'])} | "
            f"{_ms(r['simulate_median_s'])} | {per10 * 1e3:.1f} | "
            f"{r['sim_seconds_per_wall_second']:.0f} | {r['runs']} |"
        )
    return lines + [""]


# ------------------------------------------------------------------------------ main
def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="one run each, small sizes")
    parser.add_argument(
        "--only",
        default="certify,cli,lmi,sos,bounds,tightness,latency,simulation",
        help="comma-separated parts to run (default: all)",
    )
    parser.add_argument(
        "--problems",
        default="",
        help="comma-separated shipped problem names to time (default: every one); the CI "
        "smoke test times two, to stay inside its time budget",
    )
    args = parser.parse_args()
    parts = set(args.only.split(","))
    quick = args.quick
    repeats = 1 if quick else 5
    # the quick smoke test must not overwrite the committed full results and docs
    out_dir = RESULTS / "quick" if quick else RESULTS
    t_start = time.perf_counter()
    result: dict[str, object] = {
        "quick": quick,
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "machine": machine(),
        "load_start": load(),
        "notes": [],
    }
    if quick:
        result["notes"].append("--quick: hopper_linear skipped (it certifies in minutes).")
    problems = _problems(quick)
    if args.problems:
        wanted = set(args.problems.split(","))
        unknown = wanted - {p.stem for p in problems}
        if unknown:
            parser.error(f"--problems: no shipped problem named {', '.join(sorted(unknown))}")
        problems = [p for p in problems if p.stem in wanted]
        result["notes"].append(f"--problems: only {', '.join(p.stem for p in problems)}.")

    def reps(path: Path) -> int:
        return 1 if quick else SLOW.get(path.stem, repeats)

    certificates = {}
    if "certify" in parts:
        rows = []
        for path in problems:
            print(f"certify in-process: {path.stem} ({reps(path)} runs)", flush=True)
            row = certify_inprocess(path, reps(path), quick)
            certificates[path.stem] = row.pop("_certificate")
            rows.append(row)
            print(f"  {row['status']:14} {row['total_median_s']:7.2f} s", flush=True)
        result["certify_inprocess"] = rows
    if "cli" in parts:
        rows = []
        with tempfile.TemporaryDirectory(prefix="romsynth_bench_cli_") as tmp:
            for path in problems:
                print(f"certify cold CLI: {path.stem} ({reps(path)} runs)", flush=True)
                row = certify_cli(path, reps(path), Path(tmp))
                rows.append(row)
                print(
                    f"  {row['status']} (exit {row['exit_code']}) {row['total_median_s']:7.2f} s",
                    flush=True,
                )
                for err in row["errors"]:
                    print(f"  {err}", flush=True)
        result["certify_cli"] = rows
    if not quick and any(r["runs"] < 5 for r in result.get("certify_cli", [])):
        result["notes"].append(
            "hopper_linear: 1 run (in-process and CLI) instead of 5: one certify takes minutes."
        )
    if "lmi" in parts:
        print("LMI scaling", flush=True)
        dims = [2, 4, 8] if quick else [2, 4, 8, 16, 32]
        result["lmi"] = _guarded("lmi", lmi_scaling, dims, 12 if quick else 40)
    if "sos" in parts:
        print("SOS comparison", flush=True)
        from sos_compare import run as sos_run

        result["sos"] = _guarded("sos_compare", sos_run, quick)
    if "bounds" in parts:
        print("bound methods", flush=True)
        from bound_methods import run as bounds_run

        result["bound_methods"] = _guarded("bound_methods", bounds_run)
    if "tightness" in parts:
        print("tightness", flush=True)
        from tightness import run as tight_run

        result["tightness"] = _guarded("tightness", tight_run, quick, certificates)
    if "latency" in parts:
        print("filter latency (subprocess)", flush=True)
        result["filter_latency"] = _subprocess_json(
            "filter_latency.py",
            ["--quick", "--no-verify"] if quick else [],
            out_dir / "filter_latency.json",
            600,
        )
    if "simulation" in parts:
        print("simulation timing (subprocess)", flush=True)
        result["simulation"] = _subprocess_json(
            "simulate_timing.py",
            ["--quick"] if quick else [],
            out_dir / "simulate_timing.json",
            600,
        )
    result["load_end"] = load()
    result["wall_s"] = time.perf_counter() - t_start
    result["targets"] = targets(result)
    result["notes"] += NOTES
    out_dir.mkdir(parents=True, exist_ok=True)
    for name in ("sos", "tightness"):
        if isinstance(result.get(name), dict):
            path = out_dir / f"{'sos_compare' if name == 'sos' else name}.json"
            path.write_text(json.dumps(result[name], indent=2, default=str) + "\n")
    (out_dir / "benchmarks.json").write_text(json.dumps(result, indent=2, default=str) + "\n")
    doc = out_dir / "benchmarks.md" if quick else ROOT / "docs" / "benchmarks.md"
    write_markdown(result, doc)
    for t in result["targets"]:
        print(f"target: {t['target']}: {t['met']} ({t['where']})")
    print(f"done in {result['wall_s']:.0f} s; written {out_dir / 'benchmarks.json'} and {doc}")
    return 0


# Findings behind the tables, profiled by hand on 2026-12-12 (cProfile, this machine), and
# what is left to do; written into docs/benchmarks.md by every run.
NOTES: list[str] = [
    "Stage attribution changed: the previous run.py charged everything between two "
    "progress lines to the first one and took medians per line, so a repeated stage (the "
    "bounds for each cbar candidate) was undercounted and the quadrotor's 3.8 s 'filter' "
    "stage was in fact the local route's error dynamics. The filter itself "
    "(romsynth/filters/problem.py, romsynth/filters/rom.py) "
    "takes 0.06-0.26 s on a cold start and about "
    "5 ms once sympy's cache is warm, and is under 1 s of current_drift's 21 s certify "
    "(profiled): no avoidable symbolic work there, so neither file was changed (caching "
    "problem_filter, then called 4 times per CLI run, would have saved under 0.3 s; since #19 "
    "a certify run builds it once and passes it on).",
    "Follow-up (symbolic, quadrotor): local_error_dynamics (romsynth/routes/local.py) "
    "spends ~3 s in sympy simplify (_tidy) and Jacobians of the full closed loop before "
    "the cheap stability check fails; deriving A = dG/dz at 0 and checking -2 max Re "
    "eig(A) > alpha before the remainder phi and its simplification would let the "
    "quadrotor fail in well under a second.",
    "Follow-up (code, the slowest stage of most cold CLI runs): verify_emitted builds "
    "high-precision reference tables with mpmath (romsynth/emit/reference.py, ~23,700 rows, "
    "~65% of the stage when profiled) and emit.stage.margin_vs_rounding runs an interval bound "
    "(~1.9 s); fewer reference points, a vectorised reference or a cache keyed by the "
    "certificate would cut most of it.",
    "Follow-up (validation): scipy's RK45 calls a casadi Function once per right-hand side "
    "(~90,000 calls of ~30 us for 24 starts x 10 s plus the falsifier); a casadi "
    "integrator, a map over all starts at once or the emitted C right-hand side would "
    "remove the per-call overhead. The same overhead sets the simulation rate.",
    "Follow-up (bounds, current_drift's slowest stage): the branch-and-bound's affine "
    "arithmetic is pure Python (romsynth/bounds/affine.py: _mul2, tightened, add dominate "
    "the profile).",
    "Follow-up (SOS layer against Drake): romsynth's floor is cvxpy's compilation, 4-7 ms "
    "per program, where Drake builds and solves the small problems in 0.5-3 ms with the "
    "same Clarabel; handing the sparse coefficient-matching data (already built by "
    "SosProgram._match) straight to clarabel would remove it. At n = 6 the construction "
    "(55-60 ms) is the Newton polytope: above 4 dimensions newton_basis solves one LP per "
    "candidate monomial (romsynth/sos/basis.py).",
    "SumOfSquares.py's Newton-polytope option (sparse=True) fails on some "
    "lower-dimensional supports (Qhull on projected 1-d points, e.g. a quadratic form in 2 "
    "variables); there the benchmark uses its full basis and marks the row '(full basis)'.",
    "Cold start floor: the interpreter, sympy and pydantic (startup + parse) take ~0.7 s "
    "before any work.",
    "In-process runs reuse sympy's cache across repeats (the first run is slower); the cold "
    "CLI numbers are the ones the targets are about.",
]


if __name__ == "__main__":
    sys.exit(main())
