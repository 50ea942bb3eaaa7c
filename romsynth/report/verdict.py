"""The verdict box: status, guarantee with its scope, soundness in words, what would change."""

from __future__ import annotations

from collections import Counter

from romsynth.certificate import explain
from romsynth.certificate.digest import certificate_digest
from romsynth.certificate.records import Certificate, Condition
from romsynth.report.doc import Block, Box, Code, Details, Table, para
from romsynth.report.fmt import num
from romsynth.report.inputs import ReportInputs

__all__ = ["verdict_box", "STATUS_WORDS", "LABEL_WORDS", "REMEDIES"]

STATUS_WORDS = {
    "certified": "CERTIFIED",
    "empirical": "EMPIRICAL (evidence, not proof)",
    "not_certified": "NOT CERTIFIED",
    "refuted": "REFUTED",
}

LABEL_WORDS = {
    "symbolic": "proved by exact symbolic computation",
    "sdp+check": "a solver's answer re-checked exactly in rational arithmetic (proved margin)",
    "interval": "a rigorous bound by interval (ball) arithmetic",
    "empirical": "estimated from simulations: evidence, not proof",
    "sampled": "a sampled or locally optimised value: evidence, not proof",
}

# What usually has to change when a condition fails (docs/certificate.md and
# docs/method.md); the certificate's detail gives the numbers.
REMEDIES = {
    "route": "a certificate route that is implemented (lmi, local or empirical)",
    "interface_synthesis": "an interface synthesis method that applies (see the detail)",
    "smooth_filter": "a smooth filter kind (softplus, gaussian, sontag, half_sontag), not qp",
    "sigma_allowed": "declare sigma: d = 0 is not proved",
    "linear_error_dynamics": (
        "error coordinates in which zdot = A z + E w holds exactly, or the local route "
        "(sector bounds) or the empirical route"
    ),
    "issf": (
        "a relevant region Y_c that misses {L_g h = 0, b >= 0} (obstacle centres, low saddles): "
        "a smaller inflation, obstacles farther apart or a sharper combination"
    ),
    "bound_delta": "a finite sound bound of ||d|| over Y_cbar (a region away from singular points)",
    "bound_A0": "a finite sound bound over Y_cbar: a region away from where the filter is singular",
    "bound_A1": "a finite sound bound over Y_cbar: a region away from where the filter is singular",
    "bound_A2": "a finite sound bound over Y_cbar: a region away from where the filter is singular",
    "lyap2": "a decay LMI that passes the exact check: a faster or better-damped interface",
    "lyap1": "P - rho C'C >= 0 with a positive exact margin",
    "beta_fixed_point": (
        "small gain sqrt(gamma/lambda) sup||J_kappa g|| < 1: a slower-varying filter (smaller "
        "kappa_d gain, larger tau) or a faster tracking loop"
    ),
    "gain_condition": "lambda >= alpha + eps mu/(4 rho): smaller alpha, eps or mu; larger lambda",
    "region_closure": "c <= cbar: a smaller inflation (smaller iota or delta, larger alpha or mu)",
    "start_in_W": "a start in W: V(x0) <= beta and h(pi(x0)) + c >= V(x0)/mu",
    "omega_in_domain": "larger declared coordinate bounds, or a smaller beta",
}


def _soundness(cert: Certificate) -> str:
    holding = Counter(c.label for c in cert.conditions if c.holds)
    parts = [
        f"{n} {label} ({LABEL_WORDS.get(label, label)})" for label, n in sorted(holding.items())
    ]
    listing = "; ".join(parts) if parts else "no condition holds"
    if cert.status == "certified":
        return f"Soundness: proof. Every condition holds with a proof label: {listing}."
    if cert.status == "empirical":
        return f"Soundness: evidence, not proof (the weakest label is empirical): {listing}."
    if cert.status == "refuted":
        return (
            "Soundness: refuted. A simulation violated the claimed bound beyond its numerical "
            f"tolerance, so some condition below is wrong. Labels of the holding conditions: "
            f"{listing}."
        )
    failing = sum(1 for c in cert.conditions if not c.holds)
    sampled = sum(1 for c in cert.conditions if c.holds and c.label == "sampled")
    return (
        f"Soundness: no guarantee. {failing} condition(s) fail and {sampled} hold only on "
        f"samples. Labels of the holding conditions: {listing}."
    )


