"""The typed sub-records of a certificate: one definition, shared by certify and the reader.

The certificate (:class:`romsynth.certificate.records.Certificate`) holds these models
for its matrices, error coordinates, disturbance, interface, validation, code and sweep;
certify builds them, the reader validates ``certificate.json`` into them, verify, the
report and ``romsynth emit`` read their fields. Strict pydantic models (no coercion,
unknown fields refused, frozen); every ``exact`` value is an exact rational ``p`` or
``p/q`` (at most :data:`MAX_DIGITS` digits each).
"""

from __future__ import annotations

import json
import re
from typing import Annotated, Any, Literal, Union

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    WithJsonSchema,
    model_validator,
)

__all__ = [
    "LABEL",
    "OR_EMPTY_TAGS",
    "NotProduced",
    "Rational",
    "ExactNumber",
    "ConstantMatrixRecord",
    "RationalList",
    "Sha256",
    "StrictModel",
    "advisory_field",
    "optional_field",
    "or_empty",
    "shown",
    "MAX_DIGITS",
    "CodeRecord",
    "DisturbanceRecord",
    "ErrorCoordinate",
    "GramRecord",
    "InterfaceRecord",
    "Matrices",
    "MatrixRecord",
    "ClearanceRecord",
    "DepthRecord",
    "StrengthRecord",
    "NominalRecord",
    "SampledRecord",
    "PolynomialRecord",
    "SosRecord",
    "SweepEntry",
    "ValidationRecord",
    "ViolationRecord",
    "dump",
    "typed",
]

MAX_DIGITS = 1200
RATIONAL_PATTERN = r"^-?[0-9]+(/[0-9]+)?$"
_RATIONAL = re.compile(r"-?([0-9]+)(?:/([0-9]+))?")
_SHA256 = r"^[0-9a-f]{64}$"

LABEL = Literal["symbolic", "sdp+check", "interval", "empirical", "sampled"]


# ------------------------------------------------------------------------------- types
def _rational(text: str) -> str:
    if len(text) > 2 * MAX_DIGITS + 2:
        raise ValueError(
            f"expected an exact rational 'p' or 'p/q' of at most {MAX_DIGITS} digits each, "
            f"got a string of {len(text)} characters"
        )
    match = _RATIONAL.fullmatch(text)
    if match is None:
        raise ValueError(
            "expected an exact rational 'p' or 'p/q' (decimal integers, optional leading '-', "
            f"no spaces or exponent), got {shown(text)}"
        )
    numerator, denominator = match.group(1), match.group(2)
    if len(numerator) > MAX_DIGITS or (denominator is not None and len(denominator) > MAX_DIGITS):
        raise ValueError(f"an exact rational has at most {MAX_DIGITS} digits in p and in q")
    if denominator is not None and not denominator.strip("0"):
        raise ValueError(f"an exact rational's denominator must not be zero, got {shown(text)}")
    return text


def _rational_list(text: str) -> str:
    for part in text.split(", "):
        _rational(part)
    return text


