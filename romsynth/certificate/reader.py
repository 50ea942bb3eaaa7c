"""The certificate's JSON shape, and the one strict reader of ``certificate.json``.

Every field ``romsynth certify`` writes, for every route (``lmi``, ``local`` with the norm
or the row-wise sector bound, ``sos``, ``empirical``) and every status, is described here
by a pydantic model (strict: no coercion, unknown fields refused, frozen). verify, the
report and ``romsynth emit`` read a certificate only through :func:`read_certificate` /
:func:`parse_certificate` (``Certificate.read`` and ``Certificate.from_json`` are thin
wrappers), which validate against these models and then build the dataclasses of
:mod:`romsynth.certificate.records`.

Rules:

- numbers are finite (``NaN``, ``Infinity`` are refused even though Python's json module
  would accept them), integers are integers, booleans are ``true`` / ``false``;
- every ``exact`` value is an exact rational ``p`` or ``p/q`` (decimal integers, ``q`` not
  zero, at most :data:`MAX_DIGITS` digits each);
- ``schema_version`` is exactly :data:`romsynth.certificate.records.SCHEMA_VERSION`;
- a missing field, an unknown field, an array where an object belongs (or the reverse) is
  refused.

Any failure is a :class:`romsynth.core.errors.ProblemError` (exit code 2) naming the file, the
JSON path (``conditions[3].margin``, ``matrices.P.exact[0][1]``) and what was expected.

Some records are *advisory*: evidence or provenance that verify never relies on (marked
with ``json_schema_extra={"advisory": reason}``; :func:`advisory_fields` lists them).
"""

from __future__ import annotations

import json
import os
import stat
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Union

from pydantic import (
    BaseModel,
    Field,
    ValidationError,
    field_validator,
)

from romsynth.certificate.constants import NAMES
from romsynth.certificate.records import SCHEMA_VERSION, Certificate, Condition, Quantity
from romsynth.certificate.subrecords import (
    LABEL,
    MAX_DIGITS,
    OR_EMPTY_TAGS,
    CodeRecord,
    DisturbanceRecord,
    ErrorCoordinate,
    ExactNumber,
    InterfaceRecord,
    Matrices,
    NotProduced,
    Rational,
    RationalList,
    Sha256,
    StrengthRecord,
    StrictModel,
    SweepEntry,
    ValidationRecord,
    advisory_field,
    optional_field,
    or_empty,
    shown,
)
from romsynth.core.errors import ProblemError

__all__ = [
    "READABLE_VERSIONS",
    "MAX_BYTES",
    "MAX_DIGITS",
    "CertificateModel",
    "ConditionModel",
    "QuantityModel",
    "advisory_fields",
    "certificate_json_schema",
    "parse_certificate",
    "read_certificate",
]

READABLE_VERSIONS = (SCHEMA_VERSION,)
MAX_BYTES = 20 * 1024 * 1024
MAX_ERRORS = 5
STATUS = Literal["certified", "empirical", "not_certified", "refuted"]
ROUTE = Literal["lmi", "local", "sos", "empirical"]  # as romsynth.routes.catalog.ROUTES
#: A constant's name: one of the registry (romsynth.certificate.constants).
CONSTANT_NAME = Literal[NAMES]  # type: ignore[valid-type]


# ----------------------------------------------------------------------------- records
class ConditionExact(StrictModel):
    """The exact numbers a condition's check used (every one an exact rational)."""

    value: Rational = optional_field(description="the exact twin of the condition's value")
    margin: Rational = optional_field(description="the exact margin (or twin of the margin)")
    enclosure_spread: Rational = optional_field(
        description="an exact matrix check with irrational entries (a gain sqrt(10)): the "
        "spectral radius of their rational enclosure, accounted for in the margin"
    )
    lambda_: Rational = optional_field(alias="lambda")
    gamma: Rational = optional_field()
    rho: Rational = optional_field()
    beta: Rational = optional_field()
    beta_cap: Rational = optional_field()
    delta: Rational = optional_field()
    box_bound: Rational = Field(
        default=None,
        json_schema_extra={
            "advisory": "a comparison figure: delta bounded over the bounding box of the "
            "ellipsoid, never used in a conclusion (the ellipsoid bound is)"
        },
    )
    tau: Rational = optional_field(description="local route: the S-procedure multiplier")
    L: Rational = optional_field(description="local route: the sector bound")
    L_w: Rational = optional_field(description="local route: the sector bound in w")
    taus: RationalList = optional_field(description="local route, sector: rows: one per row")
    h0_lower: Rational = optional_field(description="start_in_W: a lower bound of h(pi(x0))")
    V0_upper: Rational = optional_field(description="start_in_W: an upper bound of V(x0)")


class ConditionModel(StrictModel):
    """One condition (``romsynth.certificate.records.Condition``)."""

    key: str
    title: str
    equation: str
    holds: bool
    label: LABEL
    value: float | None
    margin: float | None
    detail: str
    exact: ConditionExact


