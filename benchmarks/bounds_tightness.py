"""Tightness and cost of the sound bounds that ``romsynth certify`` computes.

    python benchmarks/bounds_tightness.py            # certify's budget, several cbar values
    python benchmarks/bounds_tightness.py --quick    # small budget, one cbar each (< 60 s)
    python benchmarks/bounds_tightness.py --json out.json

For problems/current_drift.yaml and problems/hopper_linear.yaml this reproduces the bounds
of certify's region stage exactly: it builds the filter and the error dynamics as certify
does and calls ``romsynth.pipeline.certify._bounds`` (the function certify calls for each region
candidate Y_cbar) with certify's budget, recording every call that ``_bounds`` makes into
``romsynth.bounds`` (the objective, its forms and its region are certify's own). The
cbar values are the region candidates of a certify run of each problem. For each bound it
prints the rigorous upper value, the sampled lower value, their ratio (the tightness),
the sub-boxes evaluated and the seconds spent.

Measured here, never asserted in unit tests.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

# Region candidates visited by ``romsynth certify`` on each problem (progress lines).
CANDIDATES = {
    "current_drift": (0.225, 0.0787, 0.02644),
    "hopper_linear": (1.394, 0.697, 0.400, 0.126, 0.0385, 0.0232),
}
FULL = {"current_drift": (0.225, 0.02644), "hopper_linear": (1.394, 0.0232)}
QUICK = {"current_drift": (0.02644,), "hopper_linear": (0.0232,)}
QUICK_BOXES = 400


@contextlib.contextmanager
def recording(rows: list[dict[str, object]], context: dict[str, object]) -> Iterator[None]:
    """Record every call certify's ``_bounds`` makes into ``romsynth.bounds``."""
    import romsynth.bounds as rb

    names = ("sup", "inf", "sup_abs", "sup_norm", "sup_spectral_norm")
    saved = {n: getattr(rb, n) for n in names}

    def wrap(name: str):
        original = saved[name]

        def call(*args, **kwargs):
            start, cpu = time.perf_counter(), time.process_time()
            res = original(*args, **kwargs)
            seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
            rows.append({**context, **_row(name, res, seconds, cpu)})
            return res

        return call

    for n in names:
        setattr(rb, n, wrap(n))
    try:
        yield
    finally:
        for n, f in saved.items():
            setattr(rb, n, f)


def _row(name: str, res, seconds: float, cpu: float) -> dict[str, object]:
    if hasattr(res, "rigorous"):  # Extremum (the ISSf separation is an infimum)
        upper, lower = res.rigorous, res.sampled
        ratio = lower / upper if upper and lower is not None and upper > 0 else None
    else:
        upper, lower, ratio = res.upper, res.lower, res.ratio
    return {
        "objective": res.quantity,
        "call": name,
        "upper": upper,
        "lower": lower,
        "ratio": ratio,
        "boxes": res.boxes,
        "seconds": seconds,
        "cpu_seconds": cpu,
        "converged": res.converged,
        "status": res.status,
    }


def bounds_rows(problem_name: str, cbars, boxes: int, time_limit: float) -> list[dict]:
    from romsynth.filters.problem import problem_filter
    from romsynth.model.error_dynamics import error_dynamics
    from romsynth.model.symbolic import derive_model
    from romsynth.pipeline import certify as cy
    from romsynth.spec import load_problem

    problem = load_problem(ROOT / "problems" / f"{problem_name}.yaml")
    problem, _, _ = cy._interface(problem)
    options = cy.CertifyOptions(bound_boxes=boxes, bound_time=time_limit)
    run = cy._Run(problem, derive_model(problem), options, lambda _: None)
    rom_filter = problem_filter(problem)
    dynamics = error_dynamics(run.model)
    rows: list[dict] = []
    for cbar in cbars:
        with recording(rows, {"problem": problem_name, "cbar": cbar}):
            cy._bounds(run, rom_filter, dynamics, cbar)
    return rows


def _fmt(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def print_table(rows: list[dict]) -> None:
    head = (
        f"{'problem':<14} {'cbar':>8} {'objective':<16} {'upper':>11} {'lower':>11} "
        f"{'ratio':>7} {'boxes':>6} {'seconds':>8} {'cpu s':>8}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['problem']:<14} {r['cbar']:>8.4g} {r['objective']:<16} "
            f"{_fmt(r['upper'], '11.5g')} {_fmt(r['lower'], '11.5g')} "
            f"{_fmt(r['ratio'], '7.3f')} {r['boxes']:>6d} {r['seconds']:>8.2f} "
            f"{r['cpu_seconds']:>8.2f}"
        )
    total = sum(r["seconds"] for r in rows)
    cpu = sum(r["cpu_seconds"] for r in rows)
    print(f"total bound time: {total:.1f} s ({cpu:.1f} s of CPU)")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_BOXES} boxes, one cbar")
    parser.add_argument("--all", action="store_true", help="every region candidate")
    parser.add_argument("--boxes", type=int, help="box budget (default certify's, 3000)")
    parser.add_argument("--problem", action="append", help="only this problem (repeatable)")
    parser.add_argument("--json", help="also write the rows to this JSON file")
    args = parser.parse_args()
    from romsynth.pipeline.certify import CertifyOptions

    defaults = CertifyOptions()
    boxes = args.boxes or (QUICK_BOXES if args.quick else defaults.bound_boxes)
    plan = CANDIDATES if args.all else (QUICK if args.quick else FULL)
    rows: list[dict] = []
    for name, cbars in plan.items():
        if args.problem and name not in args.problem:
            continue
        rows += bounds_rows(name, cbars, boxes, defaults.bound_time)
    print(f"box budget {boxes} per bound, time limit {defaults.bound_time:g} s")
    print_table(rows)
    if args.json:
        Path(args.json).write_text(json.dumps({"boxes": boxes, "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
