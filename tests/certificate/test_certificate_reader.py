"""The strict certificate reader (romsynth.certificate.reader): every malformed shape is bad
input (exit 2) naming the JSON path, never a traceback; what certify writes reads back."""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import threading
from pathlib import Path

import pytest

from romsynth.certificate.reader import (
    MAX_BYTES,
    CertificateModel,
    ConditionModel,
    QuantityModel,
    advisory_fields,
    certificate_json_schema,
    parse_certificate,
    read_certificate,
)
from romsynth.certificate.records import SCHEMA_VERSION, Certificate, Condition, Quantity
from romsynth.cli import main
from romsynth.core.errors import ProblemError
from romsynth.pipeline.certify import CertifyOptions, certify
from romsynth.spec import load_problem, load_problem_text

from helpers import PROBLEMS, ROOT, validated
from helpers.problems import (
    CUBIC_LOOP,
    DOUBLE_INTEGRATOR,
    PLANAR_ROWS,
    cubic_loop_lmi,
    double_integrator_empirical,
)

PROBLEM = DOUBLE_INTEGRATOR

VALIDATION = {
    "runs": 3,
    "horizon": 2.0,
    "worst_h_margin": 0.3,
    "worst_V_margin": 1e-8,
    "worst_B_margin": 2e-9,
    "violations": [],
    "left_workspace": 0,
    "falsifier_evaluations": 4,
    "falsifier_worst": None,
    "seconds": 1.5,
    "skipped": None,
    "notes": [],
}


@pytest.fixture(scope="module")
def real(tmp_path_factory) -> tuple[dict, str]:
    """One real certificate of the double integrator (no validation): (data, text)."""
    cert = certify(load_problem(PROBLEM), CertifyOptions())
    assert cert.status == "certified", cert.summary
    text = cert.to_json()
    (tmp_path_factory.mktemp("real") / "certificate.json").write_text(text)
    return json.loads(text), text


def _index(data: dict, key: str) -> int:
    return next(i for i, c in enumerate(data["conditions"]) if c["key"] == key)


def _set(path: tuple, value):
    def edit(data: dict) -> None:
        node = data
        for part in path[:-1]:
            node = node[part]
        node[path[-1]] = value

    return edit


def _delete(path: tuple):
    def edit(data: dict) -> None:
        node = data
        for part in path[:-1]:
            node = node[part]
        del node[path[-1]]

    return edit


