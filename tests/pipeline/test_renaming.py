"""User names cannot reach romsynth's own names: renaming every user name changes no number.

Issue #21 (1a): a problem whose user names looked like an internal name (a state called
``r1_dot`` beside the reference ``r1``) was refused as "not affine", because the rate of
the reference was the sympy symbol ``r1_dot``. Internal symbols now start with an
underscore (``romsynth.core.symbols``), which no user name can. Each pattern below renames
EVERY user name of a shipped problem (parameters, states, inputs, references,
feed-forwards, error coordinates) into a name romsynth uses for itself somewhere: the
displayed rate ``<reference>_dot`` of a reference component, the default error
coordinate ``z_<state>``, the names of numerical modules and of sympy's constants
(``numpy``, ``E``, ``I``, ...), the filter's own ``N`` and ``s``. The certificate must come
out with the same status, the same conditions and the same exact numbers.
"""

from __future__ import annotations

import json
import re
from fractions import Fraction
from pathlib import Path

import pytest
import yaml

from helpers.exact_fields import ROOT, certificate_of, exact_fields

FAST = ["double_integrator", "manipulator_2link", "cubic_damping"]
SLOW = ["drag_double_integrator", "current_drift", "double_integrator_walls", "quadrotor_rows"]

CODE_WORDS = (
    "N", "s", "u", "numpy", "scipy", "mpmath", "math", "E", "I", "S", "O", "Q", "x", "y",
    "z", "w", "r", "t", "e", "np", "sp", "Matrix", "Symbol", "Integer", "Rational",
)  # fmt: skip
TEXT_FIELDS = {"name", "description", "kind", "route", "mu"}  # strings that are not math


def _path(stem: str) -> Path:
    found = sorted(ROOT.glob(f"problems/**/{stem}.yaml"))
    assert len(found) == 1, stem
    return found[0]


def _user_names(data: dict) -> tuple[list[str], list[str]]:
    """(references, every other user name) of a problem file's data, psi's names first."""
    interface, cert = data["interface"], data.get("certificate", {})
    names = list(data.get("parameters", {}))
    for section, key in [("fom", "states"), ("fom", "inputs"), ("rom", "states")]:
        names += data[section][key]
    names += data["rom"].get("inputs", [])
    names += interface.get("feedforward") or []
    names += [e["name"] for e in cert.get("error_coordinates") or []]
    psi = " ".join(map(str, data["rom"]["control_projection"]))
    first = [n for n in names if re.search(rf"\b{n}\b", psi)]  # they enter zdot
    return list(interface["reference"]), first + [n for n in names if n not in first]


def rate_pattern(refs: list[str], others: list[str]) -> dict[str, str]:
    """References become q<j>; the others become q<j>_dot, the displayed rate of q<j>."""
    mapping = {r: f"q{j}" for j, r in enumerate(refs)}
    for k, n in enumerate(others):
        mapping[n] = f"q{k}_dot" if k < len(refs) else f"n{k}_dot"
    return mapping


def coordinate_pattern(refs: list[str], others: list[str]) -> dict[str, str]:
    """Every name n becomes z_<the next name>: the default error coordinate's display."""
    names = refs + others
    return {n: f"z_{names[(k + 1) % len(names)]}" for k, n in enumerate(names)}


def code_pattern(refs: list[str], others: list[str]) -> dict[str, str]:
    """Every name becomes a word of the code's own (numpy, E, N, s, ...), then word<k>."""
    names = refs + others
    words = [CODE_WORDS[k % len(CODE_WORDS)] + ("" if k < len(CODE_WORDS) else str(k))
             for k in range(len(names))]  # fmt: skip
    return dict(zip(names, words, strict=True))


PATTERNS = {"rate": rate_pattern, "coordinate": coordinate_pattern, "code": code_pattern}


def _rename_text(text: str, mapping: dict[str, str]) -> str:
    pattern = re.compile(r"\b(" + "|".join(map(re.escape, mapping)) + r")\b")
    return pattern.sub(lambda m: mapping[m.group(1)], text)


def _rename(value, mapping: dict[str, str], key: str | None = None):
    if isinstance(value, dict):
        return {mapping.get(k, k): _rename(v, mapping, k) for k, v in value.items()}
    if isinstance(value, list):
        return [_rename(v, mapping, key) for v in value]
    if isinstance(value, str) and key not in TEXT_FIELDS and key != "units":
        return _rename_text(value, mapping)
    if isinstance(value, str) and key == "name" and value in mapping:
        return mapping[value]  # an error coordinate's name
    return value


def renamed_problem(stem: str, pattern: str, folder: Path) -> tuple[Path, dict[str, str]]:
    data = yaml.safe_load(_path(stem).read_text())
    refs, others = _user_names(data)
    mapping = PATTERNS[pattern](refs, others)
    assert len(set(mapping.values())) == len(mapping), "a renaming must stay one to one"
    renamed = _rename(data, mapping)
    renamed["units"] = {mapping.get(k, k): v for k, v in data.get("units", {}).items()}
    out = folder / f"{stem}_{pattern}.yaml"
    out.write_text(yaml.safe_dump(renamed, sort_keys=False))
    return out, mapping


def _numbers(fields: dict) -> dict:
    """Status, conditions and constants with every exact value as a number."""

    def number(text):
        try:
            return Fraction(str(text))
        except (ValueError, ZeroDivisionError):
            return text

    def exact(record):
        return {k: number(v) if not isinstance(v, list | dict) else v for k, v in record.items()}

    return {
        "status": fields["status"],
        "conditions": [(c["key"], c["holds"], c["label"], exact(c["exact"]))
                       for c in fields["conditions"]],
        "constants": [(q["name"], q["label"], number(q["exact"])) for q in fields["constants"]],
        "matrices": json.dumps(fields["matrices"], sort_keys=True),
    }  # fmt: skip


_ORIGINAL: dict[str, dict] = {}


def _original(stem: str) -> dict:
    if stem not in _ORIGINAL:
        _ORIGINAL[stem] = _numbers(exact_fields(certificate_of(_path(stem))))
    return _ORIGINAL[stem]


def _cases():
    for stem in FAST + SLOW:
        for pattern in PATTERNS:
            marks = [pytest.mark.slow] if stem in SLOW else []
            yield pytest.param(stem, pattern, id=f"{stem}-{pattern}", marks=marks)


@pytest.mark.parametrize(("stem", "pattern"), list(_cases()))
def test_renamed_problem_gives_the_same_certificate(stem, pattern, tmp_path):
    path, mapping = renamed_problem(stem, pattern, tmp_path)
    renamed = _numbers(exact_fields(certificate_of(path)))
    original = _original(stem)
    assert renamed["status"] == original["status"], mapping
    assert renamed["conditions"] == original["conditions"], mapping
    assert renamed["constants"] == original["constants"], mapping
    assert renamed["matrices"] == original["matrices"], mapping


def test_a_reference_rate_named_like_a_user_state_is_not_the_user_state(tmp_path):
    """The original bug: states named r2_dot beside the reference r2 made zdot 'not affine'."""
    path, mapping = renamed_problem("double_integrator", "rate", tmp_path)
    text = path.read_text()
    assert "q0_dot" in text and "q1_dot" in text and "q0" in mapping.values()
    fields = exact_fields(certificate_of(path))
    dynamics = next(c for c in fields["conditions"] if c["key"] == "linear_error_dynamics")
    assert dynamics["holds"] is True
