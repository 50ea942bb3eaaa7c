"""romsynth's SOS layer against SumOfSquares.py (picos) and Drake's MathematicalProgram.

Run: ``python benchmarks/sos_compare.py [--quick] [--out FILE]`` (also called by
``benchmarks/run.py``). The same polynomial problems go to every tool:

- ``sos{d}_n{n}``: is p SOS? p = sum_k q_k(x)^2, q_k random integer polynomials of degree
  d/2 in n variables, as many squares as monomials with a full-rank coefficient matrix (so p has a
  positive definite Gram matrix: strictly inside the cone);
  degree d = 2 and 4.
- ``lyap{d}_n{n}``: a Lyapunov function. xdot = f(x) = (S - I) x - x^3 (componentwise
  cube, S a random skew-symmetric integer matrix, so V = ||x||^2 works); find V with the
  monomials of degree 2 .. d (d = 2 and 4) such that V - eps ||x||^2 and
  -grad V . f - eps ||x||^2 are SOS (eps = 1/100). Two Gram matrices and a free V.

Tools (each a feasibility problem: find PSD Gram matrices with the coefficients matched):

- ``romsynth/clarabel``, ``romsynth/scs``: :class:`romsynth.sos.program.SosProgram`
  (Newton-polytope basis, the per-backend interior margin of the product, Q >= eta I) on
  cvxpy; build = the Python construction and cvxpy's compilation (``compilation_time``),
  solve = the rest of ``solve()``; then the exact a posteriori check
  (:func:`romsynth.sos.check.check_gram`, V rounded to rationals first), timed apart: none of
  the other tools proves anything.
- ``romsynth sos_decomposition``: the documented one-call API (max t with Q >= t I, the
  backend fallback and the exact check included), sos problems only, total time.
- ``SumOfSquares.py/cvxopt``: ``SOSProblem.add_sos_constraint(..., sparse=True)`` (its Newton
  polytope option), solved by picos with cvxopt (picos' default tolerances, 1e-8);
  build = the construction (sympy expansion included), solve = ``prob.solve``.
- ``drake/clarabel``, ``drake/scs``: ``MathematicalProgram.AddSosConstraint`` (Drake's Newton
  polytope basis), solved by Drake's bundled Clarabel / SCS; build = the program's
  construction, solve = ``Solver.Solve``.

Tolerances: clarabel at its defaults in both romsynth and Drake (1e-8 gap and feasibility);
SCS with romsynth's options (eps_abs = eps_rel = 1e-6, max_iters 5000) in both. A tool that
is not installed is reported "not installed" and skipped. Times are medians of the runs
(``repeats``), each run building the problem from scratch after one dropped warm-up run
(imports, first-call costs; sympy's caches stay warm).
"""

from __future__ import annotations

import argparse
import importlib.util
import itertools
import json
import statistics
import sys
import time
import warnings
from fractions import Fraction
from pathlib import Path

import numpy as np
import sympy as sp

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
OUT = ROOT / "benchmarks" / "results" / "sos_compare.json"
EPS = sp.Rational(1, 100)
SCS_OPTIONS = {"max_iters": 5000, "eps_abs": 1e-6, "eps_rel": 1e-6}
SMALL = 2  # "small" problems (the Drake target): n = 2 variables


# ------------------------------------------------------------------------- problems
def _monomials(x, lo: int, hi: int) -> list[sp.Expr]:
    out = []
    for d in range(lo, hi + 1):
        for combo in itertools.combinations_with_replacement(x, d):
            out.append(sp.Mul(*combo))
    return out