# (id, edit of a deep copy, text expected in stderr: the JSON path or the reason)
MUTATIONS = [
    ("string_for_number", _set(("conditions", 3, "margin"), "abc"), "conditions[3].margin"),
    ("number_as_string", _set(("constants", 0, "value"), "0.5"), "constants[0].value"),
    ("nan", _set(("conditions", 4, "value"), float("nan")), "conditions[4].value: expected a"),
    ("infinity", _set(("constants", 1, "value"), float("inf")), "constants[1].value"),
    (
        "minus_infinity",
        _set(("matrices", "P", "rows", 0, 0), float("-inf")),
        "matrices.P.rows[0][0]",
    ),
    ("nan_in_sweep", _set(("sweep", 0, "lambda"), float("nan")), "sweep[0].lambda"),
    ("zero_denominator", _set(("matrices", "P", "exact", 0, 1), "1/0"), "matrices.P.exact[0][1]"),
    ("zeros_denominator", _set(("matrices", "A", "exact", 1, 1), "-4/000"), "must not be zero"),
    (
        "negative_zero_denominator",
        _set(("matrices", "A", "exact", 0, 0), "1/-0"),
        "matrices.A.exact[0][0]",
    ),
    ("huge_exact", _set(("matrices", "P", "exact", 0, 0), "7" * 5000), "matrices.P.exact[0][0]"),
    ("huge_denominator", _set(("matrices", "P", "exact", 1, 1), "1/" + "3" * 1201), "at most 1200"),
    ("exact_with_space", _set(("matrices", "E", "exact", 0, 0), " 1"), "matrices.E.exact[0][0]"),
    ("exact_exponent", _set(("constants", 0, "exact"), "1e5"), "constants[0].exact"),
    ("exact_letters", _set(("matrices", "C", "exact", 0, 0), "abc"), "matrices.C.exact[0][0]"),
    ("exact_float", _set(("matrices", "C", "exact", 0, 0), "1.5"), "exact rational"),
    ("exact_number", _set(("matrices", "C", "exact", 0, 0), 1), "matrices.C.exact[0][0]"),
    ("list_for_object", _set(("matrices",), []), "matrices: expected an object"),
    ("object_for_list", _set(("conditions",), {}), "conditions: expected an array"),
    ("string_for_list", _set(("notes",), "none"), "notes: expected an array"),
    ("schema_version_old", _set(("schema_version",), "1.0"), "re-run `romsynth certify`"),
    (
        "schema_version_number",
        _set(("schema_version",), 2.0),
        "got the number 2.0; this romsynth reads",
    ),
    (
        "schema_version_missing",
        _delete(("schema_version",)),
        "schema_version: missing; this romsynth reads certificates of schema_version 2.1",
    ),
    ("missing_field", _delete(("scope",)), "scope: a required field is missing"),
    ("missing_condition_field", _delete(("conditions", 2, "label")), "conditions[2].label"),
    ("extra_top_level", _set(("trust_me",), True), "trust_me: an unknown field"),
    ("extra_in_condition", _set(("conditions", 1, "proof"), "yes"), "conditions[1].proof"),
    ("extra_in_matrix", _set(("matrices", "Q"), {"rows": [], "exact": []}), "matrices.Q"),
    ("bool_as_string", _set(("conditions", 0, "holds"), "true"), "conditions[0].holds"),
    ("bool_as_int", _set(("conditions", 0, "holds"), 1), "conditions[0].holds"),
    ("int_for_bool_sweep", _set(("sweep", 0, "checked"), 0), "sweep[0].checked"),
    ("null_required_string", _set(("summary",), None), "summary: expected a string, got null"),
    ("null_condition_key", _set(("conditions", 0, "key"), None), "conditions[0].key"),
    ("null_matrix", _set(("matrices", "P"), None), "matrices.P"),
    ("row_of_wrong_type", _set(("matrices", "P", "rows", 1), "x"), "matrices.P.rows[1]"),
    ("entry_of_wrong_type", _set(("matrices", "P", "rows", 1, 0), [1.0]), "matrices.P.rows[1][0]"),
    ("ragged_matrix", _set(("matrices", "P", "rows", 0), [1.0]), "same shape"),
    ("unknown_label", _set(("conditions", 5, "label"), "proved"), "conditions[5].label"),
    ("unknown_status", _set(("status",), "CERTIFIED"), "status: expected"),
    ("unknown_route", _set(("route",), "magic"), "route: expected"),
    ("bad_hash", _set(("problem_sha256",), "ABC"), "problem_sha256: expected a SHA-256"),
    ("coordinate_as_string", _set(("error_coordinates", 0), "e1"), "error_coordinates[0]"),
    ("partial_validation", _set(("validation",), {"runs": 3}), "validation.horizon"),
    ("float_for_int", _set(("validation",), dict(VALIDATION, runs=2.5)), "validation.runs"),
    ("partial_code", _set(("code",), {"status": "verified"}), "code.compiled"),
    ("bad_digest", _set(("code",), {"certificate_digest": "0" * 63}), "code"),
    ("versions_list", _set(("versions",), ["romsynth"]), "versions: expected an object"),
]


def _write(path: Path, data) -> None:
    path.write_text(json.dumps(data, indent=1, allow_nan=True))


def _verify(capsys, path: Path) -> tuple[int, str]:
    code = main(["verify", str(path), str(PROBLEM)])
    err = capsys.readouterr().err
    return code, err