def _guarantee(cert: Certificate) -> Block:
    if cert.status in ("certified", "empirical"):
        scope = cert.scope[0].lower() + cert.scope[1:] if cert.scope else ""
        return para("Guarantee: ", Code(cert.guarantee), f", {scope}.")
    return para("Guarantee: none. ", cert.guarantee)


def _change_rows(cert: Certificate) -> tuple[tuple[str, ...], ...]:
    rows = []
    for c in cert.conditions:
        if c.holds and c.label != "sampled":
            continue
        state = "fails" if not c.holds else "only sampled"
        by = (
            num(c.margin)
            if c.margin is not None
            else (f"value {num(c.value)}" if c.value is not None else "-")
        )
        remedy = REMEDIES.get(c.key, "see the detail")
        if c.holds:
            remedy = "a sound (interval or symbolic) bound instead of a sampled one"
        rows.append((c.key, state, by, c.detail or c.title, remedy))
    return tuple(rows)


def _refutation(cert: Certificate) -> list[Block]:
    violations = cert.validation.violations if cert.validation is not None else []
    rows = tuple(
        (str(v.kind), num(v.value), num(v.bound), num(v.tolerance), num(v.time), str(v.start))
        for v in violations
    )
    if not rows:
        return []
    headers = ("violated", "value", "bound", "tolerance", "time", "start")
    return [Table(headers, rows, frozenset({5}), caption="Violations found by validation")]


def _key_numbers(cert: Certificate) -> Block | None:
    names = ("c", "mu", "beta", "lambda", "alpha", "epsilon", "sigma")
    parts = [f"{n} = {num(q.value)}" for n in names if (q := cert.constant(n)) is not None]
    return para("Key numbers: ", Code(", ".join(parts)), ".") if parts else None


def _failing_sentence(conditions: tuple[Condition, ...]) -> str:
    keys = [c.key for c in conditions if not c.holds]
    return ", ".join(keys) if keys else "none"


def verdict_box(inputs: ReportInputs) -> Box:
    """The verdict: what is guaranteed, how soundly, and what would have to change."""
    cert = inputs.certificate
    blocks: list[Block] = [
        *_summary(cert),
        _guarantee(cert),
        *_scope(cert),
        para(_soundness(cert)),
        para(
            "Problem ",
            Code(cert.problem),
            f", route {cert.route}, file ",
            Code(cert.problem_file),
            " (sha256 ",
            Code(cert.problem_sha256),
            ").",
        ),
        para(
            "Certificate digest ",
            Code(certificate_digest(inputs.raw)),
            " (SHA-256 of the certificate without its code record; the emitted code carries it).",
        ),
    ]
    numbers = _key_numbers(cert)
    if numbers is not None:
        blocks.append(numbers)
    rows = _change_rows(cert)
    if rows:
        blocks.append(
            para(
                "What would have to change (failing conditions: "
                f"{_failing_sentence(cert.conditions)}; margin < 0 is by how much a condition "
                "fails, the detail is the certificate's):"
            )
        )
        headers = ("condition", "state", "margin", "detail (from the certificate)", "typically")
        blocks.append(Table(headers, rows, frozenset({0})))
    blocks += _refutation(cert)
    blocks += [para("Note: ", n, kind="note") for n in cert.notes]
    blocks += [para("Report warning: ", w, kind="warning") for w in _warnings(inputs)]
    title = f"Verdict: {STATUS_WORDS.get(cert.status, cert.status)}"
    return Box(cert.status, title, tuple(blocks))


def _scope(cert: Certificate) -> list[Block]:
    """On the first screen: how many validation runs left Y (where the guarantee ends)."""
    v = cert.validation
    sentence = None if v is None else explain.left_workspace(v.left_workspace, v.runs)
    return [] if sentence is None else [para("Scope: ", sentence, ".", kind="warning")]


def _summary(cert: Certificate) -> list[Block]:
    """The certificate's sentence; folded when it repeats the failing details (tabled below)."""
    if cert.status != "not_certified":
        return [para(cert.summary)]
    failing = sum(1 for c in cert.conditions if not c.holds)
    sampled = sum(1 for c in cert.conditions if c.holds and c.label == "sampled")
    head = para(
        f"Not certified: {failing} condition(s) fail and {sampled} are only sampled (table below)."
    )
    return [head, Details("The certificate's summary sentence", (para(cert.summary),))]


def _warnings(inputs: ReportInputs) -> list[str]:
    out = list(inputs.warnings)
    if inputs.problem.refusal:
        out.insert(0, inputs.problem.refusal)
    return out