def sos_problem(n: int, degree: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed + 100 * n + degree)
    x = sp.symbols(f"x0:{n}", real=True)
    mons = _monomials(x, 0, degree // 2)
    while True:  # full rank: the Gram matrix is unique up to the free directions and PD
        W = rng.integers(-3, 4, size=(len(mons), len(mons)))
        if np.linalg.matrix_rank(W) == len(mons):
            break
    qs = [sum(int(w) * m for w, m in zip(row, mons, strict=True)) for row in W]
    p = sp.expand(sum(q**2 for q in qs))
    return {"name": f"sos{degree}_n{n}", "kind": "sos", "n": n, "degree": degree, "x": x, "p": p}


def lyapunov_problem(n: int, degree: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed + 1000 + 100 * n + degree)
    x = sp.symbols(f"x0:{n}", real=True)
    S = np.zeros((n, n), dtype=int)
    for i in range(n):
        for j in range(i + 1, n):
            S[i, j] = int(rng.integers(-2, 3))
            S[j, i] = -S[i, j]
    f = [sp.expand(sum(int(S[i, j]) * x[j] for j in range(n)) - x[i] - x[i] ** 3) for i in range(n)]
    basis = _monomials(x, 2, degree)
    return {
        "name": f"lyap{degree}_n{n}",
        "kind": "lyapunov",
        "n": n,
        "degree": degree,
        "x": x,
        "f": f,
        "V_basis": basis,
    }


def problems(quick: bool) -> list[dict]:
    if quick:
        return [sos_problem(2, 4), lyapunov_problem(2, 2)]
    out = [sos_problem(n, d) for d in (2, 4) for n in (2, 3, 4, 6)]
    out += [lyapunov_problem(n, 2) for n in (2, 3, 4, 6)]
    out += [lyapunov_problem(n, 4) for n in (2, 3, 4)]
    return out


def _exponents(expr: sp.Expr, x) -> tuple[int, ...]:
    return tuple(int(e) for e in sp.Poly(expr, *x).monoms()[0])


# ------------------------------------------------------------------------ romsynth
def _romsynth(prob: dict, solver: str) -> dict:
    import cvxpy as cp

    from romsynth.sos.check import check_gram
    from romsynth.sos.polynomials import RationalPolynomial, sum_linear
    from romsynth.sos.program import SosProgram

    x = prob["x"]
    start = time.perf_counter()
    program = SosProgram()
    conditions = []  # (gram name, exact polynomial or a function of the V values)
    if prob["kind"] == "sos":
        p = RationalPolynomial.from_sympy(prob["p"], x)
        program.add_sos("p", p)
        conditions.append(("p", lambda values, p=p: p))
    else:
        n = len(x)
        basis = [_exponents(m, x) for m in prob["V_basis"]]
        V = program.polynomial("V", x, basis)
        norm = RationalPolynomial.from_sympy(EPS * sum(xi**2 for xi in x), x)
        fs = [RationalPolynomial.from_sympy(fi, x) for fi in prob["f"]]
        Vdot = sum_linear([V.diff(k).times(fs[k]) for k in range(n)], x)
        c1, c2 = V - norm, -Vdot - norm
        program.add_sos("V", c1)
        program.add_sos("dV", c2)

        def exact(lin):
            return lambda values: lin.evaluate({"V": [Fraction(float(v)) for v in values["V"]]})

        conditions += [("V", exact(c1)), ("dV", exact(c2))]
    problem = program.problem(solver)
    construct = time.perf_counter() - start
    program.eta.value = program.margins.get(solver.upper(), 1e-6)
    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = program.solve(solver)
    wall = time.perf_counter() - start
    compile_s = float(getattr(problem, "compilation_time", None) or 0.0)
    solver_s = None
    stats = getattr(problem, "solver_stats", None)
    if stats is not None and stats.solve_time is not None:
        solver_s = float(stats.solve_time)
    start = time.perf_counter()
    proved = None
    if sol.values is not None:
        proved = True
        for name, poly in conditions:
            proof = check_gram(poly(sol.values), program.grams[name].basis, sol.gram(name))
            proved = proved and proof.holds
    check = time.perf_counter() - start
    sizes = [g.size for g in program.grams.values()]
    ok = sol.values is not None and sol.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)
    return {
        "build_s": construct + compile_s,
        "construct_s": construct,
        "compile_s": compile_s,
        "solve_s": wall - compile_s,
        "solver_s": solver_s,
        "check_s": check,
        "status": sol.status,
        "solved": bool(ok),
        "proved": proved,
        "gram_sizes": sizes,
    }


def _romsynth_decomposition(prob: dict) -> dict:
    from romsynth.sos.check import sos_decomposition

    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dec = sos_decomposition(prob["p"], prob["x"], solver="auto")
    total = time.perf_counter() - start
    return {
        "build_s": total - dec.seconds - dec.check_seconds,
        "solve_s": dec.seconds,
        "check_s": dec.check_seconds,
        "status": f"{dec.solver}: {dec.status}",
        "solved": dec.status in ("optimal", "optimal_inaccurate"),
        "proved": dec.holds,
        "gram_sizes": [len(dec.basis)],
    }


