"""The validation section: the continuous-time runs beside the sampled (zero-order-hold)
ones, the nominal run from the declared start, and every tiny margin with how it was
established (proved exactly, proved by a rigorous bound, or numerical evidence only).

Validation is evidence: it can refute a certificate, never prove one. "No violation" is
said only when runs were simulated; a skipped validation says why.
"""

from __future__ import annotations

from romsynth.report.doc import Block, Heading, Table, para
from romsynth.report.fmt import NONE, num
from romsynth.report.inputs import ReportInputs
from romsynth.report.units import unit_of

__all__ = [
    "validation_section",
    "result_sentence",
    "sampled_heading",
    "nominal_sentence",
    "tiny_margins",
    "TINY",
]

#: A margin below TINY times its scale (at least 1) is tiny: its sign is fragile.
TINY = 1e-6

HOW = {
    "symbolic": "proved exactly (symbolic computation)",
    "sdp+check": "proved exactly (the solver's answer re-checked in exact rationals)",
    "interval": "proved by a rigorous interval bound (sound, not an exact value)",
    "empirical": "numerical evidence only (estimated from simulations)",
    "sampled": "numerical evidence only (a sampled value)",
}
SIMULATED = "numerical evidence only (a simulation at its integration tolerance)"


def _seconds(problem) -> str:
    return unit_of(problem, "t") or "s"


def sampled_heading(sample_time: float, problem=None) -> str:
    """The sampled column's heading: ``sampled evidence (zero-order hold at T = 0.01 s)``."""
    return f"sampled evidence (zero-order hold at T = {sample_time:g} {_seconds(problem)})"


def result_sentence(runs: int, violations: int, skipped: str | None, what: str) -> str:
    """The result of one set of runs: skipped (why), none simulated, refuted or none violated.

    Parameters
    ----------
    runs, violations
        How many runs were simulated and how many violated a bound.
    skipped
        The reason validation was skipped, or None.
    what
        What the runs are (``continuous time``, ``sampled loop ...``).

    Returns
    -------
    str
        One sentence; "no violation" only when ``runs > 0``.
    """
    if skipped:
        return f"{what}: skipped ({skipped}); no run, so no evidence either way."
    if violations:
        return f"{what}: REFUTED, {violations} violation(s) in {runs} runs (see the verdict)."
    if runs <= 0:
        return f"{what}: no run was simulated, so no evidence either way."
    return f"{what}: no violation beyond the tolerance in {runs} runs."


def _rows(v, s) -> tuple[tuple[str, ...], ...]:
    """(quantity, continuous time[, sampled]) rows; a quantity a side lacks is '-'."""

    def row(label: str, ours, theirs=NONE) -> tuple[str, ...]:
        return (label, num(ours)) + (() if s is None else (num(theirs),))

    other = s if s is not None else v  # only read when a sampled record exists
    return (
        row("simulated starts in W (boundary included)", v.runs, other.runs),
        row("horizon", v.horizon),
        row("worst margin of h + c >= 0", v.worst_h_margin, other.worst_h_margin),
        row("worst margin of beta - V >= 0", v.worst_V_margin, other.worst_V_margin),
        row("worst margin of B + c >= 0", v.worst_B_margin, other.worst_B_margin),
        row(
            "runs that left the workspace Y (stopped there)", v.left_workspace, other.left_workspace
        ),
        row("falsifier evaluations", v.falsifier_evaluations),
        row("falsifier's worst margin", v.falsifier_worst),
        row("violations", len(v.violations), len(other.violations)),
        row("skipped", v.skipped or "no"),
        row("seconds (wall time, from the certificate)", v.seconds, other.seconds),
    )


def _table(v, problem) -> Table:
    s = v.sampled
    headers = ("quantity", "continuous time (the certificate's model)")
    if s is not None:
        headers += (sampled_heading(s.sample_time, problem),)
    return Table(headers, _rows(v, s), frozenset(range(1, len(headers))))


def _results(v, problem) -> list[Block]:
    blocks = [para(result_sentence(v.runs, len(v.violations), v.skipped, "Continuous time"))]
    s = v.sampled
    if s is not None:
        what = sampled_heading(s.sample_time, problem)
        what = "S" + what[1:] + " of the emitted controller"
        blocks.append(para(result_sentence(s.runs, len(s.violations), None, what)))
        blocks.append(
            para(
                "The certificate is continuous-time: the sampled column is evidence about the "
                "loop as it runs on the robot, not part of the proof.",
                kind="note",
            )
        )
    blocks.append(para("Validation is evidence: it can refute, never prove.", kind="note"))
    return blocks


