"""Shared fixtures (plain names, paths and canonical problems are in tests/helpers/)."""

from __future__ import annotations

import pytest

from helpers.problems import MINIMAL


@pytest.fixture
def minimal_text() -> str:
    """The minimal valid problem text (:data:`helpers.problems.MINIMAL`)."""
    return MINIMAL