class QuantityModel(StrictModel):
    """One constant (``romsynth.certificate.records.Quantity``)."""

    name: CONSTANT_NAME
    value: float | None
    label: LABEL
    how: str
    exact: ExactNumber | None
    lower: float | None = advisory_field(
        "a sampled value of the bound (actually attained): evidence of tightness",
        default=...,
    )
    ratio: float | None = advisory_field(
        "the sound bound / the sampled value: evidence of tightness", default=...
    )


class CertificateModel(StrictModel):
    """``certificate.json`` (``romsynth.certificate.records.Certificate``), schema version 2.0."""

    problem: str
    problem_file: str = advisory_field(
        "the path the problem was read from (provenance); problem_sha256 decides", default=...
    )
    problem_sha256: Sha256
    route: ROUTE
    status: STATUS
    summary: str
    guarantee: str
    scope: str
    conditions: list[ConditionModel]
    constants: list[QuantityModel]
    matrices: Matrices
    error_coordinates: list[ErrorCoordinate]
    disturbance: or_empty(DisturbanceRecord)
    interface: InterfaceRecord
    validation: or_empty(ValidationRecord) = advisory_field(
        "simulation evidence; verify does not simulate", default=...
    )
    strength: or_empty(StrengthRecord)
    code: or_empty(CodeRecord)
    sweep: list[SweepEntry] = advisory_field(
        "the solver's answers at each trial lambda: advice, only the exact check decides",
        default=...,
    )
    notes: list[str]
    versions: dict[str, str] = advisory_field(
        "tool and library versions of the certify run (provenance)", default=...
    )
    command: str = advisory_field("the certify command line (provenance)", default=...)
    schema_version: str

    @field_validator("schema_version")
    @classmethod
    def _version(cls, value: str) -> str:
        if value not in READABLE_VERSIONS:
            raise ValueError(_version_message(value))
        return value


def _version_message(value: object) -> str:
    versions = ", ".join(READABLE_VERSIONS)
    got = "missing" if value is None else f"got {_kind(value)}"
    return (
        f"{got}; this romsynth reads certificates of schema_version {versions} only: re-run "
        "`romsynth certify` on the problem file to write one"
    )