Rational = Annotated[
    str,
    AfterValidator(_rational),
    WithJsonSchema(
        {
            "type": "string",
            "pattern": RATIONAL_PATTERN,
            "maxLength": 2 * MAX_DIGITS + 2,
            "description": f"an exact rational p or p/q (q != 0, at most {MAX_DIGITS} digits each)",
        }
    ),
]
RationalList = Annotated[
    str,
    AfterValidator(_rational_list),
    WithJsonSchema(
        {
            "type": "string",
            "pattern": r"^-?[0-9]+(/[0-9]+)?(, -?[0-9]+(/[0-9]+)?)*$",
            "description": "exact rationals separated by ', '",
        }
    ),
]
Sha256 = Annotated[str, Field(pattern=_SHA256)]
# an irrational constant of the problem (a gain sqrt(10), an angle pi/4) as sympy writes it;
# readers parse it with romsynth's safe expression parser (names: these functions, pi, E)
CONSTANT_FUNCTIONS = frozenset(
    {"sqrt", "exp", "log", "sin", "cos", "tan", "asin", "acos", "atan", "atan2"}
    | {"sinh", "cosh", "tanh", "pi", "E"}
)
_CONSTANT_TEXT = re.compile(r"[0-9A-Za-z_+\-*/(). ]+")
_CONSTANT_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _exact_number(text: str) -> str:
    """A rational ``p/q``, or the text of a constant expression (``-sqrt(10)``, ``pi/4``)."""
    if _RATIONAL.fullmatch(text):
        return _rational(text)
    if len(text) > 2 * MAX_DIGITS + 2 or not _CONSTANT_TEXT.fullmatch(text):
        raise ValueError(
            "expected an exact number: a rational 'p' or 'p/q', or a constant expression "
            f"of numbers, + - * / ** ( ) and {', '.join(sorted(CONSTANT_FUNCTIONS))}; "
            f"got {shown(text)}"
        )
    names = set(_CONSTANT_NAME.findall(text))
    if not names:  # plain arithmetic is not an exact number: a rational is written p/q
        return _rational(text)
    unknown = names - CONSTANT_FUNCTIONS
    if unknown:
        raise ValueError(
            f"an exact constant may name only {', '.join(sorted(CONSTANT_FUNCTIONS))}; "
            f"got {', '.join(sorted(unknown))} in {shown(text)}"
        )
    return text


ExactNumber = Annotated[
    str,
    AfterValidator(_exact_number),
    WithJsonSchema(
        {
            "type": "string",
            "maxLength": 2 * MAX_DIGITS + 2,
            "description": "an exact rational p or p/q, or an exact constant expression "
            "such as -sqrt(10) or pi/4 (numbers, + - * / ** ( ), "
            + ", ".join(sorted(CONSTANT_FUNCTIONS))
            + ")",
        }
    ),
]
Matrix = list[list[float]]
ExactMatrix = list[list[Rational]]
Exponents = list[list[Annotated[int, Field(ge=0)]]]


def advisory_field(reason: str, **kwargs: Any) -> Any:
    return Field(json_schema_extra={"advisory": reason}, **kwargs)


def _drop_default(schema: dict[str, Any]) -> None:
    schema.pop("default", None)


def optional_field(**kwargs: Any) -> Any:
    """A field that may be left out but is never ``null`` (the default is not validated)."""
    return Field(default=None, json_schema_extra=_drop_default, **kwargs)


class StrictModel(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True, allow_inf_nan=False)


class NotProduced(StrictModel):
    """``{}``: the record was not produced (no validation run, no code emitted)."""


OR_EMPTY_TAGS = ("record", "empty")


def or_empty(model: type[BaseModel]) -> Any:
    """``model`` or the empty object ``{}``."""
    return Annotated[
        Union[Annotated[NotProduced, Tag("empty")], Annotated[model, Tag("record")]],  # noqa: UP007
        Discriminator(lambda v: "empty" if isinstance(v, dict) and not v else "record"),
    ]


class MatrixRecord(StrictModel):
    """A matrix: ``rows`` as doubles and ``exact`` as rationals, the same shape."""

    rows: Matrix
    exact: ExactMatrix

    @model_validator(mode="after")
    def _same_shape(self) -> MatrixRecord:
        if [len(r) for r in self.rows] != [len(r) for r in self.exact]:
            raise ValueError("rows and exact must have the same shape")
        return self


class ConstantMatrixRecord(MatrixRecord):
    """A, E, C: ``exact`` entries are rationals or exact constants (a gain ``sqrt(10)``)."""

    exact: list[list[ExactNumber]]


class PolynomialRecord(StrictModel):
    """SOS route: V(z) as exponent lists over z and exact (and double) coefficients."""

    monomials: Exponents
    exact: list[Rational]
    rows: list[float]

    @model_validator(mode="after")
    def _same_length(self) -> PolynomialRecord:
        if not len(self.monomials) == len(self.exact) == len(self.rows):
            raise ValueError("monomials, exact and rows must have the same length")
        return self