# ------------------------------------------------------------------ SumOfSquares.py
def _sumofsquares(prob: dict) -> dict:
    import picos
    from SumOfSquares import SOSProblem

    x = list(prob["x"])
    notes = []

    def add(expr):
        # its Newton-polytope option fails on some lower-dimensional supports (Qhull on
        # projected 1-d points, e.g. a quadratic form in 2 variables): the full basis then
        try:
            return sos.add_sos_constraint(expr, x, sparse=True)
        except ValueError as exc:
            notes.append(f"sparse=True failed ({exc}): full basis")
            return sos.add_sos_constraint(expr, x, sparse=False)

    start = time.perf_counter()
    sos = SOSProblem()
    if prob["kind"] == "sos":
        cons = [add(prob["p"])]
    else:
        cs = sp.symbols(f"c0:{len(prob['V_basis'])}")
        V = sum(c * m for c, m in zip(cs, prob["V_basis"], strict=True))
        norm = EPS * sum(xi**2 for xi in x)
        Vdot = sum(sp.diff(V, xi) * fi for xi, fi in zip(x, prob["f"], strict=True))
        cons = [add(sp.expand(V - norm)), add(sp.expand(-Vdot - norm))]
    build = time.perf_counter() - start
    start = time.perf_counter()
    try:
        solution = sos.solve(solver="cvxopt", verbosity=0)
        status = solution.claimedStatus
        solver_s = getattr(solution, "searchTime", None)
    except picos.SolutionFailure as exc:
        status, solver_s = f"failure: {exc}", None
    solve = time.perf_counter() - start
    return {
        "build_s": build,
        "solve_s": solve,
        "solver_s": solver_s,
        "status": str(status) + ("" if not notes else " (full basis)"),
        "solved": str(status) == "optimal",
        "proved": None,
        "gram_sizes": [len(c.basis) for c in cons],
        "notes": notes,
    }


# ---------------------------------------------------------------------------- Drake
def _drake(prob: dict, backend: str) -> dict:
    import pydrake.symbolic as sym
    from pydrake.solvers import ClarabelSolver, MathematicalProgram, ScsSolver, SolverOptions

    solver = ClarabelSolver() if backend == "clarabel" else ScsSolver()
    options = SolverOptions()
    if backend == "scs":
        for key, value in SCS_OPTIONS.items():
            options.SetOption(ScsSolver.id(), key, value)
    x_sp = prob["x"]
    n = len(x_sp)
    start = time.perf_counter()
    prog = MathematicalProgram()
    X = prog.NewIndeterminates(n, "x")
    indets = sym.Variables(X)

    def to_drake(expr):
        """A sympy polynomial in x with rational coefficients -> a Drake Expression."""
        out = 0
        for mono, c in sp.Poly(expr, *x_sp).terms():
            term = 1
            for k, e in enumerate(mono):
                if e:
                    term = term * X[k] ** int(e)
            out = out + float(c) * term
        return out

    grams = []
    if prob["kind"] == "sos":
        Q, basis = prog.AddSosConstraint(sym.Polynomial(to_drake(prob["p"]), indets))
        grams.append(len(basis))
    else:
        c = prog.NewContinuousVariables(len(prob["V_basis"]), "c")
        V = 0
        for ck, m in zip(c, prob["V_basis"], strict=True):
            V = V + ck * to_drake(m)
        Vp = sym.Polynomial(V, indets)
        norm = sym.Polynomial(float(EPS) * sum(X[k] * X[k] for k in range(n)), indets)
        fp = [sym.Polynomial(to_drake(fi), indets) for fi in prob["f"]]
        Vdot = Vp.Differentiate(X[0]) * fp[0]
        for k in range(1, n):
            Vdot = Vdot + Vp.Differentiate(X[k]) * fp[k]
        for poly in (Vp - norm, -Vdot - norm):
            Q, basis = prog.AddSosConstraint(poly)
            grams.append(len(basis))
    build = time.perf_counter() - start
    start = time.perf_counter()
    result = solver.Solve(prog, None, options)
    solve = time.perf_counter() - start
    solver_s = None
    details = result.get_solver_details()
    for attr in ("solve_time", "solve_time_sec"):
        if hasattr(details, attr):
            solver_s = float(getattr(details, attr))
            break
    return {
        "build_s": build,
        "solve_s": solve,
        "solver_s": solver_s,
        "status": str(result.get_solution_result()).split(".")[-1],
        "solved": bool(result.is_success()),
        "proved": None,
        "gram_sizes": grams,
    }


