"""romsynth verify re-bounds with its own evaluator (romsynth.verify.enclose), not the bounder.

A bug in the shared bounder (romsynth.bounds) would otherwise be confirmed by verify: these
tests check that verify imports neither the bounder nor the synthesis/solver stack, and that
a claim below the true supremum is rejected even when the shared bounder is broken.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

from romsynth.pipeline.certify import certify
from romsynth.spec import load_problem
from romsynth.verify import verify

from helpers import PROBLEMS

FORBIDDEN = (
    "romsynth.bounds",
    "romsynth.interface",
    "romsynth.routes",
    "romsynth.pipeline",
    "romsynth.theorem",
    "romsynth.core.exact",
    "romsynth.sos",
    "cvxpy",
    "clarabel",
    "scs",
)

_PROBE = """
import sys
import romsynth.verify, romsynth.cli
{run}
forbidden = {forbidden!r}
print("\\n".join(sorted(m for m in sys.modules if m == "scs" or m.startswith(forbidden))))
"""


def _loaded_after(run: str = "") -> list[str]:
    code = _PROBE.format(run=run, forbidden=tuple(f for f in FORBIDDEN if f != "scs"))
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=600
    )
    return [line for line in out.stdout.splitlines() if line]


def test_importing_verify_loads_no_bounder_synthesis_or_solver() -> None:
    assert _loaded_after() == []


# ------------------------------------------------- a broken shared bounder is not trusted
PROBLEM = PROBLEMS / "drag_double_integrator.yaml"  # delta > 0: a real interval bound of ||d||


@pytest.fixture(scope="module")
def drag_certificate(tmp_path_factory):
    cert = certify(load_problem(PROBLEM))
    assert cert.status == "certified", cert.summary
    assert cert.constant("delta").value > 0
    path = tmp_path_factory.mktemp("drag") / "certificate.json"
    path.write_text(cert.to_json())
    return path


def test_running_verify_loads_no_bounder_synthesis_or_solver(drag_certificate) -> None:
    run = (
        "from romsynth.verify import verify\n"
        f"report = verify({str(drag_certificate)!r}, {str(PROBLEM)!r})\n"
        "assert report.checks\n"
    )
    assert _loaded_after(run) == []


def test_verify_rejects_a_halved_delta_even_if_the_shared_bounder_agrees(
    tmp_path, monkeypatch
) -> None:
    """A bounder bug that halves sup ||d||: certify then writes a certificate whose delta is
    half a sound bound (below the true supremum), every derived constant (wbar, c, beta_cap,
    ...) consistent with it; a verify that re-bounded with the same bounder would confirm
    it (the broken bounder stays patched in during verify)."""
    import romsynth.bounds as shared

    true_sup_norm = shared.sup_norm

    def broken_sup_norm(*args, **kwargs):  # half the true bound, and half the sampled value
        result = true_sup_norm(*args, **kwargs)
        halve = {k: getattr(result, k) / 2 for k in ("upper", "lower") if getattr(result, k)}
        return dataclasses.replace(result, **halve)

    monkeypatch.setattr(shared, "sup_norm", broken_sup_norm)
    cert = certify(load_problem(PROBLEM))
    assert cert.status == "certified", cert.summary
    delta = cert.constant("delta")
    assert delta.value > 0 and delta.ratio is not None  # half a sound bound: below the sup
    path = tmp_path / "certificate.json"
    path.write_text(cert.to_json())
    report = verify(path, PROBLEM)
    assert not report.ok
    failing = {c.key: c for c in report.checks if not c.holds}
    assert "bound_delta" in failing, list(failing)
