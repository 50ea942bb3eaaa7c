"""Errors and exit codes shared by every stage.

Exit codes of the command line (documented in README.md and in each command's
``--help``, :data:`romsynth.cli.EXIT_CODES`):

- ``0`` success (``certify``: certified; ``verify``: verified); also a reader that closed
  the pipe (``| head -1``): the command stops quietly;
- ``1`` ran to the end but the answer is negative (not certified, refuted or empirical;
  a check failed; a certificate that claims no guarantee; an interface synthesis that
  does not apply);
- ``2`` bad input (a problem or certificate file that cannot be read, parsed or
  validated, a usage error, an output folder romsynth may not write);
- ``3`` solver or internal failure, emitted code that does not compute what was
  certified, or a limit (time, memory, disk, a killed worker, an interrupt).

With ``--json`` an error is one JSON object on stdout whose ``file``, ``line`` and
``field`` are a :class:`ProblemError`'s ``file``, ``line`` and ``path``.
"""

from __future__ import annotations

__all__ = [
    "EXIT_OK",
    "EXIT_NEGATIVE",
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL",
    "RomsynthError",
    "ProblemError",
    "ExpressionError",
    "ModelError",
    "SolverUnavailableError",
]

EXIT_OK = 0
EXIT_NEGATIVE = 1
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 3


class RomsynthError(Exception):
    """Base class of romsynth's own errors."""

    exit_code = EXIT_INTERNAL


class ExpressionError(ValueError):
    """An expression string that the safe parser refuses (no location attached yet)."""


class ProblemError(RomsynthError, ValueError):
    """Bad input in a problem file: names the file, the field path and what was expected.

    Parameters
    ----------
    message
        What is wrong and what was expected, in plain words.
    path
        The field path inside the file, e.g. ``safety.constraints[0].h``.
    file
        The problem file's path as given by the user.
    line
        1-based line number in the file where the field starts, when known.
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(
        self,
        message: str,
        path: str = "",
        file: str | None = None,
        line: int | None = None,
    ) -> None:
        self.message = message
        self.path = path
        self.file = file
        self.line = line
        super().__init__(str(self))

    def located(self, file: str | None = None, line: int | None = None) -> ProblemError:
        """Return a copy with the file (and line, when not yet known) filled in."""
        return ProblemError(
            self.message,
            self.path,
            file if file is not None else self.file,
            self.line if self.line is not None else line,
        )

    def __str__(self) -> str:
        where = self.file or "<problem>"
        if self.line is not None:
            where += f":{self.line}"
        field = f" {self.path}:" if self.path else ""
        return f"{where}:{field} {self.message}"


class ModelError(ProblemError):
    """A problem file that parses but whose model is inconsistent (shapes, dependencies)."""


class SolverUnavailableError(RomsynthError):
    """No SDP solver that the LMI route can use is installed (exit 3).

    The message names the solver the problem asked for (``certificate.options.solver``),
    the fallback (SCS) and what cvxpy reports as installed.
    """

    exit_code = EXIT_INTERNAL
