"""The certificate: one object, defined once, written once, read by verify, report and emit.

Every condition says how it was established (its *label*):

- ``symbolic``: proved by exact symbolic computation;
- ``sdp+check``: a solver's answer re-checked exactly, independently of the solver,
  with the proved margin;
- ``interval``: a rigorous bound by interval (ball) arithmetic;
- ``empirical``: estimated from simulations (evidence, not proof);
- ``sampled``: a sampled or locally optimised value (evidence, not proof).

The status is the weakest of them (docs/method.md, section 7): ``certified`` when every
condition holds and is symbolic, sdp+check or interval; ``empirical`` when the weakest is
empirical; ``not_certified`` when a condition fails or is only sampled; ``refuted`` when
validation finds a violation.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from fractions import Fraction
from pathlib import Path

from romsynth.certificate.constants import constant_named
from romsynth.certificate.subrecords import (
    CodeRecord,
    DisturbanceRecord,
    ErrorCoordinate,
    InterfaceRecord,
    Matrices,
    StrengthRecord,
    SweepEntry,
    ValidationRecord,
    dump,
    typed,
)

__all__ = [
    "SCHEMA_VERSION",
    "LABELS",
    "PROOF_LABELS",
    "Condition",
    "Quantity",
    "Certificate",
    "status_of",
    "status_sentence",
    "rational_text",
]

SCHEMA_VERSION = "2.1"  # read strictly by romsynth.certificate.reader
LABELS = ("symbolic", "sdp+check", "interval", "empirical", "sampled")
PROOF_LABELS = frozenset({"symbolic", "sdp+check", "interval"})
STATUSES = ("certified", "empirical", "not_certified", "refuted")


@dataclass(frozen=True)
class Condition:
    """One condition of the certificate, with how it was established.

    Attributes
    ----------
    key
        Stable identifier (``lyap1``, ``lyap2``, ``gain_condition``, ...).
    title
        What the condition says, in words.
    equation
        The paper's equation label, e.g. ``eq. (lyap2)``.
    holds
        Whether it holds.
    label
        One of :data:`LABELS`.
    value, margin
        The decisive number and by how much the condition holds (negative: fails). Pass
        them exact (Fraction or int) where an exact value exists: the record keeps the
        nearest double and its exact twin under ``exact["value"]`` / ``exact["margin"]``
        (a float is its own twin), and verify checks the double against the twin.
    detail
        The numbers behind it, in plain words.
    exact
        Exact rational values used by the check, as text, where an exact check ran.
    """

    key: str
    title: str
    equation: str
    holds: bool
    label: str
    value: float | None = None
    margin: float | None = None
    detail: str = ""
    exact: dict[str, str] = field(default_factory=dict)

    @classmethod
    def stated(cls, key: str, words, holds: bool, label: str, **numbers) -> Condition:
        """A condition whose prose is ``words`` (:class:`romsynth.certificate.explain.Words`:
        title, equation, detail), its numbers (``value``, ``margin``, ``exact``) given."""
        return cls(key, words.title, words.equation, holds, label, detail=words.detail, **numbers)

    def __post_init__(self) -> None:
        object.__setattr__(self, "holds", bool(self.holds))
        twins = dict(self.exact)
        for name in ("value", "margin"):
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool):
                raise TypeError(f"{self.key}.{name} is a bool, not a number")
            try:  # exact for int, Fraction and every finite double
                rational = Fraction(value)
            except (TypeError, ValueError, OverflowError):  # non-finite or not a number type
                object.__setattr__(self, name, float(value))
                continue
            object.__setattr__(self, name, float(rational))
            twins.setdefault(name, rational_text(rational))
        object.__setattr__(self, "exact", twins)
        if self.label not in LABELS:
            raise ValueError(f"unknown soundness label {self.label!r}")


@dataclass(frozen=True)
class Quantity:
    """A constant of the certificate: its value, exact form and how it was established.

    For a bound, ``value`` is the sound upper bound (None when none could be computed) and
    ``lower`` the sampled lower bound beside it; ``ratio`` = value / lower is its
    tightness.
    """

    name: str  # a name of the registry (romsynth.certificate.constants)
    value: float | None
    label: str
    how: str
    exact: str | None = None
    lower: float | None = None
    ratio: float | None = None

    def __post_init__(self) -> None:
        constant_named(self.name)  # KeyError: a name no module owns


def rational_text(value: Fraction) -> str:
    """An exact rational as text, ``p/q`` (``p`` for an integer): the form of every ``exact``."""
    value = Fraction(value)
    if value.denominator == 1:
        return str(value.numerator)
    return f"{value.numerator}/{value.denominator}"


def status_of(conditions: tuple[Condition, ...], refuted: bool = False) -> str:
    """The weakest-label rule of docs/method.md, section 7."""
    if refuted:
        return "refuted"
    if not conditions or any(not c.holds for c in conditions):
        return "not_certified"
    labels = {c.label for c in conditions}
    if "sampled" in labels:
        return "not_certified"
    if "empirical" in labels:
        return "empirical"
    return "certified"


def status_sentence(
    status: str,
    conditions: tuple[Condition, ...],
    route: str = "",
    strength=None,
    validation=None,
) -> str:
    """The status in one human sentence (a certified one with its strength and what the
    validation runs saw of the workspace; a negative one naming the route)."""
    from romsynth.certificate import explain

    failing = [c for c in conditions if not c.holds]
    sampled = [c for c in conditions if c.holds and c.label == "sampled"]
    if status == "certified":
        invariant = any(c.key == "workspace_invariance" and c.holds for c in conditions)
        return explain.certified_sentence(strength, validation, invariant)
    if status == "empirical":
        return "Empirical: every condition holds, but some rest on simulation evidence, not proof."
    if status == "refuted":
        return "Refuted: a simulation of the closed loop violated the certified guarantee."
    return explain.not_certified_sentence(route, failing, sampled)


#: The certificate's fields that are typed sub-records (dumped as JSON objects).
_SUBRECORDS = ("matrices", "interface", "disturbance", "validation", "strength", "code")


@dataclass(frozen=True)
class Certificate:
    """What ``romsynth certify`` concluded, with everything needed to re-check it."""

    problem: str
    problem_file: str
    problem_sha256: str
    route: str
    status: str
    summary: str
    guarantee: str
    scope: str
    conditions: tuple[Condition, ...]
    constants: tuple[Quantity, ...] = ()
    matrices: Matrices = field(default_factory=Matrices)
    error_coordinates: tuple[ErrorCoordinate, ...] = ()
    disturbance: DisturbanceRecord | None = None  # None: not derived (JSON {})
    interface: InterfaceRecord = field(default_factory=lambda: InterfaceRecord(method="declared"))
    validation: ValidationRecord | None = None  # None: not validated (JSON {})
    strength: StrengthRecord | None = None  # None: no inflation concluded (JSON {})
    code: CodeRecord | None = None  # None: no code emitted (JSON {})
    sweep: tuple[SweepEntry, ...] = ()
    notes: tuple[str, ...] = ()
    versions: dict[str, str] = field(default_factory=dict)
    command: str = ""
    schema_version: str = SCHEMA_VERSION

    def __post_init__(self) -> None:
        """The sub-records typed (plain JSON-shaped values are validated as the reader
        validates them: :func:`romsynth.certificate.subrecords.typed`)."""

        def put(name: str, value: object) -> None:
            object.__setattr__(self, name, value)

        put("matrices", typed(Matrices, self.matrices))
        put("interface", typed(InterfaceRecord, self.interface))
        put("error_coordinates", tuple(typed(ErrorCoordinate, c) for c in self.error_coordinates))
        put("sweep", tuple(typed(SweepEntry, e) for e in self.sweep))
        for name, model in (
            ("disturbance", DisturbanceRecord),
            ("validation", ValidationRecord),
            ("strength", StrengthRecord),
            ("code", CodeRecord),
        ):
            value = getattr(self, name)
            put(name, typed(model, value) if value else None)

    def constant(self, name: str) -> Quantity | None:
        """The constant ``name`` (a registry name: KeyError otherwise), None when absent."""
        constant_named(name)
        return next((q for q in self.constants if q.name == name), None)

    def condition(self, key: str) -> Condition | None:
        return next((c for c in self.conditions if c.key == key), None)

    def V_polynomial(self):
        """The SOS route's V(z) as (exponents k x p, float coefficients k), else None."""
        import numpy as np

        record = self.matrices.V
        if record is None:
            return None
        return (
            np.array(record.monomials, dtype=int).reshape(len(record.rows), -1),
            np.array(record.rows, dtype=float),
        )

    def to_data(self) -> dict[str, object]:
        """The certificate as JSON values (what ``certificate.json`` holds)."""
        data = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("conditions", "constants"):
                value = [asdict(v) for v in value]
            elif f.name in ("error_coordinates", "sweep"):
                value = [dump(v) for v in value]
            elif f.name in _SUBRECORDS:
                value = dump(value)
            elif isinstance(value, tuple):
                value = list(value)
            data[f.name] = value
        return data

    def to_json(self) -> str:
        return json.dumps(self.to_data(), indent=2, allow_nan=False) + "\n"

    def summary_line(self) -> str:
        """One JSON line for scripts (``--json``); ``digest`` is the certificate digest
        (:func:`romsynth.certificate.digest.certificate_digest` of this certificate's JSON)."""
        from romsynth.certificate.digest import certificate_digest

        keep = {q.name: q.value for q in self.constants}
        return json.dumps(
            {
                "problem": self.problem,
                "status": self.status,
                "route": self.route,
                "summary": self.summary,
                "constants": keep,
                "failing": [c.key for c in self.conditions if not c.holds],
                "digest": certificate_digest(json.loads(self.to_json())),
            },
            allow_nan=False,
        )

    @staticmethod
    def from_json(text: str, source: str = "<certificate>") -> Certificate:
        """Validate strictly (:func:`romsynth.certificate.reader.parse_certificate`);
        ProblemError (exit 2) names ``source``, the JSON path and what was expected."""
        from romsynth.certificate.reader import parse_certificate

        return parse_certificate(text, str(source))

    @staticmethod
    def read(path: str | Path) -> Certificate:
        """Read and validate ``certificate.json`` (see :meth:`from_json`)."""
        from romsynth.certificate.reader import read_certificate

        return read_certificate(path)
