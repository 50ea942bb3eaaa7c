"""Latency of the emitted safety filter kappa(y) against the QP solvers a user would call.

Run: ``python benchmarks/filter_latency.py [--quick] [--out FILE]``. On the planar double
integrator (``problems/double_integrator.yaml``) with each filter kind (``qp`` and the
smooth ``softplus``, ``gaussian``, ``sontag``, ``half_sontag``) it emits the code, checks
it (``verify_emitted``, fewer points than the certificate's check) and times one call of
kappa(y) at points spread over the workspace:

- the emitted C, called in a C loop (separate translation unit, ``-O2``, no inlining);
- the emitted C through ``ctypes`` (what a Python control loop would pay);
- the emitted plain-Python function, and the numpy-vectorised one (per point);
- for the QP form, the baselines a user would otherwise write per control step, each
  solving min ||v - kappa_d||^2 s.t. a . v >= b with a, b, kappa_d precomputed (only the
  parameter update and the solve are timed): cvxpy + OSQP (a DPP-parametrized problem,
  warm start), OSQP directly with warm start, and qpsolvers (each available backend);
  each is skipped with a printed note when not installed.

Writes ``benchmarks/results/filter_latency.json`` with the machine stated. The goals
(emitted C under 10 ns per call for the QP form and under 25 ns for the smooth forms,
at least 10,000x faster than cvxpy + OSQP per step) are measured, not asserted.
"""

from __future__ import annotations

import argparse
import ctypes
import importlib.util
import json
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PROBLEM = ROOT / "problems" / "double_integrator.yaml"
OUT = ROOT / "benchmarks" / "results" / "filter_latency.json"
KINDS = {
    "qp": "{kind: qp}",
    "softplus": "{kind: softplus, tau: 0.1}",
    "gaussian": "{kind: gaussian, tau: 0.1}",
    "sontag": "{kind: sontag, tau: 0.1}",
    "half_sontag": "{kind: half_sontag, tau: 0.1}",
}
DECLARED = "{kind: half_sontag, tau: 0.1}"
POINTS = 1024
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic"]

BENCH_C = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "%(name)s_safety.h"

static double rs_bench_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

