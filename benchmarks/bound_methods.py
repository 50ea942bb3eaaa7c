"""Which sound bound is tightest: interval B&B, interval over Omega, SOS (Putinar), sampled.

    python benchmarks/bound_methods.py            # every case
    python benchmarks/bound_methods.py --json out.json

For a few functions of the kind certify bounds (a remainder entry, a discrepancy d = c (k +
e)^2, a coupling term) over a box and over an elongated ellipsoid {z'Pz <= beta}, it prints
each method's sound upper bound, the sampled lower bound and their ratio, and the seconds:

- ``interval box``: romsynth.bounds.sup (arb balls, affine forms, branch and bound) over the
  box, or over the ellipsoid's bounding box;
- ``interval ellipsoid``: the same over the exact rational map of the unit ball onto Omega;
- ``sos box`` / ``sos ellipsoid``: romsynth.sos.sos_upper_bound (Putinar multipliers,
  answer checked exactly; only a passed check counts);
- ``sampled``: the best value found at sample points and local searches (a lower bound).

Measured here, never asserted in unit tests. The ratio upper/sampled is the tightness (1 is
exact); a method's gain is its ratio against the others on the same row.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from fractions import Fraction
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import sympy as sp  # noqa: E402

from romsynth.bounds import Box, sup  # noqa: E402
from romsynth.bounds.ellipsoid import Ellipsoid  # noqa: E402
from romsynth.sos import sos_upper_bound  # noqa: E402

z1, z2 = sp.symbols("z1 z2", real=True)
# an elongated ellipsoid (axes 1/sqrt(0.04) and 1/sqrt(2) along the diagonals), beta = 1/2
P = [[Fraction(51, 50), Fraction(49, 50)], [Fraction(49, 50), Fraction(51, 50)]]
BETA = Fraction(1, 2)
HALF = Fraction(1, 2)
CASES = {
    "cubic remainder z1^3 - 3 z1 z2^2": z1**3 - 3 * z1 * z2**2,
    "discrepancy (1/10)(1/2 + z1)^2 + z2^2/4": sp.Rational(1, 10) * (HALF + z1) ** 2 + z2**2 / 4,
    "coupling z1 z2 + z1^2/2": z1 * z2 + z1**2 / 2,
    "quartic z1^4 - z1^2 z2^2 + z2^4": z1**4 - z1**2 * z2**2 + z2**4,
}


def _interval(expr, box=None, ellipsoid=None) -> dict[str, object]:
    start = time.perf_counter()
    if ellipsoid is not None:
        res = sup(expr, Box((), (), ()), ellipsoid=ellipsoid, max_boxes=4000)
    else:
        res = sup(expr, box, max_boxes=4000)
    return {
        "upper": res.rigorous,
        "sampled": res.sampled,
        "seconds": time.perf_counter() - start,
    }


def _sos(expr, box=None, ellipsoid=None) -> dict[str, object]:
    start = time.perf_counter()
    res = sos_upper_bound(expr, (z1, z2), box=box, ellipsoid=ellipsoid)
    return {
        "upper": float(res.bound) if res.holds else None,
        "label": res.label,
        "seconds": time.perf_counter() - start,
    }


def run() -> list[dict[str, object]]:
    ell = Ellipsoid((z1, z2), P, BETA)
    half = ell.half_widths()
    bbox = Box((z1, z2), tuple(-h for h in half), half)
    unit = Box((z1, z2), (-1.0, -1.0), (1.0, 1.0))
    rows = []
    for name, expr in CASES.items():
        for domain in ("box [-1, 1]^2", "ellipsoid z'Pz <= 1/2"):
            row: dict[str, object] = {"function": name, "domain": domain}
            if domain.startswith("box"):
                row["interval box"] = _interval(expr, box=unit)
                row["sos box"] = _sos(expr, box=[(-1, 1), (-1, 1)])
                sampled = row["interval box"]["sampled"]
            else:
                row["interval bounding box"] = _interval(expr, box=bbox)
                row["interval ellipsoid"] = _interval(expr, ellipsoid=((z1, z2), P, BETA))
                row["sos ellipsoid"] = _sos(expr, ellipsoid=(P, BETA))
                sampled = row["interval ellipsoid"]["sampled"]
            row["sampled"] = sampled
            rows.append(row)
    return rows


def markdown(rows: list[dict[str, object]]) -> list[str]:
    methods = (
        "interval box",
        "interval bounding box",
        "interval ellipsoid",
        "sos box",
        "sos ellipsoid",
    )
    out = [
        "| function | domain | sampled | " + " | ".join(methods) + " |",
        "|---|---|---|" + "---|" * len(methods),
    ]
    for row in rows:
        s = row["sampled"]
        cells = []
        for m in methods:
            r = row.get(m)
            if r is None:
                cells.append("")
            elif r["upper"] is None:
                cells.append(f"none ({r.get('label', 'not bounded')})")
            else:
                ratio = r["upper"] / s if s else float("nan")
                cells.append(f"{r['upper']:.5g} (x{ratio:.3f}, {r['seconds']:.2f} s)")
        out.append(f"| {row['function']} | {row['domain']} | {s:.5g} | " + " | ".join(cells) + " |")
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", type=Path, help="write the rows here")
    args = parser.parse_args()
    rows = run()
    print("\n".join(markdown(rows)))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=2, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
