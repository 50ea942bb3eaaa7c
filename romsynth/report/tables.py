"""Sections built from the certificate's records: constants, conditions, code,
reproducibility (validation: :mod:`romsynth.report.validation`)."""

from __future__ import annotations

import importlib.metadata as md

from romsynth.report.doc import Block, Code, Details, Heading, Table, para
from romsynth.report.fmt import NONE, num, yes_no
from romsynth.report.inputs import ReportInputs

__all__ = [
    "constants_section",
    "conditions_section",
    "code_section",
    "reproducibility_section",
    "CONSTANT_CONDITION",
]

# the condition that uses (or establishes) each constant, for its margin
CONSTANT_CONDITION = {
    "delta": "bound_delta",
    "A0": "bound_A0",
    "A1": "bound_A1",
    "A2": "bound_A2",
    "issf_separation": "issf",
    "lambda": "lyap2",
    "gamma": "lyap2",
    "rho": "lyap1",
    "wbar": "beta_fixed_point",
    "iota": "beta_fixed_point",
    "beta": "beta_fixed_point",
    "alpha": "gain_condition",
    "epsilon": "gain_condition",
    "mu": "gain_condition",
    "alpha_max": "gain_condition",
    "c": "region_closure",
    "cbar": "region_closure",
}


def _margin_of(inputs: ReportInputs, name: str) -> str:
    key = CONSTANT_CONDITION.get(name)
    condition = inputs.certificate.condition(key) if key else None
    if condition is None:
        return NONE
    return f"{key}: {num(condition.margin)}"


def constants_section(inputs: ReportInputs) -> list[Block]:
    """Every constant of the certificate with its value, tightness, margin and provenance."""
    blocks: list[Block] = [Heading(2, "The certificate: constants", "constants")]
    constants = inputs.certificate.constants
    if not constants:
        return blocks + [para("The certificate records no constants (an early stage failed).")]
    rows = tuple(
        (
            q.name,
            num(q.value),
            q.exact or NONE,
            q.label,
            q.how,
            num(q.lower),
            num(q.ratio),
            _margin_of(inputs, q.name),
        )
        for q in constants
    )
    headers = (
        "constant",
        "value",
        "exact",
        "label",
        "how it was established",
        "sampled lower",
        "ratio upper/lower",
        "condition: margin",
    )
    blocks.append(
        para(
            "Values are printed as the certificate holds them (full precision). For a bound, value "
            "is the sound upper bound and 'sampled lower' a value actually attained; their ratio "
            "is the tightness. The margin is that of the condition using the constant."
        )
    )
    blocks.append(Table(headers, rows, frozenset({0, 1, 2, 5, 6})))
    return blocks


def conditions_section(inputs: ReportInputs) -> list[Block]:
    """One row per condition: holds or fails, label, value, margin and detail."""
    cert = inputs.certificate
    rows = tuple(
        (
            c.key,
            "holds" if c.holds else "FAILS",
            c.label,
            c.title,
            c.equation,
            num(c.value),
            num(c.margin),
            c.detail or NONE,
        )
        for c in cert.conditions
    )
    headers = ("condition", "state", "label", "what it says", "paper", "value", "margin", "detail")
    blocks: list[Block] = [
        Heading(2, "The certificate: conditions", "conditions"),
        para(
            "The status is the weakest label: certified needs every condition to hold with a "
            "symbolic, sdp+check or interval label (docs/certificate.md)."
        ),
        Table(headers, rows, frozenset({0, 5, 6})),
    ]
    exact = tuple((c.key, k, v) for c in cert.conditions for k, v in c.exact.items())
    if exact:
        table = Table(("condition", "quantity", "exact value"), exact, frozenset({0, 1, 2}))
        blocks.append(Details("Exact values the checks used", (table,)))
    return blocks


def _code_files(inputs: ReportInputs) -> list[Block]:
    code = inputs.code
    record = code.record or {}
    recorded = record.get("files") or record.get("file_hashes") or {}
    rows = []
    for name, sha, size in code.files:
        claim = recorded.get(name) or recorded.get(name.rsplit("/", 1)[-1])
        check = NONE if claim is None else ("matches" if claim == sha else "DIFFERS")
        rows.append((name, sha, str(size), check))
    if not rows:
        return [para("No DIR/code/ folder.")]
    headers = ("file", "sha256 (on disk)", "bytes", "vs the code record")
    return [Table(headers, tuple(rows), frozenset({0, 1}))]


def _code_record(record: dict | None) -> list[Block]:
    if record is None:
        return [
            para("The certificate has no code record: the emitted code's check is not reported.")
        ]
    keys = (
        "status",
        "ok",
        "compiled",
        "compiler_command",
        "points",
        "tolerance",
        "nan_free",
        "label",
        "reason",
        "certificate_digest",
    )
    rows = tuple(
        (k, yes_no(record[k]) if isinstance(record[k], bool) else num(record[k]))
        for k in keys
        if k in record
    )
    blocks: list[Block] = [Table(("check", "value"), rows, frozenset({1}))]
    worst = record.get("worst_error") or {}
    if worst:
        table = tuple((f, num(e)) for f, e in sorted(worst.items()))
        blocks.append(Table(("function", "worst relative error (C)"), table, frozenset({0, 1})))
    return blocks


def code_section(inputs: ReportInputs) -> list[Block]:
    """The generated code: files with their SHA-256 and the check recorded in the certificate."""
    blocks: list[Block] = [Heading(2, "Generated code", "code")]
    if inputs.code is None:
        return blocks + [para("No generated code (no DIR/code/ folder, no code record).")]
    return blocks + _code_files(inputs) + _code_record(inputs.code.record)


def _tool_versions() -> str:
    out = []
    for name in ("romsynth", "matplotlib", "numpy", "sympy"):
        try:
            out.append(f"{name} {md.version(name)}")
        except md.PackageNotFoundError:
            out.append(f"{name} not installed")
    return ", ".join(out)


def reproducibility_section(inputs: ReportInputs) -> list[Block]:
    """Tool and library versions, the problem's hash and the command line."""
    cert = inputs.certificate
    view = inputs.problem
    file_hash = view.sha256 or "not read"
    same = "matches" if view.sha256 == cert.problem_sha256 else "does NOT match"
    rows = tuple((name, version) for name, version in cert.versions.items())
    return [
        Heading(2, "Reproducibility", "reproducibility"),
        para("Certified with: ", Code(cert.command or "(no command recorded)"), "."),
        para(
            "Problem file ",
            Code(cert.problem_file),
            ", certificate problem_sha256 ",
            Code(cert.problem_sha256),
            "; the file read for this report (",
            Code(view.path or "none"),
            ") has sha256 ",
            Code(file_hash),
            f" ({same}).",
        ),
        para(f"Certificate schema {cert.schema_version}. Versions recorded by certify:"),
        Table(("package", "version"), rows, frozenset({1})),
        para(
            "Report written by ",
            Code(_tool_versions()),
            "; the report adds no number of "
            "its own: it reads certificate.json, the problem file and the files in data/.",
        ),
    ]