# ----------------------------------------------------------------------------- run
def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def tools() -> list[tuple[str, object, str | None]]:
    """(tool, function(problem) -> dict, why it is skipped or None)."""
    try:
        import cvxpy as cp

        solvers = set(cp.installed_solvers())
    except ImportError:
        solvers = set()
    out = []
    for name in ("clarabel", "scs"):
        out.append(
            (
                f"romsynth/{name}",
                lambda p, name=name: _romsynth(p, name.upper()),
                None if name.upper() in solvers else f"cvxpy backend {name} not installed",
            )
        )
    out.append(("romsynth sos_decomposition", _romsynth_decomposition, None))
    sos_ok = _installed("SumOfSquares") and _installed("picos") and _installed("cvxopt")
    out.append(
        (
            "SumOfSquares.py/cvxopt",
            _sumofsquares,
            None if sos_ok else "not installed (pip install SumOfSquares cvxopt)",
        )
    )
    drake_ok = _installed("pydrake")
    for backend in ("clarabel", "scs"):
        out.append(
            (
                f"drake/{backend}",
                lambda p, backend=backend: _drake(p, backend),
                None if drake_ok else "not installed (pip install drake)",
            )
        )
    return out


def _median(runs: list[dict], key: str):
    values = [r[key] for r in runs if r.get(key) is not None]
    return statistics.median(values) if values else None


def run(quick: bool = False, repeats: int | None = None) -> dict:
    """Every tool on every problem; medians of ``repeats`` runs (1 in quick mode)."""
    repeats = repeats or (1 if quick else 5)
    rows, skipped = [], {}
    available = tools()
    for name, _, why in available:
        if why:
            skipped[name] = why
            print(f"  skipped {name}: {why}", flush=True)
    for prob in problems(quick):
        for name, fn, why in available:
            if why or (name == "romsynth sos_decomposition" and prob["kind"] != "sos"):
                continue
            runs = []
            error = None
            for _ in range(repeats + 1):  # the first run warms up (imports, caches): dropped
                try:
                    runs.append(fn(prob))
                except Exception as exc:  # noqa: BLE001 - one tool's failure is a result
                    error = f"{type(exc).__name__}: {exc}"
                    break
            runs = runs[1:] if len(runs) > 1 else runs
            if error or not runs:
                rows.append({"problem": prob["name"], "tool": name, "error": error})
                print(f"  {prob['name']:12} {name:26} error {error}", flush=True)
                continue
            last = runs[-1]
            row = {
                "problem": prob["name"],
                "kind": prob["kind"],
                "n": prob["n"],
                "degree": prob["degree"],
                "tool": name,
                "runs": len(runs),
                "build_s": _median(runs, "build_s"),
                "solve_s": _median(runs, "solve_s"),
                "solver_s": _median(runs, "solver_s"),
                "check_s": _median(runs, "check_s"),
                "compile_s": _median(runs, "compile_s"),
                "status": last["status"],
                "solved": last["solved"],
                "proved": last["proved"],
                "gram_sizes": last["gram_sizes"],
                "notes": last.get("notes", []),
            }
            row["total_s"] = row["build_s"] + row["solve_s"]
            rows.append(row)
            print(
                f"  {prob['name']:12} {name:26} build {row['build_s'] * 1e3:8.1f} ms  "
                f"solve {row['solve_s'] * 1e3:8.1f} ms  {row['status']}"
                + ("" if row["proved"] is None else f"  proved={row['proved']}"),
                flush=True,
            )
    return {"repeats": repeats, "rows": rows, "skipped": skipped, "summary": summary(rows)}


def _total(rows: list[dict], problem: str, tool: str) -> float | None:
    r = next((r for r in rows if r["problem"] == problem and r["tool"] == tool), None)
    return None if r is None or r.get("error") else r["total_s"]