def nominal_sentence(n, problem=None) -> str:
    """Where the nominal run from the declared start went (a NominalRecord), in one sentence.

    Parameters
    ----------
    n
        The record (:class:`romsynth.certificate.subrecords.NominalRecord`).
    problem
        The problem, for the time unit (seconds when it declares none).

    Returns
    -------
    str
        Reached the goal at t = reached_at inside Y, left Y at t = left_at, or ended at
        goal_distance from the goal (or, without a goal, where it ended).
    """
    unit = _seconds(problem)
    run = _nominal_from(problem)
    if n.left_workspace:
        at = "" if n.left_at is None else f" at t = {n.left_at:g} {unit}"
        return (
            f"{run} left the workspace Y{at}: from there on the certificate says nothing about it."
        )
    if n.reached_goal:
        at = "" if n.reached_at is None else f" at t = {n.reached_at:g} {unit}"
        return f"{run} reached the goal {n.goal}{at}, inside Y."
    if n.goal is not None:
        return (
            f"{run} stayed in Y but did not reach the goal "
            f"{n.goal} within {num(n.goal_tolerance)}: it ended (t = {n.horizon:g} {unit}) at "
            f"distance {num(n.goal_distance)} from it."
        )
    return (
        f"{run} stayed in Y over {n.horizon:g} {unit} and "
        f"ended at pi(x) = {n.end}; the problem declares no goal."
    )


def _nominal_from(problem) -> str:
    """Where the nominal run starts: the declared start point, or the start box's centre."""
    if problem is not None and problem.start.point is None:
        return "The nominal run from the centre of the start box"
    return "The nominal run from the declared start"


def _tiny(margin, scale) -> bool:
    return margin is not None and abs(margin) < TINY * max(1.0, abs(scale or 0.0))


def _validation_margins(cert) -> list[tuple[str, float | None, float | None]]:
    """(what, worst margin, its scale) of every worst margin the validation records."""
    v = cert.validation
    if v is None:
        return []
    c, beta = cert.constant("c"), cert.constant("beta")
    c, beta = (c.value if c else None), (beta.value if beta else None)
    out = []
    for where, r in (("validation", v), ("sampled validation", v.sampled)):
        if r is None:
            continue
        out += [
            (f"{where}: worst margin of h + c >= 0", r.worst_h_margin, c),
            (f"{where}: worst margin of beta - V >= 0", r.worst_V_margin, beta),
            (f"{where}: worst margin of B + c >= 0", r.worst_B_margin, c),
        ]
    out.append(("validation: the falsifier's worst (normalised) margin", v.falsifier_worst, None))
    return out


def tiny_margins(cert) -> tuple[tuple[str, str, str], ...]:
    """(where, margin, how it was established) of every tiny margin.

    Parameters
    ----------
    cert
        The certificate.

    Returns
    -------
    tuple
        Rows for each holding condition whose margin is below :data:`TINY` relative to
        its value, and each worst margin of validation below TINY relative to its bound.
    """
    rows = [
        (c.key, num(c.margin), HOW.get(c.label, c.label))
        for c in cert.conditions
        if c.holds and _tiny(c.margin, c.value)
    ]
    rows += [
        (what, num(margin), SIMULATED)
        for what, margin, scale in _validation_margins(cert)
        if _tiny(margin, scale)
    ]
    return tuple(rows)


def _tiny_blocks(cert) -> list[Block]:
    rows = tiny_margins(cert)
    if not rows:
        return []
    return [
        para(
            f"Tiny margins (below {TINY:g} relative): whether each was proved exactly or is "
            "only numerical evidence."
        ),
        Table(("where", "margin", "how it was established"), rows, frozenset({0, 1})),
    ]


def validation_section(inputs: ReportInputs) -> list[Block]:
    """The runs' result (continuous time beside sampled), the nominal run, tiny margins."""
    blocks: list[Block] = [Heading(2, "Validation by simulation", "validation")]
    cert = inputs.certificate
    v = cert.validation
    if v is None:
        return blocks + [
            para(
                "Validation did not run (certify validates certified results only, and not with "
                "--no-validate). Validation can refute a certificate; it never proves one."
            ),
            *_tiny_blocks(cert),
        ]
    problem = inputs.problem.problem
    blocks += _results(v, problem)
    if v.nominal is not None:
        blocks.append(para(nominal_sentence(v.nominal, problem)))
    blocks.append(_table(v, problem))
    blocks += _tiny_blocks(cert)
    blocks += [para(n, kind="note") for n in v.notes]
    return blocks
