"""Every shipped certificate is identical in every exact field to the committed record.

The records in tests/data/exact_fields/ were committed at the start of issue #19 (the
pipeline redesign), from the tree before it; a change that alters a certificate's
mathematics regenerates them (``python tests/helpers/exact_fields.py``) in a commit that
shows the diff and says why.
"""

from __future__ import annotations

import json

import pytest

from helpers.exact_fields import DATA, SHIPPED, certificate_of, exact_digest, exact_fields

SLOW = {"hopper_linear", "quadrotor_rows"}  # minutes of sound bounds each
DIGESTS = json.loads((DATA / "digests.json").read_text())


def _cases():
    for path in SHIPPED:
        marks = [pytest.mark.slow] if path.stem in SLOW else []
        yield pytest.param(path, id=path.stem, marks=marks)


def test_every_shipped_problem_has_a_record():
    assert sorted(DIGESTS) == sorted(p.stem for p in SHIPPED)


@pytest.mark.parametrize("path", list(_cases()))
def test_exact_fields_unchanged(path):
    fields = exact_fields(certificate_of(path))
    recorded = json.loads((DATA / f"{path.stem}.json").read_text())
    assert exact_digest(recorded) == DIGESTS[path.stem]  # the record is the committed one
    for key in recorded:  # field by field first: a failure names what changed
        assert fields[key] == recorded[key], f"{path.stem}: {key} changed"
    assert exact_digest(fields) == DIGESTS[path.stem]
