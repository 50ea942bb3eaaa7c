"""Tightness of the certificates: the certified guarantee against simulation, and every bound.

Run: ``python benchmarks/tightness.py [--quick] [--out FILE]`` (also called by
``benchmarks/run.py`` with the certificates of its certify runs).

- Guarantee against simulation: for a few alpha (the declared one times 0.5, 1 and 2) each
  shipped problem is certified anew and simulated 10 s from its declared start
  (:func:`romsynth.pipeline.sweep.run_sweep`, what ``romsynth simulate FILE --alpha a,b,c``
  does). The
  certificate says min_t h(pi(x(t))) >= -c(alpha); the gap min h + c >= 0 is the
  conservatism seen on this run (the guarantee covers every start in W, the simulation is
  one start, so the gap is an upper estimate of the conservatism at the worst start).
- Bounds: every constant of a certificate that carries a sampled ``lower`` value next to its
  sound bound (sup bounds: sound upper over sampled lower; inf bounds, e.g. the ISSf
  separation: sampled over sound lower), with the ratio upper / lower (1 = tight).

The hopper is left out of the alpha sweep (one certify takes minutes); --quick sweeps only
the double integrator at two alphas with small bound budgets.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
OUT = ROOT / "benchmarks" / "results" / "tightness.json"
FACTORS = (0.5, 1.0, 2.0)
SWEEP_SKIP = ("hopper_linear",)


def bound_rows(problem: str, certificate) -> list[dict[str, object]]:
    """Every constant with a sampled lower value: sound value, sampled value, ratio."""
    rows = []
    for q in certificate.constants:
        if q.lower is None or q.value is None:
            continue
        value, lower = float(q.value), float(q.lower)
        hi, lo = max(value, lower), min(value, lower)
        ratio = q.ratio if q.ratio is not None else (hi / lo if lo > 0 else None)
        rows.append(
            {
                "problem": problem,
                "status": certificate.status,
                "bound": q.name,
                "label": q.label,
                "sound": value,
                "sampled": lower,
                "kind": "sup" if value >= lower else "inf",
                "upper_over_lower": None if ratio is None else float(ratio),
                "how": q.how,
            }
        )
    return rows


def guarantee_rows(path: Path, quick: bool) -> list[dict[str, object]]:
    from romsynth.pipeline.certify import CertifyOptions
    from romsynth.pipeline.sweep import Overrides, run_sweep
    from romsynth.spec import load_problem

    problem = load_problem(path)
    alpha = float(problem.safety.alpha)
    factors = FACTORS[:2] if quick else FACTORS
    options = CertifyOptions(bound_boxes=200, candidates=2) if quick else CertifyOptions()
    start = time.perf_counter()
    runs = run_sweep(problem, [alpha * f for f in factors], Overrides(), None, options)
    seconds = time.perf_counter() - start
    rows = []
    for run in runs:
        s = run.summary()
        c = s["c"]
        rows.append(
            {
                "problem": path.stem,
                "alpha": s["alpha"],
                "status": s["status"],
                "c": c,
                "guarantee": None if c is None else (-c if c else 0.0),
                "min_h": s["min_h"],
                "gap": None if c is None else s["min_h"] + c,
                "within_guarantee": s["within_guarantee"],
                "left_workspace": s["left_workspace"],
                "end_time": s["end_time"],
                "sweep_seconds": seconds,
            }
        )
    return rows


def run(quick: bool = False, certificates: dict | None = None) -> dict[str, object]:
    """The alpha sweeps, and the bounds of ``certificates`` (name -> Certificate; certified
    anew at the declared alpha when not given)."""
    from romsynth.pipeline.certify import CertifyOptions, certify
    from romsynth.spec import load_problem

    paths = sorted((ROOT / "problems").glob("*.yaml"))
    certificates = dict(certificates or {})
    bounds = []
    for path in paths:
        cert = certificates.get(path.stem)
        if cert is None and not (quick or path.stem in SWEEP_SKIP):
            cert = certify(load_problem(path), CertifyOptions())
        if cert is not None:
            bounds += bound_rows(path.stem, cert)
    sweep_paths = [p for p in paths if p.stem not in SWEEP_SKIP]
    if quick:
        sweep_paths = [p for p in sweep_paths if p.stem == "double_integrator"]
    sweep = []
    for path in sweep_paths:
        cert = certificates.get(path.stem)
        if cert is not None and cert.status != "certified":
            continue  # certified problems only (the declared alpha decides)
        print(f"  alpha sweep: {path.stem}", flush=True)
        sweep += guarantee_rows(path, quick)
    return {
        "factors_of_declared_alpha": list(FACTORS[:2] if quick else FACTORS),
        "sweep_skipped": list(SWEEP_SKIP) + (["all but double_integrator"] if quick else []),
        "budgets": "quick (bound_boxes=200, candidates=2)" if quick else "defaults",
        "guarantee": sweep,
        "bounds": bounds,
    }


def _g(v, fmt: str = ".4g") -> str:
    return "-" if v is None else format(v, fmt)


def markdown(result: dict) -> list[str]:
    lines = [
        "Certified guarantee min h >= -c(alpha) against the simulated min h (10 s from the "
        "declared start; alpha = the declared one times "
        + ", ".join(f"{f:g}" for f in result["factors_of_declared_alpha"])
        + "; not swept: "
        + ", ".join(result["sweep_skipped"])
        + "). gap = min h + c: how much of the certified margin the run did not use.",
        "",
        "| problem | alpha | status | -c (certified) | min h (simulated) | gap | within |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in result["guarantee"]:
        within = {True: "yes", False: "**no**", None: "-"}[r["within_guarantee"]]
        lines.append(
            f"| {r['problem']} | {r['alpha']:.4g} | {r['status']} | {_g(r['guarantee'])} | "
            f"{r['min_h']:.4g} | {_g(r['gap'])} | {within} |"
        )
    lines += [
        "",
        "Bounds of each certificate with a sampled value beside the sound one "
        "(upper/lower: 1 is tight).",
        "",
        "| problem | status | bound | label | sound | sampled | upper/lower |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in result["bounds"]:
        lines.append(
            f"| {r['problem']} | {r['status']} | {r['bound']} | {r['label']} | "
            f"{r['sound']:.4g} | {r['sampled']:.4g} | {_g(r['upper_over_lower'], '.3g')} |"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="double integrator, two alphas")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    result = run(args.quick)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2, default=str) + "\n")
    print("\n".join(markdown(result)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