def summary(rows: list[dict]) -> dict:
    """romsynth/clarabel (build + solve, the exact check apart) against the others."""
    names = list(dict.fromkeys(r["problem"] for r in rows))
    vs_sos, vs_drake = [], []
    for p in names:
        mine = _total(rows, p, "romsynth/clarabel")
        theirs = _total(rows, p, "SumOfSquares.py/cvxopt")
        if mine and theirs:
            vs_sos.append((p, mine / theirs))
        drake = _total(rows, p, "drake/clarabel")
        n = next(r["n"] for r in rows if r["problem"] == p and "n" in r)
        if mine and drake and n <= SMALL:
            vs_drake.append((p, mine / drake))
    out: dict[str, object] = {
        "metric": "romsynth/clarabel build + solve over the other tool's build + solve "
        "(same problem; romsynth's exact check not included)",
        "ratio_vs_sumofsquares": dict(vs_sos),
        "ratio_vs_drake_small": dict(vs_drake),
    }
    if vs_sos:
        worst = max(vs_sos, key=lambda t: t[1])
        out["vs_sumofsquares_all_faster"] = all(r <= 1 for _, r in vs_sos)
        out["vs_sumofsquares"] = (
            f"romsynth/clarabel over SumOfSquares.py: {min(r for _, r in vs_sos):.2f}x to "
            f"{worst[1]:.2f}x ({worst[0]} worst) over {len(vs_sos)} problems"
        )
    else:
        out["vs_sumofsquares_all_faster"] = None
        out["vs_sumofsquares"] = "SumOfSquares.py not run"
    if vs_drake:
        worst = max(vs_drake, key=lambda t: t[1])
        out["vs_drake_small_within_2x"] = all(r <= 2 for _, r in vs_drake)
        out["vs_drake"] = f"romsynth/clarabel over drake/clarabel on n = {SMALL}: " + ", ".join(
            f"{p} {r:.1f}x" for p, r in vs_drake
        )
    else:
        out["vs_drake_small_within_2x"] = None
        out["vs_drake"] = "Drake not run"
    return out


def markdown(result: dict) -> list[str]:
    lines = [
        "Feasibility SOS programs, the same polynomials for every tool "
        "(`benchmarks/sos_compare.py` docstring). Milliseconds, medians of "
        f"{result['repeats']} run(s): build (construction, and cvxpy's compilation for "
        "romsynth), solve (the solve call), check (romsynth's exact a posteriori check, "
        "which the others do not do). Gram: the basis sizes.",
        "",
    ]
    for name, why in result.get("skipped", {}).items():
        lines.append(f"- {name}: {why}")
    if result.get("skipped"):
        lines.append("")
    lines += [
        "| problem | tool | build | solve | total | check | status | proved | Gram |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        if r.get("error"):
            lines.append(f"| {r['problem']} | {r['tool']} | error: {r['error']} ||||||| ")
            continue
        proved = "-" if r["proved"] is None else ("yes" if r["proved"] else "**no**")
        lines.append(
            f"| {r['problem']} | {r['tool']} | {r['build_s'] * 1e3:.1f} | "
            f"{r['solve_s'] * 1e3:.1f} | {r['total_s'] * 1e3:.1f} | "
            + ("-" if r["check_s"] is None else f"{r['check_s'] * 1e3:.1f}")
            + f" | {r['status']} | {proved} | {','.join(map(str, r['gram_sizes']))} |"
        )
    s = result.get("summary") or {}
    ratios = s.get("ratio_vs_sumofsquares") or {}
    drake = s.get("ratio_vs_drake_small") or {}
    if ratios or drake:
        lines += [
            "",
            "Ratios (" + s.get("metric", "") + "):",
            "",
            "| problem | over SumOfSquares.py | over Drake (n = 2) |",
            "|---|---|---|",
        ]
        for p in dict.fromkeys([*ratios, *drake]):
            a, b = ratios.get(p), drake.get(p)
            lines.append(
                f"| {p} | {'-' if a is None else f'{a:.2f}x'} | "
                f"{'-' if b is None else f'{b:.2f}x'} |"
            )
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one small size, one run")
    parser.add_argument("--repeats", type=int, help="runs per tool and problem")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    result = run(args.quick, args.repeats)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2, default=str) + "\n")
    print("\n".join(markdown(result)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
