"""Stage "emission": verified controller code for the robot's control loop.

:func:`emit` writes, from one definition per function (the problem's sympy expressions and
the filter's guarded casadi graph, read into a branch-aware DAG), C99 (``<name>_safety.h``,
``<name>_safety.c``), plain Python and numpy (``<name>_safety.py``), a C harness and a
README; :func:`verify_emitted` compiles the C with ``-std=c99 -O2 -Wall -Wextra -Werror
-pedantic`` and checks C, Python and numpy against a 32-digit reference on at least
10,000 points of the workspace and its delicate places (:class:`CodeCheck`).
"""

from romsynth.emit.check import CFLAGS, TOLERANCE, CodeCheck, verify_emitted
from romsynth.emit.emitter import EmittedCode, emit
from romsynth.emit.functions import EmitError, EmitInputError, FunctionSpec
from romsynth.emit.stage import code_stage

__all__ = [
    "CFLAGS",
    "TOLERANCE",
    "CodeCheck",
    "EmittedCode",
    "EmitError",
    "EmitInputError",
    "FunctionSpec",
    "code_stage",
    "emit",
    "verify_emitted",
]