def _assert_bad(code: int, err: str, expected: str, path: Path) -> None:
    assert code == 2, err
    assert "Traceback" not in err and "internal error" not in err, err
    assert str(path) in err, err
    assert expected in err, err


@pytest.mark.parametrize("edit,expected", [m[1:] for m in MUTATIONS], ids=[m[0] for m in MUTATIONS])
def test_a_malformed_certificate_is_bad_input_naming_the_path(
    real, tmp_path, capsys, edit, expected
):
    data = copy.deepcopy(real[0])
    edit(data)
    path = tmp_path / "certificate.json"
    _write(path, data)
    _assert_bad(*_verify(capsys, path), expected, path)


def test_condition_indexes_in_the_mutations_are_what_they_claim(real) -> None:
    data = real[0]
    assert len(data["conditions"]) > 5 and data["conditions"][4]["value"] is not None
    assert data["sweep"] and data["matrices"]["P"]["exact"][0][1] == "0"


@pytest.mark.parametrize(
    "text,expected",
    [
        ("", "empty"),
        ("   \n", "empty"),
        ("{", "not JSON"),
        ("certificate", "not JSON"),
        ("[1, 2]", "expected a JSON object at the top level, got an array"),
        ('"2.0"', "top level"),
        ("null", "top level"),
        ('{"schema_version": "2.1", "schema_version": "2.1"}', "appears twice"),
        ("[" * 100000 + "]" * 100000, "nested too deeply"),
        ('{"schema_version": "2.1", "n": ' + "9" * 5000 + "}", "not a certificate"),
    ],
    ids=[
        "empty",
        "blank",
        "truncated",
        "word",
        "array",
        "string",
        "null",
        "duplicate",
        "deep",
        "long_int",
    ],
)
def test_text_that_is_not_a_certificate_object(tmp_path, capsys, text, expected) -> None:
    path = tmp_path / "certificate.json"
    path.write_text(text)
    _assert_bad(*_verify(capsys, path), expected, path)


def test_nan_written_as_a_json_constant_is_refused_with_its_path(real, tmp_path, capsys) -> None:
    text = real[1].replace('"margin": 3.', '"margin": NaN, "_was": 3.', 1)
    if text == real[1]:  # the margin's digits differ on this machine: edit the parsed data
        data = copy.deepcopy(real[0])
        data["conditions"][_index(data, "lyap2")]["margin"] = float("nan")
        text = json.dumps(data, allow_nan=True)
    path = tmp_path / "certificate.json"
    path.write_text(text)
    code, err = _verify(capsys, path)
    _assert_bad(code, err, "expected a finite number, got NaN", path)
    assert "conditions[" in err


def test_not_utf8_is_refused(real, tmp_path, capsys) -> None:
    path = tmp_path / "certificate.json"
    path.write_bytes(real[1].encode().replace(b"double_integrator", b"double_\xff", 1))
    _assert_bad(*_verify(capsys, path), "not UTF-8", path)


def test_a_directory_is_refused(tmp_path, capsys) -> None:
    _assert_bad(*_verify(capsys, tmp_path), "directory", tmp_path)


def test_a_missing_file_is_refused(tmp_path, capsys) -> None:
    path = tmp_path / "absent.json"
    _assert_bad(*_verify(capsys, path), "cannot read", path)


def test_a_fifo_is_refused_without_hanging(tmp_path, capsys) -> None:
    path = tmp_path / "certificate.json"
    os.mkfifo(path)
    result: list = []
    worker = threading.Thread(target=lambda: result.append(_verify(capsys, path)), daemon=True)
    worker.start()
    worker.join(20)
    if worker.is_alive():  # unblock the reader before failing
        with open(path, "w"):
            pass
        pytest.fail("reading a FIFO hung")
    _assert_bad(*result[0], "not a regular file", path)


def test_dev_zero_is_refused_without_reading(capsys) -> None:
    _assert_bad(*_verify(capsys, Path("/dev/zero")), "not a regular file", Path("/dev/zero"))