int main(int argc, char **argv)
{
    static double pts[%(points)d][2];
    double out[2], acc = 0.0, best = 1e300;
    long calls = argc > 1 ? atol(argv[1]) : 10000000L;
    int rep, i;
    long k;
    for (i = 0; i < %(points)d; ++i) {
        if (scanf("%%lf %%lf", &pts[i][0], &pts[i][1]) != 2) {
            return 2;
        }
    }
    for (rep = 0; rep < 7; ++rep) {
        double t0 = rs_bench_now(), t1;
        for (k = 0; k < calls; ++k) {
            rs_%(name)s_kappa(pts[k & %(mask)d], out);
            acc += out[0] + out[1];
        }
        t1 = rs_bench_now();
        if ((t1 - t0) / (double)calls < best) {
            best = (t1 - t0) / (double)calls;
        }
    }
    printf("%%.4f %%g\n", best, acc);
    return 0;
}
"""


def _problem(kind: str):
    from romsynth.spec import load_problem_text

    text = PROBLEM.read_text()
    if DECLARED not in text:
        raise SystemExit(f"the benchmark expects 'filter: {DECLARED}' in {PROBLEM}")
    return load_problem_text(text.replace(DECLARED, KINDS[kind]), f"di_{kind}.yaml")


def _points(problem, count: int, seed: int = 0) -> np.ndarray:
    ws = problem.certificate.workspace
    lo = np.array([float(v) for v in ws.lower])
    hi = np.array([float(v) for v in ws.upper])
    return np.random.default_rng(seed).uniform(lo, hi, size=(count, len(lo)))


def _gcc() -> str | None:
    return shutil.which("gcc")


def _c_loop(emitted, pts: np.ndarray, work: Path, calls: int) -> float | None:
    gcc = _gcc()
    if gcc is None:
        return None
    src = work / f"bench_{emitted.name}.c"
    src.write_text(BENCH_C % {"name": emitted.name, "points": len(pts), "mask": len(pts) - 1})
    exe = work / f"bench_{emitted.name}"
    obj = work / f"{emitted.name}_safety.o"
    inc = f"-I{emitted.out_dir}"
    subprocess.run([gcc, *CFLAGS, "-c", "-o", str(obj), str(emitted.files["source"])], check=True)
    subprocess.run([gcc, "-O2", inc, "-o", str(exe), str(src), str(obj), "-lm"], check=True)
    text = "\n".join(f"{float.hex(a)} {float.hex(b)}" for a, b in pts) + "\n"
    res = subprocess.run([str(exe), str(calls)], input=text, capture_output=True, text=True)
    return float(res.stdout.split()[0])


def _ctypes(emitted, pts: np.ndarray, work: Path, calls: int) -> float | None:
    gcc = _gcc()
    if gcc is None:
        return None
    lib_path = work / f"lib{emitted.name}.so"
    subprocess.run(
        [
            gcc,
            *CFLAGS,
            "-fPIC",
            "-shared",
            "-o",
            str(lib_path),
            str(emitted.files["source"]),
            "-lm",
        ],
        check=True,
    )
    lib = ctypes.CDLL(str(lib_path))
    fun = getattr(lib, f"rs_{emitted.name}_kappa")
    arr = ctypes.c_double * 2
    fun.argtypes = [arr, arr]
    fun.restype = None
    ins = [arr(*p) for p in pts]
    out = arr()
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter_ns()
        for k in range(calls):
            fun(ins[k % len(ins)], out)
        best = min(best, (time.perf_counter_ns() - t0) / calls)
    return best


def _python(module, pts: np.ndarray, calls: int) -> tuple[float, float]:
    rows = [tuple(p) for p in pts]
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter_ns()
        for k in range(calls):
            module.kappa(rows[k % len(rows)])
        best = min(best, (time.perf_counter_ns() - t0) / calls)
    big = np.tile(pts, (max(1, 100000 // len(pts)), 1))
    vec = float("inf")
    for _ in range(3):
        t0 = time.perf_counter_ns()
        module.kappa_vec(big)
        vec = min(vec, (time.perf_counter_ns() - t0) / len(big))
    return best, vec


def _load(emitted):
    spec = importlib.util.spec_from_file_location(f"bench_{emitted.name}", emitted.files["python"])
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _qp_data(rom_filter, pts: np.ndarray) -> list[tuple[np.ndarray, float, np.ndarray]]:
    """(a, b, kappa_d) at each point: what every QP baseline is handed."""
    import sympy as sp

    kd = sp.lambdify(rom_filter.y, list(rom_filter.kappa_d), "numpy")
    t = rom_filter.terms(pts)
    return [
        (np.asarray(t["a"][k], float), float(t["b"][k]), np.asarray(kd(*p), float))
        for k, p in enumerate(pts)
    ]


def _time_steps(solve, data, steps: int) -> tuple[float, list[np.ndarray]]:
    sols = []
    times = []
    for k in range(steps):
        a, b, kd = data[k % len(data)]
        t0 = time.perf_counter_ns()
        v = solve(a, b, kd)
        times.append(time.perf_counter_ns() - t0)
        sols.append(np.asarray(v, float).ravel())
    return statistics.median(times), sols


def _cvxpy(data, steps: int):
    try:
        import cvxpy as cp
    except ImportError:
        return None, "cvxpy not installed"
    if "OSQP" not in cp.installed_solvers():
        return None, "cvxpy has no OSQP backend"
    v = cp.Variable(2)
    kd = cp.Parameter(2)
    a = cp.Parameter(2)
    b = cp.Parameter()
    prob = cp.Problem(cp.Minimize(cp.sum_squares(v - kd)), [a @ v >= b])

    def solve(av, bv, kdv):
        kd.value, a.value, b.value = kdv, av, bv
        prob.solve(solver=cp.OSQP, warm_start=True)
        return v.value

    solve(*data[0])  # compile once (DPP), as a control loop would
    return _time_steps(solve, data, steps), "cvxpy " + cp.__version__ + " + OSQP, DPP, warm start"


def _osqp(data, steps: int):
    try:
        import osqp
        import scipy.sparse as sps
    except ImportError:
        return None, "osqp not installed"
    a0, b0, kd0 = data[0]
    # osqp's Python binding keeps pointers to the arrays it is given (1.1.3): temporaries
    # passed to setup/update gave wrong warm-started answers, so the buffers live here
    q = -2 * np.array(kd0, float)
    lo, hi, ax = np.array([b0], float), np.array([np.inf]), np.array(a0, float)
    P = sps.csc_matrix(2 * np.eye(2))
    A = sps.csc_matrix((ax.copy(), [0, 0], [0, 1, 2]), shape=(1, 2))
    m = osqp.OSQP()
    m.setup(P=P, q=q, A=A, l=lo, u=hi, verbose=False, warm_starting=True)

    def solve(av, bv, kdv):
        q[:] = -2 * kdv
        lo[0] = bv
        ax[:] = av
        m.update(q=q, l=lo, Ax=ax)
        return m.solve().x.copy()

    return _time_steps(solve, data, steps), f"osqp {getattr(osqp, '__version__', '?')} direct"


def _qpsolvers(data, steps: int) -> list[tuple[str, object, str]]:
    try:
        import qpsolvers
    except ImportError:
        return [("qpsolvers", None, "qpsolvers not installed")]
    import scipy.sparse as sps

    out = []
    P = sps.csc_matrix(2 * np.eye(2))
    for solver in ("osqp", "clarabel", "quadprog", "daqp", "proxqp"):
        if solver not in qpsolvers.available_solvers:
            out.append((f"qpsolvers[{solver}]", None, f"backend {solver} not installed"))
            continue

        def solve(av, bv, kdv, solver=solver):
            G = sps.csc_matrix(-np.asarray(av, float).reshape(1, -1))
            return qpsolvers.solve_qp(P, -2 * kdv, G, np.array([-bv]), solver=solver)

        out.append(
            (
                f"qpsolvers[{solver}]",
                _time_steps(solve, data, steps),
                "qpsolvers " + qpsolvers.__version__,
            )
        )
    return out


def _machine() -> dict[str, str]:
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    gcc = _gcc()
    gcc_version = (
        subprocess.run([gcc, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
        if gcc
        else "not installed"
    )
    import os

    load = ", ".join(f"{v:.2f}" for v in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    return {
        "cpu": cpu,
        "cores": str(os.cpu_count()),
        "load_average_1_5_15_min": load,
        "system": f"{platform.system()} {platform.release()} {platform.machine()}",
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "gcc": gcc_version,
    }


def _emitted_rows(kind: str, work: Path, calls: int, verify: bool) -> tuple[list[dict], object]:
    from romsynth.emit import emit
    from romsynth.emit.check import verify_emitted
    from romsynth.filters.problem import problem_filter

    problem = _problem(kind)
    rom_filter = problem_filter(problem)
    emitted = emit(problem, rom_filter, work / kind)
    status = "not checked"
    if verify:
        status = verify_emitted(emitted, problem, rom_filter, samples=2000).status
    pts = _points(problem, POINTS)
    rows = []
    c_ns = _c_loop(emitted, pts, work, calls)
    ct_ns = _ctypes(emitted, pts, work, max(20000, calls // 500))
    module = _load(emitted)
    py_ns, np_ns = _python(module, pts, 20000)
    for method, ns in (
        ("emitted C, C loop", c_ns),
        ("emitted C via ctypes", ct_ns),
        ("emitted Python (math)", py_ns),
        ("emitted numpy, per point", np_ns),
    ):
        note = "" if ns is not None else "gcc not installed"
        rows.append(
            {"method": method, "kind": kind, "ns_per_call": ns, "check": status, "note": note}
        )
    return rows, (problem, rom_filter, module, pts)


def _baseline_rows(ctx, steps: int) -> list[dict]:
    problem, rom_filter, module, pts = ctx
    data = _qp_data(rom_filter, pts[:256])
    exact = [np.asarray(module.kappa(p)) for p in pts[:256]]
    found = [
        ("cvxpy + OSQP per step", *_cvxpy(data, steps)),
        ("OSQP, warm start", *_osqp(data, steps)),
    ]
    found += _qpsolvers(data, steps)
    rows = []
    for method, result, note in found:
        if result is None:
            print(f"  skipped {method}: {note}")
            rows.append({"method": method, "kind": "qp", "ns_per_call": None, "note": note})
            continue
        ns, sols = result
        gap = max(float(np.max(np.abs(s - exact[k % len(exact)]))) for k, s in enumerate(sols))
        rows.append(
            {
                "method": method,
                "kind": "qp",
                "ns_per_call": float(ns),
                "note": note,
                "max_abs_gap_to_closed_form": gap,
            }
        )
    return rows


def _goals(rows: list[dict]) -> dict[str, object]:
    def ns(method: str, kind: str) -> float | None:
        return next(
            (r["ns_per_call"] for r in rows if r["method"] == method and r["kind"] == kind), None
        )

    c_qp = ns("emitted C, C loop", "qp")
    smooth = {
        k: ns("emitted C, C loop", k) for k in ("softplus", "gaussian", "sontag", "half_sontag")
    }
    cvx = ns("cvxpy + OSQP per step", "qp")
    return {
        "c_qp_ns": c_qp,
        "c_qp_under_10ns": None if c_qp is None else c_qp < 10,
        "c_smooth_ns": smooth,
        "c_smooth_under_25ns": {k: None if v is None else v < 25 for k, v in smooth.items()},
        "speedup_vs_cvxpy_osqp": None if not (c_qp and cvx) else cvx / c_qp,
        "speedup_at_least_10000x": None if not (c_qp and cvx) else cvx / c_qp >= 1e4,
    }


def _table(rows: list[dict]) -> str:
    lines = [f"{'method':34s} {'kind':12s} {'ns/call':>12s}  note"]
    for r in rows:
        ns = "skipped" if r["ns_per_call"] is None else f"{r['ns_per_call']:12.1f}"
        lines.append(f"{r['method']:34s} {r['kind']:12s} {ns:>12s}  {r.get('note', '')}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table, write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls and steps")
    parser.add_argument("--no-verify", action="store_true", help="skip verify_emitted")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    calls = 2_000_000 if args.quick else 20_000_000
    steps = 100 if args.quick else 1000
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="romsynth_bench_") as tmp:
        work = Path(tmp)
        ctx = None
        for kind in KINDS:
            print(f"{kind}: emit, check, time")
            kind_rows, kind_ctx = _emitted_rows(kind, work, calls, not args.no_verify)
            rows += kind_rows
            if kind == "qp":
                ctx = kind_ctx
        print("baselines (QP form)")
        rows += _baseline_rows(ctx, steps)
    result = {
        "benchmark": "filter_latency",
        "problem": "double_integrator (filter kind varied)",
        "machine": _machine(),
        "c_flags": CFLAGS,
        "points": POINTS,
        "timed": "one kappa(y) per call at points cycling over 1024 uniform workspace points; "
        "C loop: best of 7 runs; baselines: median step, a, b, kappa_d precomputed",
        "rows": rows,
        "goals": _goals(rows),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(_table(rows))
    print(json.dumps(result["goals"], indent=2))
    print(f"written: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
