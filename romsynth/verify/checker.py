"""``romsynth verify``: an independent checker for certificates (the orchestration).

A certificate is worth what its checker is worth. :func:`verify` re-establishes every claim
of a ``certificate.json`` from the problem file, without any solver and without trusting
the certificate's derived data, one claim group per module (see the package docstring for
what each re-implements):

- the problem file's bytes hash to the certificate's ``problem_sha256`` (here);
- every number shown is its exact twin, the status and summary, the labels, the
  hypotheses, the sentences and the numbers in prose (``claims``);
- the scope (Y proved invariant or not) and the strength (``scope``);
- the error dynamics A, E, C, the coordinates and w (``dynamics``), and on the local route
  the sector bound of the remainder (``sector``);
- the LMIs or the SOS identities with the recorded margins (``lmis``);
- Theorem 2 in exact rationals, Omega_beta in D and w in its box (``theorem``);
- delta, A0, A1, A2 and the ISSf separation, re-bounded by verify's own arithmetic
  (``bounds``, with ``enclose``);
- the start lies in W (``start``), and the code folder carries the digest (``code``);
- a not-certified certificate: what its negative verdict rests on (``negative``).

Which Lyapunov claims are re-checked, and how the error dynamics are rebuilt, is read from
the kind of proof the certificate records, in one table (:data:`PROOFS`).

Exit codes: 0 when every condition holds, 1 when any fails, 2 on bad input.
"""

from __future__ import annotations

import contextlib
import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from romsynth.certificate.records import Certificate
from romsynth.spec.build import load_problem_bytes
from romsynth.verify import claims, code, lmis, scope, sector, start, theorem
from romsynth.verify.bounds import check_bounds, claimed_bounds
from romsynth.verify.dynamics import check_matrices
from romsynth.verify.lmis import MARGIN_REL_TOL
from romsynth.verify.negative import run_negative
from romsynth.verify.problem import derived, with_interface
from romsynth.verify.session import VERIFY_BOXES, VERIFY_TIME, Check, Failed, Proof, Session
from romsynth.verify.start import START_REL_TOL

# Check, VerifyReport, verify; and the claim groups' tolerances and budgets, re-exported
__all__ = [
    "MARGIN_REL_TOL",
    "PROOFS",
    "START_REL_TOL",
    "VERIFY_BOXES",
    "VERIFY_TIME",
    "Check",
    "VerifyReport",
    "verify",
]

#: The kind of proof a certificate records (its ``route``) -> how its claims are re-checked.
#: Within a kind the records decide: the row-wise sector (``matrices.L_rows``, lyap2's
#: ``taus``) or the norm one, V and the Gram matrices (``matrices.V``, ``matrices.sos``).
#: The route is the key, not the presence of those records, because a not-certified
#: certificate may stop before writing them and is still re-checked as its route's (its
#: error dynamics rebuilt linearised or exactly). A route not listed is refused (``route``).
PROOFS: dict[str, Proof] = {
    "lmi": Proof(linearised=False, sector=False, lyapunov=lmis.check_lmis, V=lmis.quadratic_V),
    "local": Proof(
        linearised=True,
        sector=True,
        lyapunov=lmis.check_lmis,
        V=lmis.quadratic_V,
        requires=("sector_bound",),
    ),
    "sos": Proof(linearised=True, sector=False, lyapunov=lmis.check_sos, V=lmis.polynomial_V),
}


@dataclass(frozen=True)
class VerifyReport:
    """All re-checked conditions; ``ok`` when every one holds."""

    checks: tuple[Check, ...]
    negative: bool = False  # the certificate claims no guarantee; ok = its verdict confirmed

    @property
    def ok(self) -> bool:
        return bool(self.checks) and all(c.holds for c in self.checks)


def verify(
    certificate_path: str | Path, problem_path: str | Path, progress: Callable | None = None
) -> VerifyReport:
    """Re-check a certificate against its problem file (see the module docstring).

    Raises
    ------
    ProblemError
        When either file cannot be read or the certificate is malformed (exit code 2).
    """
    progress = progress or (lambda _line: None)
    cert = _read_certificate(certificate_path)
    from romsynth.spec.reading import read_problem_file

    raw = read_problem_file(problem_path)  # regular file, bounded, never blocking
    session = Session(cert, raw, str(problem_path), progress)
    session.certificate_path = Path(certificate_path)
    session.proof = PROOFS.get(cert.route)
    with contextlib.suppress(Failed):  # a failed check that later ones depend on
        _run(session)
    return VerifyReport(tuple(session.checks), session.negative)


def _read_certificate(path: str | Path) -> Certificate:
    """The strict reader (romsynth.certificate.reader): ProblemError names the JSON path."""
    return Certificate.read(path)


def _routes() -> str:
    """The routes of :data:`PROOFS` in words: "lmi, local and sos"."""
    *rest, last = PROOFS
    return f"{', '.join(rest)} and {last}" if rest else last


def _check_hash(ck: Session) -> None:
    digest = hashlib.sha256(ck.raw).hexdigest()
    theirs = ck.cert.problem_sha256
    ck.require(
        "problem_hash",
        digest == theirs,
        f"sha256 of the problem file {digest[:16]}... "
        + ("matches" if digest == theirs else f"!= certificate {theirs[:16]}..."),
    )


def _run(ck: Session) -> None:
    cert = ck.cert
    _check_hash(ck)
    claims.check_twins(ck)
    claims.check_status(ck)
    if cert.status == "not_certified" and ck.proof is not None:
        run_negative(ck)
        return
    ck.require(
        "claims_certified",
        cert.status == "certified",
        f"the certificate's status is '{cert.status}'"
        + ("" if cert.status == "certified" else ": it claims no guarantee, nothing to verify"),
    )
    ck.require(
        "route",
        ck.proof is not None,
        f"route '{cert.route}' (this checker handles {_routes()})",
    )
    claims.check_labels(ck)
    problem = with_interface(ck, load_problem_bytes(ck.raw, ck.problem_path))
    model = derived(problem)
    claims.check_hypotheses(ck, problem, model.discrepancy.verdict.exact)
    dyn = check_matrices(ck, model, bound_sector=ck.proof.sector)
    P = ck.proof.lyapunov(ck, dyn)
    c = theorem.check_theorem(ck, model, dyn, claimed_bounds(ck))
    claims.check_sentences(ck, problem, model.undercut, c)
    scope.check_scope(ck, problem, c)
    scope.check_strength(ck, problem, c)
    claims.check_summary(ck)
    theorem.check_domain(ck, dyn, P)
    claims.check_prose(ck, ck.derived)
    sector.check_sector_record(ck, dyn)
    check_bounds(ck, model, dyn)
    start.check_start(ck, model, dyn, P)
    code.check_code(ck)
