"""Time a closed-loop simulation of every shipped problem (issue: simulation; target < 10 s).

Run by hand: ``python benchmarks/simulate_timing.py [--quick]``. Writes
``benchmarks/results/simulate_timing.json`` (``--quick``: ``benchmarks/results/quick/``,
not committed) with the machine, the versions and the median
of several runs per problem (build of the compiled closed loop and one 10 s simulation
from the declared start; the certify run of ``romsynth simulate`` is timed elsewhere).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results" / "simulate_timing.json"
QUICK_OUT = ROOT / "benchmarks" / "results" / "quick" / "simulate_timing.json"
sys.path.insert(0, str(ROOT))

from romsynth.filters.problem import problem_filter  # noqa: E402
from romsynth.interface.synthesis import with_interface  # noqa: E402
from romsynth.simulation.closed_loop import build_closed_loop, simulate  # noqa: E402
from romsynth.spec import load_problem  # noqa: E402


def time_problem(path: Path, repeats: int, horizon: float) -> dict[str, object]:
    problem = with_interface(load_problem(path))
    rom_filter = problem_filter(problem)
    builds, runs = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        loop = build_closed_loop(problem, rom_filter)
        builds.append(time.perf_counter() - start)
        x0 = np.array([float(v) for v in problem.start.point])
        start = time.perf_counter()
        traj = simulate(loop, x0, horizon)
        runs.append(time.perf_counter() - start)
    return {
        "problem": path.stem,
        "horizon_s": horizon,
        "simulated_s": traj.end_time,
        "build_median_s": statistics.median(builds),
        "simulate_median_s": statistics.median(runs),
        "sim_seconds_per_wall_second": traj.end_time / statistics.median(runs),
        "runs": repeats,
    }


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true", help="one run each (CI smoke test)")
    parser.add_argument(
        "--out", type=Path, help=f"JSON file (default {OUT}; with --quick {QUICK_OUT})"
    )
    args = parser.parse_args()
    args.out = args.out or (QUICK_OUT if args.quick else OUT)  # a smoke test commits nothing
    repeats = 1 if args.quick else 5
    rows = [time_problem(p, repeats, 10.0) for p in sorted((ROOT / "problems").glob("*.yaml"))]
    result = {
        "machine": {
            "platform": platform.platform(),
            "processor": platform.processor(),
            "python": sys.version.split()[0],
            "load_average_1_5_15_min": ", ".join(f"{v:.2f}" for v in os.getloadavg()),
        },
        "rows": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    for row in rows:
        print(
            f"{row['problem']:20} build {row['build_median_s'] * 1e3:7.1f} ms   "
            f"simulate {row['simulate_median_s'] * 1e3:7.1f} ms   "
            f"({row['sim_seconds_per_wall_second']:.0f} s simulated per s)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