def test_a_huge_file_is_refused_before_it_is_read(tmp_path, capsys) -> None:
    path = tmp_path / "certificate.json"
    with open(path, "wb") as f:  # sparse: fast and takes no disk
        f.truncate(MAX_BYTES + 1)
    _assert_bad(*_verify(capsys, path), "too large", path)


def test_the_version_message_names_the_readable_versions(real, tmp_path) -> None:
    data = dict(real[0], schema_version="1.0")
    with pytest.raises(ProblemError) as info:
        parse_certificate(json.dumps(data), "old.json")
    message = str(info.value)
    assert "old.json" in message and "got the string '1.0'" in message and SCHEMA_VERSION in message
    assert "re-run `romsynth certify`" in message


def test_at_most_five_errors_are_listed(real) -> None:
    data = copy.deepcopy(real[0])
    for i in range(8):
        data["conditions"][i]["holds"] = "yes"
    with pytest.raises(ProblemError) as info:
        parse_certificate(json.dumps(data), "many.json")
    message = str(info.value)
    assert "conditions[0].holds" in message and "conditions[4].holds" in message
    assert "conditions[5].holds" not in message and "3 more" in message


# ------------------------------------------------------------------------- round trips
def test_what_certify_writes_reads_back_identically(real, tmp_path) -> None:
    data, text = real
    path = tmp_path / "certificate.json"
    path.write_text(text)
    cert = read_certificate(path)
    assert cert.to_json() == text
    assert Certificate.read(path) == Certificate.from_json(text) == cert
    assert isinstance(cert.conditions, tuple) and isinstance(cert.conditions[0], Condition)
    assert isinstance(cert.constants[0], Quantity) and isinstance(cert.sweep, tuple)


def test_the_cli_verifies_the_real_certificate(real, tmp_path, capsys) -> None:
    path = tmp_path / "certificate.json"
    path.write_text(real[1])
    code = main(["verify", str(path), str(PROBLEM)])
    out = capsys.readouterr()
    assert code == 0, out.out + out.err
    assert "VERIFIED" in out.out


def test_validation_code_and_synthesized_records_are_accepted(real) -> None:
    data = copy.deepcopy(real[0])
    data["validation"] = dict(
        VALIDATION,
        violations=[
            {
                "start": [1.0, 2.0],
                "time": 0.5,
                "kind": "h",
                "value": -1.0,
                "bound": 0.0,
                "tolerance": 1e-6,
            }
        ],
    )
    data["interface"] = {
        "method": "lqr",
        "control": ["-4*vx + 4*r1 + r1_ff"],
        "gains": {"K": [["4", "0"], ["0", "4"]]},
        "notes": [],
    }
    data["code"] = {
        "status": "verified",
        "compiled": True,
        "compiler_command": "gcc -o harness safety.c",
        "points": 10,
        "worst_error": {"h": 1e-16},
        "python_worst_error": {"h": 1e-16},
        "numpy_worst_error": {"h": 1e-16},
        "worst_point": {"h": [[0.5, 1.0], 0]},
        "scale": {"h": [1.0]},
        "tolerance": 1e-12,
        "ok": True,
        "nan_free": True,
        "excluded_points": [[2.0, 0.0]],
        "excluded_kappa": ["inf"],
        "point_counts": {"random": 10},
        "file_hashes": {"safety.c": "0" * 64},
        "reference": {
            "digits": 32,
            "method": "mpmath",
            "coefficient_gap": 0.0,
            "derivation_gap": 0.0,
            "constant_rounding": 0.0,
        },
        "seconds": 1.0,
        "reason": "",
        "label": "sampled",
        "saddle_points": [],
        "issf_margin_vs_rounding": {"checked": False, "reason": "no region"},
        "certificate_digest": "a" * 64,
        "files": {"safety.c": "b" * 64},
    }
    text = json.dumps(data, indent=2) + "\n"
    assert parse_certificate(text, "full.json").to_json() == text
    worst = data["code"]["worst_point"]["h"]
    data["code"]["worst_point"]["h"] = [worst[0], True]
    with pytest.raises(ProblemError, match=r"code\.worst_point\.h\[1\]"):
        parse_certificate(json.dumps(data), "bad.json")


