"""Shared test helpers, importable as ``helpers`` (``pythonpath = ["tests"]`` in pyproject.toml).

Plain names only (fixtures live in tests/conftest.py): the repository's paths and the
certify-then-validate helper. The canonical small problems are in :mod:`helpers.problems`,
the exact fields of a certificate in :mod:`helpers.exact_fields`.
"""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PROBLEMS = ROOT / "problems"
SHIPPED = sorted(PROBLEMS.glob("*.yaml"))
DATA = ROOT / "tests" / "data"


def validated(problem, options=None):
    """The certificate of a certify run followed by the validation stage (as the CLI runs)."""
    from romsynth.pipeline.certify import certify_run, validate_run

    return validate_run(certify_run(problem, options)).certificate