class GramRecord(StrictModel):
    """SOS route: the exact Gram certificate m'Gm of one identity."""

    basis: Exponents
    exact: ExactMatrix
    method: Literal["margin", "rounding"]
    margin: Rational


class SosRecord(StrictModel):
    lyap1: GramRecord
    lyap2: GramRecord
    multipliers: dict[str, GramRecord]


class Matrices(StrictModel):
    """The matrices: A, E, C (error dynamics), P; L_rows (local, sector: rows); V, sos."""

    A: ConstantMatrixRecord = optional_field()
    E: ConstantMatrixRecord = optional_field()
    C: ConstantMatrixRecord = optional_field()
    P: MatrixRecord = optional_field()
    L_rows: MatrixRecord = optional_field(
        description="local route, sector: rows: one row per phi_i (z columns, then w columns)"
    )
    V: PolynomialRecord = optional_field()
    sos: SosRecord = optional_field()


class ErrorCoordinate(StrictModel):
    name: str
    expr: str
    bound: str | None


class DisturbanceRecord(StrictModel):
    kind: Literal["jkd", "rdot", "rdot_and_rff"]
    components: list[str]
    vanishes: bool = optional_field()


class InterfaceRecord(StrictModel):
    method: str
    control: list[str] = optional_field()
    gains: dict[str, list[list[str]]] = optional_field()
    notes: list[str] = optional_field()


class ViolationRecord(StrictModel):
    start: list[float]
    time: float
    kind: str
    value: float
    bound: float
    tolerance: float


class NominalRecord(StrictModel):
    """The nominal run from ``start.point`` (evidence): where it went, whether it left Y and
    whether it reached ``start.goal``."""

    horizon: float
    left_workspace: bool
    left_at: float | None  # time (s) pi(x) first left Y; None when it stayed
    end: list[float]  # pi(x) at the end of the run (or where it left Y)
    goal: list[float] | None
    goal_tolerance: float | None
    goal_distance: float | None  # ||pi(x(end)) - goal||; None without a goal
    reached_goal: bool | None  # within goal_tolerance, inside Y; None without a goal
    reached_at: float | None  # first time within goal_tolerance


class SampledRecord(StrictModel):
    """Validation of the emitted controller under zero-order hold at ``sample_time`` (sampled
    evidence about the sampled loop; the certificate itself is continuous-time)."""

    sample_time: float
    runs: int
    worst_h_margin: float | None
    worst_V_margin: float | None
    worst_B_margin: float | None
    violations: list[ViolationRecord]
    left_workspace: int
    seconds: float


class ValidationRecord(StrictModel):
    """Validation by simulation (romsynth.validation.runs.Validation)."""

    runs: int
    horizon: float
    worst_h_margin: float | None
    worst_V_margin: float | None
    worst_B_margin: float | None
    violations: list[ViolationRecord]
    left_workspace: int
    falsifier_evaluations: int
    falsifier_worst: float | None
    seconds: float
    skipped: str | None
    notes: list[str]
    nominal: NominalRecord | None = None
    sampled: SampledRecord | None = None


class ClearanceRecord(StrictModel):
    """A constraint of a known shape: a disc/ball a||y - o||^2 - k or a distance ||y - o|| - r,
    its radius and the radius the guarantee keeps at c (rounded down; None: c reaches the
    centre)."""

    shape: Literal["disc", "distance"]
    centre: list[float]
    radius: float
    clearance_radius: float | None


class DepthRecord(StrictModel):
    """How far below zero one constraint goes in Y: depth_lower <= -min_Y h_i <= depth_upper.

    ``depth_lower`` is -h_i(witness) rounded down (an interval upper bound of h_i at the exact
    point ``witness`` of Y); ``depth_upper`` is minus an interval lower bound of min_Y h_i.
    """

    name: str
    depth_lower: float
    depth_upper: float | None
    witness: list[Rational]
    clearance: ClearanceRecord | None


