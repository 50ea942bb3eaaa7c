"""The exact fields of a certificate, and the committed digests of every shipped one.

Issue #19 (the pipeline redesign) must leave every shipped problem's certificate
identical in every exact field. ``exact_fields`` projects a certificate (its JSON) on
the fields that are exact or decided: the problem hash, route and status; every
condition's key, verdict, label and exact twins; every constant's name, label and exact
value; every matrix's exact entries; the error coordinates, the disturbance and the
interface record. Floats that are only advisory (sampled lower bounds, timings, the
validation record, the code check, prose) are left out.

Regenerate (a change to a certificate's mathematics must show the diff and say why)::

    python tests/helpers/exact_fields.py                  # every shipped problem, hopper included
    python tests/helpers/exact_fields.py problems/X.yaml  # only the problems named

The script needs only romsynth (it imports nothing from the test tree), so it runs from
any directory; the tests import it as ``helpers.exact_fields``.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # tests/helpers/exact_fields.py -> the checkout
DATA = ROOT / "tests" / "data" / "exact_fields"
SHIPPED = sorted((ROOT / "problems").glob("*.yaml")) + sorted(
    (ROOT / "problems" / "variants").glob("*.yaml")
)


def exact_fields(data: dict) -> dict:
    """The exact fields of a certificate given as JSON (see the module docstring)."""
    return {
        "problem_sha256": data["problem_sha256"],
        "route": data["route"],
        "status": data["status"],
        "conditions": [
            {"key": c["key"], "holds": c["holds"], "label": c["label"], "exact": c["exact"]}
            for c in data["conditions"]
        ],
        "constants": [
            {"name": q["name"], "label": q["label"], "exact": q["exact"]}
            for q in data["constants"]
        ],
        "matrices": {
            name: record.get("exact", record) for name, record in sorted(data["matrices"].items())
        },
        "error_coordinates": data["error_coordinates"],
        "disturbance": data["disturbance"],
        "interface": data["interface"],
    }


def exact_digest(fields: dict) -> str:
    """SHA-256 of the canonical JSON of :func:`exact_fields`."""
    text = json.dumps(fields, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def certificate_of(path: Path) -> dict:
    """Certify a shipped problem (no validation, no code: exact fields only) as JSON."""
    from romsynth.pipeline.certify import certify
    from romsynth.spec import load_problem

    return json.loads(certify(load_problem(path)).to_json())


def regenerate(paths: list[Path]) -> None:
    DATA.mkdir(parents=True, exist_ok=True)
    digests_file = DATA / "digests.json"
    digests = json.loads(digests_file.read_text()) if digests_file.exists() else {}
    for path in paths:
        fields = exact_fields(certificate_of(path))
        name = path.stem
        (DATA / f"{name}.json").write_text(json.dumps(fields, indent=1, sort_keys=True) + "\n")
        digests[name] = exact_digest(fields)
        print(f"{name}: {digests[name]}", flush=True)
    digests_file.write_text(json.dumps(digests, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    chosen = [Path(p) for p in sys.argv[1:]] or SHIPPED
    regenerate(chosen)