# --------------------------------------------------------------------------- advisory
def _models_in(annotation: Any) -> list[tuple[str, type[BaseModel]]]:
    """(path suffix, model) of every model inside a type (lists: ``[]``, dicts: ``.*``)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [] if annotation is NotProduced else [("", annotation)]
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is Annotated:
        return _models_in(args[0])
    if origin in (list, tuple):
        return [("[]" + s, m) for a in args if a is not Ellipsis for s, m in _models_in(a)]
    if origin is dict:
        return [(".*" + s, m) for s, m in _models_in(args[1])]
    if origin in (Union, types.UnionType):
        return [x for a in args for x in _models_in(a)]
    return []


def _advisory_of(model: type[BaseModel], prefix: str, out: dict[str, str]) -> None:
    for name, info in model.model_fields.items():
        key = info.alias or name
        path = f"{prefix}.{key}" if prefix else key
        extra = info.json_schema_extra
        if isinstance(extra, dict) and "advisory" in extra:
            out[path] = str(extra["advisory"])
            continue
        for suffix, sub in _models_in(info.annotation):
            _advisory_of(sub, path + suffix, out)


def advisory_fields() -> dict[str, str]:
    """JSON path pattern -> why the field is advisory (verify never relies on it).

    Paths use ``[]`` for every element of an array and ``.*`` for every member of an
    object, e.g. ``constants[].lower``."""
    out: dict[str, str] = {}
    _advisory_of(CertificateModel, "", out)
    return out


def certificate_json_schema() -> dict[str, Any]:
    """The JSON Schema of ``certificate.json`` (advisory fields carry ``"advisory"``)."""
    schema = CertificateModel.model_json_schema(by_alias=True)
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = f"romsynth certificate (schema_version {SCHEMA_VERSION})"
    schema["properties"]["schema_version"]["const"] = SCHEMA_VERSION
    return schema


# ------------------------------------------------------------------------------ reader
class _NonFinite:
    """What ``NaN`` / ``Infinity`` parse to: no model accepts it, so the path is named."""

    def __init__(self, text: str) -> None:
        self.text = text

    def __repr__(self) -> str:
        return self.text


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise _Duplicate(key)
        out[key] = value
    return out


class _Duplicate(Exception):
    pass


def read_certificate(path: str | Path) -> Certificate:
    """Read and validate ``certificate.json``.

    Raises
    ------
    ProblemError
        (exit code 2) when the path is not a regular readable file of at most 20 MB of
        UTF-8 JSON, or the JSON is not a certificate of this schema version; the message
        names the file, the JSON path and what was expected.
    """
    name = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ProblemError(f"cannot read the certificate: {exc.strerror}", "", name) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = "a directory" if stat.S_ISDIR(info.st_mode) else "not a regular file"
            raise ProblemError(
                f"the certificate is {kind} (a FIFO, device or directory is refused): give "
                "the path of a certificate.json file",
                "",
                name,
            )
        if info.st_size > MAX_BYTES:
            raise ProblemError(_too_large(info.st_size), "", name)
        chunks, size = [], 0
        while size <= MAX_BYTES:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > MAX_BYTES:
            raise ProblemError(_too_large(size), "", name)
    except OSError as exc:
        raise ProblemError(f"cannot read the certificate: {exc.strerror}", "", name) from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProblemError(
            f"the certificate is not UTF-8 text (byte {exc.start}): not a certificate.json",
            "",
            name,
        ) from None
    return parse_certificate(text, name)


def _too_large(size: int) -> str:
    return (
        f"the certificate is too large ({size} bytes; at most {MAX_BYTES} bytes are read): "
        "not a certificate.json written by romsynth certify"
    )


def parse_certificate(text: str, source: str = "<certificate>") -> Certificate:
    """Validate the text of a ``certificate.json`` and build the :class:`Certificate`.

    ``source`` names the text in messages (the file's path). Raises ProblemError (exit
    code 2) on anything that is not a certificate of this schema version."""
    source = str(source)
    if not text.strip():
        raise ProblemError("the certificate is empty: expected a JSON object", "", source)
    try:
        data = json.loads(text, parse_constant=_NonFinite, object_pairs_hook=_no_duplicates)
    except json.JSONDecodeError as exc:
        raise ProblemError(
            f"not JSON: {exc.msg} (column {exc.colno})", "", source, exc.lineno
        ) from None
    except _Duplicate as exc:
        raise ProblemError(
            f"not a certificate: the key {shown(exc.args[0])} appears twice in one object",
            "",
            source,
        ) from None
    except RecursionError:
        raise ProblemError("not a certificate: the JSON is nested too deeply", "", source) from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise ProblemError(f"not a certificate: {exc}", "", source) from None
    if not isinstance(data, dict):
        raise ProblemError(
            f"expected a JSON object at the top level, got {_kind(data)}", "", source
        )
    version = data.get("schema_version")
    if version not in READABLE_VERSIONS:
        raise ProblemError(_version_message(version), "schema_version", source)
    try:
        CertificateModel.model_validate(data)
    except ValidationError as exc:
        raise _problem(exc, source) from None
    except RecursionError:
        raise ProblemError("not a certificate: the JSON is nested too deeply", "", source) from None
    return _build(data)


def _build(data: dict[str, Any]) -> Certificate:
    """The dataclasses, from JSON that the models accepted (so every key is known)."""
    fields = dict(data)
    fields["conditions"] = tuple(Condition(**c) for c in data["conditions"])
    fields["constants"] = tuple(Quantity(**q) for q in data["constants"])
    for key in ("error_coordinates", "sweep", "notes"):
        fields[key] = tuple(data[key])
    return Certificate(**fields)


# ----------------------------------------------------------------------------- messages
def _path(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in OR_EMPTY_TAGS or part == "[key]":
            continue
        else:
            out += f".{part}" if out else str(part)
    return out or "(top level)"


def _kind(value: Any) -> str:
    if isinstance(value, _NonFinite):
        return value.text
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "an object"
    if isinstance(value, list):
        return "an array"
    if isinstance(value, str):
        return f"the string {shown(value)}"
    return f"the number {shown(value)}"


_EXPECTED = {
    "missing": "a required field is missing",
    "extra_forbidden": "an unknown field (not part of the certificate's schema_version "
    f"{SCHEMA_VERSION})",
    "float_type": "expected a finite number",
    "finite_number": "expected a finite number",
    "int_type": "expected an integer",
    "bool_type": "expected true or false",
    "string_type": "expected a string",
    "list_type": "expected an array",
    "tuple_type": "expected an array",
    "dict_type": "expected an object",
    "model_type": "expected an object",
    "model_attributes_type": "expected an object",
}


def _message(error: dict[str, Any]) -> str:
    kind, msg, given = error["type"], error["msg"], error.get("input")
    if kind == "value_error":
        return msg.removeprefix("Value error, ")
    if kind == "extra_forbidden" or kind == "missing":
        return _EXPECTED[kind]
    if kind in _EXPECTED:
        return f"{_EXPECTED[kind]}, got {_kind(given)}"
    if kind == "literal_error":
        return f"expected {msg.removeprefix('Input should be ')}, got {_kind(given)}"
    if kind == "string_pattern_mismatch" and "[0-9a-f]{64}" in msg:
        return f"expected a SHA-256 of 64 lowercase hex digits, got {_kind(given)}"
    text = msg[:1].lower() + msg[1:]
    return f"{text}, got {_kind(given)}"


def _problem(exc: ValidationError, source: str) -> ProblemError:
    errors = exc.errors(include_url=False)
    located = [(_path(e["loc"]), _message(e)) for e in errors[:MAX_ERRORS]]
    first_path, first = located[0]
    more = "".join(f"; {path}: {text}" for path, text in located[1:])
    if len(errors) > MAX_ERRORS:
        more += f"; and {len(errors) - MAX_ERRORS} more"
    return ProblemError(f"{first}{more} (not a valid romsynth certificate)", first_path, source)
