"""The Assumptions section: what the guarantee takes for granted, each in one sentence.

Built from the problem (:class:`romsynth.spec.problem.Problem`) and the certificate's
route and records. Report-only prose: the sentences about conditions themselves are the
certificate's (:mod:`romsynth.certificate.explain`); here each assumption says whether it
is *assumed* (outside the proof), *proved* (a condition of the certificate establishes
it) or *evidence* (simulations only).
"""

from __future__ import annotations

from romsynth.report.doc import Block, Heading, Table, para
from romsynth.report.fmt import num
from romsynth.report.inputs import ReportInputs
from romsynth.report.validation import result_sentence

__all__ = [
    "assumptions_section",
    "assumption_rows",
    "V_FORMS",
    "VERIFIED_ROUTES",
    "WORKSPACE_KEY",
]

#: The condition that proves pi(x) stays in Y (composed h below -c on the boundary of Y).
WORKSPACE_KEY = "workspace_invariance"

#: The routes ``romsynth verify`` re-checks (romsynth.verify.checker.PROOFS; the report may
#: not import verify, a test keeps the two equal).
VERIFIED_ROUTES = ("lmi", "local", "sos")

V_FORMS = {
    "lmi": "a quadratic V(z) = z'Pz in the error coordinates z, from a decay LMI whose "
    "solution P was re-checked in exact rationals",
    "local": "a quadratic V(z) = z'Pz valid only on the declared bounds of the error "
    "coordinates (a local certificate: the nonlinear remainder is sector-bounded there)",
    "sos": "a polynomial V(z) (a sum-of-squares certificate whose Gram identities were "
    "checked exactly)",
    "empirical": "V(z) = ||z||^2 with its decay rate lambda and offset iota fitted to "
    "simulated runs: the route is evidence, not proof",
}

Row = tuple[str, str, str]


def _sampled_result(cert) -> str:
    v = cert.validation
    s = None if v is None else v.sampled
    if s is None:
        return "the certificate records no sampled validation, so that gap is not even tested"
    text = result_sentence(s.runs, len(s.violations), None, "the sampled validation")
    return text.rstrip(".") + " (evidence, not proof)"


def _timing(problem, cert) -> Row:
    period = None if problem is None else problem.interface.sample_time
    if period is not None:
        sentence = (
            f"The certificate assumes continuous time while the controller runs at a period "
            f"of T = {float(period):g} s; beside it, {_sampled_result(cert)}."
        )
        return ("continuous-time control", "assumed (sampled at T)", sentence)
    sentence = (
        "The controller acts in continuous time without delay: u(t) = k(x(t), r(t), r_ff(t)) "
        "at every instant."
    )
    if problem is None:
        sentence += " (The problem file was not read, so a declared sample time is unknown.)"
    return ("continuous-time control", "assumed", sentence)


def _workspace(cert) -> Row:
    condition = cert.condition(WORKSPACE_KEY)
    if condition is not None and condition.holds:
        sentence = (
            "pi(x(t)) stays in the workspace Y: proved by the condition "
            f"{WORKSPACE_KEY} (the composed h is below -c on the boundary of Y, so by a "
            "first-exit argument a run that keeps h >= -c never leaves Y)."
        )
        return ("pi(x) stays in Y", "proved", sentence)
    why = f" The certificate's scope: {cert.scope}." if cert.scope else ""
    if condition is not None:
        why += f" The condition {WORKSPACE_KEY} fails ({condition.detail or condition.title})."
    sentence = "Assumed: the guarantee holds only while pi(x) stays in Y." + why
    return ("pi(x) stays in Y", "assumed", sentence)


def _verify(cert) -> Row:
    if cert.route not in VERIFIED_ROUTES:
        sentence = (
            f"romsynth verify does not re-check the {cert.route} route (it handles "
            f"{', '.join(VERIFIED_ROUTES)}): nothing of this certificate is checked "
            "independently of certify."
        )
        return ("independent check", "none", sentence)
    sentence = (
        "romsynth verify re-checks every condition from the certificate's exact numbers and "
        "the problem file (exact rational arithmetic, its own interval bounds, no solver) and "
        "rebuilds the sentences from the numbers it re-established, but it shares with "
        "certify the problem parser, the symbolic model derivation (d, the Lie derivatives), "
        "the filter's definition and the certificate reader (docs/certificate.md)."
    )
    return ("independent check", "partly independent", sentence)


def _route(cert) -> Row:
    form = V_FORMS.get(cert.route)
    if form is None:
        return ("route and V", "-", f"Route {cert.route}: the report knows no form of V for it.")
    status = "evidence" if cert.route == "empirical" else "proof route"
    return ("route and V", status, f"Route {cert.route}: the certificate uses {form}.")


def _model(problem) -> Row:
    extra = ""
    bound = None if problem is None else problem.certificate.disturbance_bound
    if bound is not None:
        extra = f" (the problem declares a disturbance bound {num(float(bound))})"
    sentence = (
        "The robot is exactly the full-order model declared in the problem file, "
        f"xdot = F(x, u): no model error beyond what the problem declares is covered{extra}."
    )
    return ("the FOM as declared", "assumed", sentence)


def assumption_rows(inputs: ReportInputs) -> tuple[Row, ...]:
    """(assumption, status, sentence) for every assumption of the guarantee.

    Parameters
    ----------
    inputs
        The report's inputs: the certificate and, when read, the problem.

    Returns
    -------
    tuple of (str, str, str)
        Timing, measurement, the model, input limits, the workspace, what verify re-does,
        and the route with its form of V.
    """
    problem, cert = inputs.problem.problem, inputs.certificate
    measurement = (
        "exact state measurement",
        "assumed",
        "The FOM state x is measured exactly, without noise, delay or estimation error.",
    )
    inputs_row = (
        "no input limits",
        "assumed",
        "The certificate assumes unlimited inputs: the problem format declares no input "
        "limits, so saturation of u is not covered.",
    )
    return (
        _timing(problem, cert),
        measurement,
        _model(problem),
        inputs_row,
        _workspace(cert),
        _verify(cert),
        _route(cert),
    )


def assumptions_section(inputs: ReportInputs) -> list[Block]:
    """The Assumptions section (every report, certified or not)."""
    intro = (
        "What the guarantee takes for granted. 'assumed': outside the proof, to be judged by "
        "the reviewer; 'proved': a condition of the certificate establishes it."
    )
    if inputs.certificate.status not in ("certified", "empirical"):
        intro += " This certificate gives no guarantee; the list says what one would rest on."
    table = Table(("assumption", "status", "in one sentence"), assumption_rows(inputs))
    return [Heading(2, "Assumptions", "assumptions"), para(intro), table]