def test_a_not_certified_certificate_reads_back() -> None:
    cert = certify(load_problem_text(cubic_loop_lmi(), "c.yaml"))
    assert cert.status == "not_certified"
    assert parse_certificate(cert.to_json(), "nc.json").to_json() == cert.to_json()


ROUTES = [
    ("sos", lambda: load_problem(PROBLEMS / "cubic_damping.yaml"), CertifyOptions()),
    ("local", lambda: load_problem(CUBIC_LOOP), CertifyOptions()),
    ("local_rows", lambda: load_problem_text(PLANAR_ROWS, "planar.yaml"), CertifyOptions()),
    (
        "empirical",
        lambda: load_problem_text(double_integrator_empirical(), "di_emp.yaml"),
        CertifyOptions(validation_starts=4, validation_horizon=2.0),
    ),
    (
        "lmi_validated",
        lambda: load_problem(PROBLEM),
        CertifyOptions(validation_starts=2, validation_horizon=1.0),
    ),
]
SLOW = {"lmi_validated"}  # the validation record (~10 s); its shape is also tested by hand


@pytest.mark.parametrize(
    "load,options",
    [pytest.param(*r[1:], id=r[0], marks=[pytest.mark.slow] * (r[0] in SLOW)) for r in ROUTES],
)
def test_every_route_reads_back(load, options) -> None:
    """What certify writes on every route (lmi: the module fixture) parses and round-trips."""
    cert = validated(load(), options)
    text = cert.to_json()
    assert parse_certificate(text, "route.json").to_json() == text


# ---------------------------------------------------------------------- models and schema
@pytest.mark.parametrize(
    "model,dataclass",
    [(CertificateModel, Certificate), (ConditionModel, Condition), (QuantityModel, Quantity)],
)
def test_the_models_have_the_dataclasses_fields(model, dataclass) -> None:
    assert list(model.model_fields) == [f.name for f in dataclasses.fields(dataclass)]


def test_advisory_fields_are_listed_from_the_schema() -> None:
    fields = advisory_fields()
    for path in (
        "sweep",
        "validation",
        "versions",
        "command",
        "problem_file",
        "constants[].lower",
        "constants[].ratio",
        "code.compiler_command",
        "code.points",
        "code.worst_error",
    ):
        assert path in fields and fields[path], path
    for path in ("problem_sha256", "conditions", "matrices", "code.files", "code.status"):
        assert path not in fields
    assert all(reason and len(reason) < 200 for reason in fields.values())


def test_schema_command_prints_the_certificate_schema(capsys) -> None:
    assert main(["schema", "--certificate"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["properties"]["schema_version"]["const"] == SCHEMA_VERSION == "2.1"
    assert schema["properties"]["sweep"]["advisory"]
    assert schema["additionalProperties"] is False
    assert schema == certificate_json_schema()
    assert main(["schema"]) == 0
    assert json.loads(capsys.readouterr().out)["title"] == "romsynth problem file"


def test_the_json_schema_accepts_the_real_certificate(real) -> None:
    import jsonschema  # a dev dependency: this test never skips

    jsonschema.validate(real[0], certificate_json_schema())
    bad = dict(real[0], extra=1)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, certificate_json_schema())


def test_the_docs_list_every_advisory_field() -> None:
    security = (ROOT / "docs" / "security.md").read_text()
    section = security.split("## Advisory fields of the certificate", 1)[1]
    for path in advisory_fields():
        assert f"`{path}`" in section, path
    assert "schema --certificate" in (ROOT / "docs" / "certificate.md").read_text()