class StrengthRecord(StrictModel):
    """What the guarantee h >= -c is worth against each constraint's depth over Y
    (romsynth.theorem.scope): ``vacuous`` when c >= depth_lower_i for every i, ``weak`` when
    c >= weak_fraction x depth_lower_i for some i with a positive depth, else ``strong``."""

    level: Literal["strong", "weak", "vacuous"]
    c: float
    weak_fraction: float
    constraints: list[DepthRecord]


class SweepEntry(StrictModel):
    decay: float = Field(alias="lambda")  # lambda (a Python keyword): docs/naming.md
    gamma: float | None
    solver: str
    status: str
    fallback: str
    checked: bool
    c: float | None


_CODE_MEASURE = (
    "the code check's own measurement (evidence on a dense sample, not a proof); the code "
    "folder is tied to the certificate by code.certificate_digest and code.files"
)


class CodeReference(StrictModel):
    digits: int
    method: str
    coefficient_gap: float | None
    derivation_gap: float | None
    constant_rounding: float | None


class MarginVsRounding(StrictModel):
    checked: bool
    reason: str = optional_field()
    holds: bool = optional_field()
    margin_lower_bound: float | None = optional_field()
    margin_sampled: float | None = optional_field()
    rounding_effect_bound: float | None = optional_field()
    label: LABEL = optional_field()
    detail: str = optional_field()


class CodeRecord(StrictModel):
    """The check of the emitted code (romsynth.emit.check.CodeCheck) and its provenance."""

    status: Literal["verified", "unverified", "mismatch"]
    compiled: bool
    compiler_command: str = advisory_field(
        "the compiler command line the code check ran (provenance)", default=...
    )
    points: int = advisory_field(_CODE_MEASURE, default=...)
    worst_error: dict[str, float] = advisory_field(_CODE_MEASURE, default=...)
    python_worst_error: dict[str, float] = advisory_field(_CODE_MEASURE, default=...)
    numpy_worst_error: dict[str, float] = advisory_field(_CODE_MEASURE, default=...)
    worst_point: dict[str, Annotated[tuple[list[float], int], Field(strict=False)]] = (
        advisory_field(_CODE_MEASURE, default=...)
    )
    scale: dict[str, list[float]] = advisory_field(_CODE_MEASURE, default=...)
    tolerance: float = advisory_field(_CODE_MEASURE, default=...)
    ok: bool
    nan_free: bool
    excluded_points: list[list[float]] = advisory_field(_CODE_MEASURE, default=...)
    excluded_kappa: list[Literal["inf", "finite", "nan"]]
    point_counts: dict[str, int] = advisory_field(_CODE_MEASURE, default=...)
    file_hashes: dict[str, Sha256]
    reference: CodeReference = advisory_field(_CODE_MEASURE, default=...)
    seconds: float = advisory_field("the code check's wall time", default=...)
    reason: str
    label: LABEL
    saddle_points: list[list[float]] = advisory_field(_CODE_MEASURE, default=...)
    issf_margin_vs_rounding: MarginVsRounding = advisory_field(
        "the code check's own bound of the ISSf margin against the code's rounding (about the "
        "emitted code; not a condition of the certificate, verify does not re-do it)",
        default=...,
    )
    certificate_digest: Sha256 = optional_field(
        description="the certificate digest the code was emitted with (64 lowercase hex)"
    )
    files: dict[str, Sha256] = optional_field(
        description="code file name -> SHA-256 (64 lowercase hex)"
    )


def shown(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 60 else text[:45] + f"... ({len(text)} characters)"


def typed(model: type[BaseModel], data: Any) -> Any:
    """``data`` (plain JSON-shaped values, or already the model) as the model, validated as
    the reader validates ``certificate.json`` (a JSON round trip, then strict validation)."""
    if isinstance(data, model):
        return data
    return model.model_validate(json.loads(json.dumps(data, allow_nan=False)))


def dump(record: BaseModel | None) -> Any:
    """The JSON value of a record (``{}`` for None: not produced); only the fields set."""
    if record is None:
        return {}
    return record.model_dump(mode="json", by_alias=True, exclude_unset=True)
