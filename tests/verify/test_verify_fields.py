"""Every number a certificate shows is a number verify checks.

For three real certificates (the LMI, local and SOS routes), every numeric field is changed
alone: the double only, the exact twin only, and both consistently (an integer: by one).
verify must then fail and name the field (in the failing check's field, key or detail);
only the fields on the advisory list (romsynth.certificate.reader.advisory_fields, listed
with their reasons in docs/security.md) and the witnesses below may pass. Unchanged, verify
holds.
"""

from __future__ import annotations

import copy
import json
import re
from fractions import Fraction

import pytest

from romsynth.certificate.reader import advisory_fields
from romsynth.pipeline.certify import CertifyOptions, certify
from romsynth.spec import load_problem
from romsynth.verify import verify

from helpers import PROBLEMS
from helpers.problems import CUBIC_LOOP

CASES = {
    "lmi": PROBLEMS / "double_integrator.yaml",
    "local": CUBIC_LOOP,
    "sos": PROBLEMS / "cubic_damping.yaml",
}

#: Witnesses: a multiplier of the S-procedure is any value for which the exact check passes;
#: another valid multiplier is an equally valid proof (its margin is re-checked). Listed in
#: docs/security.md beside the advisory fields.
WITNESSES = (re.compile(r"^conditions\[lyap2\]\.exact\.(tau|taus)$"),)

RATIONAL = re.compile(r"^-?[0-9]+(/[0-9]+)?$")


@pytest.fixture(scope="module")
def certificates(tmp_path_factory) -> dict[str, tuple]:
    out = {}
    for route, problem in CASES.items():
        cert = certify(load_problem(problem), CertifyOptions())
        assert cert.status == "certified", cert.summary
        out[route] = (json.loads(cert.to_json()), problem, tmp_path_factory.mktemp(route))
    return out


def _pattern(path: tuple) -> str:
    """The advisory-list form of a concrete path: arrays as [], object members by name."""
    out = ""
    for step in path:
        out += "[]" if isinstance(step, int) else ("." if out else "") + step
    return out


def _advisory(path: tuple) -> str | None:
    pattern = _pattern(path)
    for key, reason in advisory_fields().items():
        regex = "^" + re.escape(key).replace(r"\.\*", r"\.[^.\[]+").replace(r"\[\]", r"\[\]")
        if re.match(regex + r"($|[.\[])", pattern):
            return reason
    return None


def _name(data: dict, path: tuple) -> str:
    """A readable path: constants[lambda].value, conditions[lyap2].margin, matrices.P..."""
    out, node = "", data
    for step in path:
        if isinstance(step, int):
            label = step
            if isinstance(node[step], dict) and ("name" in node[step] or "key" in node[step]):
                label = node[step].get("name", node[step].get("key"))
            out += f"[{label}]"
        else:
            out += ("." if out else "") + step
        node = node[step]
    return out


def _leaves(node, path=()):
    """(path, value) of every number and exact-rational string."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _leaves(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _leaves(value, (*path, i))
    elif isinstance(node, bool):
        return
    elif isinstance(node, int | float) or (isinstance(node, str) and RATIONAL.match(node)):
        yield path, node


def _twin(data: dict, path: tuple) -> tuple | None:
    """The exact twin's path of a double (or None)."""
    parent = _get(data, path[:-1])
    if path[-1] == "value" and "exact" in parent and path[0] == "constants":
        return (*path[:-1], "exact") if parent["exact"] is not None else None
    if path[0] == "conditions" and path[-1] in ("value", "margin"):
        return (*path[:-1], "exact", path[-1])
    if path[0] == "matrices" and "rows" in path:
        i = path.index("rows")
        return (*path[:i], "exact", *path[i + 1 :])
    return None


def _get(data, path):
    for step in path:
        data = data[step]
    return data


def _set(data, path, value) -> None:
    _get(data, path[:-1])[path[-1]] = value


def _changed(value):
    if isinstance(value, str):
        q = Fraction(value) * Fraction(1001, 1000) + Fraction(1, 997)
        return f"{q.numerator}/{q.denominator}" if q.denominator != 1 else str(q.numerator)
    if isinstance(value, int):
        return value + 1
    return value * 1.001 + 1 / 997


def _mutations(data: dict):
    """(readable name, mode, mutated copy) for every numeric field."""
    twins = set()
    for path, value in _leaves(data):
        if _advisory(path):
            continue
        twin = _twin(data, path) if isinstance(value, float) else None
        name = _name(data, path)
        modes = ["alone"]
        if twin is not None:
            twins.add(twin)
            modes.append("both")
        elif path in twins:
            modes = ["exact"]
        for mode in modes:
            changed = copy.deepcopy(data)
            if mode == "both":
                q = Fraction(_changed(_get(data, twin)))
                _set(changed, twin, f"{q.numerator}/{q.denominator}")
                _set(changed, path, float(q))
            else:
                _set(changed, path, _changed(value))
            yield name, mode, changed


def _ident(name: str) -> str:
    """What a failing check must mention: the record's name or the matrix."""
    m = re.match(r"^(constants|conditions)\[([^\]]+)\]", name)
    if m:
        return m.group(2)
    m = re.match(r"^matrices\.(\w+)", name)
    if m:
        return m.group(1) if m.group(1) != "sos" else name.split(".")[2]
    return name.split(".")[0].split("[")[0]


@pytest.mark.parametrize("route", list(CASES))
def test_every_numeric_field_is_checked(certificates, route) -> None:
    data, problem, folder = certificates[route]
    path = folder / "certificate.json"
    path.write_text(json.dumps(data))
    assert verify(path, problem).ok
    passed, unnamed, count = [], [], 0
    for name, mode, changed in _mutations(data):
        if any(w.match(name) for w in WITNESSES):
            continue
        count += 1
        path.write_text(json.dumps(changed))
        report = verify(path, problem)
        if report.ok:
            passed.append((name, mode))
            continue
        failing = [c for c in report.checks if not c.holds]
        ident = _ident(name)
        if not any(ident in f"{c.field} {c.key} {c.detail}" for c in failing):
            unnamed.append((name, mode, [(c.key, c.field) for c in failing]))
    assert count > 40
    assert not passed, f"changed fields that still verify: {passed}"
    assert not unnamed, f"rejected without naming the field: {unnamed}"


def test_the_advisory_list_is_documented() -> None:
    text = (PROBLEMS.parent / "docs" / "security.md").read_text()
    for key in advisory_fields():
        assert f"`{key}`" in text, key
